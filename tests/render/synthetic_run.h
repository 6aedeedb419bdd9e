#pragma once
// A small, fully deterministic run folder (docs/run_dir.md, maps/ only) on a
// procedural head-like mesh, for the render tests, the golden image, the
// render benchmark and the CI render check before any scoring happened
// (test support: tb_render_test_support, never in talkbench or its plugins).
//
// Mesh: an ellipsoid (half-axes 0.08 x 0.11 x 0.09, y up) sampled on a
// rows x cols latitude-longitude grid (V = rows * cols, closed around, open at
// the poles), with a nose bump on the +z side, centred at the origin.
// Fields (all >= 0): method i's error e_i(v) = (1 + i/2) * (0.2 + 1.8 * g(v))
// where g is a Gaussian bump (sigma 0.035) at the mouth (0, -0.04, front);
// the variation is 0.5 * g(v) * (1 + 0.5 * sin(x * 40)); the mouth distance
// over time is 4 * (1 - |cos(pi t / 0.6 s)|) with closures at its minima.
//
// Example: synthetic_head(10, 20).num_vertices() == 200.

#include <filesystem>
#include <string>
#include <vector>

#include "datasets/formats/mesh.h"
#include "tests/render/image_check.h"

namespace tb {

struct SyntheticRunOptions {
  int rows = 40;                 // latitude rings, >= 3
  int cols = 60;                 // points per ring, >= 3
  std::vector<std::string> methods = {"alpha", "beta"};  // labels, one error map each
  std::vector<std::string> sequences = {"s01", "s02"};   // ids; each gets maps and a mouth file
  std::string layout = "vocaset";  // meta.json layout (picks the mask levels)
  std::string error_unit = "mm";   // meta.json error_unit
  int frames = 90;                 // mouth-distance frames per sequence, >= 2
  double fps = 30;                 // frames per second, > 0
  void check() const;              // throws ConfigError naming the field
};

Mesh synthetic_head(int rows, int cols);
// The fields above; method index >= 0.
std::vector<float> synthetic_error(const Mesh& mesh, int method);
std::vector<float> synthetic_variation(const Mesh& mesh);

// Writes DIR/maps/{meta.json, template.ply, <method>.npy, <method>/<seq>.npy,
// gt_variation.npy, mouth/<seq>.json}. Atomic per file.
void write_synthetic_run(const std::filesystem::path& dir, const SyntheticRunOptions& options);

// The golden picture's scene: synthetic_head(40, 60) coloured by
// synthetic_error(mesh, 1) over [0, 3] mm with viridis, front view, titled
// "reference" (tests/golden/heatmap_front_400.png is this at 400 px). Needs a
// display (IoError otherwise).
RgbImage render_reference_heatmap(int size_px);

}  // namespace tb
