#include <cstdio>
#include <filesystem>
#include <optional>
#include <sstream>

#include <fmt/format.h>

#include "core/error.h"
#include "evaluation/run_dir.h"
#include "evaluation/run_lock.h"
#include "reports/report_html.h"
#include "runners/cli.h"
#include "runners/commands.h"
#include "reports/render/render_loader.h"

namespace tb {

namespace {
// "0.5,1,2,4" -> {0.5, 1, 2, 4}; UsageError naming the option otherwise.
std::vector<double> parse_list(const ArgParser& p, const std::string& option, const std::string& text, double lo,
                               double hi, bool lo_open) {
  std::vector<double> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) out.push_back(p.to_double(option, item, lo, hi, lo_open));
  return out;
}
}  // namespace

int run_render(const Args& args) {
  std::string run_dir, sequence, size = "800", out, levels, quantiles, error_max;
  ArgParser p("render",
              "Render a scored run's maps: per-method error heatmaps (front and side), differences, the "
              "ground truth's variation, the weighting masks and an inner-mouth distance plot.");
  p.positional("RUN_DIR", "a run folder written by score or demo (reads RUN_DIR/maps)", &run_dir);
  p.option("--sequence", "ID", "one sequence's maps instead of the means over the split", &sequence);
  p.option("--size", "PX", "square image side in pixels (default 800)", &size);
  p.option("--out", "DIR", "output folder (default RUN_DIR/renders)", &out);
  p.option("--mask-levels", "W,W,...", "mask weights (default 0.5,1.5; BIWI 0.5,1,2,4)", &levels);
  p.option("--mask-quantiles", "Q,...", "variation quantiles between levels (default j/K)", &quantiles);
  p.option("--error-max", "X", "fix the error colour range to [0, X] (default: the run's maximum)", &error_max);
  p.epilog(
      "Writes PNGs, maps.vtp (every per-vertex array, for ParaView), coloured PLYs (for MeshLab) and\n"
      "index.json (read by report.html, which is rewritten when RUN_DIR has summary.json). Needs an X display: run headless under `xvfb-run -a`.\n");
  if (!p.parse(args)) return 0;
  RenderRequest o;
  o.size_px = static_cast<int>(p.to_int("--size", size, 64, 4096));
  o.sequence = sequence;
  o.out_dir = out;
  if (!levels.empty()) o.mask_levels = parse_list(p, "--mask-levels", levels, 0.0, 1e6, true);
  if (!quantiles.empty()) o.mask_quantiles = parse_list(p, "--mask-quantiles", quantiles, 0.0, 1.0, false);
  if (!error_max.empty()) o.error_max = p.to_double("--error-max", error_max, 0.0, 1e9, true);
  std::error_code ec;
  if (!std::filesystem::is_directory(run_dir, ec)) throw IoError(fmt::format("{}: no such folder", run_dir));
  // Fail in one line before reading anything when there is no display (or no
  // render plugin).
  render_plugin::require_display();
  std::optional<RunLock> lock;  // renders into the run folder: one writer at a time
  if (out.empty()) lock.emplace(run_dir, "render");
  const RenderSummary r = render_plugin::render_run(run_dir, o);
  // report.html embeds renders/index.json: write it again when the run has one.
  if (out.empty() && std::filesystem::exists(RunDir(run_dir).summary_json(), ec)) {
    write_run_reports(run_dir);
  }
  std::printf("render: %zu image(s) and %zu data file(s) in %s (error range 0 to %.4g)\n", r.images, r.data_files,
              r.out_dir.string().c_str(), r.error_range_hi);
  return 0;
}

}  // namespace tb
