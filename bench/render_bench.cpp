// Render speed: one 800 x 800 heatmap view of a 23370-vertex mesh (BIWI's
// vertex count) in a reused offscreen window, the target being at most 0.2 s
// a view. Needs an X display: run as `xvfb-run -a build/bench/render_bench`.
// The mesh is BIWI's topology from ../shared/assets when present, else the
// synthetic head on a 114 x 205 grid (also 23370 vertices).
//
//   BM_RenderView          render + read back the pixels (what every view costs)
//   BM_RenderViewPng    the same plus PNG encoding and the atomic write

#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <memory>

#include "core/error.h"
#include "reports/render/render.h"
#include "tests/render/synthetic_run.h"

namespace {

using namespace tb;

struct Scene {
  Mesh mesh;
  std::vector<float> error;
  std::string source;
};

const Scene& scene() {
  static const Scene s = [] {
    Scene out;
    const char* env = std::getenv("TB_SHARED_ASSETS");
    const std::filesystem::path assets = env ? env : "../shared/assets";
    const auto biwi = assets / "biwi" / "BIWI_faceformer.ply";
    std::error_code ec;
    if (std::filesystem::exists(biwi, ec)) {
      out.mesh = read_mesh(biwi);
      out.source = "BIWI_faceformer.ply";
    } else {
      out.mesh = synthetic_head(114, 205);
      out.source = "synthetic head 114 x 205";
    }
    // Any smooth field does: distance from the mesh's first vertex.
    const float* p0 = out.mesh.positions.data();
    out.error.resize(static_cast<std::size_t>(out.mesh.num_vertices()));
    for (std::size_t v = 0; v < out.error.size(); ++v) {
      const float* p = &out.mesh.positions[3 * v];
      out.error[v] = std::sqrt((p[0] - p0[0]) * (p[0] - p0[0]) + (p[1] - p0[1]) * (p[1] - p0[1]) +
                               (p[2] - p0[2]) * (p[2] - p0[2]));
    }
    return out;
  }();
  return s;
}

// One window for every benchmark and repetition (the renders reuse it).
MeshRenderer* renderer(std::string* error) {
  static std::unique_ptr<MeshRenderer> r;
  static std::string failure;
  if (!r && failure.empty()) {
    try {
      r = std::make_unique<MeshRenderer>(scene().mesh, 800);
    } catch (const Error& e) {
      failure = e.what();
    }
  }
  *error = failure;
  return r.get();
}

void run(benchmark::State& state, bool png) {
  std::string error;
  MeshRenderer* r = renderer(&error);
  if (r == nullptr) {
    state.SkipWithError(error.c_str());
    return;
  }
  ScalarStyle style;
  style.title = "bench";
  style.subtitle = scene().source;
  style.bar_title = "error (units)";
  style.range_hi = *std::max_element(scene().error.begin(), scene().error.end());
  const auto out = std::filesystem::temp_directory_path() / "tb_render_bench.png";
  r->render(scene().error, style, View::kFront);  // warm: shaders compiled, textures made
  int i = 0;
  for (auto _ : state) {
    const View view = (i++ % 2 == 0) ? View::kFront : View::kSide;
    if (png) {
      r->render_png(scene().error, style, view, out);
    } else {
      auto pixels = r->render(scene().error, style, view);
      benchmark::DoNotOptimize(pixels.data());
    }
  }
  std::filesystem::remove(out);
  state.counters["vertices"] = static_cast<double>(scene().mesh.num_vertices());
}

void BM_RenderView(benchmark::State& state) { run(state, false); }
void BM_RenderViewPng(benchmark::State& state) { run(state, true); }

BENCHMARK(BM_RenderView)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(10)->Repetitions(5)
    ->ReportAggregatesOnly(true);
BENCHMARK(BM_RenderViewPng)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(10)->Repetitions(5)
    ->ReportAggregatesOnly(true);

}  // namespace

BENCHMARK_MAIN();
