#pragma once
// Weighting masks derived from the ground truth's per-vertex temporal
// variation: vertices that move more get a larger loss weight.
//
// Rule (quantile thresholds of the variation):
//   levels w_0 < w_1 < ... < w_{K-1} (the weights), quantiles q_1 < ... < q_{K-1}
//   in (0, 1) (default q_j = j / K: K bins of equal vertex count);
//   thresholds t_j = quantile_of_sorted(sorted variation, q_j) (metrics/aggregate.h), numpy's default "linear"
//   interpolation over the sorted values (position q * (V - 1));
//   level(v) = #{ j : variation_v > t_j }   (strictly greater: ties stay low,
//   so a mesh that does not move at all gets the lowest weight everywhere);
//   weight(v) = w_{level(v)}.
// The paper's levels: VOCAset two [0.5, 1.5] (the default here), BIWI four
// [0.5, 1, 2, 4]; each family's are in datasets/family.h.
//
// Example (a unit test): variation {0, 1, 2, 3}, levels {0.5, 1.5}, default
// quantile 0.5 -> threshold 1.5 -> level {0, 0, 1, 1}, weight {0.5, 0.5, 1.5, 1.5}.
//
// Pure: no I/O; the quantiles are metrics/aggregate.h's.

#include <cstdint>
#include <string>
#include <vector>

namespace tb {

struct WeightMaskOptions {
  // The weights, strictly ascending, at least one, all finite and > 0.
  std::vector<double> levels = {0.5, 1.5};
  // K - 1 strictly ascending quantiles in (0, 1); empty: j / K.
  std::vector<double> quantiles;
  // Throws ConfigError naming the field and its value.
  void check() const;
  // The quantiles in use (the given ones, or j / K).
  std::vector<double> effective_quantiles() const;
};

struct WeightMask {
  std::vector<double> thresholds;   // K - 1 variation thresholds (variation's units)
  std::vector<std::int32_t> level;  // V: level index in [0, K)
  std::vector<float> weight;        // V: levels[level[v]]
  std::vector<std::int64_t> counts; // K: vertices per level
};

// Applies the rule above. variation: V >= 1 finite values >= 0 (any units).
// Throws ShapeError on an empty or non-finite variation, ConfigError through
// options.check().
WeightMask derive_weight_mask(const std::vector<float>& variation, const WeightMaskOptions& options);

}  // namespace tb
