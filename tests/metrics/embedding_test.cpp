#include "metrics/embedding.h"

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.h"
#include "metrics/aggregate.h"

namespace tb {
namespace {

// Seeded standard normals (SplitMix64 + Box-Muller), the same on every platform.
class Normals {
 public:
  explicit Normals(std::uint64_t seed) : rng_(seed) {}
  double next() {
    const double u1 = static_cast<double>((rng_.next() >> 11) + 1) * 0x1.0p-53;
    const double u2 = static_cast<double>(rng_.next() >> 11) * 0x1.0p-53;
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * 3.14159265358979323846 * u2);
  }

 private:
  SplitMix64 rng_;
};

std::vector<double> random_points(int n, int d, std::uint64_t seed) {
  Normals normals(seed);
  std::vector<double> x(static_cast<std::size_t>(n) * d);
  for (double& v : x) v = normals.next();
  return x;
}

// Three blobs of `per_blob` points in d dimensions: centres 10 * N(0, 1) per
// coordinate (about 100 apart), points centre + N(0, 1) (about 10 apart).
struct Blobs {
  std::vector<double> points;
  std::vector<int> labels;
  int n = 0;
  int d = 0;
};
Blobs three_blobs(int per_blob, int d, std::uint64_t seed) {
  Normals normals(seed);
  Blobs b;
  b.n = 3 * per_blob;
  b.d = d;
  for (int c = 0; c < 3; ++c) {
    std::vector<double> centre(static_cast<std::size_t>(d));
    for (double& v : centre) v = 10.0 * normals.next();
    for (int i = 0; i < per_blob; ++i) {
      for (int k = 0; k < d; ++k) b.points.push_back(centre[static_cast<std::size_t>(k)] + normals.next());
      b.labels.push_back(c);
    }
  }
  return b;
}

// The message of the ErrorType that fn() throws ("" when it throws nothing).
template <typename ErrorType, typename Fn>
std::string message_of(Fn fn) {
  try {
    fn();
  } catch (const ErrorType& e) {
    return e.what();
  }
  return "";
}

// ---- silhouette -------------------------------------------------------------

TEST(Silhouette, HandComputedLine) {
  // Points 0, 1 (label 0) and 4, 5 (label 1) on a line.
  //   s(0): a = 1, b = (4 + 5) / 2 = 4.5, s = 3.5 / 4.5 = 7/9
  //   s(1): a = 1, b = (3 + 4) / 2 = 3.5, s = 2.5 / 3.5 = 5/7
  //   s(4) = 5/7 and s(5) = 7/9 by symmetry.
  //   score = (7/9 + 5/7) / 2 = (49 + 45) / 126 = 47/63.
  const std::optional<double> s = silhouette_score({0, 1, 4, 5}, 4, 1, {0, 0, 1, 1});
  ASSERT_TRUE(s.has_value());
  EXPECT_NEAR(*s, 47.0 / 63.0, 1e-12);
  // Any label values, any order of the points; and the same in 2-D, rotated.
  EXPECT_NEAR(*silhouette_score({5, 0, 4, 1}, 4, 1, {-3, 7, -3, 7}), 47.0 / 63.0, 1e-12);
  const double c = 0.6, s2 = 0.8;  // a rotation by atan(4/3)
  EXPECT_NEAR(*silhouette_score({0, 0, c, s2, 4 * c, 4 * s2, 5 * c, 5 * s2}, 4, 2, {0, 0, 1, 1}), 47.0 / 63.0, 1e-12);
}

TEST(Silhouette, SingletonClusterScoresZero) {
  // Points 0, 1 (label 0) and 10 (label 1, alone).
  //   s(0): a = 1, b = 10, s = 9/10;  s(1): a = 1, b = 9, s = 8/9;  s(10) = 0.
  //   score = (9/10 + 8/9 + 0) / 3 = (81 + 80) / 270 = 161/270.
  const std::optional<double> s = silhouette_score({0, 1, 10}, 3, 1, {0, 0, 1});
  ASSERT_TRUE(s.has_value());
  EXPECT_NEAR(*s, 161.0 / 270.0, 1e-12);
  // Every point alone: every s(i) = 0.
  EXPECT_EQ(*silhouette_score({0, 1, 10}, 3, 1, {0, 1, 2}), 0.0);
}

TEST(Silhouette, WrongClusteringIsNegative) {
  // Points 0, 4 (label 0) and 1, 5 (label 1): every point is nearer the other cluster.
  //   s(0): a = 4, b = (1 + 5) / 2 = 3, s = -1/4;  s(4): a = 4, b = (3 + 1) / 2 = 2, s = -1/2
  //   s(1) = -1/2, s(5) = -1/4 by symmetry: score = -3/8.
  EXPECT_NEAR(*silhouette_score({0, 4, 1, 5}, 4, 1, {0, 0, 1, 1}), -3.0 / 8.0, 1e-12);
}

TEST(Silhouette, CoincidentPointsScoreZero) {
  // a = b = 0 for every point: s = 0 (not 0 / 0).
  EXPECT_EQ(*silhouette_score({2, 2, 2, 2}, 4, 1, {0, 0, 1, 1}), 0.0);
}

TEST(Silhouette, FewerThanTwoClustersIsUndefined) {
  EXPECT_FALSE(silhouette_score({0, 1, 4, 5}, 4, 1, {3, 3, 3, 3}).has_value());
  EXPECT_FALSE(silhouette_score({}, 0, 3, {}).has_value());
  EXPECT_FALSE(silhouette_score({1, 2}, 1, 2, {0}).has_value());
}

TEST(Silhouette, ShapeErrors) {
  EXPECT_THROW(silhouette_score({0, 1, 4, 5}, 4, 1, {0, 0, 1}), ShapeError);
  EXPECT_THROW(silhouette_score({0, 1, 4}, 4, 1, {0, 0, 1, 1}), ShapeError);
  EXPECT_THROW(silhouette_score({0, 1, 4, 5}, 4, 0, {0, 0, 1, 1}), ShapeError);
  const std::string m = message_of<ShapeError>([] { silhouette_score({0, 1, 4, NAN}, 2, 2, {0, 1}); });
  EXPECT_NE(m.find("row 1, column 1"), std::string::npos) << m;
}

// ---- perplexity calibration -------------------------------------------------

double row_entropy(const std::vector<double>& p, int n, int i) {
  double h = 0.0;
  for (int j = 0; j < n; ++j) {
    const double v = p[static_cast<std::size_t>(i * n + j)];
    if (v > 0.0) h -= v * std::log(v);
  }
  return h;
}

TEST(TsneAffinities, EveryRowHasTheTargetEntropy) {
  const int n = 40, d = 5;
  const std::vector<double> x = random_points(n, d, 11);
  for (double perplexity : {2.0, 5.0, 12.0}) {
    const ConditionalAffinities a = conditional_affinities(x, n, d, perplexity);
    EXPECT_EQ(a.uncalibrated_rows, 0);
    ASSERT_EQ(a.p.size(), static_cast<std::size_t>(n * n));
    for (int i = 0; i < n; ++i) {
      double sum = 0.0;
      for (int j = 0; j < n; ++j) sum += a.p[static_cast<std::size_t>(i * n + j)];
      EXPECT_NEAR(sum, 1.0, 1e-12) << "row " << i;
      EXPECT_EQ(a.p[static_cast<std::size_t>(i * n + i)], 0.0);
      EXPECT_NEAR(row_entropy(a.p, n, i), std::log(perplexity), 1e-4) << "row " << i << ", perplexity " << perplexity;
      EXPECT_GT(a.beta[static_cast<std::size_t>(i)], 0.0);
    }
  }
}

TEST(TsneAffinities, ScaleInvariantUpToBeta) {
  // Scaling the points by 100 scales every squared distance by 1e4: the same
  // p (to the tolerance) with beta / 1e4.
  const int n = 20, d = 3;
  std::vector<double> x = random_points(n, d, 5);
  const ConditionalAffinities a = conditional_affinities(x, n, d, 4.0);
  for (double& v : x) v *= 100.0;
  const ConditionalAffinities b = conditional_affinities(x, n, d, 4.0);
  EXPECT_EQ(b.uncalibrated_rows, 0);
  for (std::size_t k = 0; k < a.p.size(); ++k) EXPECT_NEAR(a.p[k], b.p[k], 1e-4);
  for (int i = 0; i < n; ++i) EXPECT_NEAR(b.beta[i] * 1e4 / a.beta[i], 1.0, 1e-3);
}

TEST(TsneAffinities, HeaderExampleAndUnreachableTarget) {
  // 0, 1, 2 on a line, perplexity 2: the middle row is (1/2, 0, 1/2).
  const ConditionalAffinities a = conditional_affinities({0, 1, 2}, 3, 1, 2.0);
  EXPECT_EQ(a.p[3], 0.5);
  EXPECT_EQ(a.p[4], 0.0);
  EXPECT_EQ(a.p[5], 0.5);
  EXPECT_NEAR(row_entropy(a.p, 3, 0), std::log(2.0), 1e-4);
  // Duplicates: every distance equal, entropy ln 3 whatever beta; target ln 2 unreachable.
  const ConditionalAffinities dup = conditional_affinities({1, 1, 1, 1}, 4, 1, 2.0);
  EXPECT_EQ(dup.uncalibrated_rows, 4);
  EXPECT_NEAR(dup.p[1], 1.0 / 3.0, 1e-15);
  // Errors.
  EXPECT_THROW(conditional_affinities({0, 1, 2}, 3, 1, 0.5), ConfigError);
  EXPECT_THROW(conditional_affinities({0}, 1, 1, 2.0), ShapeError);
  EXPECT_THROW(conditional_affinities({0, 1}, 3, 1, 2.0), ShapeError);
}

// ---- t-SNE ------------------------------------------------------------------

TEST(Tsne, SeparatesThreeBlobs) {
  const Blobs b = three_blobs(20, 50, 3);
  TsneOptions o;
  o.perplexity = 10.0;
  const TsneResult r = tsne(b.points, b.n, b.d, o);
  ASSERT_EQ(r.xy.size(), static_cast<std::size_t>(2 * b.n));
  EXPECT_EQ(r.perplexity_used, 10.0);
  EXPECT_EQ(r.learning_rate_used, 200.0);
  EXPECT_EQ(r.iterations, 1000);
  EXPECT_EQ(r.uncalibrated_rows, 0);
  const std::optional<double> s = silhouette_score(r.xy, b.n, 2, b.labels);
  ASSERT_TRUE(s.has_value());
  EXPECT_GT(*s, 0.8);
  // Centred.
  double m0 = 0.0, m1 = 0.0;
  for (int i = 0; i < b.n; ++i) {
    m0 += r.xy[2 * i];
    m1 += r.xy[2 * i + 1];
  }
  EXPECT_NEAR(m0 / b.n, 0.0, 1e-9);
  EXPECT_NEAR(m1 / b.n, 0.0, 1e-9);
  // A run stopped just after the exaggeration phase has a larger KL.
  o.iterations = 260;
  const TsneResult short_run = tsne(b.points, b.n, b.d, o);
  EXPECT_GT(r.kl_divergence, 0.0);
  EXPECT_LT(r.kl_divergence, short_run.kl_divergence);
}

TEST(Tsne, ParityWithFullMatrixReference) {
  // Reference values from an independent pure-Python transcription of van der
  // Maaten's tsne.py (full n x n matrices: x2p binary search, P + P^T, Q,
  // gradient 4 (PQ * num) (y_i - y_j)), with this header's initialisation and
  // sklearn's gains rule, on 20 points in 4-D drawn as 4 u - 2 from
  // SplitMix64(99) uniforms (top 53 bits), perplexity 5, seed 5, 5 iterations.
  // Only 5: the descent amplifies rounding differences about 10x per step at
  // this step size, so longer runs cannot be compared number by number.
  const int n = 20, d = 4;
  SplitMix64 rng(99);
  std::vector<double> x(static_cast<std::size_t>(n * d));
  for (double& v : x) v = static_cast<double>(rng.next() >> 11) * 0x1.0p-53 * 4.0 - 2.0;
  TsneOptions o;
  o.perplexity = 5.0;
  o.iterations = 5;
  o.seed = 5;
  const TsneResult r = tsne(x, n, d, o);
  const std::vector<double> expected = {33.86359215031789,  7.286711193239042,  16.461554423634432, 23.293883751999523,
                                        2.5893689963014372, -8.569547568146643, -6.666369413431026, -9.352819667079991};
  for (std::size_t k = 0; k < expected.size(); ++k) EXPECT_NEAR(r.xy[k], expected[k], 1e-9) << k;
  EXPECT_NEAR(r.kl_divergence, 2.4249709446420513, 1e-9);
  o.iterations = 1;
  EXPECT_NEAR(tsne(x, n, d, o).kl_divergence, 2.395740557071675, 1e-12);
}

TEST(Tsne, SameSeedSameBitsOtherSeedOtherResult) {
  const Blobs b = three_blobs(10, 8, 9);
  TsneOptions o;
  o.iterations = 300;
  o.seed = 42;
  const TsneResult r1 = tsne(b.points, b.n, b.d, o);
  const TsneResult r2 = tsne(b.points, b.n, b.d, o);
  EXPECT_EQ(r1.xy, r2.xy);  // bit-identical
  EXPECT_EQ(r1.kl_divergence, r2.kl_divergence);
  o.seed = 43;
  const TsneResult r3 = tsne(b.points, b.n, b.d, o);
  EXPECT_NE(r1.xy, r3.xy);
}

TEST(Tsne, PerplexityClampedForFewPoints) {
  const std::vector<double> x = random_points(10, 4, 1);
  TsneOptions o;
  o.iterations = 50;
  const TsneResult r = tsne(x, 10, 4, o);
  EXPECT_EQ(r.perplexity_used, 3.0);  // (10 - 1) / 3
  EXPECT_EQ(r.uncalibrated_rows, 0);
  o.perplexity = 2.5;  // below the clamp: used as given
  EXPECT_EQ(tsne(x, 10, 4, o).perplexity_used, 2.5);
  // n = 3: (n - 1) / 3 < 1, floored at 1.
  EXPECT_EQ(tsne({0, 1, 3}, 3, 1, o).perplexity_used, 1.0);
}

TEST(Tsne, AutoLearningRate) {
  const std::vector<double> x = random_points(10, 4, 1);
  TsneOptions o;
  o.iterations = 10;
  o.learning_rate = 0.0;
  EXPECT_EQ(tsne(x, 10, 4, o).learning_rate_used, 50.0);  // max(10 / 12 / 4, 50)
}

TEST(Tsne, TinyInputs) {
  TsneOptions o;
  o.iterations = 100;
  const TsneResult empty = tsne({}, 0, 3, o);
  EXPECT_TRUE(empty.xy.empty());
  EXPECT_EQ(empty.iterations, 0);
  const TsneResult one = tsne({1, 2, 3}, 1, 3, o);
  EXPECT_EQ(one.xy, (std::vector<double>{0.0, 0.0}));
  EXPECT_EQ(one.perplexity_used, 0.0);
  // Two points: p_12 = q_12 = 1/2, so KL 0 (header example).
  const TsneResult two = tsne({0, 0, 3, 4}, 2, 2, o);
  EXPECT_EQ(two.perplexity_used, 1.0);
  EXPECT_EQ(two.uncalibrated_rows, 0);
  EXPECT_NEAR(two.kl_divergence, 0.0, 1e-12);
  EXPECT_NEAR(two.xy[0], -two.xy[2], 1e-12);  // centred
}

TEST(Tsne, InputErrors) {
  TsneOptions o;
  std::vector<double> x = random_points(5, 3, 2);
  x[3 * 3 + 1] = NAN;
  const std::string m = message_of<ShapeError>([&] { tsne(x, 5, 3, o); });
  EXPECT_NE(m.find("row 3, column 1"), std::string::npos) << m;
  x[3 * 3 + 1] = INFINITY;
  EXPECT_THROW(tsne(x, 5, 3, o), ShapeError);
  EXPECT_THROW(tsne(random_points(5, 3, 2), 5, 4, o), ShapeError);
  EXPECT_THROW(tsne({}, -1, 3, o), ShapeError);
  o.max_points = 4;
  const std::string big = message_of<ConfigError>([&] { tsne(random_points(5, 3, 2), 5, 3, o); });
  EXPECT_NE(big.find("max_points"), std::string::npos) << big;
  EXPECT_NE(big.find("subsample"), std::string::npos) << big;
}

TEST(Tsne, OptionsCheckNamesTheField) {
  auto message = [](auto set) {
    TsneOptions o;
    set(o);
    return message_of<ConfigError>([&] { o.check(); });
  };
  EXPECT_EQ(message([](TsneOptions&) {}), "");
  EXPECT_NE(message([](TsneOptions& o) { o.perplexity = 0.5; }).find("perplexity"), std::string::npos);
  EXPECT_NE(message([](TsneOptions& o) { o.perplexity = NAN; }).find("perplexity"), std::string::npos);
  EXPECT_NE(message([](TsneOptions& o) { o.iterations = 0; }).find("iterations"), std::string::npos);
  EXPECT_NE(message([](TsneOptions& o) { o.learning_rate = INFINITY; }).find("learning_rate"), std::string::npos);
  EXPECT_NE(message([](TsneOptions& o) { o.early_exaggeration = 0.5; }).find("early_exaggeration"), std::string::npos);
  EXPECT_NE(message([](TsneOptions& o) { o.exaggeration_iterations = -1; }).find("exaggeration_iterations"),
            std::string::npos);
  EXPECT_NE(message([](TsneOptions& o) { o.max_points = 1; }).find("max_points"), std::string::npos);
  // tsne() checks its options too.
  TsneOptions o;
  o.iterations = 0;
  EXPECT_THROW(tsne({0, 1}, 2, 1, o), ConfigError);
}

// Timing probe, not a test: run with --gtest_also_run_disabled_tests
// --gtest_filter='*DISABLED_Timing*'.
TEST(Tsne, DISABLED_Timing2000x256) {
  const int n = 2000, d = 256;
  const std::vector<double> x = random_points(n, d, 7);
  const TsneResult r = tsne(x, n, d, TsneOptions{});
  EXPECT_EQ(r.xy.size(), static_cast<std::size_t>(2 * n));
  std::printf("kl %.6f, uncalibrated rows %d\n", r.kl_divergence, r.uncalibrated_rows);
}

}  // namespace
}  // namespace tb
