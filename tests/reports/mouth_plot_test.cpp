#include "reports/mouth_plot.h"

#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "core/error.h"

namespace tb {
namespace {

using Colour = std::array<std::uint8_t, 3>;

// The header's example: 10 fps, three frames, one method, a closure at frame 1.
MouthSeries example() {
  MouthSeries s;
  s.sequence = "s01";
  s.fps = 10;
  s.unit = "mm";
  s.gt = {2, 0, 2};
  s.methods = {"a"};
  s.predicted = {{2, 1, 2}};
  s.events = {1};
  s.events_source = "alignment";
  return s;
}

TEST(MouthChart, EventsThenMethodsThenTheGroundTruth) {
  const LineChart c = mouth_chart(example(), 1000, 600);
  EXPECT_EQ(c.title, "Inner-mouth distance, sequence s01");
  EXPECT_EQ(c.x_label, "time (s)");
  EXPECT_EQ(c.y_label, "inner-mouth distance (mm)");
  EXPECT_TRUE(c.y_includes_zero);
  EXPECT_FALSE(c.log_y);
  EXPECT_EQ(c.width_px, 1000);
  EXPECT_EQ(c.height_px, 600);
  ASSERT_EQ(c.series.size(), 3u);
  // The closure at frame 1: t = 0.1 s, from 0 to the largest distance, 2.
  EXPECT_EQ(c.series[0].label, "closure events (alignment)");
  EXPECT_EQ(c.series[0].x, (std::vector<double>{0.1, 0.1}));
  EXPECT_EQ(c.series[0].y, (std::vector<double>{0.0, 2.0}));
  EXPECT_TRUE(c.series[0].dashed);
  EXPECT_EQ(c.series[0].colour, (Colour{153, 153, 153}));
  EXPECT_EQ(c.series[1].label, "a");
  EXPECT_EQ(c.series[1].x, (std::vector<double>{0.0, 0.1, 0.2}));
  EXPECT_EQ(c.series[1].y, (std::vector<double>{2, 1, 2}));
  EXPECT_FALSE(c.series[1].dashed);
  EXPECT_EQ(c.series[1].colour, (Colour{31, 119, 180}));  // tab10[0]
  EXPECT_EQ(c.series[2].label, "ground truth");
  EXPECT_EQ(c.series[2].y, (std::vector<double>{2, 0, 2}));
  EXPECT_EQ(c.series[2].colour, (Colour{0, 0, 0}));
  const RgbImage im = draw_line_chart(c);
  EXPECT_EQ(im.width, 1000);
  EXPECT_EQ(im.height, 600);
}

TEST(MouthChart, SkipsWhatCannotBeDrawn) {
  MouthSeries s = example();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  s.gt = {2, nan, 3};
  s.methods = {"a", "b"};
  s.predicted = {{nan, nan}, {1, 4, 1, 1}};  // "a" has nothing to draw; "b" is longer than the ground truth
  s.events = {-1, 3, 1, 4};                  // frames outside [0, 4) are dropped
  s.events_source = "";
  s.unit = "";
  const LineChart c = mouth_chart(s, 120, 72);
  EXPECT_EQ(c.width_px, 200);  // clamped to the line chart's range
  EXPECT_EQ(c.height_px, 200);
  EXPECT_EQ(c.y_label, "inner-mouth distance");
  ASSERT_EQ(c.series.size(), 4u);  // events at frames 3 and 1, "b", the ground truth
  EXPECT_EQ(c.series[0].label, "closure events (?)");
  EXPECT_EQ(c.series[0].x, (std::vector<double>{0.3, 0.3}));
  EXPECT_EQ(c.series[0].y, (std::vector<double>{0.0, 4.0}));
  EXPECT_EQ(c.series[1].label, "");  // one legend entry for all events
  EXPECT_EQ(c.series[2].label, "b");
  EXPECT_EQ(c.series[2].colour, (Colour{255, 127, 14}));  // tab10[1]: "a" keeps its colour though left out
  EXPECT_EQ(c.series[3].x, (std::vector<double>{0.0, 0.2}));
  EXPECT_EQ(c.series[3].y, (std::vector<double>{2, 3}));
}

TEST(MouthChart, NamesBadInputs) {
  MouthSeries s = example();
  s.fps = 0;
  EXPECT_THROW(mouth_chart(s, 1000, 600), ConfigError);
  s = example();
  s.gt.clear();
  EXPECT_THROW(mouth_chart(s, 1000, 600), ShapeError);
  s = example();
  s.methods.push_back("b");
  EXPECT_THROW(mouth_chart(s, 1000, 600), ShapeError);
}

}  // namespace
}  // namespace tb
