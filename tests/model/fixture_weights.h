#pragma once
// Deterministic weights for the model's parity fixtures, defined by a tensor's
// name and shape alone, so that tests/fixtures/model/make_model_fixtures.py
// (numpy) and the C++ tests generate bit-identical tensors without committing
// them. No libtorch here: the generator is plain integer and double arithmetic.
//
// The generator, for a tensor `name` of shape `shape` (numel elements, C order):
//   seed = fnv1a64(UTF-8 bytes of name)
//   z_c  = splitmix64(seed, c),                c = 0 .. numel-1
//   r_c  = double(z_c >> 40) / 2^24 * 2 - 1     in [-1, 1), exact in double
// and the value, computed in double and rounded once to float32:
//   name ends with "bias"                         0.05 * r
//   name ends with "weight_g" or "original0"      1 + 0.1 * r
//   1-D and name ends with "weight" (norms)       1 + 0.1 * r
//   name ends with "masked_spec_embed"            r
//   name ends with "layer_weights"                r
//   anything else (>= 2-D weights, embeddings,
//   weight-norm "weight_v" / "original1")         r / sqrt(fan_in), fan_in = numel / shape[0]
// The rules are tried in that order; the first that matches applies.
//
// Example:
//   auto w = tb::test::fixture_weights("encoder.layers.0.attention.q_proj.weight", {768, 768});
//   // w.size() == 589824, every |w[i]| < 1 / sqrt(768)
//   auto g = tb::test::fixture_weights("encoder.layers.0.layer_norm.weight", {768});
//   // every g[i] in [0.9, 1.1)

#include <cstdint>
#include <string>
#include <vector>

namespace tb::test {

// FNV-1a, 64 bits: h = 0xcbf29ce484222325; for each byte b: h = (h ^ b) * 0x100000001b3 (mod 2^64).
// Example: fnv1a64("") == 0xcbf29ce484222325, fnv1a64("a") == 0xaf63dc4c8601ec8c.
std::uint64_t fnv1a64(const std::string& bytes);

// splitmix64's output for counter c under `seed`:
//   z = seed + (c + 1) * 0x9E3779B97F4A7C15 (mod 2^64)
//   z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9;  z = (z ^ (z >> 27)) * 0x94D049BB133111EB;  z ^ (z >> 31)
// Counter c of seed s equals the (c+1)-th output of the classic splitmix64 stream started at state s.
// Example: splitmix64(0, 0) == 0xe220a8397b1dcdaf.
std::uint64_t splitmix64(std::uint64_t seed, std::uint64_t counter);

// r_c for c = 0 .. count-1 under seed fnv1a64(name): values in [-1, 1), multiples of 2^-23.
// Throws ShapeError when count < 0.
// Example: fixture_uniform("clip_a", 8000) is the noise of tests/fixtures/model/clip_a.npy before scaling.
std::vector<double> fixture_uniform(const std::string& name, std::int64_t count);

// The tensor's values by the rules above, in C (row-major) order; numel = product of shape.
// shape: rank >= 1, every extent >= 0 (an extent 0 gives an empty vector).
// Throws ShapeError for a rank-0 shape, a negative extent, or a numel beyond 2^40.
// Example: fixture_weights("fc.bias", {3}) has three values in [-0.05, 0.05).
std::vector<float> fixture_weights(const std::string& name, const std::vector<std::int64_t>& shape);

}  // namespace tb::test
