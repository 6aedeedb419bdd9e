#include "tests/render/image_check.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include <vtkImageData.h>
#include <vtkNew.h>
#include <vtkPNGReader.h>
#include <vtkPNGWriter.h>
#include <vtkUnsignedCharArray.h>

#include "core/atomic_file.h"
#include "core/error.h"

namespace tb {

RgbImage read_png(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw IoError(fmt::format("{}: no such file", path.string()));
  const std::string bytes = read_file(path);
  static const char kMagic[8] = {'\x89', 'P', 'N', 'G', '\r', '\n', '\x1a', '\n'};
  if (bytes.size() < 8 || !std::equal(kMagic, kMagic + 8, bytes.begin())) {
    throw format_error(path.string(), "byte 0", "expected the PNG signature");
  }
  vtkNew<vtkPNGReader> reader;
  reader->SetMemoryBuffer(bytes.data());
  reader->SetMemoryBufferLength(static_cast<vtkIdType>(bytes.size()));
  reader->Update();
  vtkImageData* img = reader->GetOutput();
  int dims[3] = {0, 0, 0};
  img->GetDimensions(dims);
  const int comps = img->GetNumberOfScalarComponents();
  if (dims[0] <= 0 || dims[1] <= 0 || img->GetScalarType() != VTK_UNSIGNED_CHAR || comps < 1 || comps > 4) {
    throw format_error(path.string(), "", "expected an 8-bit grey, RGB or RGBA PNG");
  }
  RgbImage out;
  out.width = dims[0];
  out.height = dims[1];
  out.rgb.resize(static_cast<std::size_t>(dims[0]) * dims[1] * 3);
  const auto* src = static_cast<const std::uint8_t*>(img->GetScalarPointer());
  for (int y = 0; y < dims[1]; ++y) {
    const std::uint8_t* row = src + static_cast<std::size_t>(dims[1] - 1 - y) * dims[0] * comps;
    for (int x = 0; x < dims[0]; ++x) {
      for (int c = 0; c < 3; ++c) {
        const int sc = comps >= 3 ? c : 0;
        out.rgb[(static_cast<std::size_t>(y) * dims[0] + x) * 3 + c] = row[x * comps + sc];
      }
    }
  }
  return out;
}


RgbImage crop(const RgbImage& image, int x0, int y0, int w, int h) {
  const int xa = std::clamp(x0, 0, image.width), ya = std::clamp(y0, 0, image.height);
  const int xb = std::clamp(x0 + w, xa, image.width), yb = std::clamp(y0 + h, ya, image.height);
  RgbImage out;
  out.width = xb - xa;
  out.height = yb - ya;
  out.rgb.reserve(static_cast<std::size_t>(out.width) * out.height * 3);
  for (int y = ya; y < yb; ++y) {
    const auto* row = image.rgb.data() + (static_cast<std::size_t>(y) * image.width + xa) * 3;
    out.rgb.insert(out.rgb.end(), row, row + static_cast<std::size_t>(out.width) * 3);
  }
  return out;
}

namespace {
std::array<int, 3> to_u8(const Rgb& c) {
  return {static_cast<int>(std::lround(std::clamp(c[0], 0.0, 1.0) * 255)),
          static_cast<int>(std::lround(std::clamp(c[1], 0.0, 1.0) * 255)),
          static_cast<int>(std::lround(std::clamp(c[2], 0.0, 1.0) * 255))};
}
int max_channel_diff(const std::uint8_t* p, const std::array<int, 3>& c) {
  return std::max({std::abs(p[0] - c[0]), std::abs(p[1] - c[1]), std::abs(p[2] - c[2])});
}
}  // namespace

double non_background_share(const RgbImage& image, const Rgb& background, int tolerance) {
  const std::size_t n = image.rgb.size() / 3;
  if (n == 0) return 0;
  const auto bg = to_u8(background);
  std::size_t count = 0;
  for (std::size_t i = 0; i < n; ++i) count += max_channel_diff(&image.rgb[3 * i], bg) > tolerance ? 1 : 0;
  return static_cast<double>(count) / static_cast<double>(n);
}

double share_near(const RgbImage& image, const Rgb& colour, int tolerance) {
  const std::size_t n = image.rgb.size() / 3;
  if (n == 0) return 0;
  const auto c = to_u8(colour);
  std::size_t count = 0;
  for (std::size_t i = 0; i < n; ++i) count += max_channel_diff(&image.rgb[3 * i], c) <= tolerance ? 1 : 0;
  return static_cast<double>(count) / static_cast<double>(n);
}

ImageDifference compare_images(const RgbImage& a, const RgbImage& b, int tolerance) {
  TB_CHECK(a.width == b.width && a.height == b.height, ShapeError, "compare_images: {} x {} against {} x {}",
           a.width, a.height, b.width, b.height);
  ImageDifference d;
  const std::size_t n = a.rgb.size() / 3;
  if (n == 0) return d;
  double sum = 0;
  std::size_t differing = 0;
  for (std::size_t i = 0; i < n; ++i) {
    int worst = 0;
    for (int c = 0; c < 3; ++c) {
      const int diff = std::abs(a.rgb[3 * i + c] - b.rgb[3 * i + c]);
      sum += diff;
      worst = std::max(worst, diff);
    }
    differing += worst > tolerance ? 1 : 0;
  }
  d.mean_abs = sum / (3.0 * static_cast<double>(n));
  d.differing_share = static_cast<double>(differing) / static_cast<double>(n);
  return d;
}

}  // namespace tb
