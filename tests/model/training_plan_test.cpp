// The training options, the learning-rate schedule and the batch order
// (model/training_plan.h).

#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include "core/error.h"
#include "model/training_plan.h"

namespace tb {
namespace {

TEST(TrainingPlan, NoamPeaksAtTheWarmupAndMatchesVaswaniForItsPeak) {
  EXPECT_DOUBLE_EQ(noam_lr(1600, 1600, 0.01), 0.01);
  EXPECT_DOUBLE_EQ(noam_lr(800, 1600, 0.01), 0.005);
  EXPECT_DOUBLE_EQ(noam_lr(6400, 1600, 0.01), 0.005);
  // d_model^-0.5 min(s^-0.5, s warmup^-1.5) with peak (d_model warmup)^-0.5.
  const double d = 256, w = 4000, peak = 1 / std::sqrt(d * w);
  for (double s : {1.0, 100.0, 4000.0, 20000.0}) {
    EXPECT_NEAR(noam_lr(static_cast<std::int64_t>(s), 4000, peak),
                std::pow(d, -0.5) * std::min(std::pow(s, -0.5), s * std::pow(w, -1.5)), 1e-15);
  }
  EXPECT_THROW(noam_lr(0, 10, 1), ConfigError);
  TrainOptions o;
  o.lr = 0;
  o.warmup = 4000;
  EXPECT_DOUBLE_EQ(o.peak_lr(256), peak);
}

TEST(TrainingPlan, BatchesBucketByLengthAndCoverEveryItemOncePerEpoch) {
  const std::vector<std::int64_t> lengths = {5, 1, 4, 2, 9, 3, 7};
  const auto b0 = epoch_batches(lengths, 2, 0, 0);
  ASSERT_EQ(b0.size(), 4u);
  std::multiset<std::int32_t> seen;
  std::set<std::vector<std::int32_t>> buckets;
  for (const auto& b : b0) {
    seen.insert(b.begin(), b.end());
    buckets.insert(b);
  }
  EXPECT_EQ(seen, (std::multiset<std::int32_t>{0, 1, 2, 3, 4, 5, 6}));
  // Sorted by length 1, 2, 3, 4, 5, 7, 9: ids {1, 3}, {5, 2}, {0, 6}, {4}.
  EXPECT_EQ(buckets, (std::set<std::vector<std::int32_t>>{{1, 3}, {5, 2}, {0, 6}, {4}}));
  // The same seed and epoch: the same order; other epochs reorder.
  EXPECT_EQ(epoch_batches(lengths, 2, 0, 0), b0);
  bool differs = false;
  for (int e = 1; e < 6; ++e) differs = differs || epoch_batches(lengths, 2, 0, e) != b0;
  EXPECT_TRUE(differs);
  EXPECT_TRUE(epoch_batches({}, 3, 0, 0).empty());
  EXPECT_THROW(epoch_batches(lengths, 0, 0, 0), ConfigError);
}

TEST(TrainingPlan, OptionsRoundTripAndNameTheBadField) {
  TrainOptions o;
  o.steps = 77;
  o.loss.regulariser = "tikhonov";
  o.loss.lambda = 10;
  EXPECT_EQ(TrainOptions::from_json(o.to_json(), "t"), o);
  EXPECT_EQ(TrainOptions::from_json(nlohmann::json::object(), "t"), TrainOptions{});
  auto message = [](const nlohmann::json& j) {
    try {
      TrainOptions::from_json(j, "opts.json");
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_NE(message({{"stpes", 3}}).find("did you mean 'steps'"), std::string::npos);
  EXPECT_NE(message({{"loss", {{"regulariser", "l2"}}}}).find("loss.regulariser"), std::string::npos);
  EXPECT_NE(message({{"batch_size", 0}}).find("batch_size"), std::string::npos);
  EXPECT_NE(message({{"steps", "ten"}}).find("steps must be an integer"), std::string::npos);
  EXPECT_NE(message({{"loss", {{"laplacian", "cot"}}}}).find("cotangent or uniform"), std::string::npos);
}

}  // namespace
}  // namespace tb
