#include "reports/plot.h"

#include <zlib.h>

#include <cmath>
#include <cstdlib>
#include <limits>
#include <random>

#include <gtest/gtest.h>

#include "core/atomic_file.h"
#include "core/error.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

struct Rgb {
  int r, g, b;
  bool operator==(const Rgb& o) const { return r == o.r && g == o.g && b == o.b; }
};
// The colours plot.h documents.
constexpr Rgb kWhite{255, 255, 255};
constexpr Rgb kBlack{0, 0, 0};
constexpr Rgb kText{34, 34, 34};
constexpr Rgb kTab10[10] = {{31, 119, 180}, {255, 127, 14}, {44, 160, 44},  {214, 39, 40},  {148, 103, 189},
                            {140, 86, 75},  {227, 119, 194}, {127, 127, 127}, {188, 189, 34}, {23, 190, 207}};

Rgb pixel(const RgbImage& im, int x, int y) {
  const std::size_t i = 3 * (static_cast<std::size_t>(y) * im.width + x);
  return {im.rgb[i], im.rgb[i + 1], im.rgb[i + 2]};
}

int count_colour(const RgbImage& im, Rgb c) {
  int n = 0;
  for (int y = 0; y < im.height; ++y)
    for (int x = 0; x < im.width; ++x) n += pixel(im, x, y) == c;
  return n;
}

// The plot area found from the black frame: scanning from (x, y), a point
// inside it, outwards to the first black pixel each way.
struct Frame {
  int left = -1, top = -1, right = -1, bottom = -1;  // the frame's own rows and columns
};
Frame find_frame(const RgbImage& im, int x, int y) {
  Frame f;
  for (int i = y; i >= 0; --i)
    if (pixel(im, x, i) == kBlack) { f.top = i; break; }
  for (int i = y; i < im.height; ++i)
    if (pixel(im, x, i) == kBlack) { f.bottom = i; break; }
  for (int i = x; i >= 0; --i)
    if (pixel(im, i, y) == kBlack) { f.left = i; break; }
  for (int i = x; i < im.width; ++i)
    if (pixel(im, i, y) == kBlack) { f.right = i; break; }
  return f;
}

// The mean row of pixels of colour c in column x between rows y0 and y1; -1 when none.
double mean_row(const RgbImage& im, int x, int y0, int y1, Rgb c) {
  double sum = 0;
  int n = 0;
  for (int y = y0; y <= y1; ++y)
    if (pixel(im, x, y) == c) sum += y, ++n;
  return n ? sum / n : -1;
}

RgbImage gradient(int w, int h) {
  RgbImage im;
  im.width = w, im.height = h;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      im.rgb.push_back(static_cast<std::uint8_t>(x * 7 + y));
      im.rgb.push_back(static_cast<std::uint8_t>(y * 13));
      im.rgb.push_back(static_cast<std::uint8_t>((x ^ y) * 3));
    }
  return im;
}

std::uint32_t be32(const std::string& s, std::size_t at) {
  return (std::uint32_t(static_cast<unsigned char>(s[at])) << 24) |
         (std::uint32_t(static_cast<unsigned char>(s[at + 1])) << 16) |
         (std::uint32_t(static_cast<unsigned char>(s[at + 2])) << 8) | std::uint32_t(static_cast<unsigned char>(s[at + 3]));
}

struct Chunk {
  std::string type, data;
};

// Splits a PNG into chunks, checking the signature and every CRC.
std::vector<Chunk> parse_png(const std::string& png) {
  std::vector<Chunk> chunks;
  EXPECT_GE(png.size(), 8u);
  EXPECT_EQ(png.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  std::size_t at = 8;
  while (at + 12 <= png.size()) {
    const std::uint32_t len = be32(png, at);
    EXPECT_LE(at + 12 + len, png.size());
    if (at + 12 + len > png.size()) break;
    Chunk c{png.substr(at + 4, 4), png.substr(at + 8, len)};
    const uLong crc = crc32(crc32(0L, Z_NULL, 0), reinterpret_cast<const Bytef*>(png.data() + at + 4), 4 + len);
    EXPECT_EQ(be32(png, at + 8 + len), static_cast<std::uint32_t>(crc)) << "CRC of chunk " << c.type;
    chunks.push_back(std::move(c));
    at += 12 + len;
  }
  EXPECT_EQ(at, png.size()) << "bytes after the last chunk";
  return chunks;
}

// Decodes a PNG as encode_png writes it (8-bit RGB, filter 0 on every row).
RgbImage decode_png(const std::string& png) {
  const auto chunks = parse_png(png);
  RgbImage im;
  if (chunks.empty()) return im;
  EXPECT_EQ(chunks.front().type, "IHDR");
  EXPECT_EQ(chunks.back().type, "IEND");
  EXPECT_TRUE(chunks.back().data.empty());
  const std::string& ihdr = chunks.front().data;
  EXPECT_EQ(ihdr.size(), 13u);
  if (ihdr.size() != 13) return im;
  im.width = static_cast<int>(be32(ihdr, 0));
  im.height = static_cast<int>(be32(ihdr, 4));
  EXPECT_EQ(ihdr[8], 8) << "bit depth";
  EXPECT_EQ(ihdr[9], 2) << "colour type RGB";
  EXPECT_EQ(ihdr[10], 0) << "compression";
  EXPECT_EQ(ihdr[11], 0) << "filter method";
  EXPECT_EQ(ihdr[12], 0) << "interlace";
  std::string idat;
  for (const Chunk& c : chunks)
    if (c.type == "IDAT") idat += c.data;
  const std::size_t stride = 1 + 3 * static_cast<std::size_t>(im.width);
  std::vector<std::uint8_t> raw(stride * im.height + 1);  // one spare byte: a longer stream must fail
  uLongf raw_size = raw.size();
  EXPECT_EQ(uncompress(raw.data(), &raw_size, reinterpret_cast<const Bytef*>(idat.data()), idat.size()), Z_OK);
  EXPECT_EQ(raw_size, stride * im.height);
  for (int y = 0; y < im.height; ++y) {
    EXPECT_EQ(raw[y * stride], 0) << "filter type of row " << y;
    im.rgb.insert(im.rgb.end(), raw.begin() + y * stride + 1, raw.begin() + (y + 1) * stride);
  }
  return im;
}

// ---------------------------------------------------------------------------
// PNG

TEST(LineChart, Tab10ColoursRepeatEveryTenSeries) {
  using C = std::array<std::uint8_t, 3>;
  EXPECT_EQ(tab10_colour(0), (C{31, 119, 180}));
  EXPECT_EQ(tab10_colour(9), (C{23, 190, 207}));
  EXPECT_EQ(tab10_colour(11), (C{255, 127, 14}));
}

TEST(Png, OnePixelRoundTrip) {
  const RgbImage red{1, 1, {255, 0, 0}};
  const std::string png = encode_png(red);
  const RgbImage back = decode_png(png);
  EXPECT_EQ(back.width, 1);
  EXPECT_EQ(back.height, 1);
  EXPECT_EQ(back.rgb, red.rgb);
  // signature 8 + IHDR 25 + IDAT (12 + a 12-byte zlib stream of 4 bytes) + IEND 12
  EXPECT_EQ(png.size(), 8u + 25u + 12u + 12u + 12u);
}

TEST(Png, GradientPixelsExact) {
  const RgbImage im = gradient(37, 23);  // odd sizes: no row padding assumptions
  const RgbImage back = decode_png(encode_png(im));
  EXPECT_EQ(back.width, 37);
  EXPECT_EQ(back.height, 23);
  EXPECT_EQ(back.rgb, im.rgb);
}

TEST(Png, RejectsBadShapes) {
  EXPECT_THROW(encode_png(RgbImage{0, 1, {}}), ShapeError);
  EXPECT_THROW(encode_png(RgbImage{1, -1, {}}), ShapeError);
  EXPECT_THROW(encode_png(RgbImage{2, 2, std::vector<std::uint8_t>(11)}), ShapeError);
  try {
    encode_png(RgbImage{2, 2, std::vector<std::uint8_t>(11)});
  } catch (const ShapeError& e) {
    EXPECT_NE(std::string(e.what()).find("12"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("11"), std::string::npos) << e.what();
  }
}

TEST(Png, WriteIsReadBack) {
  testing::TempDir dir;
  const RgbImage im = gradient(10, 4);
  write_png(dir / "sub" / "a.png", im);  // parents are created
  EXPECT_EQ(read_file(dir / "sub" / "a.png"), encode_png(im));
}

TEST(Png, WriteIntoUnwritablePlaceThrowsIoError) {
  testing::TempDir dir;
  testing::write_bytes(dir / "file", "not a folder");
  // A parent that is a regular file cannot be created (even by root).
  EXPECT_THROW(write_png(dir / "file" / "a.png", gradient(2, 2)), IoError);
  EXPECT_THROW(write_png(dir / "file" / "deeper" / "a.png", gradient(2, 2)), IoError);
  EXPECT_THROW(write_png("/proc/tb_no_such_dir/a.png", gradient(2, 2)), IoError);
}

// ---------------------------------------------------------------------------
// Line charts

LineChart flat_line_chart() {
  LineChart c;
  c.title = "flat";
  c.x_label = "step";
  c.y_label = "loss";
  c.series.push_back({"one", {0, 1, 2}, {1, 1, 1}});
  c.series.push_back({"span", {0, 0.5}, {0, 2}});  // makes the y range [0, 2]; stays left of the middle
  return c;
}

TEST(LineChart, HorizontalLineInTheVerticalMiddle) {
  const RgbImage im = draw_line_chart(flat_line_chart());
  ASSERT_EQ(im.width, 900);
  ASSERT_EQ(im.height, 540);
  ASSERT_EQ(im.rgb.size(), 3u * 900 * 540);
  const int cx = im.width / 2;
  // The plot area around the middle of the image.
  const int y_line = static_cast<int>(mean_row(im, cx, 0, im.height - 1, kTab10[0]));
  ASSERT_GT(y_line, 0) << "no pixel of series 0 in the middle column";
  const Frame f = find_frame(im, cx, y_line - 10);
  ASSERT_GT(f.top, 0);
  ASSERT_GT(f.bottom, f.top);
  ASSERT_GT(f.left, 0);
  ASSERT_GT(f.right, f.left);
  const double centre = (f.top + 1 + f.bottom) / 2.0;  // plot rows are top+1 .. bottom-1
  EXPECT_NEAR(mean_row(im, cx, f.top + 1, f.bottom - 1, kTab10[0]), centre, 2.0);
  // At least 2 px wide where it is fully opaque.
  int thick = 0;
  for (int y = f.top + 1; y < f.bottom; ++y) thick += pixel(im, cx, y) == kTab10[0];
  EXPECT_GE(thick, 2);
  // The plot's top left corner is background (the legend goes to the top right).
  EXPECT_EQ(pixel(im, f.left + 3, f.top + 3), kWhite);
  EXPECT_EQ(mean_row(im, cx, f.top + 1, f.bottom - 1, kTab10[1]), -1);
  // Outside the plot, left of the frame, no series colour.
  for (int y = 0; y < im.height; ++y)
    for (int x = 0; x < f.left; ++x) ASSERT_FALSE(pixel(im, x, y) == kTab10[0]) << x << "," << y;
  // Text was drawn (title, labels).
  EXPECT_GT(count_colour(im, kText), 200);
}

// The row of series 0 in the middle column, and its distance from the plot
// area's middle row.
double offset_from_the_middle(const RgbImage& im) {
  const int cx = im.width / 2;
  const double y_line = mean_row(im, cx, 0, im.height - 1, kTab10[0]);
  if (y_line < 0) return -1;
  const Frame f = find_frame(im, cx, static_cast<int>(y_line) - 4);
  if (f.top < 0 || f.bottom <= f.top) return -1;
  return std::abs(mean_row(im, cx, f.top + 1, f.bottom - 1, kTab10[0]) - (f.top + 1 + f.bottom) / 2.0);
}

TEST(LineChart, YIncludesZeroSpansZero) {
  // y = 1 and a span to y = 2: the data's range is [1, 2], with zero [0, 2],
  // so y = 1 is drawn through the plot's middle only with y_includes_zero.
  LineChart c;
  c.series.push_back({"one", {0, 1, 2}, {1, 1, 1}});
  c.series.push_back({"span", {0, 0.5}, {1, 2}});
  const double without = offset_from_the_middle(draw_line_chart(c));
  c.y_includes_zero = true;
  const double with = offset_from_the_middle(draw_line_chart(c));
  ASSERT_GE(with, 0);
  EXPECT_NEAR(with, 0.0, 2.0);
  EXPECT_GT(without, 100.0);  // near the bottom of a 400-odd px tall plot
  c.log_y = true;             // a log axis has no zero: ignored
  EXPECT_NO_THROW(draw_line_chart(c));
}

TEST(LineChart, ASeriesNamesItsOwnColour) {
  LineChart c;
  c.series.push_back({"own", {0, 1, 2}, {0, 1, 2}});
  c.series.push_back({"default", {0, 1, 2}, {2, 1, 0}});
  c.series[0].colour = std::array<std::uint8_t, 3>{200, 0, 100};
  const RgbImage im = draw_line_chart(c);
  EXPECT_GT(count_colour(im, {200, 0, 100}), 500);  // the line and its legend sample
  EXPECT_EQ(count_colour(im, kTab10[0]), 0);         // not tab10[0] ...
  EXPECT_GT(count_colour(im, kTab10[1]), 500);       // ... and the next series keeps tab10[1]
}

// The geometric mean of a log axis's ends is drawn in its middle row.
void expect_geometric_mean_in_the_middle(double lo, double hi) {
  LineChart c;
  c.log_y = true;
  c.series.push_back({"loss", {0, 1, 2}, {lo, std::sqrt(lo * hi), hi}});
  const RgbImage im = draw_line_chart(c);
  const int cx = im.width / 2;
  const int y_line = static_cast<int>(mean_row(im, cx, 0, im.height - 1, kTab10[0]));
  ASSERT_GT(y_line, 0);
  const Frame f = find_frame(im, cx, y_line);
  ASSERT_GT(f.left, 0);
  ASSERT_GT(f.right, f.left);
  // The plot's middle column is x = 1, where the line (straight in log space)
  // passes sqrt(lo * hi).
  const int plot_cx = (f.left + f.right + 1) / 2;
  const double centre = (f.top + 1 + f.bottom) / 2.0;
  EXPECT_NEAR(mean_row(im, plot_cx, f.top + 1, f.bottom - 1, kTab10[0]), centre, 2.0) << lo << " .. " << hi;
}

TEST(LineChart, LogAxisPutsTheMiddleDecadeInTheMiddle) {
  expect_geometric_mean_in_the_middle(1, 100);     // decade ticks
  expect_geometric_mean_in_the_middle(0.3, 0.8);   // within a decade: linear ticks
  expect_geometric_mean_in_the_middle(1e-9, 1e6);  // decades every 5

  LineChart c;
  c.log_y = true;
  c.series.push_back({"loss", {0, 1, 2}, {1, 10, 100}});
  const int cx = 450;

  // The same data on a linear axis: 10 lies near the bottom.
  c.log_y = false;
  const RgbImage lin = draw_line_chart(c);
  const int y_lin = static_cast<int>(mean_row(lin, cx, 0, lin.height - 1, kTab10[0]));
  const Frame fl = find_frame(lin, cx, y_lin - 5);
  EXPECT_GT(y_lin, fl.top + 0.8 * (fl.bottom - fl.top));
}

TEST(LineChart, LogAxisSkipsNonPositiveValues) {
  LineChart c;
  c.log_y = true;
  c.series.push_back({"loss", {0, 1, 2, 3}, {1, 0, -5, 100}});
  EXPECT_NO_THROW({
    const RgbImage im = draw_line_chart(c);
    EXPECT_GT(count_colour(im, kTab10[0]), 0);  // the two isolated dots
  });
  c.series[0].y = {0, -1, 0, -2};
  c.series[0].label = "";  // no legend sample either
  EXPECT_EQ(count_colour(draw_line_chart(c), kTab10[0]), 0);
}

// The middle of the image holds "no data" text and no series colour.
void expect_no_data(const RgbImage& im, const LineChart& c) {
  ASSERT_EQ(im.width, c.width_px);
  ASSERT_EQ(im.height, c.height_px);
  for (const Rgb& colour : kTab10) {
    // Legend samples are allowed; nothing in the middle band.
    for (int y = im.height / 2 - 20; y < im.height / 2 + 20; ++y)
      for (int x = im.width / 2 - 60; x < im.width / 2 + 60; ++x) ASSERT_FALSE(pixel(im, x, y) == colour);
  }
  int text = 0;
  for (int y = im.height / 2 - 30; y < im.height / 2 + 30; ++y)
    for (int x = im.width / 2 - 80; x < im.width / 2 + 80; ++x) text += pixel(im, x, y) == kText;
  EXPECT_GT(text, 20) << "no 'no data' text in the middle";
}

TEST(LineChart, EmptyAndAllNanDrawEmptyAxes) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  LineChart none;
  expect_no_data(draw_line_chart(none), none);

  LineChart empty;
  empty.series.push_back({"empty", {}, {}});
  expect_no_data(draw_line_chart(empty), empty);

  LineChart nans;
  nans.title = "all NaN";
  nans.series.push_back({"a", {nan, 1, inf}, {0, nan, 1}});
  nans.series.push_back({"b", {0, 1}, {-inf, nan}, true});
  expect_no_data(draw_line_chart(nans), nans);
  nans.log_y = true;
  expect_no_data(draw_line_chart(nans), nans);
}

TEST(LineChart, NanBreaksTheLine) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  LineChart c;
  // A horizontal line y = 1 over x in [0, 4] with a hole at x = 2.
  c.series.push_back({"", {0, 1, 2, 3, 4}, {1, 1, nan, 1, 1}});
  c.series.push_back({"", {0, 4}, {0, 2}});  // gives the y range [0, 2]
  const RgbImage im = draw_line_chart(c);
  const int cx = im.width / 2;
  const int y_any = static_cast<int>(mean_row(im, im.width / 5, 0, im.height - 1, kTab10[0]));
  ASSERT_GT(y_any, 0);
  const Frame f = find_frame(im, cx, y_any - 10);
  const int plot_w = f.right - f.left - 1;
  const int x_quarter = f.left + 1 + plot_w / 4, x_mid = f.left + 1 + plot_w / 2;
  EXPECT_GT(mean_row(im, x_quarter, f.top + 1, f.bottom - 1, kTab10[0]), 0) << "drawn at x = 1";
  EXPECT_EQ(mean_row(im, x_mid, f.top + 1, f.bottom - 1, kTab10[0]), -1) << "a gap at x = 2";
}

TEST(LineChart, ConstantDataGetsARange) {
  LineChart c;
  c.series.push_back({"const", {5, 5, 5}, {3, 3, 3}});
  const RgbImage im = draw_line_chart(c);
  EXPECT_GT(count_colour(im, kTab10[0]), 0);
  c.series[0].y = {0, 0, 0};
  EXPECT_GT(count_colour(draw_line_chart(c), kTab10[0]), 0);
  c.log_y = true;
  c.series[0].y = {0.5, 0.5, 0.5};
  EXPECT_GT(count_colour(draw_line_chart(c), kTab10[0]), 0);
}

TEST(LineChart, DashedSeriesHasGaps) {
  LineChart solid;
  solid.series.push_back({"a", {0, 1}, {1, 1}});
  solid.series.push_back({"", {0, 1}, {0, 2}});
  LineChart dashed = solid;
  dashed.series[0].dashed = true;
  const int n_solid = count_colour(draw_line_chart(solid), kTab10[0]);
  const int n_dashed = count_colour(draw_line_chart(dashed), kTab10[0]);
  EXPECT_GT(n_dashed, 0);
  // on 5, off 3: about 5/8 of the ink.
  EXPECT_NEAR(static_cast<double>(n_dashed) / n_solid, 5.0 / 8.0, 0.12);
}

TEST(LineChart, ExtremeValuesDoNotCrash) {
  LineChart c;
  c.series.push_back({"huge", {-1e308, 0, 1e308}, {1e308, -1e308, 5}});
  c.series.push_back({"tiny", {0, 1e-300}, {1e-310, 2e-310}});
  EXPECT_NO_THROW(draw_line_chart(c));
  c.log_y = true;
  EXPECT_NO_THROW(draw_line_chart(c));
  LineChart many;
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0, 1);
  LineSeries s{"noisy", {}, {}};
  for (int i = 0; i < 20000; ++i) s.x.push_back(i), s.y.push_back(std::exp(-i / 5000.0) + 0.01 * noise(rng));
  many.series.push_back(s);
  many.width_px = 200, many.height_px = 200;
  EXPECT_GT(count_colour(draw_line_chart(many), kTab10[0]), 0);
}

template <typename F>
std::string config_error_of(F f) {
  try {
    f();
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "(no ConfigError)";
}

TEST(LineChart, CheckNamesTheField) {
  LineChart c;
  c.width_px = 199;
  EXPECT_NE(config_error_of([&] { c.check(); }).find("width_px"), std::string::npos);
  EXPECT_NE(config_error_of([&] { c.check(); }).find("199"), std::string::npos);
  EXPECT_NE(config_error_of([&] { draw_line_chart(c); }).find("width_px"), std::string::npos);
  c.width_px = 4000;
  c.height_px = 4001;
  EXPECT_NE(config_error_of([&] { c.check(); }).find("height_px"), std::string::npos);
  c.height_px = 200;
  EXPECT_NO_THROW(c.check());
  c.series.push_back({"ok", {1}, {1}});
  c.series.push_back({"bad", {1, 2}, {1}});
  const std::string what = config_error_of([&] { c.check(); });
  EXPECT_NE(what.find("series[1]"), std::string::npos) << what;
  EXPECT_NE(what.find("bad"), std::string::npos) << what;
}

TEST(LineChart, NonAsciiTextIsDrawnAsQuestionMarks) {
  LineChart a, b;
  a.title = "loss \xc3\xa9\xe2\x82\xac";  // "loss é€": two code points
  b.title = "loss ??";
  EXPECT_EQ(draw_line_chart(a).rgb, draw_line_chart(b).rgb);
  a.title = "tab\there";
  b.title = "tab?here";
  EXPECT_EQ(draw_line_chart(a).rgb, draw_line_chart(b).rgb);
}

// ---------------------------------------------------------------------------
// Scatter panels

ScatterPanel three_clusters(unsigned seed, int categories = 3) {
  ScatterPanel p;
  p.title = "panel";
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0, 1);
  for (int c = 0; c < categories; ++c) {
    p.category_names.push_back("cat " + std::to_string(c));
    for (int i = 0; i < 40; ++i) {
      p.x.push_back(10 * std::cos(c * 2.1) + noise(rng));
      p.y.push_back(10 * std::sin(c * 2.1) + noise(rng));
      p.category.push_back(c);
    }
  }
  return p;
}

TEST(Scatter, EveryCategoryColourAppears) {
  const RgbImage im = draw_scatter_panels({three_clusters(1)});
  EXPECT_EQ(im.width, 600);
  EXPECT_EQ(im.height, 600);
  for (int c = 0; c < 3; ++c) EXPECT_GT(count_colour(im, kTab10[c]), 40) << "category " << c;
  EXPECT_EQ(count_colour(im, kTab10[3]), 0);
}

TEST(Scatter, PanelsSideBySideUnderATitle) {
  const RgbImage im = draw_scatter_panels({three_clusters(1), three_clusters(2)}, 300, "t-SNE");
  EXPECT_EQ(im.width, 600);
  EXPECT_GT(im.height, 300);
  // Each half holds all three colours.
  for (int half = 0; half < 2; ++half)
    for (int c = 0; c < 3; ++c) {
      int n = 0;
      for (int y = 0; y < im.height; ++y)
        for (int x = half * 300; x < (half + 1) * 300; ++x) n += pixel(im, x, y) == kTab10[c];
      EXPECT_GT(n, 0) << "panel " << half << " category " << c;
    }
  EXPECT_EQ(draw_scatter_panels({three_clusters(1)}, 300).height, 300);
}

TEST(Scatter, MoreThanTenCategoriesCycleShapes) {
  const RgbImage im = draw_scatter_panels({three_clusters(3, 23)}, 800);
  for (int c = 0; c < 10; ++c) EXPECT_GT(count_colour(im, kTab10[c]), 0) << c;
}

TEST(Scatter, EmptyAndNanPanelsDrawEmptyAxes) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  ScatterPanel empty;
  ScatterPanel nans;
  nans.x = {nan, 1};
  nans.y = {0, nan};
  nans.category = {0, 0};
  nans.category_names = {"a"};
  ScatterPanel one;
  one.x = {2};
  one.y = {2};
  one.category = {1};
  one.category_names = {"a", "b"};
  RgbImage im;
  EXPECT_NO_THROW(im = draw_scatter_panels({empty, nans, one}, 300));
  EXPECT_EQ(im.width, 900);
  EXPECT_GT(count_colour(im, kTab10[1]), 0);  // the single point (and its legend marker)
}

TEST(Scatter, CheckNamesTheField) {
  ScatterPanel p = three_clusters(1);
  p.category[5] = 3;
  std::string what = config_error_of([&] { p.check(); });
  EXPECT_NE(what.find("category[5]"), std::string::npos) << what;
  what = config_error_of([&] { draw_scatter_panels({three_clusters(1), p}); });
  EXPECT_NE(what.find("panels[1]"), std::string::npos) << what;
  EXPECT_NE(what.find("category[5]"), std::string::npos) << what;
  p.category[5] = -1;
  EXPECT_NE(config_error_of([&] { p.check(); }).find("-1"), std::string::npos);
  p = three_clusters(1);
  p.y.pop_back();
  EXPECT_NE(config_error_of([&] { p.check(); }).find("y has"), std::string::npos);
  p = three_clusters(1);
  p.category.pop_back();
  EXPECT_NE(config_error_of([&] { p.check(); }).find("category has"), std::string::npos);
  EXPECT_NE(config_error_of([&] { draw_scatter_panels({}); }).find("panels"), std::string::npos);
  EXPECT_NE(config_error_of([&] { draw_scatter_panels({three_clusters(1)}, 100); }).find("panel_px"),
            std::string::npos);
  EXPECT_NE(config_error_of([&] { draw_scatter_panels(std::vector<ScatterPanel>(5), 4000); }).find("16000"),
            std::string::npos);
}

// ---------------------------------------------------------------------------
// Samples: a loss chart and a two-panel scatter, written to
// $TB_PLOT_SAMPLES_DIR (for looking at) or a temporary folder, and read back.

TEST(PlotSamples, WriteAndReadBack) {
  testing::TempDir tmp;
  const char* env = std::getenv("TB_PLOT_SAMPLES_DIR");
  const std::filesystem::path dir = env && *env ? std::filesystem::path(env) : tmp.path();

  LineChart loss;
  loss.title = "Training loss (stage 1)";
  loss.x_label = "step";
  loss.y_label = "L2 vertex loss";
  loss.log_y = true;
  std::mt19937 rng(11);
  std::normal_distribution<double> noise(0, 1);
  LineSeries train{"train", {}, {}}, val{"validation", {}, {}, true};
  for (int step = 0; step <= 20000; step += 50) {
    train.x.push_back(step);
    train.y.push_back(2.0 * std::exp(-step / 2500.0) + 0.004 + 0.0015 * std::abs(noise(rng)));
    if (step % 1000 == 0) {
      val.x.push_back(step);
      val.y.push_back(2.2 * std::exp(-step / 3000.0) + 0.009);
    }
  }
  loss.series = {train, val};
  const RgbImage chart = draw_line_chart(loss);
  write_png(dir / "loss_log.png", chart);
  EXPECT_EQ(decode_png(read_file(dir / "loss_log.png")).rgb, chart.rgb);

  ScatterPanel a = three_clusters(5, 4), b = three_clusters(6, 12);
  a.title = "style embedding by speaker";
  b.title = "by emotion (12)";
  const RgbImage scatter = draw_scatter_panels({a, b}, 600, "t-SNE of style codes");
  write_png(dir / "scatter_2panels.png", scatter);
  EXPECT_EQ(decode_png(read_file(dir / "scatter_2panels.png")).rgb, scatter.rgb);
}

}  // namespace
}  // namespace tb
