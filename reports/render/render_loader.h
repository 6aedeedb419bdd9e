#pragma once
// Opens the render plugin (libtb_render.so, reports/render/plugin.h: the VTK
// renders) on demand, so that only `render`, `score --render` and
// `demo --render` pay VTK's start-up; talkbench links no VTK.
//
// Search order (core/plugin_loader.h): $TB_RENDER_PLUGIN alone when set;
// <dir of talkbench>/../reports/render/libtb_render.so (the build tree);
// <dir of talkbench>/../lib/talkbench/libtb_render.so (an install); the build
// tree it was compiled in; then the dynamic loader's own search for
// "libtb_render.so".
//
// Errors are those of reports/render/render.h, rethrown with the same type,
// message and place after they crossed the C boundary, so `main` prints the
// same line. A plugin that cannot be opened is an IoError naming every path
// looked for:
//   "cannot open the render plugin libtb_render.so (build the target
//    tb_render_plugin, or set TB_RENDER_PLUGIN): /b/reports/render/libtb_render.so:
//    no such file; ..."
//
// Example:
//   render_plugin::require_display();        // fails before any work
//   RenderRequest r;  r.size_px = 400;
//   const RenderSummary s = render_plugin::render_run("runs/demo", r);
//   // s.images pictures and s.data_files data files in s.out_dir

#include <cstddef>
#include <filesystem>
#include <string>
#include <vector>

#include "reports/render/plugin.h"

namespace tb {

// RenderOptions of reports/render/render.h as talkbench passes it; every
// empty or zero field asks for the plugin's default.
struct RenderRequest {
  int size_px = 0;                     // square heatmap side in [64, 4096]; 0: the default (800)
  std::string sequence;                // "": error maps are means over the split
  std::filesystem::path out_dir;       // "": RUN_DIR/renders
  std::vector<double> mask_levels;     // empty: by meta.json's layout
  std::vector<double> mask_quantiles;  // empty: j / K
  double error_max = 0;                // > 0: fixes the error colour range to [0, error_max]
};

// RenderResult of reports/render/render.h, counted.
struct RenderSummary {
  std::size_t images = 0;          // pictures, listed in OUT/index.json
  std::size_t data_files = 0;      // .vtp and .ply files
  double error_range_hi = 0;       // the shared error colour range [0, hi]
  double difference_range = 0;     // differences over [-d, d]
  std::filesystem::path out_dir;   // OUT
};

struct LoadedRenderPlugin {
  const TbRenderPlugin* plugin = nullptr;
  std::string path;
};

// Opened once per process; later calls return the same plugin. Throws the
// IoError above when no candidate opens.
const LoadedRenderPlugin& load_render_plugin();

namespace render_plugin {
// require_display() of reports/render/render.h: throws IoError ("render: no
// X display (DISPLAY is unset); ... xvfb-run -a") unless $DISPLAY names an X
// server that answers and offers GLX.
void require_display();
// render_run() of reports/render/render.h.
RenderSummary render_run(const std::filesystem::path& run_dir, const RenderRequest& request);
}  // namespace render_plugin

// Throws the exception a plugin call failed with (`error` from a call that
// returned 1): the tb::Error its kind names, with its message and place.
[[noreturn]] void rethrow_render_error(const TbRenderError& error);

}  // namespace tb
