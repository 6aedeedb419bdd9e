#pragma once
// Exact t-SNE and the silhouette score, for looking at style vectors
// (n <= a few thousand points of d <= 256 dimensions).
//
// All arrays are row-major std::vector<double>: points n x d, embeddings
// n x 2. Distances are Euclidean in the input space.
//
// ---- Silhouette score (Rousseeuw 1987) -------------------------------------
//   a(i) = mean distance from i to the other points of its own cluster
//   b(i) = smallest, over the other clusters C, of the mean distance from i
//          to the points of C
//   s(i) = (b(i) - a(i)) / max(a(i), b(i)), in [-1, 1]
//   s(i) = 0 when i is alone in its cluster, and when a(i) = b(i) = 0
//          (coincident points)
//   score = mean over all n points of s(i)
// Example: points 0, 1 (label 0) and 4, 5 (label 1) on a line:
//   s(0) = (4.5 - 1) / 4.5 = 7/9, s(1) = (3.5 - 1) / 3.5 = 5/7, and the
//   same by symmetry for 5 and 4: score = (7/9 + 5/7) / 2 = 47/63.
//
// ---- Exact t-SNE (van der Maaten and Hinton 2008) -------------------------
//   1. D_ij = |x_i - x_j|^2.
//   2. Per point i, a binary search of the precision beta_i so that
//        p_j|i = exp(-beta_i D_ij) / sum_{k != i} exp(-beta_i D_ik)
//      has entropy H_i = -sum_j p_j|i ln p_j|i = ln(perplexity), to within
//      1e-5 nats, in at most 100 steps (beta starts at 1, doubles or halves
//      until the target is bracketed, then bisects). A row that cannot reach
//      the target (duplicates: all its distances equal) keeps the closest
//      beta found and is counted in uncalibrated_rows.
//   3. p_ij = max((p_j|i + p_i|j) / (2n), 1e-12) for i != j.
//   4. y_i start as independent draws from N(0, 1e-4) per coordinate
//      (variance 1e-4, standard deviation 1e-2, the paper's N(0, 1e-4 I)):
//      SplitMix64(seed) gives two uniforms per point, u1 = (k + 1) / 2^53 in
//      (0, 1] and u2 = k' / 2^53 in [0, 1) from the top 53 bits of two draws,
//      and Box-Muller y_i = 1e-2 * sqrt(-2 ln u1) * (cos 2 pi u2, sin 2 pi u2).
//   5. q_ij = w_ij / Z, w_ij = 1 / (1 + |y_i - y_j|^2), Z = sum_{k != l} w_kl.
//      Gradient g_i = 4 sum_j (e p_ij - q_ij) w_ij (y_i - y_j), with the
//      early exaggeration e = early_exaggeration for the first
//      exaggeration_iterations iterations, then 1.
//   6. Per coordinate, gains (delta-bar-delta): gain + 0.2 when the gradient
//      and the previous update have opposite signs (g * u < 0), else
//      gain * 0.8, never below 0.01; u = m u - eta * gain * g; y += u; then
//      the embedding is centred (mean subtracted). Momentum m = 0.5 during
//      the exaggeration phase, 0.8 after it (sklearn's schedule).
//   7. kl_divergence = sum_{i != j} p_ij ln(p_ij / q_ij) at the final y,
//      with the unexaggerated p.
// Deterministic: single-threaded loops in a fixed order, so the same inputs,
// options and build give bit-identical output. The uniform draws are the same
// on every platform; the normals and everything after them go through libm
// (exp, log, cos, sin) and Eigen's SIMD sums, and the descent amplifies a
// last-bit difference (roughly tenfold per step at eta = 200, n = 20): on
// another libm, compiler or instruction set expect an equally good but
// different layout, not nearby numbers. Compare runs by KL or silhouette.
// Step size: when 4 eta e / n is far above 1 (40 for the defaults at n = 60)
// the exaggeration phase oscillates rather than contracting smoothly, and the
// clusters form only in the second phase: keep the 1000 iterations for small n.
// Cost: O(n^2 d) once for the affinities, O(n^2) per iteration, 8 n^2 bytes
// for P (32 MB at n = 2000).

#include <cstdint>
#include <optional>
#include <vector>

namespace tb {

struct TsneOptions {
  // Effective number of neighbours, >= 1. For small n it is clamped to
  // max(1, min(perplexity, (n - 1) / 3)); the value used is recorded.
  double perplexity = 30.0;
  int iterations = 1000;  // gradient steps, >= 1
  // Step size eta, > 0; <= 0 means "auto": max(n / early_exaggeration / 4, 50).
  double learning_rate = 200.0;
  double early_exaggeration = 12.0;   // factor on p during the first phase, >= 1
  int exaggeration_iterations = 250;  // length of that phase (and of momentum 0.5), >= 0
  std::uint64_t seed = 0;             // seed of the initial positions (SplitMix64)
  // Exact O(n^2) t-SNE up to this many points, >= 2; more is a ConfigError
  // asking the caller to subsample.
  int max_points = 2000;
  // Throws ConfigError naming the bad field and its value.
  void check() const;
};

struct TsneResult {
  std::vector<double> xy;           // n x 2 row-major embedding, centred
  double perplexity_used = 0.0;     // after clamping to the point count; 0 for n <= 1
  double learning_rate_used = 0.0;  // eta after the "auto" rule; 0 for n <= 1
  double kl_divergence = 0.0;       // KL(P || Q) at the final embedding (nats)
  int iterations = 0;               // gradient steps run; 0 for n <= 1
  int uncalibrated_rows = 0;        // rows whose entropy missed ln(perplexity) by > 1e-5
};

// Exact t-SNE of n points (see above). points: n x d row-major, d >= 1.
// n <= 1 is not an error: xy is 2n zeros (a single point sits at the
// origin), every other field is 0, and no optimisation is run.
// Throws ShapeError when points.size() != n * d, n < 0 or d < 1, or a value
// is not finite (naming the row and column); ConfigError on bad options or
// n > options.max_points.
// Example: two points give perplexity_used 1 (each point's only neighbour
// has p_j|i = 1) and kl_divergence 0 (p_12 = q_12 = 1/2 wherever they lie).
TsneResult tsne(const std::vector<double>& points, int n, int d, const TsneOptions& options);

// Step 2 above on its own: the conditional affinities of n points.
struct ConditionalAffinities {
  std::vector<double> p;      // n x n row-major, p[i * n + j] = p_j|i; rows sum to 1, diagonal 0
  std::vector<double> beta;   // n precisions (1 / (2 sigma_i^2)), in 1 / (input units)^2
  int uncalibrated_rows = 0;  // rows whose entropy missed ln(perplexity) by > 1e-5
};
// perplexity is used as given (no clamping), >= 1: a target above n - 1 is
// unreachable and leaves every row uncalibrated. n >= 2.
// Throws ShapeError as tsne() does (and for n < 2), ConfigError for
// perplexity < 1 or not finite.
// Example: for 3 points at 0, 1, 2 on a line and perplexity 2, the middle
// row is (1/2, 0, 1/2) for any beta: its entropy is ln 2 exactly.
ConditionalAffinities conditional_affinities(const std::vector<double>& points, int n, int d, double perplexity);

// The silhouette score (see above) of n points with cluster labels (any ints).
// points: n x d row-major; labels: n values.
// Returns std::nullopt when fewer than 2 distinct labels are present
// (including n = 0). When every point is alone in its cluster the score is 0
// (sklearn raises instead).
// Throws ShapeError when points.size() != n * d, labels.size() != n, n < 0,
// d < 1, or a value is not finite (naming the row).
// Example: see the line example above: 47/63.
std::optional<double> silhouette_score(const std::vector<double>& points, int n, int d, const std::vector<int>& labels);

}  // namespace tb
