#include "tests/model/fixture_weights.h"

#include <cmath>
#include <string_view>

#include <fmt/ranges.h>

#include "core/error.h"

namespace tb::test {

namespace {

constexpr std::int64_t kMaxNumel = std::int64_t{1} << 40;

bool ends_with(std::string_view s, std::string_view suffix) {
  return s.size() >= suffix.size() && s.substr(s.size() - suffix.size()) == suffix;
}

double uniform(std::uint64_t z) { return static_cast<double>(z >> 40) / 16777216.0 * 2.0 - 1.0; }

// 1 + 0.1 r with the product rounded on its own, as numpy computes it: the
// volatile store keeps the compiler from fusing it into one fma (which rounds
// once and would differ in the last bit on targets that contract by default).
double one_plus_tenth(double r) {
  volatile double tenth = 0.1 * r;
  return 1.0 + tenth;
}

}  // namespace

std::uint64_t fnv1a64(const std::string& bytes) {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (const char ch : bytes) {
    h ^= static_cast<std::uint64_t>(static_cast<unsigned char>(ch));
    h *= 0x100000001b3ULL;
  }
  return h;
}

std::uint64_t splitmix64(std::uint64_t seed, std::uint64_t counter) {
  std::uint64_t z = seed + (counter + 1) * 0x9E3779B97F4A7C15ULL;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

std::vector<double> fixture_uniform(const std::string& name, std::int64_t count) {
  TB_CHECK(count >= 0, ShapeError, "fixture_uniform(\"{}\"): count must be >= 0, got {}", name, count);
  TB_CHECK(count <= kMaxNumel, ShapeError, "fixture_uniform(\"{}\"): count {} exceeds 2^40", name, count);
  const std::uint64_t seed = fnv1a64(name);
  std::vector<double> r(static_cast<std::size_t>(count));
  for (std::size_t c = 0; c < r.size(); ++c) r[c] = uniform(splitmix64(seed, c));
  return r;
}

std::vector<float> fixture_weights(const std::string& name, const std::vector<std::int64_t>& shape) {
  TB_CHECK(!shape.empty(), ShapeError, "fixture_weights(\"{}\"): a rank-0 shape has no fan-in", name);
  std::int64_t numel = 1;
  for (const std::int64_t extent : shape) {
    TB_CHECK(extent >= 0, ShapeError, "fixture_weights(\"{}\"): negative extent in shape [{}]", name,
             fmt::join(shape, ", "));
    TB_CHECK(extent == 0 || numel <= kMaxNumel / extent, ShapeError,
             "fixture_weights(\"{}\"): shape [{}] has more than 2^40 elements", name, fmt::join(shape, ", "));
    numel *= extent;
  }
  const std::vector<double> r = fixture_uniform(name, numel);
  std::vector<float> out(r.size());
  if (ends_with(name, "bias")) {
    for (std::size_t i = 0; i < r.size(); ++i) out[i] = static_cast<float>(0.05 * r[i]);
  } else if (ends_with(name, "weight_g") || ends_with(name, "original0") ||
             (shape.size() == 1 && ends_with(name, "weight"))) {
    for (std::size_t i = 0; i < r.size(); ++i) out[i] = static_cast<float>(one_plus_tenth(r[i]));
  } else if (ends_with(name, "masked_spec_embed") || ends_with(name, "layer_weights")) {
    for (std::size_t i = 0; i < r.size(); ++i) out[i] = static_cast<float>(r[i]);
  } else if (numel > 0) {
    const double root_fan_in = std::sqrt(static_cast<double>(numel / shape[0]));
    for (std::size_t i = 0; i < r.size(); ++i) out[i] = static_cast<float>(r[i] / root_fan_in);
  }
  return out;
}

}  // namespace tb::test
