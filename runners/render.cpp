#include <cstdio>
#include <filesystem>
#include <optional>

#include <fmt/format.h>

#include "core/error.h"
#include "evaluation/run_dir.h"
#include "evaluation/run_lock.h"
#include "reports/report_html.h"
#include "runners/cli.h"
#include "runners/commands.h"
#include "reports/render/render_loader.h"

namespace tb {

int run_render(const Args& args) {
  std::filesystem::path run_dir;
  RenderRequest o;
  o.size_px = 800;
  ArgParser p("render",
              "Render a scored run's maps: per-method error heatmaps (front and side), differences, the "
              "ground truth's variation, the weighting masks and an inner-mouth distance plot.");
  p.positional("RUN_DIR", "a run folder written by score or demo (reads RUN_DIR/maps)", &run_dir);
  p.option("--sequence", "ID", "one sequence's maps instead of the means over the split", &o.sequence);
  p.option("--size", "PX", "square image side in pixels", &o.size_px, Range{64, 4096});
  p.option("--out", "DIR", "output folder (default RUN_DIR/renders)", &o.out_dir);
  p.option("--mask-levels", "W,W,...", "mask weights (default 0.5,1.5; BIWI 0.5,1,2,4)", &o.mask_levels,
           Range::left_open(0, 1e6));
  p.option("--mask-quantiles", "Q,...", "variation quantiles between levels (default j/K)", &o.mask_quantiles,
           Range{0, 1});
  p.option("--error-max", "X", "fix the error colour range to [0, X] (default: the run's maximum)", &o.error_max,
           Range::left_open(0, 1e9));
  p.epilog(
      "Writes PNGs, maps.vtp (every per-vertex array, for ParaView), coloured PLYs (for MeshLab) and\n"
      "index.json (read by report.html, which is rewritten when RUN_DIR has summary.json). Needs an X display: run headless under `xvfb-run -a`.\n");
  if (!p.parse(args)) return 0;
  std::error_code ec;
  if (!std::filesystem::is_directory(run_dir, ec)) throw IoError(fmt::format("{}: no such folder", run_dir.string()));
  // Fail in one line before reading anything when there is no display (or no
  // render plugin).
  render_plugin::require_display();
  std::optional<RunLock> lock;  // renders into the run folder: one writer at a time
  if (o.out_dir.empty()) lock.emplace(run_dir, "render");
  const RenderSummary r = render_plugin::render_run(run_dir, o);
  // report.html embeds renders/index.json: write it again when the run has one.
  if (o.out_dir.empty() && std::filesystem::exists(RunDir(run_dir).summary_json(), ec)) {
    write_run_reports(run_dir);
  }
  std::printf("render: %zu image(s) and %zu data file(s) in %s (error range 0 to %.4g)\n", r.images, r.data_files,
              r.out_dir.string().c_str(), r.error_range_hi);
  return 0;
}

}  // namespace tb
