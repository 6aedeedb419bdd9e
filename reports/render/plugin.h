#pragma once
// The render layer's plugin interface. The VTK renders (reports/render/render.h)
// live in libtb_render.so, which with the render tests is the only code that
// links VTK (44 shared libraries, 80-100 ms of start-up on a loaded machine);
// talkbench opens it with dlopen only for `render`, `score --render` and
// `demo --render` (reports/render/render_loader.h), so no other command pays for VTK.
//
// The boundary is a C ABI: plain structs and functions, no C++ type and no
// exception crosses it. A failure comes back as an error kind and a one-line
// message, and the host rethrows the tb::Error type it names, so `main` prints
// the same line and exits with the same code as before the split.
//
// Example (reports/render/render_loader.h does this):
//   void* h = dlopen("libtb_render.so", RTLD_NOW | RTLD_LOCAL);
//   auto get = (const TbRenderPlugin* (*)())dlsym(h, "tb_render_plugin");
//   const TbRenderPlugin* p = get();  // p->abi_version == TB_RENDER_ABI_VERSION
//   TbRenderError e = {};
//   if (p->require_display(&e) != 0) puts(e.message);  // "render: no X display (...)"

#include <cstddef>

#define TB_RENDER_ABI_VERSION 1

extern "C" {

// Which tb::Error (core/error.h, core/interrupt.h) a call failed with, so the
// host throws the same type; the last three stand for what is not a tb::Error.
enum TbRenderErrorKind {
  TB_RENDER_OK = 0,
  TB_RENDER_ERROR = 1,          // tb::Error itself
  TB_RENDER_SHAPE_ERROR = 2,
  TB_RENDER_FORMAT_ERROR = 3,
  TB_RENDER_DATASET_ERROR = 4,
  TB_RENDER_CONFIG_ERROR = 5,
  TB_RENDER_MODEL_ERROR = 6,
  TB_RENDER_IO_ERROR = 7,       // also std::filesystem::filesystem_error, as "PATH: reason"
  TB_RENDER_INTERNAL_ERROR = 8,
  TB_RENDER_USAGE_ERROR = 9,
  TB_RENDER_INTERRUPTED = 10,
  TB_RENDER_OUT_OF_MEMORY = 11,  // std::bad_alloc
  TB_RENDER_EXCEPTION = 12,      // any other std::exception: a talkbench bug
};

// Filled by a call that returns 1. Both strings are NUL-terminated and cut to
// fit (a cut message ends in "...").
struct TbRenderError {
  int kind;            // TbRenderErrorKind; TB_RENDER_OK after a call that returned 0
  char message[2048];  // the exception's what(), one line
  char place[256];     // "reports/render/render.cpp:41" for a check macro's error, else ""
};

// RenderOptions of reports/render/render.h. A zeroed struct asks for
// RenderOptions{}: every 0 or null below means "the default".
struct TbRenderOptions {
  int size_px;                         // square heatmap side in [64, 4096]; 0: the default (800)
  const char* sequence;                // null or "": error maps are means over the split
  const char* out_dir;                 // null or "": RUN_DIR/renders
  const double* mask_levels;           // mask_level_count weights; 0: by meta.json's layout
  std::size_t mask_level_count;
  const double* mask_quantiles;        // mask_quantile_count quantiles; 0: j / K
  std::size_t mask_quantile_count;
  double error_max;                    // > 0 fixes the error colour range to [0, error_max]; 0: the run's maximum
  // The host's check of the struct's form before the call (render_loader.cpp;
  // no exception crosses the boundary): a count without its array is an
  // InternalError. The values (size, error_max, the arrays') are
  // RenderOptions::check's, in the plugin, whose errors come back with their
  // place (one range, checked once).
  void check() const;
};

// What render_run wrote (RenderResult of reports/render/render.h, counted).
struct TbRenderSummary {
  std::size_t images;        // pictures, each listed in OUT/index.json
  std::size_t data_files;    // .vtp and .ply files, listed there too
  double error_range_hi;     // the shared error colour range [0, hi]
  double difference_range;   // differences drawn over [-d, d]; 0 with one method
  char out_dir[4096];        // OUT, the folder written (NUL-terminated)
};

struct TbRenderPlugin {
  int abi_version;           // TB_RENDER_ABI_VERSION of the plugin's build; keep it the first member
  const char* vtk_version;   // e.g. "9.1.0"
  // require_display(): 0 when $DISPLAY names an X server that answers and
  // offers GLX; else 1 with an IoError's one line in *error.
  int (*require_display)(TbRenderError* error);
  // render_run(run_dir, options): 0 with *summary filled, else 1 with *error
  // (IoError without a display, DatasetError, FormatError, ShapeError,
  // ConfigError as render_run throws them). options may be null (the defaults).
  int (*render_run)(const char* run_dir, const TbRenderOptions* options, TbRenderSummary* summary,
                    TbRenderError* error);
};

// Exported by libtb_render.so (everything else in it is hidden).
__attribute__((visibility("default"))) const TbRenderPlugin* tb_render_plugin();

}  // extern "C"
