#include "metrics/weight_masks.h"

#include <algorithm>
#include <cctype>
#include <cmath>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "core/error.h"
#include "metrics/aggregate.h"

namespace tb {

void WeightMaskOptions::check() const {
  TB_CHECK(!levels.empty(), ConfigError, "weight mask levels: need at least one level");
  for (std::size_t i = 0; i < levels.size(); ++i) {
    TB_CHECK(std::isfinite(levels[i]) && levels[i] > 0, ConfigError,
             "weight mask levels: level {} is {}, expected a finite value > 0", i, levels[i]);
    TB_CHECK(i == 0 || levels[i] > levels[i - 1], ConfigError,
             "weight mask levels: expected strictly ascending values, got [{}]",
             fmt::join(levels, ", "));
  }
  if (quantiles.empty()) return;
  TB_CHECK(quantiles.size() + 1 == levels.size(), ConfigError,
           "weight mask quantiles: {} levels need {} quantiles, got {}", levels.size(),
           levels.size() - 1, quantiles.size());
  for (std::size_t i = 0; i < quantiles.size(); ++i) {
    TB_CHECK(quantiles[i] > 0 && quantiles[i] < 1, ConfigError,
             "weight mask quantiles: quantile {} is {}, expected a value in (0, 1)", i, quantiles[i]);
    TB_CHECK(i == 0 || quantiles[i] > quantiles[i - 1], ConfigError,
             "weight mask quantiles: expected strictly ascending values, got [{}]",
             fmt::join(quantiles, ", "));
  }
}

std::vector<double> WeightMaskOptions::effective_quantiles() const {
  if (!quantiles.empty()) return quantiles;
  std::vector<double> q;
  const double k = static_cast<double>(levels.size());
  for (std::size_t j = 1; j < levels.size(); ++j) q.push_back(static_cast<double>(j) / k);
  return q;
}

WeightMask derive_weight_mask(const std::vector<float>& variation, const WeightMaskOptions& options) {
  options.check();
  TB_CHECK(!variation.empty(), ShapeError, "weight mask: empty variation");
  for (std::size_t v = 0; v < variation.size(); ++v) {
    TB_CHECK(std::isfinite(variation[v]), ShapeError,
             "weight mask: variation of vertex {} is {}, expected a finite value", v, variation[v]);
  }
  std::vector<double> sorted(variation.begin(), variation.end());
  std::sort(sorted.begin(), sorted.end());
  WeightMask mask;
  for (double q : options.effective_quantiles()) mask.thresholds.push_back(quantile_of_sorted(sorted, q));
  mask.counts.assign(options.levels.size(), 0);
  mask.level.resize(variation.size());
  mask.weight.resize(variation.size());
  for (std::size_t v = 0; v < variation.size(); ++v) {
    std::int32_t k = 0;
    for (double t : mask.thresholds) k += static_cast<double>(variation[v]) > t ? 1 : 0;
    mask.level[v] = k;
    mask.weight[v] = static_cast<float>(options.levels[static_cast<std::size_t>(k)]);
    ++mask.counts[static_cast<std::size_t>(k)];
  }
  return mask;
}

}  // namespace tb
