#include "tests/model/fixture_weights.h"

#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "tests/support/test_support.h"

namespace tb::test {
namespace {

std::uint64_t parse_hex(const std::string& text) { return std::stoull(text, nullptr, 16); }

// FNV-1a of the float32 values' little-endian bytes (the fixture script hashes the same bytes).
std::uint64_t hash_floats(const std::vector<float>& values) {
  std::string bytes;
  bytes.reserve(values.size() * 4);
  for (const float v : values) {
    std::uint32_t bits = 0;
    std::memcpy(&bits, &v, 4);
    for (int k = 0; k < 4; ++k) bytes.push_back(static_cast<char>((bits >> (8 * k)) & 0xff));
  }
  return fnv1a64(bytes);
}

// Neumaier-compensated sum in double, within a few ulps of the exactly rounded sum (Python's math.fsum).
double compensated_sum(const std::vector<float>& values, double* abs_sum) {
  double sum = 0.0, compensation = 0.0;
  *abs_sum = 0.0;
  for (const float f : values) {
    const double x = f;
    const double t = sum + x;
    compensation += std::abs(sum) >= std::abs(x) ? (sum - t) + x : (x - t) + sum;
    sum = t;
    *abs_sum += std::abs(x);
  }
  return sum + compensation;
}

TEST(FixtureWeights, Fnv1a64PublishedVectors) {
  EXPECT_EQ(fnv1a64(""), 0xcbf29ce484222325ULL);
  EXPECT_EQ(fnv1a64("a"), 0xaf63dc4c8601ec8cULL);
  EXPECT_EQ(fnv1a64("foobar"), 0x85944171f73967e8ULL);
}

TEST(FixtureWeights, Splitmix64StreamSeededWithZero) {
  // The first outputs of splitmix64 started at state 0 (Vigna's reference implementation).
  EXPECT_EQ(splitmix64(0, 0), 0xe220a8397b1dcdafULL);
  EXPECT_EQ(splitmix64(0, 1), 0x6e789e6aa1b965f4ULL);
  EXPECT_EQ(splitmix64(0, 2), 0x06c45d188009454fULL);
}

TEST(FixtureWeights, UniformIsInRangeOnTheGridAndCounterBased) {
  const std::vector<double> r = fixture_uniform("clip_a", 1000);
  ASSERT_EQ(r.size(), 1000u);
  for (const double x : r) {
    EXPECT_GE(x, -1.0);
    EXPECT_LT(x, 1.0);
    EXPECT_EQ(std::ldexp(x + 1.0, 23), std::floor(std::ldexp(x + 1.0, 23)));  // a multiple of 2^-23
  }
  // A prefix does not depend on the count, and another name gives another stream.
  const std::vector<double> prefix = fixture_uniform("clip_a", 10);
  EXPECT_EQ(std::vector<double>(r.begin(), r.begin() + 10), prefix);
  EXPECT_NE(fixture_uniform("clip_b", 10), prefix);
}

TEST(FixtureWeights, RulesByNameAndShape) {
  const std::vector<double> r = fixture_uniform("x.weight", 12);
  // A >= 2-D weight: r / sqrt(fan_in), fan_in = numel / shape[0] = 6.
  const std::vector<float> w2 = fixture_weights("x.weight", {2, 3, 2});
  ASSERT_EQ(w2.size(), 12u);
  for (std::size_t i = 0; i < 12; ++i) EXPECT_EQ(w2[i], static_cast<float>(r[i] / std::sqrt(6.0))) << i;
  // The same name 1-D is a norm weight: 1 + 0.1 r.
  const std::vector<float> w1 = fixture_weights("x.weight", {12});
  for (std::size_t i = 0; i < 12; ++i) EXPECT_EQ(w1[i], static_cast<float>(1.0 + 0.1 * r[i])) << i;
  for (const float v : fixture_weights("a.b.bias", {3, 4})) {
    EXPECT_GE(v, -0.05f);
    EXPECT_LT(v, 0.05f);
  }
  for (const char* name : {"conv.weight_g", "conv.parametrizations.weight.original0"}) {
    for (const float v : fixture_weights(name, {1, 1, 8})) {
      EXPECT_GE(v, 0.9f) << name;
      EXPECT_LT(v, 1.1f) << name;
    }
  }
  // weight_v follows the general rule (fan_in = 4 * 8), masked_spec_embed and layer_weights are r itself.
  const std::vector<double> rv = fixture_uniform("conv.weight_v", 64);
  const std::vector<float> v = fixture_weights("conv.weight_v", {2, 4, 8});
  for (std::size_t i = 0; i < 64; ++i) EXPECT_EQ(v[i], static_cast<float>(rv[i] / std::sqrt(32.0))) << i;
  const std::vector<double> rm = fixture_uniform("masked_spec_embed", 5);
  const std::vector<float> m = fixture_weights("masked_spec_embed", {5});
  for (std::size_t i = 0; i < 5; ++i) EXPECT_EQ(m[i], static_cast<float>(rm[i])) << i;
}

TEST(FixtureWeights, EmptyExtentGivesNoValues) {
  EXPECT_TRUE(fixture_weights("w.weight", {0, 4}).empty());
  EXPECT_TRUE(fixture_weights("w.weight", {4, 0}).empty());
}

TEST(FixtureWeights, BadShapesThrowShapeError) {
  EXPECT_THROW(fixture_weights("w.weight", {}), ShapeError);
  EXPECT_THROW(fixture_weights("w.weight", {3, -1}), ShapeError);
  EXPECT_THROW(fixture_weights("w.weight", {1 << 30, 1 << 30, 4}), ShapeError);
  EXPECT_THROW(fixture_uniform("w", -1), ShapeError);
}

// The values tests/fixtures/model/make_model_fixtures.py computes with numpy, one tensor per rule.
TEST(FixtureWeights, MatchesThePythonGenerator) {
  std::ifstream in(tb::testing::fixture("model/generator_reference.json"));
  ASSERT_TRUE(in) << "missing tests/fixtures/model/generator_reference.json";
  const nlohmann::json ref = nlohmann::json::parse(in);
  ASSERT_EQ(ref.at("splitmix64_seed0").size(), 3u);
  for (std::uint64_t c = 0; c < 3; ++c)
    EXPECT_EQ(splitmix64(0, c), parse_hex(ref["splitmix64_seed0"][c].get<std::string>()));
  ASSERT_GE(ref.at("tensors").size(), 4u);
  for (const auto& entry : ref["tensors"]) {
    const std::string name = entry.at("name").get<std::string>();
    const std::vector<std::int64_t> shape = entry.at("shape").get<std::vector<std::int64_t>>();
    SCOPED_TRACE(name);
    EXPECT_EQ(fnv1a64(name), parse_hex(entry.at("seed").get<std::string>()));
    const std::vector<float> w = fixture_weights(name, shape);
    const std::vector<double> first = entry.at("first").get<std::vector<double>>();
    ASSERT_GE(w.size(), first.size());
    for (std::size_t i = 0; i < first.size(); ++i) EXPECT_EQ(w[i], static_cast<float>(first[i])) << "index " << i;
    EXPECT_EQ(w.back(), static_cast<float>(entry.at("last").get<double>()));
    double abs_sum = 0.0;
    const double sum = compensated_sum(w, &abs_sum);
    EXPECT_NEAR(sum, entry.at("sum").get<double>(), 1e-13 * abs_sum);
    EXPECT_EQ(hash_floats(w), parse_hex(entry.at("fnv1a64_of_float32_le_bytes").get<std::string>()));
  }
}

}  // namespace
}  // namespace tb::test
