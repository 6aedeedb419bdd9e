#pragma once
// Offscreen VTK renders of a scored run (docs/run_dir.md): per-vertex error
// heatmaps, differences of two methods' error maps, the ground truth's
// temporal variation, the weighting masks derived from it, and inner-mouth
// distance plots (drawn headless by reports/mouth_plot.h, no VTK). PNG for
// people, .vtp (every per-vertex array on one mesh) for ParaView, PLY with
// vertex colours for MeshLab, and renders/index.json for report.html
// (reports/gallery.h reads it).
//
// talkbench reaches these through the plugin libtb_render.so (plugin.h, a C
// ABI; reports/render/render_loader.h opens it), so that it links no VTK; the render
// tests, render_check and render_bench link this library (tb_render) directly.
//
// Debian's VTK renders only through an X display (GLX); headless machines run
// under `xvfb-run -a`. Every entry point that opens a window calls
// require_display() first, which throws IoError (one line) when $DISPLAY is
// unset or the X server does not answer or lacks GLX, so nothing aborts.
//
// Conventions:
//   - meshes are in dataset units, y up, the face looking along +z (FLAME,
//     VOCAset, BIWI and the synthetic corpus); the front view looks along -z,
//     the side view along -x (from the face's left, +x);
//   - error maps of one run share one colour range [0, max over methods and
//     vertices] (or [0, RenderOptions::error_max]) with viridis, so pictures
//     of different methods compare; differences B - A share one range
//     symmetric about zero with the cool-warm map (red: B errs more);
//   - the variation has its own viridis range [0, max].

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "datasets/formats/mesh.h"
#include "reports/gallery.h"
#include "reports/mouth_plot.h"
#include "reports/render/colormap.h"

namespace tb {

// Throws IoError ("no X display: DISPLAY is unset; run under xvfb-run -a")
// unless $DISPLAY names an X server that answers and offers GLX.
void require_display();

enum class View { kFront, kSide };
const char* view_name(View view);

// How one picture of a scalar field on the mesh looks.
struct ScalarStyle {
  std::string title;        // first line, large: the method's name
  std::string subtitle;     // second line: the metric and what was averaged
  std::string bar_title;    // scalar bar title with the unit, e.g. "error (mm)"
  ColorMap map = ColorMap::kViridis;
  double range_lo = 0;      // colour range in the scalars' units
  double range_hi = 1;
  // Categorical: scalars are level indices 0..K-1 drawn with K flat colours
  // and these labels in the bar (e.g. "w = 0.5"); range ignored.
  std::vector<std::string> level_labels;
};

// One reusable offscreen window showing one mesh. Construction opens the
// window (require_display() first); each render reuses it.
class MeshRenderer {
 public:
  // positions_v3: V x 3 dataset units. size_px: square image side in [64, 4096].
  MeshRenderer(const Mesh& mesh, int size_px);
  ~MeshRenderer();
  MeshRenderer(const MeshRenderer&) = delete;
  MeshRenderer& operator=(const MeshRenderer&) = delete;

  // scalars: V values (ShapeError otherwise). Draws and returns the image as
  // tightly packed 8-bit RGB, top row first (size x size x 3).
  std::vector<std::uint8_t> render(const std::vector<float>& scalars, const ScalarStyle& style, View view);
  // The same, written as a PNG (atomically).
  void render_png(const std::vector<float>& scalars, const ScalarStyle& style, View view,
                  const std::filesystem::path& png);
  int size_px() const;

 private:
  void draw(const std::vector<float>& scalars, const ScalarStyle& style, View view);
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// A named per-vertex array for the .vtp and PLY writers.
struct PointArray {
  std::string name;
  std::vector<float> values;  // V
};
// All arrays as point data on one mesh (VTK XML PolyData, binary, atomic).
void write_vtp(const std::filesystem::path& path, const Mesh& mesh, const std::vector<PointArray>& arrays);
// Binary PLY with uchar red/green/blue per vertex: `values` mapped through
// `map` over [lo, hi] (atomic). MeshLab shows the colours.
void write_colored_ply(const std::filesystem::path& path, const Mesh& mesh, const std::vector<float>& values,
                       ColorMap map, double lo, double hi);

struct RenderOptions {
  int size_px = 800;            // square heatmap side, pixels, in [64, 4096]
  std::string sequence;         // "": error maps are means over the split; else this sequence's maps
  std::filesystem::path out_dir;  // "": RUN_DIR/renders
  std::vector<double> mask_levels;     // empty: by meta.json's layout (metrics/weight_masks.h)
  std::vector<double> mask_quantiles;  // empty: j / K
  double error_max = 0;         // > 0: fixes the error colour range to [0, error_max]
  // Throws ConfigError naming the field.
  void check() const;
};

struct RenderResult {
  std::vector<GalleryImage> images;      // also in OUT/index.json
  std::vector<std::string> data_files;   // .vtp and .ply, relative to OUT
  double error_range_hi = 0;             // shared error colour range [0, hi]
  double difference_range = 0;           // differences drawn over [-d, d]
  std::filesystem::path out_dir;         // OUT: the folder written
};

// Reads RUN_DIR/maps (meta.json, template.ply, the npy maps, mouth/*.json),
// renders everything and writes OUT/index.json last. Throws DatasetError when
// a map the meta names is missing, FormatError on a malformed file,
// ShapeError when a map's length differs from the template's vertex count,
// IoError without a display.
RenderResult render_run(const std::filesystem::path& run_dir, const RenderOptions& options);


}  // namespace tb
