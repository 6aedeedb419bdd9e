// Mean Temporal Misalignment (metrics/mtm.h): hand values for its parts, and
// parity with the published evaluation code on the committed reference
// (tests/fixtures/mtm/make_mtm_fixture.py, run with numpy and scipy).
#include "metrics/mtm.h"

#include <cmath>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/support/test_support.h"

namespace tb {
namespace {

using nlohmann::json;

std::vector<double> doubles(const json& j) { return j.get<std::vector<double>>(); }

TEST(Mtm, SmoothingIsScipysGaussianFilter) {
  // A constant stays constant (the weights sum to 1, the ends reflect).
  for (double v : gaussian_smooth(std::vector<double>(5, 3.0), 2.0)) EXPECT_NEAR(v, 3.0, 1e-15);
  // An impulse spreads into the normalised Gaussian of radius 8.
  std::vector<double> x(41, 0.0);
  x[20] = 1.0;
  const auto s = gaussian_smooth(x, 2.0);
  double total = 0;
  for (int k = -8; k <= 8; ++k) total += std::exp(-0.125 * k * k);
  EXPECT_NEAR(s[20], 1.0 / total, 1e-15);
  EXPECT_NEAR(s[23], std::exp(-0.125 * 9) / total, 1e-15);
  EXPECT_EQ(s[11], 0.0);  // beyond the radius
  EXPECT_TRUE(gaussian_smooth({}, 2.0).empty());
}

TEST(Mtm, PeaksAreStrictAPlateauCountsOnceAndEndsNever) {
  EXPECT_EQ(local_maxima({0, 2, 1, 3, 3, 3, 0, 5}), (std::vector<std::int64_t>{1, 4}));
  EXPECT_EQ(local_maxima({0, 1, 1, 0}), (std::vector<std::int64_t>{1}));  // a two-sample top: its left one
  EXPECT_EQ(local_maxima({5, 1, 5}), (std::vector<std::int64_t>{}));
  EXPECT_EQ(local_maxima({0, 1, 1, 2}), (std::vector<std::int64_t>{}));  // a step is no peak
}

TEST(Mtm, ADelayedCurveIsMisalignedByItsDelay) {
  std::vector<double> g, p;
  for (int t = 0; t < 90; ++t) g.push_back(std::sin(t / 3.0));
  for (int t = 0; t < 90; ++t) p.push_back(std::sin((t - 3) / 3.0));
  const MtmValue v = mean_temporal_misalignment(g, p);
  ASSERT_TRUE(v.defined);
  EXPECT_GT(v.matches, 5);
  EXPECT_NEAR(v.mean_frames, 3.0, 0.35);
  EXPECT_EQ(mean_temporal_misalignment(g, g).mean_frames, 0.0);
  EXPECT_FALSE(mean_temporal_misalignment(std::vector<double>(10, 1.0), std::vector<double>(10, 1.0)).defined);
}

TEST(Mtm, EqualsThePublishedEvaluationCodeOnTheReference) {
  std::ifstream in(testing::fixture("mtm/mtm_reference.json"));
  std::stringstream ss;
  ss << in.rdbuf();
  const json ref = json::parse(ss.str());
  ASSERT_GE(ref["cases"].size(), 9u);
  for (const auto& c : ref["cases"]) {
    SCOPED_TRACE(c["name"].get<std::string>());
    const auto gs = gaussian_smooth(doubles(c["gt"]), 2.0), ps = gaussian_smooth(doubles(c["pred"]), 2.0);
    const auto rg = doubles(c["gt_smooth"]), rp = doubles(c["pred_smooth"]);
    ASSERT_EQ(gs.size(), rg.size());
    for (std::size_t i = 0; i < gs.size(); ++i) EXPECT_NEAR(gs[i], rg[i], 1e-12 * (1 + std::abs(rg[i])));
    for (std::size_t i = 0; i < ps.size(); ++i) EXPECT_NEAR(ps[i], rp[i], 1e-12 * (1 + std::abs(rp[i])));
    EXPECT_EQ(local_maxima(rg), c["gt_peaks"].get<std::vector<std::int64_t>>());
    std::vector<std::vector<std::int64_t>> path;
    for (const auto& [i, j] : ddtw_path(rg, rp)) path.push_back({i, j});
    EXPECT_EQ(path, c["path"].get<std::vector<std::vector<std::int64_t>>>());
    const MtmValue v = mean_temporal_misalignment(doubles(c["gt"]), doubles(c["pred"]));
    EXPECT_EQ(v.matches, static_cast<std::int64_t>(c["deltas"].size()));
    if (c["mtm"].is_null()) {
      EXPECT_FALSE(v.defined);
    } else {
      ASSERT_TRUE(v.defined);
      EXPECT_DOUBLE_EQ(v.mean_frames, c["mtm"].get<double>());
    }
  }
}

}  // namespace
}  // namespace tb
