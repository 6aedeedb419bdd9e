#pragma once
// Headless raster plots: training loss curves and t-SNE scatter panels drawn
// into an RGB image and saved as PNG. No VTK, no X display, no font files:
// text is an embedded 5x7 bitmap font (ASCII 32..126, two descender rows,
// advance 6 px, cell 9 px tall) drawn at an integer scale; every other
// character is drawn as '?' (one '?' per UTF-8 code point).
//
// Look (documented so that tests and callers may rely on it):
//   background  white   (255, 255, 255), inside and outside the plot area
//   plot frame  black   (0, 0, 0), 1 px just outside the plot area, with
//               outward tick marks; nothing else is pure black (but a series
//               that names black as its colour)
//   text        #222222 (34, 34, 34): title, tick labels, axis titles, legend,
//               the "no data" note
//   grid        #e6e6e6 at labelled ticks, under the data
//   data        matplotlib's tab10 in order: series i (line chart, unless it
//               names its own colour) and category i (scatter) get tab10[i % 10]:
//               (31,119,180) (255,127,14) (44,160,44) (214,39,40) (148,103,189)
//               (140,86,75) (227,119,194) (127,127,127) (188,189,34) (23,190,207)
// The text scale is s = clamp(min(width, height) / 270, 1, 4) (2 for the
// defaults); the title is drawn at s + 1 when it fits, else at s.
//
// Axes. A linear axis spans the finite data [lo, hi] (line charts: x exactly,
// y with a 4% margin each side; scatter: 4% each side). Constant data
// (hi - lo <= 1e-9 * max(|lo|, |hi|)) gets [v - 0.1|v|, v + 0.1|v|], or
// [-1, 1] for v = 0. Ticks are the multiples of a "nice" step 1, 2 or 5 x 10^k
// inside the range, with the step grown until the labels do not overlap;
// labels print as many decimals as the step needs (step 0.5: "0.0", "0.5"),
// or scientific ("1.5e6") from |value| >= 1e6 or a step below 1e-5.
// A log axis (LineChart::log_y) works on log10 of the positive data, with a
// 4% margin in log space; a constant value v gets [v/2, 2v]. Spanning at least
// one decade, it has major ticks at powers of ten (every 1, 2, 5, ... decades,
// labelled "0.001" .. "10000", else "1e-5", "1e6"), unlabelled minor ticks at
// 2..9 x 10^k, and labels at 2 and 5 x 10^k where they fit; spanning less, it
// has linear nice ticks in value space.
//
// Data that cannot be drawn is skipped, never an error: a point with a NaN or
// infinite coordinate (or y <= 0 on a log axis) breaks its line there; an
// isolated point between two breaks is drawn as a dot. With nothing to draw
// (no series, empty series, all points skipped) the axes span [0, 1] (a log
// axis [1, 10]) and "no data" is written in the middle of the plot area.
//
// Lines are drawn max(2, 1.5 s) px wide, anti-aliased, with round joins;
// dashed series use dashes 5 line widths long with gaps of 3 along the whole
// polyline. The legend (one row per series with a non-empty label; scatter:
// one per category name, in several columns when they do not fit one) is a
// framed box inside the plot area, in the corner that covers the least drawn
// data (ties: upper right, upper left, lower right, lower left). When even
// that corner would hide more than 2% of the drawn data, the plot is narrowed
// and the legend goes right of it (unless that would halve the plot).
//
// Example:
//   LineChart c;  c.title = "loss";  c.x_label = "step";  c.log_y = true;
//   c.series.push_back({"train", {0, 1, 2}, {1.0, 0.1, 0.01}});
//   c.series.push_back({"val", {0, 1, 2}, {1.2, 0.3, 0.2}, /*dashed=*/true});
//   write_png("out/loss.png", draw_line_chart(c));   // 900 x 540 px
// A horizontal series y = 1 with another spanning y in [0, 2] is drawn
// through the vertical middle of the plot area.

#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace tb {

// An 8-bit RGB raster: width x height pixels, row-major, top row first,
// 3 bytes (R, G, B) per pixel: pixel (x, y) starts at rgb[3 * (y * width + x)].
struct RgbImage {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> rgb;
};

// The bytes of a PNG file holding `image`: signature, IHDR (width, height,
// bit depth 8, colour type 2 = RGB, compression 0, filter 0, interlace 0),
// one IDAT with the zlib stream (compress2, default level) of the rows, each
// row prefixed by filter type 0 (None), and IEND; every chunk's CRC is zlib's
// crc32 over its type and data.
// Throws ShapeError when width or height <= 0, or rgb.size() != 3 * width * height.
// Example: a 1 x 1 image {255, 0, 0} encodes to 69 bytes starting
// "\x89PNG\r\n\x1a\n" whose IDAT inflates to the 4 bytes {0, 255, 0, 0}.
std::string encode_png(const RgbImage& image);

// encode_png(image) written atomically to `path` (core/atomic_file.h: a
// temporary file beside it, fsynced, renamed over it; parent folders are
// created). Throws ShapeError as encode_png, IoError naming the path when the
// folder cannot be created or written (e.g. a parent that is a regular file).
void write_png(const std::filesystem::path& path, const RgbImage& image);

// One curve of a line chart: the points (x[i], y[i]) joined in order.
struct LineSeries {
  std::string label;      // legend entry; "" leaves the series out of the legend
  std::vector<double> x;  // any units; same length as y
  std::vector<double> y;
  bool dashed = false;    // dashed instead of solid
  // Its colour (R, G, B), in the plot and its legend entry; empty: tab10[i % 10]
  // for series i.
  std::optional<std::array<std::uint8_t, 3>> colour = std::nullopt;
};

// A line chart (training and validation loss against step, ...).
struct LineChart {
  std::string title;    // one line above the plot; "" for none
  std::string x_label;  // axis titles; "" for none (y_label is drawn rotated)
  std::string y_label;
  std::vector<LineSeries> series;  // drawn in order, colours tab10[i % 10]
  bool log_y = false;   // log10 y axis; points with y <= 0 are skipped
  bool y_includes_zero = false;  // a linear y axis spans 0 too (the 4% margin then applies to [min(lo, 0), max(hi, 0)])
  int width_px = 900;   // image size, each in [200, 4000]
  int height_px = 540;
  // Throws ConfigError naming the field and its value: width_px or height_px
  // outside [200, 4000], or series[i] whose x and y lengths differ.
  void check() const;
};

// The chart as an image of width_px x height_px. Calls chart.check().
RgbImage draw_line_chart(const LineChart& chart);

// matplotlib's tab10 colour i % 10 (R, G, B): the colour series i of a line
// chart gets when it names none. Example: tab10_colour(11) == {255, 127, 14}.
std::array<std::uint8_t, 3> tab10_colour(std::size_t i);

// One scatter plot (a t-SNE embedding coloured by speaker, emotion, ...).
struct ScatterPanel {
  std::string title;                         // above the panel; "" for none
  std::vector<double> x, y;                  // point coordinates, same length
  std::vector<int> category;                 // same length, each in [0, category_names.size())
  std::vector<std::string> category_names;   // legend entries, one per category
  // Category c is drawn in tab10[c % 10] with the marker shape
  // (c / 10) % 4: filled circle, filled square, filled triangle, cross;
  // radius 1 + s px, opaque, in input order.
  // Throws ConfigError naming the field: x, y, category of different lengths,
  // or category[i] outside [0, category_names.size()).
  void check() const;
};

// `panels` side by side, left to right, each a square of panel_px x panel_px
// with its own axes, ticks and legend, under one centred title line when
// `title` is not empty (the image is then taller than panel_px by that line).
// Throws ConfigError when panels is empty, panel_px is outside [200, 4000],
// the image would be wider than 16000 px, or a panel fails check() (the
// message names panels[i] and the field).
RgbImage draw_scatter_panels(const std::vector<ScatterPanel>& panels, int panel_px = 600,
                             const std::string& title = "");

}  // namespace tb
