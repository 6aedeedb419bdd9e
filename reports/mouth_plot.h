#pragma once
// The inner-mouth distance over time of one sequence as a headless line
// chart (reports/plot.h): no VTK, no X display. `talkbench render` draws it
// from maps/mouth/<sequence>.json beside the heatmaps.
//
// Example:
//   MouthSeries s;  s.sequence = "s01";  s.fps = 10;  s.unit = "mm";
//   s.gt = {2, 0, 2};  s.methods = {"a"};  s.predicted = {{2, 1, 2}};
//   s.events = {1};  s.events_source = "alignment";
//   write_mouth_plot(s, 1000, 600, "renders/mouth_s01.png");
//   // series: the event line (t = 0.1 s, y 0 .. 2), "a", "ground truth"

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "reports/plot.h"

namespace tb {

// Inner-mouth distance over time for one sequence.
struct MouthSeries {
  std::string sequence;
  double fps = 30;
  std::string unit;                         // of the distances, e.g. "mm"
  std::vector<float> gt;                    // T
  std::vector<std::string> methods;         // labels
  std::vector<std::vector<float>> predicted;  // per method: T' values
  std::vector<std::int64_t> events;         // closure frames
  std::string events_source;                // "alignment" or "geometry"
};

// The chart: time in s (frame i at i / fps) against the distance, the y axis
// from 0. First the closure events in [0, max(T, T')) as dashed grey
// (153, 153, 153) vertical lines from 0 to the largest finite distance (1 when
// there is none), the first labelled "closure events (SOURCE)" ("?" for no
// source), the others unlabelled; then method i in tab10[i % 10] (a method
// with no finite value is left out, keeping its colour); then the ground
// truth in black. Non-finite values are skipped. Title "Inner-mouth distance,
// sequence ID"; y title "inner-mouth distance (UNIT)" ("inner-mouth distance"
// without a unit). The image is width_px x height_px, each clamped to the
// line chart's [200, 4000].
// Throws ConfigError when fps is not finite and positive, ShapeError when gt
// is empty or predicted and methods differ in length.
LineChart mouth_chart(const MouthSeries& series, int width_px, int height_px);

// draw_line_chart(mouth_chart(...)) written to `png` (write_png: atomic).
void write_mouth_plot(const MouthSeries& series, int width_px, int height_px, const std::filesystem::path& png);

}  // namespace tb
