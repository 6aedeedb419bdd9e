// render_check: the image tool of the CI render check (scripts/ci_render_check.sh).
//
//   render_check synth DIR [ROWS COLS]     write a synthetic run folder (maps/ only)
//   render_check render RUN_DIR SIZE      render_run(RUN_DIR) into RUN_DIR/renders (as `talkbench render`)
//   render_check heatmaps RENDERS SIZE     check the error heatmaps listed in RENDERS/index.json:
//                                          SIZE x SIZE, 10-90 % non-background pixels each, both ends
//                                          of the colour map present, the top end on a mesh
//   render_check golden OUT.png SIZE       render the golden scene (render_reference_heatmap)
//   render_check compare A.png B.png MAX_MEAN_ABS MAX_SHARE
//                                          mean |a - b| (0..255) and share of pixels off by > 24
//   render_check screenshot IMG            a report screenshot shows text (dark pixels) and
//                                          heatmaps (viridis colours)
// Exit 0 when every check passes, 1 when one fails (one line each), 2 on bad usage.

#include <cstdio>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "core/atomic_file.h"
#include "core/error.h"
#include "reports/render/colormap.h"
#include "reports/render/render.h"
#include "tests/render/image_check.h"
#include "tests/render/synthetic_run.h"

namespace {

using namespace tb;

int failures = 0;
void check(bool ok, const std::string& what) {
  std::printf("%s %s\n", ok ? "ok  " : "FAIL", what.c_str());
  if (!ok) ++failures;
}

// Pixels within `tol` of some colour of the viridis table.
double viridis_share(const RgbImage& img, int tol) {
  const std::vector<std::uint8_t> table = colormap_table_u8(ColorMap::kViridis, 64);
  std::size_t n = 0;
  const std::size_t total = img.rgb.size() / 3;
  for (std::size_t i = 0; i < total; ++i) {
    const std::uint8_t* p = &img.rgb[3 * i];
    // Skip greys: viridis is never grey.
    if (std::max({p[0], p[1], p[2]}) - std::min({p[0], p[1], p[2]}) < 40) continue;
    for (std::size_t k = 0; k < table.size(); k += 3) {
      if (std::abs(p[0] - table[k]) <= tol && std::abs(p[1] - table[k + 1]) <= tol &&
          std::abs(p[2] - table[k + 2]) <= tol) {
        ++n;
        break;
      }
    }
  }
  return total ? static_cast<double>(n) / static_cast<double>(total) : 0.0;
}

int heatmaps(const std::filesystem::path& renders, int size) {
  const nlohmann::json index = nlohmann::json::parse(read_file(renders / "index.json"));
  const Rgb low = sample_colormap(ColorMap::kViridis, 0), high = sample_colormap(ColorMap::kViridis, 1);
  double low_any = 0, high_any = 0, high_mesh = 0;
  int n_error = 0;
  for (const auto& e : index.at("images")) {
    const std::string file = e.at("file"), kind = e.at("kind");
    const RgbImage img = read_png(renders / file);
    if (kind == "mouth") {
      check(img.width > 0 && img.height > 0 && non_background_share(img) > 0.02,
            fmt::format("{}: {} x {}, {:.1f} % non-background", file, img.width, img.height,
                        100 * non_background_share(img)));
      continue;
    }
    const double nonbg = non_background_share(img);
    check(img.width == size && img.height == size && nonbg > 0.10 && nonbg < 0.90,
          fmt::format("{}: {} x {} (want {}), {:.1f} % non-background (want 10-90 %)", file, img.width,
                      img.height, size, 100 * nonbg));
    if (kind != "error") continue;
    ++n_error;
    low_any = std::max(low_any, share_near(img, low, 12));
    high_any = std::max(high_any, share_near(img, high, 12));
    // The mesh area: left of the scalar bar, below the title band.
    const RgbImage mesh = crop(img, 0, img.height / 10, img.width * 4 / 5, img.height * 9 / 10);
    high_mesh = std::max(high_mesh, share_near(mesh, high, 40));
  }
  check(n_error > 0, fmt::format("{} error heatmap(s) listed in index.json", n_error));
  check(low_any > 0, fmt::format("low end of the colour map present ({:.3f} % of pixels)", 100 * low_any));
  check(high_any > 0, fmt::format("high end of the colour map present ({:.3f} % of pixels)", 100 * high_any));
  check(high_mesh > 0,
        fmt::format("high end reached on a mesh (worst method's maximum; {:.3f} % of pixels)", 100 * high_mesh));
  return failures ? 1 : 0;
}

int compare(const std::filesystem::path& a, const std::filesystem::path& b, double max_mean, double max_share) {
  const ImageDifference d = compare_images(read_png(a), read_png(b), 24);
  check(d.mean_abs <= max_mean && d.differing_share <= max_share,
        fmt::format("{} against {}: mean |difference| {:.3f} (max {}), {:.3f} % of pixels off by > 24 (max {} %)",
                    a.string(), b.string(), d.mean_abs, max_mean, 100 * d.differing_share, 100 * max_share));
  return failures ? 1 : 0;
}

int screenshot(const std::filesystem::path& path) {
  const RgbImage img = read_png(path);
  std::size_t dark = 0;
  for (std::size_t i = 0; i < img.rgb.size() / 3; ++i) {
    const std::uint8_t* p = &img.rgb[3 * i];
    dark += std::max({p[0], p[1], p[2]}) < 90 && std::max({p[0], p[1], p[2]}) - std::min({p[0], p[1], p[2]}) < 30;
  }
  const double dark_share = static_cast<double>(dark) / static_cast<double>(img.rgb.size() / 3);
  const double heat = viridis_share(img, 10);
  check(dark_share > 0.002, fmt::format("{}: text visible ({:.2f} % dark grey pixels)", path.string(), 100 * dark_share));
  check(heat > 0.01, fmt::format("{}: heatmaps visible ({:.2f} % viridis pixels)", path.string(), 100 * heat));
  return failures ? 1 : 0;
}

int usage() {
  std::fputs(
      "usage: render_check synth DIR [ROWS COLS] | render RUN_DIR SIZE | heatmaps RENDERS SIZE | golden OUT.png SIZE |\n"
      "       compare A.png B.png MAX_MEAN_ABS MAX_SHARE | screenshot IMG\n",
      stderr);
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  const std::vector<std::string> a(argv + 1, argv + argc);
  try {
    if (a.size() >= 2 && a[0] == "synth") {
      SyntheticRunOptions o;
      if (a.size() == 4) {
        o.rows = std::stoi(a[2]);
        o.cols = std::stoi(a[3]);
      }
      write_synthetic_run(a[1], o);
      return 0;
    }
    if (a.size() == 3 && a[0] == "render") {
      RenderOptions o;
      o.size_px = std::stoi(a[2]);
      render_run(a[1], o);
      return 0;
    }
    if (a.size() == 3 && a[0] == "heatmaps") return heatmaps(a[1], std::stoi(a[2]));
    if (a.size() == 3 && a[0] == "golden") {
      write_png(a[1], render_reference_heatmap(std::stoi(a[2])));
      return 0;
    }
    if (a.size() == 5 && a[0] == "compare") return compare(a[1], a[2], std::stod(a[3]), std::stod(a[4]));
    if (a.size() == 2 && a[0] == "screenshot") return screenshot(a[1]);
    return usage();
  } catch (const tb::Error& e) {
    std::fprintf(stderr, "render_check: %s\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "render_check: %s\n", e.what());
    return 2;
  }
}
