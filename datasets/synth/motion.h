#pragma once
// Facial motion of the synthetic corpus, driven by phone timings.
//
// 1. Curves (motion_curves). Every phone is a viseme target
//    (jaw, lip opening, rounding, spreading) with a dominance; the curve at
//    time t blends the targets with Gaussian dominance functions
//    (Cohen-Massaro coarticulation):
//      D_k(t) = a_k exp(-((t - lag - c_k) / w_k)^2),  w_k = coarticulation * (0.5 dur_k + 0.04 s)
//      F(t) = sum_k D_k(t) T_k / sum_k D_k(t)
//    c_k is the phone's centre, a_k its dominance (bilabials, labiodentals and
//    rounded consonants high, velars low). The jaw opens most on open vowels
//    (AA AE AO AW AY, stressed AH; AH0 is a reduced schwa). The seal curve is 1 on a plateau around the centre of
//    every B, P and M (never shifted by the lag: the lips touch at the acoustic
//    centre) and falls to 0 before the centres of the neighbouring phones
//    (beside a pause it reaches halfway into the pause: lips closed at rest).
//    Brows rise a little on stressed vowels.
// 2. Geometry (animate). Per frame, on the subject's template:
//      lip fields: upper lip up and lower lip down by open/2, rounding pushes
//      the lips forward and narrows them, spreading widens the corners;
//      the jaw rotation about the x axis through the rig's pivot, weighted by
//      the rig's jaw mask; then the seal moves each inner-lip pair (and, less,
//      the rows behind it) toward its midpoint, so at seal 1 the inner lips
//      coincide: the inner-mouth distance is exactly 0 at every B/P/M centre;
//      optional head motion: a small rigid rotation about the neck.
// Each subject's SubjectStyle scales the curves (amplitudes, jaw bias,
// rounding, spreading, coarticulation width, a timing lead or lag), so
// subjects are told apart by their motion.
//
// Example: for "bob" (B AA1 B) at 60 fps, the inner-mouth distance is 0 at
// both B centres and about 1 cm at the AA centre.

#include <cstdint>
#include <string>
#include <vector>

#include "core/alignment.h"
#include "core/vertex_sequence.h"
#include "datasets/synth/head.h"

namespace tb {

// A subject's speaking style and voice. subject_style() draws it from the
// seed; the demo may copy one subject's style onto another's template.
struct SubjectStyle {
  double jaw_gain = 1.0;         // scales the jaw curve
  double jaw_bias = 0.0;         // added to the jaw curve while speaking (fraction of the maximum)
  double lip_gain = 1.0;         // scales the lip-opening curve
  double round_gain = 1.0;       // scales rounding
  double spread_gain = 1.0;      // scales spreading
  double coarticulation = 1.0;   // scales the dominance widths (larger: smoother, more overlap)
  double lag_s = 0.0;            // motion after (+) or before (-) the audio, seconds
  double brow_gain = 0.5;        // brow raise on stressed vowels
  double head_motion_gain = 1.0; // scales the optional head motion
  int voice = 0;                 // 0 cmu_us_slt, 1 cmu_us_rms, 2 cmu_us_awb
  double f0_shift = 1.0;         // flite's f0_shift
  double duration_stretch = 1.0; // flite's duration_stretch
  // [jaw_gain, jaw_bias, lip_gain, round_gain, spread_gain, coarticulation, lag_s, brow_gain]
  std::vector<double> vector() const;
};

// Deterministic in (seed, subject index). Each style dimension walks its own
// low-discrepancy sequence from a seeded start, so the first N subjects are
// spread over the range rather than clumped. `voice` is given by the caller's
// layout (a subject keeps one voice); pass -1 to draw it.
SubjectStyle subject_style(std::uint64_t seed, int subject_index, int voice = -1);

// Per-frame curves, frame f at time f / fps.
struct MotionCurves {
  double fps = 0.0;
  std::vector<float> jaw;     // jaw opening, 0 closed, 1 the open-vowel target (times style)
  std::vector<float> open;    // lip opening
  std::vector<float> round;   // lip rounding
  std::vector<float> spread;  // lip spreading
  std::vector<float> seal;    // 1: inner lips pressed together
  std::vector<float> brow;    // brow raise
  std::int64_t frames() const { return static_cast<std::int64_t>(jaw.size()); }
};

// Throws ShapeError when frames < 1 or fps <= 0.
MotionCurves motion_curves(const Alignment& alignment, const SubjectStyle& style, double fps, std::int64_t frames);

struct AnimateOptions {
  bool head_motion = false;   // small rigid head rotation (a few tenths of a degree)
  std::uint64_t seed = 0;     // phases of the head motion
  // Nothing to refuse: a switch and a seed, every value meaningful. There
  // for the rule that every options struct has one.
  void check() const {}
};

// template_v3: the subject's neutral head (V x 3, the head's units), same
// vertex count as `head`. Returns curves.frames() frames at curves.fps.
// Throws ShapeError on a vertex-count mismatch.
VertexSequence animate(const HeadMesh& head, const std::vector<float>& template_v3, const MotionCurves& curves,
                       const SubjectStyle& style, const AnimateOptions& options = {});

// The number of frames for a clip: round(duration_s * fps), at least 1.
std::int64_t frames_for(double duration_s, double fps);

}  // namespace tb
