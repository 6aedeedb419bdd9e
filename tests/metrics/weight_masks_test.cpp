#include "metrics/weight_masks.h"

#include <cmath>

#include <gtest/gtest.h>

#include "core/error.h"
#include "metrics/aggregate.h"

namespace tb {
namespace {

TEST(WeightMasks, HeaderExampleTwoLevels) {
  const WeightMask m = derive_weight_mask({0, 1, 2, 3}, WeightMaskOptions{});
  ASSERT_EQ(m.thresholds.size(), 1u);
  EXPECT_DOUBLE_EQ(m.thresholds[0], 1.5);
  EXPECT_EQ(m.level, (std::vector<std::int32_t>{0, 0, 1, 1}));
  EXPECT_EQ(m.weight, (std::vector<float>{0.5f, 0.5f, 1.5f, 1.5f}));
  EXPECT_EQ(m.counts, (std::vector<std::int64_t>{2, 2}));
}

TEST(WeightMasks, BiwiFourLevelsByQuartiles) {
  WeightMaskOptions o;
  o.levels = {0.5, 1, 2, 4};  // BIWI's (datasets/family.h)
  // Variation in shuffled order: 0..7. Quartile thresholds at 1.75, 3.5, 5.25.
  const WeightMask m = derive_weight_mask({7, 0, 5, 2, 6, 1, 4, 3}, o);
  ASSERT_EQ(m.thresholds.size(), 3u);
  EXPECT_DOUBLE_EQ(m.thresholds[0], 1.75);
  EXPECT_DOUBLE_EQ(m.thresholds[1], 3.5);
  EXPECT_DOUBLE_EQ(m.thresholds[2], 5.25);
  EXPECT_EQ(m.level, (std::vector<std::int32_t>{3, 0, 2, 1, 3, 0, 2, 1}));
  EXPECT_EQ(m.weight, (std::vector<float>{4, 0.5f, 2, 1, 4, 0.5f, 2, 1}));
  EXPECT_EQ(m.counts, (std::vector<std::int64_t>{2, 2, 2, 2}));
}

TEST(WeightMasks, ConfiguredQuantilesMoveTheThreshold) {
  WeightMaskOptions o;
  o.quantiles = {0.9};  // only the top tenth gets the high weight
  std::vector<float> var(11);
  for (int i = 0; i <= 10; ++i) var[static_cast<std::size_t>(i)] = static_cast<float>(i);
  const WeightMask m = derive_weight_mask(var, o);
  EXPECT_DOUBLE_EQ(m.thresholds[0], 9.0);
  EXPECT_EQ(m.counts, (std::vector<std::int64_t>{10, 1}));
  EXPECT_EQ(m.level.back(), 1);
}

TEST(WeightMasks, TiesStayAtTheLowerLevel) {
  const WeightMask m = derive_weight_mask({0, 0, 0, 0}, WeightMaskOptions{});
  EXPECT_EQ(m.counts, (std::vector<std::int64_t>{4, 0}));
  WeightMaskOptions one;
  one.levels = {1.0};
  const WeightMask u = derive_weight_mask({3, 1}, one);
  EXPECT_TRUE(u.thresholds.empty());
  EXPECT_EQ(u.weight, (std::vector<float>{1, 1}));
}

TEST(WeightMasks, DefaultLevelsAreVocasets) {
  EXPECT_EQ(WeightMaskOptions{}.levels, (std::vector<double>{0.5, 1.5}));
}

TEST(WeightMasks, QuantileMatchesNumpyLinear) {
  // numpy.quantile([4, 1, 3, 2], 0.25) == 1.75
  EXPECT_DOUBLE_EQ(quantile_of({4, 1, 3, 2}, 0.25), 1.75);
  EXPECT_DOUBLE_EQ(quantile_of_sorted({1, 2, 3, 4}, 0.25), 1.75);
  EXPECT_DOUBLE_EQ(quantile_of_sorted({5}, 0.7), 5.0);
  EXPECT_DOUBLE_EQ(quantile_of_sorted({1, 2}, 1.0), 2.0);
  EXPECT_THROW(quantile_of_sorted({}, 0.5), ShapeError);
  EXPECT_THROW(quantile_of_sorted({1}, 1.5), ConfigError);
}

TEST(WeightMasks, BadOptionsAndInputsThrow) {
  WeightMaskOptions o;
  o.levels = {1.5, 0.5};
  EXPECT_THROW(o.check(), ConfigError);
  o.levels = {0.5, 1.5};
  o.quantiles = {0.2, 0.4};
  EXPECT_THROW(o.check(), ConfigError);  // 2 levels need 1 quantile
  o.quantiles = {1.0};
  EXPECT_THROW(o.check(), ConfigError);
  o.quantiles = {};
  o.levels = {0.0, 1.0};
  EXPECT_THROW(o.check(), ConfigError);
  o.levels = {};
  EXPECT_THROW(o.check(), ConfigError);
  EXPECT_THROW(derive_weight_mask({}, WeightMaskOptions{}), ShapeError);
  EXPECT_THROW(derive_weight_mask({1.0f, std::nanf("")}, WeightMaskOptions{}), ShapeError);
}

}  // namespace
}  // namespace tb
