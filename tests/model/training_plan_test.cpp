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

TEST(TrainingPlan, CosineWarmsUpLinearlyThenDecaysToZeroAfterTheLastStep) {
  // warmup 10, steps 110: s / 10 up to 10, then (1 + cos(pi (s - 10) / 101)) / 2.
  EXPECT_DOUBLE_EQ(cosine_lr(1, 10, 110, 1e-3), 1e-4);
  EXPECT_DOUBLE_EQ(cosine_lr(10, 10, 110, 1e-3), 1e-3);
  EXPECT_NEAR(cosine_lr(60, 10, 110, 1e-3), 1e-3 * 0.5 * (1 + std::cos(M_PI * 50.0 / 101.0)), 1e-18);
  EXPECT_NEAR(cosine_lr(110, 10, 110, 1e-3), 1e-3 * 0.5 * (1 + std::cos(M_PI * 100.0 / 101.0)), 1e-18);
  EXPECT_GT(cosine_lr(110, 10, 110, 1e-3), 0.0);  // the last step still learns
  EXPECT_EQ(cosine_lr(111, 10, 110, 1e-3), 0.0);
  double previous = 1;
  for (std::int64_t s = 10; s <= 110; ++s) {
    const double lr = cosine_lr(s, 10, 110, 1.0);
    EXPECT_LE(lr, previous);
    previous = lr;
  }
  EXPECT_THROW(cosine_lr(0, 10, 110, 1), ConfigError);
  TrainOptions o;
  EXPECT_EQ(o.schedule, LrSchedule::kCosine);
  EXPECT_DOUBLE_EQ(scheduled_lr(o, o.warmup, 64), o.lr);
  o.schedule = LrSchedule::kNoam;
  EXPECT_DOUBLE_EQ(scheduled_lr(o, 4 * o.warmup, 64), o.lr / 2);
  // Enums: another name is refused where it is read (a JSON file, the command line).
  EXPECT_THROW(TrainOptions::from_json({{"schedule", "linear"}}, "t"), ConfigError);
  EXPECT_THROW(TrainOptions::from_json({{"style_reference", "self"}}, "t"), ConfigError);
  EXPECT_EQ(TrainOptions::from_json({{"schedule", "noam"}, {"style_reference", "own"}}, "t").style_reference,
            StyleReference::kOwn);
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
  o.loss.regulariser = Regulariser::kTikhonov;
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
  EXPECT_EQ(message({{"steps", "ten"}}), "opts.json: steps: expects an integer in [1, 100000000], got \"ten\"");
  EXPECT_EQ(message({{"loss", {{"laplacian", "cotangnet"}}}}),
            "opts.json: loss.laplacian: 'cotangnet' is not one of cotangent, uniform (did you mean 'cotangent'?)");
  EXPECT_EQ(message({{"loss", {{"laplacian", "cot"}}}}), "opts.json: loss.laplacian: 'cot' is not one of cotangent, uniform");
}

// The checks of train's options on the same values from JSON: integers that
// are integers (never rounded or wrapped), the CLI's ranges, the key's path.
TEST(TrainingPlan, OptionsFromJsonHaveTheCommandLinesChecksAndNameTheKeyPath) {
  auto message = [](const std::string& text) {
    try {
      TrainOptions::from_json(nlohmann::json::parse(text), "o.json");
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_EQ(message(R"({"seed": -1})"), "o.json: seed: expects an integer in [0, 18446744073709551615], got -1");
  EXPECT_EQ(message(R"({"seed": 1.5})"), "o.json: seed: expects an integer in [0, 18446744073709551615], got 1.5");
  EXPECT_EQ(message(R"({"seed": 1e30})"), "o.json: seed: expects an integer in [0, 18446744073709551615], got 1e+30");
  EXPECT_EQ(message(R"({"steps": 1099511627776})"), "o.json: steps: 1099511627776 is outside [1, 100000000]");
  EXPECT_EQ(message(R"({"steps": 4.0})"), "o.json: steps: expects an integer in [1, 100000000], got 4.0");
  EXPECT_EQ(message(R"({"batch_size": 4097})"), "o.json: batch_size: 4097 is outside [1, 4096]");
  EXPECT_EQ(message(R"({"beta2": 1})"), "o.json: beta2: 1 is outside [0, 1)");
  EXPECT_EQ(message(R"({"eps": 0})"), "o.json: eps: 0 is outside (0, 1)");
  EXPECT_EQ(message(R"({"loss": {"lambda": -2}})"), "o.json: loss.lambda: -2 is outside [0, 1000000000]");
  EXPECT_EQ(message(R"({"loss": {"temporal": 1}})"), "o.json: loss.temporal: expects true or false, got 1");
  EXPECT_EQ(message(R"({"loss": {"lamda": 2}})"), "o.json: loss: unknown key 'lamda' (did you mean 'lambda'?)");
  EXPECT_EQ(message(R"({"loss": 3})"), "o.json: loss: expects a JSON object, got 3");
  EXPECT_EQ(message(R"([1])"), "o.json: expects a JSON object, got [1]");
  // The largest seed is one.
  EXPECT_EQ(TrainOptions::from_json(nlohmann::json::parse(R"({"seed": 18446744073709551615})"), "o").seed,
            18446744073709551615ull);
}

TEST(ConfigFields, ReadsNestedObjectsAndArraysNamingThePath) {
  const auto j = nlohmann::json::parse(R"({"a": {"n": 3, "s": "x"}, "list": [1, "two"], "f": 0.5})");
  const ConfigFields top(j, "c.json", "", {"a", "list", "f", "absent"});
  const ConfigFields a = top.object("a", {"n", "s"});
  int n = 0;
  a.get("n", &n, 1, 5);
  EXPECT_EQ(n, 3);
  std::string s = "kept";
  a.get("missing", &s);
  EXPECT_EQ(s, "kept");
  EXPECT_EQ(a.where("n"), "c.json: a.n");
  const auto& list = top.array("list");
  EXPECT_EQ(ConfigFields::integer(list[0], "c.json: list[0]", 0, 9), 1);
  try {
    ConfigFields::integer(list[1], "c.json: list[1]", 0, 9);
    ADD_FAILURE() << "accepted";
  } catch (const ConfigError& e) {
    EXPECT_STREQ(e.what(), "c.json: list[1]: expects an integer in [0, 9], got \"two\"");
  }
  EXPECT_THROW(top.array("f"), ConfigError);
  EXPECT_TRUE(top.array("absent").empty());
  EXPECT_TRUE(top.object("absent", {}).where().find("absent") != std::string::npos);
  double f = 0;
  EXPECT_THROW(top.get("f", &f, 1.0, 2.0), ConfigError);
  top.get("f", &f, 0.0, 1.0, /*lo_open=*/true);
  EXPECT_EQ(f, 0.5);
  try {
    ConfigFields(nlohmann::json{{"zzzzzzzz", 1}}, "c.json", "x", {"a", "list"});
    ADD_FAILURE() << "accepted";
  } catch (const ConfigError& e) {
    EXPECT_STREQ(e.what(), "c.json: x: unknown key 'zzzzzzzz' (the keys are a, list)");
  }
}

}  // namespace
}  // namespace tb
