#pragma once
// Checks on rendered pictures, for the render tests and the CI render check
// (test support: tb_render_test_support, never in talkbench or its plugins):
// read a PNG, the share of non-background pixels, the share of pixels near a
// colour, and a tolerant comparison against a golden image.
//
//   non_background_share: pixels whose largest channel difference from the
//     background exceeds `tolerance` (0..255), over all pixels;
//   share_near: pixels within `tolerance` of `colour` in every channel;
//   compare_images: mean over pixels and channels of |a - b| (0..255), and the
//     share of pixels where any channel differs by more than `tolerance`.
// Example (a unit test): a 2 x 1 image {white, black} has non_background_share 0.5
// against a white background.

#include <cstdint>
#include <filesystem>
#include <vector>

#include "reports/render/colormap.h"

#include "reports/plot.h"

namespace tb {

// RgbImage and write_png (atomic, our own encoder) are reports/plot.h's.

// Throws FormatError naming the file when it is not a readable 8-bit PNG
// (grey, RGB or RGBA; alpha is dropped), IoError when it is missing.
RgbImage read_png(const std::filesystem::path& path);

// The sub-image [x0, x0 + w) x [y0, y0 + h) (top-left origin), clipped.
RgbImage crop(const RgbImage& image, int x0, int y0, int w, int h);

double non_background_share(const RgbImage& image, const Rgb& background = {1, 1, 1}, int tolerance = 8);
double share_near(const RgbImage& image, const Rgb& colour, int tolerance);

struct ImageDifference {
  double mean_abs = 0;         // 0..255
  double differing_share = 0;  // 0..1
};
// Throws ShapeError when the sizes differ.
ImageDifference compare_images(const RgbImage& a, const RgbImage& b, int tolerance = 24);

}  // namespace tb
