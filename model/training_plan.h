#pragma once
// What a training run does, without libtorch (DESIGN.md section 7; the
// paper's section "Results", first paragraphs): the options of Stage I and
// Stage II, the learning-rate schedule, and the order in which batches are
// drawn. The training loop (model/training.h) runs them; the runners check
// and record them. Everything here is pure and deterministic.
//
// The schedule (Vaswani et al., "Attention is all you need", eq. 3), written
// with its peak value:
//   lr(s) = peak * min(s / warmup, sqrt(warmup / s)),  s = 1, 2, ... (the step about to run)
// which is d_model^-0.5 * min(s^-0.5, s * warmup^-1.5) for peak =
// (d_model * warmup)^-0.5. Stage I's default peak is that value for the
// decoder's width; Stage II's is the paper's 0.01 with 1600 warm-up steps.
//
// Batches (length-bucketed): the items are sorted by length (ties by index)
// and cut into consecutive batches of batch_size (the last one may be
// smaller), so a batch holds items of similar length and pads little; each
// epoch draws the batches in a new order, a Fisher-Yates shuffle with
// SplitMix64 seeded by (seed, epoch). Step s (0-based) is batch s % B of
// epoch s / B, B the batches per epoch: the whole data order follows from
// the seed, so a resumed run draws exactly what an uninterrupted one would.
//
// Example: lengths {5, 1, 4, 2}, batch_size 2 -> buckets {1, 3} (lengths 1, 2)
// and {2, 0} (4, 5), in an order that depends on the epoch.

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace tb {

// Stage II's loss (the paper's equation s2loss) and its ablation switches.
struct StageTwoLoss {
  bool vertex_mask = true;        // weighted vertex MAE (false: every vertex weight 1, ver_only)
  bool landmarks = true;          // + the 68-landmark MAE (and its first differences when temporal)
  double inner_mouth_weight = 2.0;  // landmark weight of the inner lips 60-67 (the others: 1)
  bool temporal = true;           // + MAEs of the first differences of vertices (and landmarks)
  std::string regulariser = "lap_mod";  // "none" | "lap_mod" (L W's columns) | "tikhonov" (|W|^2)
  double lambda = 1.0;            // the regulariser's weight (the paper: 1.0; Tik10.0: 10)
  // The mesh Laplacian of Lap-Mod: "cotangent" (of the training split's mean
  // template) or "uniform" (graph). Default cotangent: it measures curvature
  // of the surface itself, so an irregular but smooth triangulation is not
  // penalised, which the uniform one does where triangle sizes vary.
  std::string laplacian = "cotangent";
  bool operator==(const StageTwoLoss&) const = default;
};

struct TrainOptions {
  int stage = 2;                  // 1: Mel reconstruction (F_s1); 2: vertices (F_s2)
  std::int64_t steps = 1000;      // optimiser steps in all, >= 1
  int batch_size = 8;             // items per batch, >= 1
  double lr = 0.01;               // the schedule's peak; <= 0: Stage I's (d_model * warmup)^-0.5
  std::int64_t warmup = 1600;     // warm-up steps, >= 1
  double beta1 = 0.9, beta2 = 0.98, eps = 1e-9;  // Adam
  double clip = 1.0;              // gradient-norm clip (total L2 norm); 0: none
  std::uint64_t seed = 0;         // parameter initialisation, data order, dropout
  std::int64_t checkpoint_every = 100;  // steps between resume points, >= 1
  std::int64_t eval_every = 0;    // steps between validation passes; 0: at the end of every epoch
  double budget_minutes = 0;      // > 0: stop cleanly after this much training time (recorded)
  StageTwoLoss loss;              // Stage II only
  bool operator==(const TrainOptions&) const = default;

  // The schedule's peak for a decoder of width d_model (lr, or Stage I's default).
  double peak_lr(int d_model) const;
  // Throws ConfigError naming the field and its value.
  void check() const;
  // {"stage":..., "steps":..., ..., "loss": {...}}; from_json reads the same
  // keys (any subset: the others keep their defaults; unknown keys are a
  // ConfigError with the closest name) and calls check(). `what` names the source.
  nlohmann::json to_json() const;
  static TrainOptions from_json(const nlohmann::json& j, const std::string& what);
};

// The items of a run, as the runners prepare them (runners/training_data.h)
// and the plugin trains on them (model/training.h).
struct TrainItem {
  std::string id, subject;
  std::vector<std::int64_t> phone_ids, durations;  // model/phones.h ids; 16 ms frames (sum: the Mel frames)
  std::vector<float> style_audio;                  // 16 kHz, peak 1
  std::vector<float> target;                       // Stage I: Mel [T, mel_bins]; Stage II: vertices [F, 3V] (scaled)
  std::int64_t target_frames = 0;
  bool validation = false;
};

struct TrainData {
  std::vector<TrainItem> items;
  double fps = 0;                        // Stage II: the vertices' rate
  std::int64_t vertices = 0;             // Stage II: V
  std::vector<float> vertex_weights;     // [V] the weighting mask
  std::vector<std::int32_t> landmark_vertices;  // [L, 3]
  std::vector<float> landmark_bary;             // [L, 3]
  std::vector<std::int32_t> lap_rows, lap_cols;  // the V x V mesh Laplacian, COO
  std::vector<float> lap_values;
  std::string digest;                    // of everything above (the runners compute it)
};

// The schedule above. step >= 1, warmup >= 1.
double noam_lr(std::int64_t step, std::int64_t warmup, double peak);

// The batches of one epoch: item indices into `lengths`. Throws ConfigError
// when batch_size < 1; an empty `lengths` gives no batch.
std::vector<std::vector<std::int32_t>> epoch_batches(const std::vector<std::int64_t>& lengths, int batch_size,
                                                     std::uint64_t seed, std::int64_t epoch);

}  // namespace tb
