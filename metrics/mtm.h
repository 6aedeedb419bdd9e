#pragma once
// Mean Temporal Misalignment (MTM) of Chae-Yeon et al., "Perceptually
// Accurate 3D Talking Head Generation" (CVPR 2025), as their evaluation code
// computes it (kaist-ami/Perceptual-3D-Talking-Head, evaluation/evaluate_MTM.py,
// commit 488a198):
//   d_t     = |v_upper(t) - v_lower(t)|, the distance of two outer-lip
//             vertices (their code: FLAME's 3531 and 3504), of G and of P
//   s       = gaussian_filter1d(d, sigma 2): a Gaussian of radius
//             floor(4 sigma + 0.5) = 8, weights normalised, the ends
//             extended by reflection (scipy's "reflect": d c b a | a b c d)
//   path    = derivative DTW of s(G) and s(P): DTW on the first differences
//             (np.diff with the first value prepended, so the first is 0),
//             cost |a - b|; traced back from the last cells, preferring the
//             diagonal, then a step in G, then in P, on ties
//   extrema = strict local maxima and minima of each smoothed curve
//             (scipy.signal.find_peaks: a flat top counts once, at its
//             middle; the first and last frames never count)
//   each path pair (i, j) with i a G extremum and j a P extremum of the same
//   kind, and j within the G extrema neighbouring i (the curve's ends when
//   there is none), gives |i - j| frames; MTM is their mean, undefined when
//   no pair matches. The split's MTM is the mean over the sequences that have
//   one (their "Overall Mean").
// Where talkbench differs: the curves are over the frames the length policy
// aligned (their code keeps both whole, and takes every second frame of
// VOCAset's 60 fps ground truth, which talkbench's loader already yields at
// 30 fps), and the vertex pair is an input (--lip-pair), so the metric exists
// on every topology.
//
// Example: a curve and the same curve delayed by 2 frames: every matched
// extremum is 2 frames off, MTM = 2.

#include <cstdint>
#include <utility>
#include <vector>

namespace tb {

// scipy.ndimage.gaussian_filter1d(x, sigma) with its defaults (mode reflect,
// truncate 4). sigma > 0; an empty input gives an empty output.
std::vector<double> gaussian_smooth(const std::vector<double>& x, double sigma);

// The indices scipy.signal.find_peaks(x) returns (no conditions): strict
// local maxima, a plateau's middle (the left one of two), never an end.
std::vector<std::int64_t> local_maxima(const std::vector<double>& x);

// The derivative-DTW warping path of x and y as (i, j) pairs, in order.
std::vector<std::pair<std::int64_t, std::int64_t>> ddtw_path(const std::vector<double>& x,
                                                             const std::vector<double>& y);

struct MtmValue {
  bool defined = false;        // false: no extremum matched
  double mean_frames = 0.0;    // mean |i - j| over the matches
  std::int64_t matches = 0;
};

// MTM of one sequence from the two lip-distance curves (any lengths).
MtmValue mean_temporal_misalignment(const std::vector<double>& gt_distance, const std::vector<double>& pred_distance,
                                    double sigma = 2.0);

}  // namespace tb
