#include "reports/render/colormap.h"

#include <cmath>

#include <gtest/gtest.h>

#include "core/error.h"
#include "tests/render/image_check.h"

namespace tb {
namespace {

void expect_rgb(const Rgb& c, int r, int g, int b) {
  EXPECT_NEAR(c[0] * 255, r, 0.51);
  EXPECT_NEAR(c[1] * 255, g, 0.51);
  EXPECT_NEAR(c[2] * 255, b, 0.51);
}

TEST(ColorMap, ViridisEndpointsAreTheTabulatedOnes) {
  expect_rgb(sample_colormap(ColorMap::kViridis, 0.0), 0x44, 0x01, 0x54);
  expect_rgb(sample_colormap(ColorMap::kViridis, 1.0), 0xfd, 0xe7, 0x25);
  expect_rgb(sample_colormap(ColorMap::kViridis, 5.0 / 9.0), 0x1f, 0x9e, 0x89);
  // Clamped outside [0, 1]; NaN maps to the low end.
  expect_rgb(sample_colormap(ColorMap::kViridis, -3.0), 0x44, 0x01, 0x54);
  expect_rgb(sample_colormap(ColorMap::kViridis, 7.0), 0xfd, 0xe7, 0x25);
  expect_rgb(sample_colormap(ColorMap::kViridis, std::nan("")), 0x44, 0x01, 0x54);
}

TEST(ColorMap, ViridisLightnessRisesMonotonically) {
  double prev = -1;
  for (int i = 0; i <= 255; ++i) {
    const double l = cie_lightness(sample_colormap(ColorMap::kViridis, i / 255.0));
    EXPECT_GT(l, prev) << "at t = " << i / 255.0;
    prev = l;
  }
  EXPECT_NEAR(cie_lightness(sample_colormap(ColorMap::kViridis, 0)), 16.0, 1.5);
  EXPECT_NEAR(cie_lightness(sample_colormap(ColorMap::kViridis, 1)), 91.0, 1.5);
}

TEST(ColorMap, LightnessOfBlackAndWhite) {
  EXPECT_NEAR(cie_lightness({0, 0, 0}), 0.0, 1e-9);
  EXPECT_NEAR(cie_lightness({1, 1, 1}), 100.0, 1e-3);
  EXPECT_NEAR(cie_lightness({0.5, 0.5, 0.5}), 53.39, 0.05);
}

TEST(ColorMap, CoolWarmIsMorelandsDivergingMap) {
  expect_rgb(sample_colormap(ColorMap::kCoolWarm, 0.0), 0x3b, 0x4c, 0xc0);
  expect_rgb(sample_colormap(ColorMap::kCoolWarm, 1.0), 0xb4, 0x04, 0x26);
  const Rgb mid = sample_colormap(ColorMap::kCoolWarm, 0.5);
  for (double c : mid) EXPECT_NEAR(c * 255, 221, 1.5);  // neutral light grey
  // Blue below the middle, red above.
  const Rgb q1 = sample_colormap(ColorMap::kCoolWarm, 0.25), q3 = sample_colormap(ColorMap::kCoolWarm, 0.75);
  EXPECT_GT(q1[2], q1[0]);
  EXPECT_GT(q3[0], q3[2]);
  // Lightness rises to the middle and falls after it.
  double prev = -1;
  for (int i = 0; i <= 128; ++i) {
    const double l = cie_lightness(sample_colormap(ColorMap::kCoolWarm, i / 256.0));
    EXPECT_GE(l, prev - 1e-9);
    prev = l;
  }
  for (int i = 129; i <= 256; ++i) {
    const double l = cie_lightness(sample_colormap(ColorMap::kCoolWarm, i / 256.0));
    EXPECT_LE(l, prev + 1e-9);
    prev = l;
  }
}

TEST(ColorMap, TableHasNEntriesAndRejectsFewerThanTwo) {
  const auto t = colormap_table_u8(ColorMap::kViridis, 3);
  ASSERT_EQ(t.size(), 9u);
  EXPECT_EQ(t[0], 0x44);
  EXPECT_EQ(t[6], 0xfd);
  EXPECT_THROW(colormap_table_u8(ColorMap::kViridis, 1), Error);
}

TEST(ImageCheck, SharesAndDifferences) {
  RgbImage a;
  a.width = 2;
  a.height = 1;
  a.rgb = {255, 255, 255, 0, 0, 0};
  EXPECT_DOUBLE_EQ(non_background_share(a), 0.5);
  EXPECT_DOUBLE_EQ(share_near(a, {0, 0, 0}, 0), 0.5);
  RgbImage b = a;
  b.rgb[3] = 30;  // one channel of the black pixel off by 30
  const ImageDifference d = compare_images(a, b, 24);
  EXPECT_DOUBLE_EQ(d.mean_abs, 30.0 / 6.0);
  EXPECT_DOUBLE_EQ(d.differing_share, 0.5);
  EXPECT_DOUBLE_EQ(compare_images(a, b, 30).differing_share, 0.0);
  RgbImage c = crop(a, 1, 0, 5, 5);
  EXPECT_EQ(c.width, 1);
  EXPECT_EQ(c.height, 1);
  EXPECT_EQ(c.rgb[0], 0);
  RgbImage small;
  small.width = small.height = 1;
  small.rgb = {0, 0, 0};
  EXPECT_THROW(compare_images(a, small), ShapeError);
}

}  // namespace
}  // namespace tb
