#pragma once
// The `talkbench demo` job: the whole pipeline on the embedded default, with
// nothing to download.
//
//  1. A small synthetic corpus (datasets/synth/synth.h) in the vocaset (or
//     biwi) layout in OUT/corpus (a few subjects and sentences; alignments, landmarks and
//     vertex sets ship with it).
//  2. Simulated method outputs, in FaceFormer's own format
//     (OUT/predictions/<label>/<seq>_condition_<subject>.npy, T x 3V float32,
//     absolute positions, the layout's fps), each labelled as a simulation everywhere:
//       sim-lag2    the ground truth lagged by 2 frames: P_t = G_max(t-2, 0)
//       sim-smooth  the ground truth over-smoothed in time: a Gaussian of
//                   sigma 3 frames along t (clamped at the ends)
//       sim-damped  mouth motion damped by 30%: P = T + (G - T) (1 - 0.3 w_v),
//                   T the subject's template, w_v the head rig's mouth weight
//                   (max of jaw, lip-opening and lip-width weights, in [0, 1])
//       sim-style   the synthetic motion of the same alignment on the same
//                   subject's head, driven with the next subject's style vector
//  3. `talkbench score`'s own code path (evaluation/score.h) on every sample
//     of the corpus with every metric, writing the run folder into OUT
//     (report.html, tables, summary.json, maps/).
//  4. With `render`, the renders (reports/render/render.h) and report.html
//     again with them.
// What the planted degradations imply (tests/runners/demo_test.cpp checks it):
// the lag hurts d_close_0 far more than d_close_2; damping raises d_close_k
// and lip_max_mm; over-smoothing moves d_sigma.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "evaluation/score.h"

namespace tb {

struct DemoOptions {
  std::filesystem::path out = "talkbench-demo";  // everything goes here
  std::string layout = "vocaset";    // the corpus's layout: vocaset or biwi
  int subjects = 4;                  // synthetic subjects, >= 2 (sim-style borrows the next one's style)
  int sentences = 6;                 // sentences per subject, >= 1
  std::uint64_t seed = 0;            // corpus seed (and bootstrap seed)
  int bootstrap_resamples = 2000;    // B for the CIs
  bool render = false;               // also render heatmaps (needs a display: xvfb-run)
  bool quiet = false;                // no stage lines on stderr
  // The reference model's row: the small configuration trained here, Stage
  // II from scratch, for this many steps on the corpus's ratio:75-25-0 train
  // part (0: no row; without the model plugin the row is left out, said so).
  int model_steps = 300;
  std::vector<std::string> command;  // for provenance
  // Throws ConfigError naming the bad field.
  void check() const;
};

struct DemoResult {
  ScoreResult score;
  std::filesystem::path report;      // OUT/report.html
  double synth_s = 0.0;              // corpus
  double simulate_s = 0.0;           // predictions
  double render_s = 0.0;
  double model_s = 0.0;              // training the reference model and running it
  std::string model_note;            // why the reference model's row is missing, or ""
  double total_s = 0.0;
};

// The simulations, in the order they are scored: label and description (the
// lag in ms at `fps`, the corpus's frame rate).
std::vector<std::pair<std::string, std::string>> demo_simulations(double fps = 30.0);

DemoResult demo_run(const DemoOptions& options);

}  // namespace tb
