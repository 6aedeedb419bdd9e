#include "reports/mouth_plot.h"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "core/error.h"

namespace tb {

namespace {

// The finite values of v at their times i / fps.
LineSeries timed(const std::vector<float>& v, double fps, std::string label, std::array<std::uint8_t, 3> colour) {
  LineSeries out;
  out.label = std::move(label);
  out.colour = colour;
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (!std::isfinite(v[i])) continue;
    out.x.push_back(static_cast<double>(i) / fps);
    out.y.push_back(v[i]);
  }
  return out;
}

}  // namespace

LineChart mouth_chart(const MouthSeries& s, int width_px, int height_px) {
  TB_CHECK(s.fps > 0 && std::isfinite(s.fps), ConfigError, "mouth plot {}: fps is {}", s.sequence, s.fps);
  TB_CHECK(!s.gt.empty(), ShapeError, "mouth plot {}: no ground-truth frames", s.sequence);
  TB_CHECK_EQ(s.predicted.size(), s.methods.size(), ShapeError, "mouth plot: series per method");
  LineChart c;
  c.title = fmt::format("Inner-mouth distance, sequence {}", s.sequence);
  c.x_label = "time (s)";
  c.y_label = s.unit.empty() ? std::string("inner-mouth distance") : fmt::format("inner-mouth distance ({})", s.unit);
  c.y_includes_zero = true;
  c.width_px = std::clamp(width_px, 200, 4000);
  c.height_px = std::clamp(height_px, 200, 4000);

  double y_max = 0;
  std::size_t frames = s.gt.size();
  auto finite_max = [&](const std::vector<float>& v) {
    for (float x : v)
      if (std::isfinite(x)) y_max = std::max(y_max, static_cast<double>(x));
  };
  finite_max(s.gt);
  for (const auto& p : s.predicted) {
    finite_max(p);
    frames = std::max(frames, p.size());
  }
  if (y_max <= 0) y_max = 1;

  // Events first, so the curves are drawn over them.
  const std::string events_label =
      fmt::format("closure events ({})", s.events_source.empty() ? "?" : s.events_source);
  for (std::int64_t e : s.events) {
    if (e < 0 || static_cast<std::size_t>(e) >= frames) continue;
    const double t = static_cast<double>(e) / s.fps;
    LineSeries line{c.series.empty() ? events_label : "", {t, t}, {0.0, y_max}, /*dashed=*/true};
    line.colour = std::array<std::uint8_t, 3>{153, 153, 153};
    c.series.push_back(std::move(line));
  }
  for (std::size_t i = 0; i < s.methods.size(); ++i) {
    LineSeries m = timed(s.predicted[i], s.fps, s.methods[i], tab10_colour(i));
    if (!m.x.empty()) c.series.push_back(std::move(m));
  }
  c.series.push_back(timed(s.gt, s.fps, "ground truth", {0, 0, 0}));
  return c;
}

void write_mouth_plot(const MouthSeries& s, int width_px, int height_px, const std::filesystem::path& png) {
  write_png(png, draw_line_chart(mouth_chart(s, width_px, height_px)));
}

}  // namespace tb
