#include "reports/plot.h"

#include <zlib.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "core/atomic_file.h"
#include "core/error.h"

namespace tb {

// ---------------------------------------------------------------------------
// PNG
// ---------------------------------------------------------------------------

namespace {

void put_u32(std::string& out, std::uint32_t v) {
  out.push_back(static_cast<char>((v >> 24) & 0xff));
  out.push_back(static_cast<char>((v >> 16) & 0xff));
  out.push_back(static_cast<char>((v >> 8) & 0xff));
  out.push_back(static_cast<char>(v & 0xff));
}

void put_chunk(std::string& out, const char type[4], const std::string& data) {
  put_u32(out, static_cast<std::uint32_t>(data.size()));
  const std::size_t type_at = out.size();
  out.append(type, 4);
  out += data;
  uLong crc = crc32(0L, Z_NULL, 0);
  crc = crc32(crc, reinterpret_cast<const Bytef*>(out.data() + type_at), static_cast<uInt>(4 + data.size()));
  put_u32(out, static_cast<std::uint32_t>(crc));
}

}  // namespace

std::string encode_png(const RgbImage& image) {
  TB_CHECK(image.width > 0 && image.height > 0, ShapeError, "PNG image: size must be positive, got {} x {}",
           image.width, image.height);
  const std::size_t w = static_cast<std::size_t>(image.width);
  const std::size_t h = static_cast<std::size_t>(image.height);
  TB_CHECK(image.rgb.size() == 3 * w * h, ShapeError, "PNG image: rgb must hold 3 x {} x {} = {} bytes, got {}", w,
           h, 3 * w * h, image.rgb.size());

  std::string raw;
  raw.reserve(h * (1 + 3 * w));
  for (std::size_t y = 0; y < h; ++y) {
    raw.push_back('\0');  // filter type None
    raw.append(reinterpret_cast<const char*>(image.rgb.data() + 3 * w * y), 3 * w);
  }
  uLongf packed_size = compressBound(static_cast<uLong>(raw.size()));
  std::string packed(packed_size, '\0');
  const int rc = compress2(reinterpret_cast<Bytef*>(packed.data()), &packed_size,
                           reinterpret_cast<const Bytef*>(raw.data()), static_cast<uLong>(raw.size()),
                           Z_DEFAULT_COMPRESSION);
  TB_CHECK(rc == Z_OK, InternalError, "PNG image: zlib compress2 failed with code {}", rc);
  packed.resize(packed_size);

  std::string ihdr;
  put_u32(ihdr, static_cast<std::uint32_t>(w));
  put_u32(ihdr, static_cast<std::uint32_t>(h));
  ihdr += std::string("\x08\x02\x00\x00\x00", 5);  // depth 8, RGB, deflate, filter 0, no interlace

  std::string out("\x89PNG\r\n\x1a\n", 8);
  put_chunk(out, "IHDR", ihdr);
  put_chunk(out, "IDAT", packed);
  put_chunk(out, "IEND", std::string());
  return out;
}

void write_png(const std::filesystem::path& path, const RgbImage& image) {
  write_file_atomic(path, encode_png(image));
}

// ---------------------------------------------------------------------------
// Drawing
// ---------------------------------------------------------------------------

namespace {

struct Rgb {
  std::uint8_t r, g, b;
};

constexpr Rgb kBackground{255, 255, 255};
constexpr Rgb kFrame{0, 0, 0};
constexpr Rgb kText{34, 34, 34};
constexpr Rgb kGrid{230, 230, 230};
constexpr Rgb kLegendBorder{170, 170, 170};
// matplotlib's tab10 (the same values as reports/render/colormap.cpp, which
// lives in the VTK plugin library and so cannot be linked from here).
constexpr std::array<Rgb, 10> kTab10{{{31, 119, 180},
                                      {255, 127, 14},
                                      {44, 160, 44},
                                      {214, 39, 40},
                                      {148, 103, 189},
                                      {140, 86, 75},
                                      {227, 119, 194},
                                      {127, 127, 127},
                                      {188, 189, 34},
                                      {23, 190, 207}}};

Rgb tab10(std::size_t i) { return kTab10[i % kTab10.size()]; }

}  // namespace

std::array<std::uint8_t, 3> tab10_colour(std::size_t i) {
  const Rgb c = tab10(i);
  return {c.r, c.g, c.b};
}

namespace {

// A rectangle of pixels [x0, x1) x [y0, y1).
struct Rect {
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  int width() const { return x1 - x0; }
  int height() const { return y1 - y0; }
};

class Canvas {
 public:
  Canvas(int width, int height) {
    image_.width = width;
    image_.height = height;
    image_.rgb.assign(3 * static_cast<std::size_t>(width) * height, 255);
  }
  int width() const { return image_.width; }
  int height() const { return image_.height; }
  RgbImage take() { return std::move(image_); }

  // Paints `c` over pixel (x, y) with opacity alpha in [0, 1]; off-canvas is ignored.
  void blend(int x, int y, Rgb c, double alpha) {
    if (x < 0 || y < 0 || x >= image_.width || y >= image_.height || !(alpha > 0)) return;
    std::uint8_t* p = &image_.rgb[3 * (static_cast<std::size_t>(y) * image_.width + x)];
    if (alpha >= 1) {
      p[0] = c.r, p[1] = c.g, p[2] = c.b;
      return;
    }
    auto mix = [alpha](std::uint8_t under, std::uint8_t over) {
      return static_cast<std::uint8_t>(std::lround(under + alpha * (over - under)));
    };
    p[0] = mix(p[0], c.r), p[1] = mix(p[1], c.g), p[2] = mix(p[2], c.b);
  }
  void set(int x, int y, Rgb c) { blend(x, y, c, 1.0); }
  void fill(Rect r, Rgb c, double alpha = 1.0) {
    for (int y = std::max(r.y0, 0); y < std::min(r.y1, image_.height); ++y)
      for (int x = std::max(r.x0, 0); x < std::min(r.x1, image_.width); ++x) blend(x, y, c, alpha);
  }
  // Copies `im` with its top left at (x0, y0), clipped to the canvas.
  void paste(const RgbImage& im, int x0, int y0) {
    for (int y = 0; y < im.height; ++y)
      for (int x = 0; x < im.width; ++x) {
        const std::uint8_t* p = &im.rgb[3 * (static_cast<std::size_t>(y) * im.width + x)];
        set(x0 + x, y0 + y, Rgb{p[0], p[1], p[2]});
      }
  }
  // A 1 px rectangle outline just inside r.
  void outline(Rect r, Rgb c) {
    fill({r.x0, r.y0, r.x1, r.y0 + 1}, c);
    fill({r.x0, r.y1 - 1, r.x1, r.y1}, c);
    fill({r.x0, r.y0, r.x0 + 1, r.y1}, c);
    fill({r.x1 - 1, r.y0, r.x1, r.y1}, c);
  }

 private:
  RgbImage image_;
};

// --- the font ---------------------------------------------------------------
// 5 x 9 cells: rows 0..6 hold capitals and digits (baseline under row 6),
// rows 7..8 the descenders. Missing rows are blank. '#' is ink.
constexpr int kGlyphW = 5;
constexpr int kGlyphH = 9;
constexpr int kAdvance = 6;  // glyph width plus one column of spacing
constexpr int kCapH = 7;

struct Glyph {
  const char* rows[kGlyphH];
};

// clang-format off
constexpr Glyph kFont[95] = {
  /*   */ {{".....", ".....", ".....", ".....", ".....", ".....", "....."}},
  /* ! */ {{"..#..", "..#..", "..#..", "..#..", "..#..", ".....", "..#.."}},
  /* " */ {{".#.#.", ".#.#.", ".#.#.", ".....", ".....", ".....", "....."}},
  /* # */ {{".#.#.", ".#.#.", "#####", ".#.#.", "#####", ".#.#.", ".#.#."}},
  /* $ */ {{"..#..", ".####", "#.#..", ".###.", "..#.#", "####.", "..#.."}},
  /* % */ {{"##...", "##..#", "...#.", "..#..", ".#...", "#..##", "...##"}},
  /* & */ {{".##..", "#..#.", "#.#..", ".#...", "#.#.#", "#..#.", ".##.#"}},
  /* ' */ {{"..#..", "..#..", ".#...", ".....", ".....", ".....", "....."}},
  /* ( */ {{"...#.", "..#..", ".#...", ".#...", ".#...", "..#..", "...#."}},
  /* ) */ {{".#...", "..#..", "...#.", "...#.", "...#.", "..#..", ".#..."}},
  /* * */ {{".....", "..#..", "#.#.#", ".###.", "#.#.#", "..#..", "....."}},
  /* + */ {{".....", "..#..", "..#..", "#####", "..#..", "..#..", "....."}},
  /* , */ {{".....", ".....", ".....", ".....", ".....", "..#..", "..#..", ".#..."}},
  /* - */ {{".....", ".....", ".....", "#####", ".....", ".....", "....."}},
  /* . */ {{".....", ".....", ".....", ".....", ".....", ".##..", ".##.."}},
  /* / */ {{".....", "....#", "...#.", "..#..", ".#...", "#....", "....."}},
  /* 0 */ {{".###.", "#...#", "#..##", "#.#.#", "##..#", "#...#", ".###."}},
  /* 1 */ {{"..#..", ".##..", "..#..", "..#..", "..#..", "..#..", ".###."}},
  /* 2 */ {{".###.", "#...#", "....#", "...#.", "..#..", ".#...", "#####"}},
  /* 3 */ {{"#####", "...#.", "..#..", "...#.", "....#", "#...#", ".###."}},
  /* 4 */ {{"...#.", "..##.", ".#.#.", "#..#.", "#####", "...#.", "...#."}},
  /* 5 */ {{"#####", "#....", "####.", "....#", "....#", "#...#", ".###."}},
  /* 6 */ {{"..##.", ".#...", "#....", "####.", "#...#", "#...#", ".###."}},
  /* 7 */ {{"#####", "....#", "...#.", "..#..", ".#...", ".#...", ".#..."}},
  /* 8 */ {{".###.", "#...#", "#...#", ".###.", "#...#", "#...#", ".###."}},
  /* 9 */ {{".###.", "#...#", "#...#", ".####", "....#", "...#.", ".##.."}},
  /* : */ {{".....", ".##..", ".##..", ".....", ".##..", ".##..", "....."}},
  /* ; */ {{".....", ".##..", ".##..", ".....", ".##..", ".##..", "..#..", ".#..."}},
  /* < */ {{"...#.", "..#..", ".#...", "#....", ".#...", "..#..", "...#."}},
  /* = */ {{".....", ".....", "#####", ".....", "#####", ".....", "....."}},
  /* > */ {{".#...", "..#..", "...#.", "....#", "...#.", "..#..", ".#..."}},
  /* ? */ {{".###.", "#...#", "....#", "...#.", "..#..", ".....", "..#.."}},
  /* @ */ {{".###.", "#...#", "....#", ".##.#", "#.#.#", "#.#.#", ".###."}},
  /* A */ {{".###.", "#...#", "#...#", "#####", "#...#", "#...#", "#...#"}},
  /* B */ {{"####.", "#...#", "#...#", "####.", "#...#", "#...#", "####."}},
  /* C */ {{".###.", "#...#", "#....", "#....", "#....", "#...#", ".###."}},
  /* D */ {{"###..", "#..#.", "#...#", "#...#", "#...#", "#..#.", "###.."}},
  /* E */ {{"#####", "#....", "#....", "####.", "#....", "#....", "#####"}},
  /* F */ {{"#####", "#....", "#....", "####.", "#....", "#....", "#...."}},
  /* G */ {{".###.", "#...#", "#....", "#.###", "#...#", "#...#", ".####"}},
  /* H */ {{"#...#", "#...#", "#...#", "#####", "#...#", "#...#", "#...#"}},
  /* I */ {{".###.", "..#..", "..#..", "..#..", "..#..", "..#..", ".###."}},
  /* J */ {{"..###", "...#.", "...#.", "...#.", "...#.", "#..#.", ".##.."}},
  /* K */ {{"#...#", "#..#.", "#.#..", "##...", "#.#..", "#..#.", "#...#"}},
  /* L */ {{"#....", "#....", "#....", "#....", "#....", "#....", "#####"}},
  /* M */ {{"#...#", "##.##", "#.#.#", "#.#.#", "#...#", "#...#", "#...#"}},
  /* N */ {{"#...#", "#...#", "##..#", "#.#.#", "#..##", "#...#", "#...#"}},
  /* O */ {{".###.", "#...#", "#...#", "#...#", "#...#", "#...#", ".###."}},
  /* P */ {{"####.", "#...#", "#...#", "####.", "#....", "#....", "#...."}},
  /* Q */ {{".###.", "#...#", "#...#", "#...#", "#.#.#", "#..#.", ".##.#"}},
  /* R */ {{"####.", "#...#", "#...#", "####.", "#.#..", "#..#.", "#...#"}},
  /* S */ {{".####", "#....", "#....", ".###.", "....#", "....#", "####."}},
  /* T */ {{"#####", "..#..", "..#..", "..#..", "..#..", "..#..", "..#.."}},
  /* U */ {{"#...#", "#...#", "#...#", "#...#", "#...#", "#...#", ".###."}},
  /* V */ {{"#...#", "#...#", "#...#", "#...#", "#...#", ".#.#.", "..#.."}},
  /* W */ {{"#...#", "#...#", "#...#", "#.#.#", "#.#.#", "#.#.#", ".#.#."}},
  /* X */ {{"#...#", "#...#", ".#.#.", "..#..", ".#.#.", "#...#", "#...#"}},
  /* Y */ {{"#...#", "#...#", ".#.#.", "..#..", "..#..", "..#..", "..#.."}},
  /* Z */ {{"#####", "....#", "...#.", "..#..", ".#...", "#....", "#####"}},
  /* [ */ {{".###.", ".#...", ".#...", ".#...", ".#...", ".#...", ".###."}},
  /* \ */ {{".....", "#....", ".#...", "..#..", "...#.", "....#", "....."}},
  /* ] */ {{".###.", "...#.", "...#.", "...#.", "...#.", "...#.", ".###."}},
  /* ^ */ {{"..#..", ".#.#.", "#...#", ".....", ".....", ".....", "....."}},
  /* _ */ {{".....", ".....", ".....", ".....", ".....", ".....", ".....", "#####"}},
  /* ` */ {{".#...", "..#..", "...#.", ".....", ".....", ".....", "....."}},
  /* a */ {{".....", ".....", ".###.", "....#", ".####", "#...#", ".####"}},
  /* b */ {{"#....", "#....", "####.", "#...#", "#...#", "#...#", "####."}},
  /* c */ {{".....", ".....", ".####", "#....", "#....", "#....", ".####"}},
  /* d */ {{"....#", "....#", ".####", "#...#", "#...#", "#...#", ".####"}},
  /* e */ {{".....", ".....", ".###.", "#...#", "#####", "#....", ".###."}},
  /* f */ {{"..##.", ".#..#", ".#...", "###..", ".#...", ".#...", ".#..."}},
  /* g */ {{".....", ".....", ".####", "#...#", "#...#", "#...#", ".####", "....#", ".###."}},
  /* h */ {{"#....", "#....", "####.", "#...#", "#...#", "#...#", "#...#"}},
  /* i */ {{"..#..", ".....", ".##..", "..#..", "..#..", "..#..", ".###."}},
  /* j */ {{"...#.", ".....", "..##.", "...#.", "...#.", "...#.", "...#.", "#..#.", ".##.."}},
  /* k */ {{"#....", "#....", "#..#.", "#.#..", "##...", "#.#..", "#..#."}},
  /* l */ {{".##..", "..#..", "..#..", "..#..", "..#..", "..#..", ".###."}},
  /* m */ {{".....", ".....", "##.#.", "#.#.#", "#.#.#", "#.#.#", "#.#.#"}},
  /* n */ {{".....", ".....", "####.", "#...#", "#...#", "#...#", "#...#"}},
  /* o */ {{".....", ".....", ".###.", "#...#", "#...#", "#...#", ".###."}},
  /* p */ {{".....", ".....", "####.", "#...#", "#...#", "#...#", "####.", "#....", "#...."}},
  /* q */ {{".....", ".....", ".####", "#...#", "#...#", "#...#", ".####", "....#", "....#"}},
  /* r */ {{".....", ".....", "#.##.", "##..#", "#....", "#....", "#...."}},
  /* s */ {{".....", ".....", ".####", "#....", ".###.", "....#", "####."}},
  /* t */ {{".#...", ".#...", "###..", ".#...", ".#...", ".#..#", "..##."}},
  /* u */ {{".....", ".....", "#...#", "#...#", "#...#", "#..##", ".##.#"}},
  /* v */ {{".....", ".....", "#...#", "#...#", "#...#", ".#.#.", "..#.."}},
  /* w */ {{".....", ".....", "#...#", "#...#", "#.#.#", "#.#.#", ".#.#."}},
  /* x */ {{".....", ".....", "#...#", ".#.#.", "..#..", ".#.#.", "#...#"}},
  /* y */ {{".....", ".....", "#...#", "#...#", "#...#", "#...#", ".####", "....#", ".###."}},
  /* z */ {{".....", ".....", "#####", "...#.", "..#..", ".#...", "#####"}},
  /* { */ {{"...#.", "..#..", "..#..", ".#...", "..#..", "..#..", "...#."}},
  /* | */ {{"..#..", "..#..", "..#..", "..#..", "..#..", "..#..", "..#.."}},
  /* } */ {{".#...", "..#..", "..#..", "...#.", "..#..", "..#..", ".#..."}},
  /* ~ */ {{".....", ".....", ".#...", "#.#.#", "...#.", ".....", "....."}},
};
// clang-format on

// The characters of UTF-8 text as font indices: printable ASCII as itself,
// anything else (controls, each multi-byte code point, stray bytes) as '?'.
std::vector<int> glyph_indices(const std::string& text) {
  std::vector<int> out;
  out.reserve(text.size());
  bool in_sequence = false;
  for (const char ch : text) {
    const auto b = static_cast<unsigned char>(ch);
    if (b >= 0x80 && b < 0xC0 && in_sequence) continue;  // continuation byte
    in_sequence = b >= 0xC0;
    out.push_back(b >= 32 && b <= 126 ? b - 32 : '?' - 32);
  }
  return out;
}

int text_width(const std::string& text, int scale) {
  const int n = static_cast<int>(glyph_indices(text).size());
  return n == 0 ? 0 : (n * kAdvance - 1) * scale;
}
int text_height(int scale) { return kGlyphH * scale; }

// Draws `text` with the top left of its first cell at (x, y); `vertical`
// draws it rotated 90 degrees counter-clockwise, reading upwards from (x, y)
// as its bottom left.
void draw_text(Canvas& canvas, int x, int y, const std::string& text, int scale, Rgb colour,
               bool vertical = false) {
  int pen = 0;
  for (const int g : glyph_indices(text)) {
    const Glyph& glyph = kFont[g];
    for (int gy = 0; gy < kGlyphH; ++gy) {
      const char* row = glyph.rows[gy];
      if (row == nullptr) continue;
      for (int gx = 0; gx < kGlyphW; ++gx) {
        if (row[gx] != '#') continue;
        for (int sy = 0; sy < scale; ++sy)
          for (int sx = 0; sx < scale; ++sx) {
            const int u = pen + gx * scale + sx;  // along the text
            const int v = gy * scale + sy;        // down the glyph
            if (vertical)
              canvas.set(x + v, y - 1 - u, colour);
            else
              canvas.set(x + u, y + v, colour);
          }
      }
    }
    pen += kAdvance * scale;
  }
}

// Centred horizontally on cx, top at y, moved sideways to stay on the canvas
// where it fits (a text wider than the canvas starts at its left edge).
void draw_text_centred(Canvas& canvas, int cx, int y, const std::string& text, int scale, Rgb colour) {
  const int w = text_width(text, scale);
  draw_text(canvas, std::clamp(cx - w / 2, 0, std::max(0, canvas.width() - w)), y, text, scale, colour);
}

// --- coverage masks -----------------------------------------------------------
// A float coverage in [0, 1] per pixel of a rectangle: lines and markers are
// drawn into one (max of coverages, so joins do not darken), then composited.
class Mask {
 public:
  explicit Mask(Rect r) : rect_(r), cov_(static_cast<std::size_t>(std::max(r.width(), 0)) * std::max(r.height(), 0)) {}
  const Rect& rect() const { return rect_; }
  float& at(int x, int y) { return cov_[static_cast<std::size_t>(y - rect_.y0) * rect_.width() + (x - rect_.x0)]; }
  float at(int x, int y) const {
    return cov_[static_cast<std::size_t>(y - rect_.y0) * rect_.width() + (x - rect_.x0)];
  }
  void raise(int x, int y, double c) {
    if (x < rect_.x0 || y < rect_.y0 || x >= rect_.x1 || y >= rect_.y1) return;
    float& v = at(x, y);
    v = std::max(v, static_cast<float>(c));
  }
  void clear() { std::fill(cov_.begin(), cov_.end(), 0.0f); }
  // Pixel bounds of [lo, hi] clipped to the mask, as [first, last).
  void clip_x(double lo, double hi, int& first, int& last) const { clip(lo, hi, rect_.x0, rect_.x1, first, last); }
  void clip_y(double lo, double hi, int& first, int& last) const { clip(lo, hi, rect_.y0, rect_.y1, first, last); }
  void composite(Canvas& canvas, Rgb colour) const {
    for (int y = rect_.y0; y < rect_.y1; ++y)
      for (int x = rect_.x0; x < rect_.x1; ++x) canvas.blend(x, y, colour, at(x, y));
  }
  // Sum of coverage inside r (the "ink" a legend there would hide).
  double sum(Rect r) const {
    double s = 0;
    for (int y = std::max(r.y0, rect_.y0); y < std::min(r.y1, rect_.y1); ++y)
      for (int x = std::max(r.x0, rect_.x0); x < std::min(r.x1, rect_.x1); ++x) s += at(x, y);
    return s;
  }
  void max_with(const Mask& other) {
    for (std::size_t i = 0; i < cov_.size(); ++i) cov_[i] = std::max(cov_[i], other.cov_[i]);
  }

 private:
  static void clip(double lo, double hi, int bound_lo, int bound_hi, int& first, int& last) {
    first = static_cast<int>(std::max<double>(bound_lo, std::floor(lo)));
    last = static_cast<int>(std::min<double>(bound_hi, std::ceil(hi) + 1));
  }
  Rect rect_;
  std::vector<float> cov_;
};

struct Point {
  double x, y;  // pixel coordinates (pixel centres at +0.5)
};

struct DashStyle {
  bool dashed = false;
  double on = 0, off = 0;
};

// A polyline of width `width` px into `mask`: coverage = clamp(width/2 + 0.5 - d, 0, 1)
// with d the distance of a pixel centre to the nearest segment (round joins and caps).
void stroke_polyline(Mask& mask, const std::vector<Point>& pts, double width, const DashStyle& dash) {
  if (pts.empty()) return;
  const double hw = width / 2;
  const double reach = hw + 1;
  double arc = 0;  // arc length at the start of the segment
  const std::size_t n_segments = pts.size() == 1 ? 1 : pts.size() - 1;
  for (std::size_t i = 0; i < n_segments; ++i) {
    const Point a = pts[i];
    const Point b = pts.size() == 1 ? pts[0] : pts[i + 1];
    const double dx = b.x - a.x, dy = b.y - a.y;
    const double len2 = dx * dx + dy * dy;
    const double len = std::sqrt(len2);
    int xf, xl, yf, yl;
    mask.clip_x(std::min(a.x, b.x) - reach, std::max(a.x, b.x) + reach, xf, xl);
    mask.clip_y(std::min(a.y, b.y) - reach, std::max(a.y, b.y) + reach, yf, yl);
    for (int y = yf; y < yl; ++y) {
      for (int x = xf; x < xl; ++x) {
        const double px = x + 0.5 - a.x, py = y + 0.5 - a.y;
        const double t = len2 > 0 ? std::clamp((px * dx + py * dy) / len2, 0.0, 1.0) : 0.0;
        const double ex = px - t * dx, ey = py - t * dy;
        const double cov = std::clamp(hw + 0.5 - std::sqrt(ex * ex + ey * ey), 0.0, 1.0);
        if (cov <= 0) continue;
        if (dash.dashed && std::fmod(arc + t * len, dash.on + dash.off) >= dash.on) continue;
        mask.raise(x, y, cov);
      }
    }
    arc += len;
  }
}

enum class Marker { kCircle, kSquare, kTriangle, kCross };

bool inside_marker(Marker m, double dx, double dy, double r) {
  switch (m) {
    case Marker::kCircle:
      return dx * dx + dy * dy <= r * r;
    case Marker::kSquare:
      return std::abs(dx) <= 0.85 * r && std::abs(dy) <= 0.85 * r;
    case Marker::kTriangle:  // pointing up, apex at -r, base at +0.8 r
      return dy >= -r && dy <= 0.8 * r && std::abs(dx) <= (dy + r) / 1.8 * 1.1;
    case Marker::kCross: {
      if (std::abs(dx) > r || std::abs(dy) > r) return false;
      const double half = std::max(1.0, 0.3 * r);
      return std::abs(dx - dy) / std::sqrt(2.0) <= half || std::abs(dx + dy) / std::sqrt(2.0) <= half;
    }
  }
  return false;
}

// A marker centred at c into `mask`, coverage from 4 x 4 samples per pixel.
void stamp_marker(Mask& mask, Point c, Marker m, double r) {
  int xf, xl, yf, yl;
  mask.clip_x(c.x - r - 1, c.x + r + 1, xf, xl);
  mask.clip_y(c.y - r - 1, c.y + r + 1, yf, yl);
  for (int y = yf; y < yl; ++y)
    for (int x = xf; x < xl; ++x) {
      int hits = 0;
      for (int sy = 0; sy < 4; ++sy)
        for (int sx = 0; sx < 4; ++sx)
          hits += inside_marker(m, x + (sx + 0.5) / 4 - c.x, y + (sy + 0.5) / 4 - c.y, r);
      if (hits) mask.raise(x, y, hits / 16.0);
    }
}

// --- axes -------------------------------------------------------------------

struct Tick {
  double pos = 0;     // in axis space (log10 of the value on a log axis)
  std::string label;  // "" for an unlabelled (minor) tick
};

struct Axis {
  double lo = 0, hi = 1;  // axis space
  bool log = false;
  std::vector<Tick> ticks;
  // Position in [0, 1] along the axis of a data value.
  double unit(double v) const { return ((log ? std::log10(v) : v) - lo) / (hi - lo); }
};

constexpr double kHuge = 1e300;  // data are clamped here so that ranges stay finite

bool usable(double v, bool log) { return std::isfinite(v) && (!log || v > 0); }
double clamp_huge(double v) { return std::clamp(v, -kHuge, kHuge); }

// A finite [lo, hi] with hi > lo: constant data widened (see plot.h).
void widen_constant(double& lo, double& hi, bool log) {
  if (hi - lo > 1e-9 * std::max(std::abs(lo), std::abs(hi))) return;
  const double v = (lo + hi) / 2;
  if (log) {
    lo = v - std::log10(2.0), hi = v + std::log10(2.0);
  } else if (v == 0) {
    lo = -1, hi = 1;
  } else {
    lo = v - 0.1 * std::abs(v), hi = v + 0.1 * std::abs(v);
  }
}

// 1, 2 or 5 x 10^k, the smallest such >= range / target.
double nice_step(double range, int target) {
  const double raw = range / std::max(target, 1);
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  const double f = raw / mag;
  return (f <= 1 ? 1 : f <= 2 ? 2 : f <= 5 ? 5 : 10) * mag;
}

std::string tidy_exponent(std::string s) {
  const auto e = s.find('e');
  if (e == std::string::npos) return s;
  std::string mant = s.substr(0, e), exp = s.substr(e + 1);
  const bool neg = !exp.empty() && exp[0] == '-';
  if (!exp.empty() && (exp[0] == '+' || exp[0] == '-')) exp.erase(0, 1);
  while (exp.size() > 1 && exp[0] == '0') exp.erase(0, 1);
  return mant + "e" + (neg ? "-" : "") + exp;
}

// A tick value printed with the precision its step needs.
std::string format_tick(double v, double step, double max_abs) {
  if (std::abs(v) < step * 1e-6) v = 0;
  if (max_abs >= 1e6 || step < 1e-5) {
    if (v == 0) return "0";
    const int digits = std::max(0, static_cast<int>(std::floor(std::log10(std::abs(max_abs))) -
                                                    std::floor(std::log10(step) + 1e-9)));
    return tidy_exponent(fmt::format("{:.{}e}", v, std::min(digits, 6)));
  }
  const int decimals = std::max(0, static_cast<int>(std::ceil(-std::log10(step) - 1e-9)));
  return fmt::format("{:.{}f}", v, decimals);
}

// m x 10^d, e.g. "0.002", "50", "2e-5".
std::string format_power(int m, int d) {
  if (d >= -4 && d <= 4) return fmt::format("{:.{}f}", m * std::pow(10.0, d), std::max(0, -d));
  return fmt::format("{}e{}", m, d);
}

// What a label needs along the axis, in pixels, to stay clear of its neighbours.
struct LabelRoom {
  bool horizontal;  // labels side by side along x (else stacked along y)
  int scale;
  double need(const std::string& a, const std::string& b) const {
    if (horizontal) return (text_width(a, scale) + text_width(b, scale)) / 2.0 + 3 * kAdvance * scale;
    return kCapH * scale + 4 * scale;
  }
};

// True when no two labelled ticks are closer (in pixels along an axis
// `length_px` long) than their labels need.
bool labels_fit(const Axis& axis, double length_px, const LabelRoom& room) {
  const Tick* prev = nullptr;
  for (const Tick& t : axis.ticks) {
    if (t.label.empty()) continue;
    if (prev && std::abs(t.pos - prev->pos) / (axis.hi - axis.lo) * length_px < room.need(prev->label, t.label))
      return false;
    prev = &t;
  }
  return true;
}

Axis linear_axis(double lo, double hi, double length_px, const LabelRoom& room) {
  Axis axis;
  axis.lo = lo, axis.hi = hi;
  const double max_abs = std::max(std::abs(lo), std::abs(hi));
  const double px_per_tick = (room.horizontal ? 35.0 : 30.0) * room.scale;
  const int max_target = std::clamp(static_cast<int>(length_px / px_per_tick), 2, 12);
  for (int target = max_target; target >= 1; --target) {
    const double step = nice_step(hi - lo, target);
    axis.ticks.clear();
    const double k0 = std::ceil(lo / step - 1e-9), k1 = std::floor(hi / step + 1e-9);
    for (double k = k0; k <= k1 && axis.ticks.size() < 64; ++k)
      axis.ticks.push_back({k * step, format_tick(k * step, step, max_abs)});
    if (labels_fit(axis, length_px, room)) break;
  }
  return axis;
}

// lo, hi: log10 of the range's ends.
Axis log_axis(double lo, double hi, double length_px, const LabelRoom& room) {
  if (hi - lo < 1.0) {
    Axis axis = linear_axis(std::pow(10.0, lo), std::pow(10.0, hi), length_px, room);
    for (Tick& t : axis.ticks) t.pos = std::log10(t.pos);
    axis.ticks.erase(std::remove_if(axis.ticks.begin(), axis.ticks.end(),
                                    [](const Tick& t) { return !std::isfinite(t.pos); }),
                     axis.ticks.end());
    axis.lo = lo, axis.hi = hi, axis.log = true;
    // Linear ticks crowd at the top of a log axis: thin them from the top.
    while (!labels_fit(axis, length_px, room) && axis.ticks.size() > 2) {
      for (std::size_t i = axis.ticks.size() - 1; i > 0; --i)
        if ((axis.ticks[i].pos - axis.ticks[i - 1].pos) / (hi - lo) * length_px < room.need("", "")) {
          axis.ticks.erase(axis.ticks.begin() + static_cast<std::ptrdiff_t>(i - 1));
          break;
        }
    }
    return axis;
  }
  Axis axis;
  axis.lo = lo, axis.hi = hi, axis.log = true;
  const int d0 = static_cast<int>(std::ceil(lo - 1e-9)), d1 = static_cast<int>(std::floor(hi + 1e-9));
  const int max_target = std::clamp(static_cast<int>(length_px / (40.0 * room.scale)), 2, 12);
  int every = 1;
  for (const int e : {1, 2, 5, 10, 20, 50, 100}) {
    every = e;
    if ((d1 - d0) / e + 1 <= max_target) break;
  }
  for (int d = d0; d <= d1; ++d)
    if (d % every == 0) axis.ticks.push_back({static_cast<double>(d), format_power(1, d)});
  if (every == 1 && hi - lo <= 8) {
    // The 2 and 5 multiples labelled where they fit, the rest unlabelled.
    std::vector<Tick> with_minor;
    for (int d = static_cast<int>(std::floor(lo)); d <= static_cast<int>(std::ceil(hi)); ++d)
      for (int m = 1; m <= 9; ++m) {
        const double pos = d + std::log10(static_cast<double>(m));
        if (pos < lo - 1e-9 || pos > hi + 1e-9) continue;
        with_minor.push_back({pos, m == 1 ? format_power(1, d) : ""});
      }
    axis.ticks = with_minor;
    for (const int m : {2, 5}) {
      for (Tick& t : axis.ticks) {
        const double frac = t.pos - std::floor(t.pos + 1e-9);
        if (std::abs(frac - std::log10(static_cast<double>(m))) > 1e-9) continue;
        t.label = format_power(m, static_cast<int>(std::floor(t.pos + 1e-9)));
        if (!labels_fit(axis, length_px, room)) t.label.clear();
      }
    }
  }
  return axis;
}

// The range of finite (and, on a log axis, positive) values, in axis space,
// with `margin` (a fraction of the range) added each side; false when none.
bool data_range(const std::vector<const std::vector<double>*>& values, bool log, double margin, double& lo,
                double& hi) {
  lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const auto* v : values)
    for (const double x : *v) {
      if (!usable(x, log)) continue;
      const double a = log ? std::log10(x) : clamp_huge(x);
      lo = std::min(lo, a), hi = std::max(hi, a);
    }
  if (!(lo <= hi)) return false;
  widen_constant(lo, hi, log);
  const double m = margin * (hi - lo);
  lo -= m, hi += m;
  return true;
}

// --- one plot: frame, grid, ticks, labels --------------------------------------

struct PlotStyle {
  int scale = 2;
  int pad() const { return 6 * scale; }
  int tick_len() const { return 3 * scale; }
  int minor_len() const { return 2 * scale; }
};

double x_pixel(const Rect& plot, const Axis& ax, double v) { return plot.x0 + ax.unit(v) * plot.width(); }
double y_pixel(const Rect& plot, const Axis& ax, double v) { return plot.y1 - ax.unit(v) * plot.height(); }

void draw_grid(Canvas& canvas, const Rect& plot, const Axis& xa, const Axis& ya) {
  for (const Tick& t : xa.ticks) {
    if (t.label.empty()) continue;
    const int x = static_cast<int>(std::floor(plot.x0 + (t.pos - xa.lo) / (xa.hi - xa.lo) * plot.width()));
    canvas.fill({x, plot.y0, x + 1, plot.y1}, kGrid);
  }
  for (const Tick& t : ya.ticks) {
    if (t.label.empty()) continue;
    const int y = static_cast<int>(std::floor(plot.y1 - (t.pos - ya.lo) / (ya.hi - ya.lo) * plot.height()));
    canvas.fill({plot.x0, y, plot.x1, y + 1}, kGrid);
  }
}

// The frame just outside `plot`, outward ticks, tick labels.
void draw_frame_and_ticks(Canvas& canvas, const Rect& plot, const Axis& xa, const Axis& ya, const PlotStyle& st) {
  canvas.outline({plot.x0 - 1, plot.y0 - 1, plot.x1 + 1, plot.y1 + 1}, kFrame);
  const int s = st.scale;
  for (const Tick& t : xa.ticks) {
    const int x = static_cast<int>(std::floor(plot.x0 + (t.pos - xa.lo) / (xa.hi - xa.lo) * plot.width()));
    const int len = t.label.empty() ? st.minor_len() : st.tick_len();
    canvas.fill({x, plot.y1 + 1, x + 1, plot.y1 + 1 + len}, kFrame);
    if (!t.label.empty()) draw_text_centred(canvas, x, plot.y1 + 1 + st.tick_len() + 2 * s, t.label, s, kText);
  }
  for (const Tick& t : ya.ticks) {
    const int y = static_cast<int>(std::floor(plot.y1 - (t.pos - ya.lo) / (ya.hi - ya.lo) * plot.height()));
    const int len = t.label.empty() ? st.minor_len() : st.tick_len();
    canvas.fill({plot.x0 - 1 - len, y, plot.x0 - 1, y + 1}, kFrame);
    if (!t.label.empty()) {
      const int w = text_width(t.label, s);
      draw_text(canvas, plot.x0 - 1 - st.tick_len() - 2 * s - w, y - (kCapH * s) / 2, t.label, s, kText);
    }
  }
}

int max_label_width(const Axis& axis, int scale) {
  int w = 0;
  for (const Tick& t : axis.ticks) w = std::max(w, text_width(t.label, scale));
  return w;
}

void draw_no_data(Canvas& canvas, const Rect& plot, int scale) {
  draw_text_centred(canvas, (plot.x0 + plot.x1) / 2, (plot.y0 + plot.y1) / 2 - (kCapH * scale) / 2, "no data",
                    scale, kText);
}

// The title centred on cx, at s + 1 when it fits `max_w`, else at s.
int title_scale(const std::string& title, int scale, int max_w) {
  return text_width(title, scale + 1) <= max_w ? scale + 1 : scale;
}

// --- legends ------------------------------------------------------------------

struct LegendEntry {
  std::string label;
  Rgb colour;
  bool dashed = false;      // line entries
  bool marker = false;      // scatter entries: a marker instead of a line
  Marker shape = Marker::kCircle;
};

// The size of a legend box: entries in columns of at most as many rows as fit
// `max_h` px, filled top to bottom, left to right.
struct LegendLayout {
  int rows = 0, cols = 0, width = 0, height = 0, sample_w = 0;
  std::vector<int> col_w;
};

struct LegendStyle {
  int scale = 2;
  int row_h() const { return text_height(scale) + 2 * scale; }
  int box_pad() const { return 4 * scale; }
  int gap() const { return 3 * scale; }      // sample to text
  int col_gap() const { return 4 * scale; }  // between columns
  int margin() const { return 4 * scale; }   // box to plot frame
};

LegendLayout measure_legend(const std::vector<LegendEntry>& entries, const LegendStyle& ls, int max_h,
                            double marker_r) {
  LegendLayout L;
  if (entries.empty()) return L;
  const int s = ls.scale;
  L.sample_w = entries.front().marker ? static_cast<int>(2 * marker_r + 2) : 18 * s;
  const int rows_fit = std::max(1, (max_h - 2 * ls.box_pad() + 2 * s) / ls.row_h());
  const int n = static_cast<int>(entries.size());
  L.cols = (n + rows_fit - 1) / rows_fit;
  L.rows = (n + L.cols - 1) / L.cols;
  L.col_w.assign(L.cols, 0);
  for (int i = 0; i < n; ++i)
    L.col_w[i / L.rows] = std::max(L.col_w[i / L.rows], L.sample_w + ls.gap() + text_width(entries[i].label, s));
  L.width = 2 * ls.box_pad();
  for (int c = 0; c < L.cols; ++c) L.width += L.col_w[c] + (c ? ls.col_gap() : 0);
  L.height = 2 * ls.box_pad() + L.rows * ls.row_h() - 2 * s;
  return L;
}

// The corner of `plot` where a box of the legend's size hides the least of
// `ink` (ties: upper right, upper left, lower right, lower left).
Rect best_corner(const Rect& plot, const LegendLayout& L, const LegendStyle& ls, const Mask& ink,
                 double* hidden) {
  const int m = ls.margin();
  const std::array<Rect, 4> corners{{
      {plot.x1 - m - L.width, plot.y0 + m, plot.x1 - m, plot.y0 + m + L.height},
      {plot.x0 + m, plot.y0 + m, plot.x0 + m + L.width, plot.y0 + m + L.height},
      {plot.x1 - m - L.width, plot.y1 - m - L.height, plot.x1 - m, plot.y1 - m},
      {plot.x0 + m, plot.y1 - m - L.height, plot.x0 + m + L.width, plot.y1 - m},
  }};
  Rect box = corners[0];
  double best = ink.sum(box);
  for (std::size_t i = 1; i < corners.size(); ++i) {
    const double v = ink.sum(corners[i]);
    if (v < best - 1e-6) best = v, box = corners[i];
  }
  if (hidden) *hidden = best;
  return box;
}

void paint_legend(Canvas& canvas, const Rect& box, const LegendLayout& L, const LegendStyle& ls,
                  const std::vector<LegendEntry>& entries, double line_width, double marker_r,
                  const DashStyle& dash) {
  if (entries.empty()) return;
  const int s = ls.scale;
  canvas.fill(box, kBackground, 0.85);
  canvas.outline(box, kLegendBorder);
  Mask sample_mask(box);
  for (int i = 0; i < static_cast<int>(entries.size()); ++i) {
    const int c = i / L.rows, r = i % L.rows;
    int x = box.x0 + ls.box_pad();
    for (int k = 0; k < c; ++k) x += L.col_w[k] + ls.col_gap();
    const int y = box.y0 + ls.box_pad() + r * ls.row_h();
    const double cy = y + (kCapH * s) / 2.0;
    sample_mask.clear();
    if (entries[i].marker) {
      stamp_marker(sample_mask, {x + L.sample_w / 2.0, cy}, entries[i].shape, marker_r);
    } else {
      DashStyle d = dash;
      d.dashed = entries[i].dashed;
      stroke_polyline(sample_mask, {{x + line_width / 2, cy}, {x + L.sample_w - line_width / 2, cy}}, line_width, d);
    }
    sample_mask.composite(canvas, entries[i].colour);
    draw_text(canvas, x + L.sample_w + ls.gap(), y, entries[i].label, s, kText);
  }
}

// A legend that would hide more than this fraction of the drawn data in its
// best corner goes outside the plot, to its right.
constexpr double kMaxHiddenInk = 0.02;

// Where the legend goes: inside `plot` at its best corner, or (outside) right
// of the plot's frame, top aligned.
Rect legend_box(const Rect& plot, const LegendLayout& L, const LegendStyle& ls, const Mask& ink, bool outside,
                double* hidden) {
  if (outside) {
    if (hidden) *hidden = 0;
    const int x0 = plot.x1 + 1 + 2 * ls.margin();
    return {x0, plot.y0, x0 + L.width, plot.y0 + L.height};
  }
  return best_corner(plot, L, ls, ink, hidden);
}

// The width an outside legend takes from the plot (0 when inside or empty).
int outside_legend_room(const LegendLayout& L, const LegendStyle& ls, bool outside) {
  return outside && L.width > 0 ? L.width + 2 * ls.margin() : 0;
}

// Whether to draw again with the legend outside: it hides too much inside and
// the plot keeps at least half of its width without it.
bool legend_should_go_outside(double hidden, double total, const LegendLayout& L, const LegendStyle& ls,
                              const Rect& plot) {
  return L.width > 0 && total > 0 && hidden > kMaxHiddenInk * total &&
         outside_legend_room(L, ls, true) <= plot.width() / 2;
}

int scale_for(int w, int h) { return std::clamp(std::min(w, h) / 270, 1, 4); }

}  // namespace

// ---------------------------------------------------------------------------
// Line charts
// ---------------------------------------------------------------------------

void LineChart::check() const {
  TB_CHECK(width_px >= 200 && width_px <= 4000, ConfigError, "line chart: width_px must be in [200, 4000], not {}",
           width_px);
  TB_CHECK(height_px >= 200 && height_px <= 4000, ConfigError,
           "line chart: height_px must be in [200, 4000], not {}", height_px);
  for (std::size_t i = 0; i < series.size(); ++i)
    TB_CHECK(series[i].x.size() == series[i].y.size(), ConfigError,
             "line chart: series[{}] ('{}'): x has {} values but y has {}", i, series[i].label, series[i].x.size(),
             series[i].y.size());
}

namespace {

// A line chart's drawable points, per series (a skipped point is NaN in both
// coordinates: a break), and the data's ranges on both axes.
struct LinePoints {
  std::vector<std::vector<double>> xs, ys;
  bool any = false;                           // some point is drawable
  double xlo = 0, xhi = 1, ylo = 0, yhi = 1;  // on a log axis: 1 .. 10 when there is no data
};

// Which points are drawable: both coordinates usable (y > 0 on a log axis).
// x spans the data exactly, y with a 4% margin (and 0 when y_includes_zero).
LinePoints drawable_points(const LineChart& chart) {
  LinePoints pts;
  for (const LineSeries& ser : chart.series) {
    std::vector<double> x, y;
    for (std::size_t i = 0; i < ser.x.size(); ++i) {
      const bool ok = usable(ser.x[i], false) && usable(ser.y[i], chart.log_y);
      x.push_back(ok ? clamp_huge(ser.x[i]) : std::nan(""));
      y.push_back(ok ? (chart.log_y ? ser.y[i] : clamp_huge(ser.y[i])) : std::nan(""));
      pts.any = pts.any || ok;
    }
    pts.xs.push_back(std::move(x));
    pts.ys.push_back(std::move(y));
  }
  if (pts.any) {
    static const std::vector<double> kZero{0.0};
    std::vector<const std::vector<double>*> xv, yv;
    for (const auto& v : pts.xs) xv.push_back(&v);
    for (const auto& v : pts.ys) yv.push_back(&v);
    if (chart.y_includes_zero && !chart.log_y) yv.push_back(&kZero);
    data_range(xv, false, 0.0, pts.xlo, pts.xhi);
    data_range(yv, chart.log_y, 0.04, pts.ylo, pts.yhi);
  }
  return pts;
}

// Series k's colour: its own, else tab10[k % 10].
Rgb series_colour(const LineChart& chart, std::size_t k) {
  const auto& c = chart.series[k].colour;
  return c ? Rgb{(*c)[0], (*c)[1], (*c)[2]} : tab10(k);
}

// What a line chart's layout is wherever its legend goes: the styles, the
// title's scale, the plot's rows and left edge, the y axis, the legend.
struct LineLayout {
  PlotStyle st;
  LegendStyle ls;
  int title_scale = 1;
  Rect plot;  // x1 not yet known: it depends on the legend and the x labels
  Axis ya;
  std::vector<LegendEntry> entries;
  LegendLayout legend;
  double line_w = 2;
  DashStyle dash;
};

// Layout: title, plot, x labels below, y labels left.
LineLayout line_layout(const LineChart& chart, const LinePoints& pts) {
  LineLayout L;
  const int W = chart.width_px, H = chart.height_px;
  L.st.scale = scale_for(W, H);
  const int s = L.st.scale, pad = L.st.pad();
  L.ls = LegendStyle{s};
  for (std::size_t k = 0; k < chart.series.size(); ++k)
    if (!chart.series[k].label.empty())
      L.entries.push_back({chart.series[k].label, series_colour(chart, k), chart.series[k].dashed});
  L.line_w = std::max(2.0, 1.5 * s);
  L.dash = DashStyle{true, 5 * L.line_w, 3 * L.line_w};
  L.title_scale = title_scale(chart.title, s, W - 2 * pad);
  const int top = pad + (chart.title.empty() ? 0 : text_height(L.title_scale) + pad) + kCapH * s / 2;
  const int bottom =
      L.st.tick_len() + 2 * s + text_height(s) + (chart.x_label.empty() ? 0 : 3 * s + text_height(s)) + pad;
  const LabelRoom room_y{false, s};
  L.plot = Rect{0, top, 0, H - bottom};
  L.ya = chart.log_y ? log_axis(pts.ylo, pts.yhi, L.plot.height(), room_y)
                     : linear_axis(pts.ylo, pts.yhi, L.plot.height(), room_y);
  L.plot.x0 = pad + (chart.y_label.empty() ? 0 : text_height(s) + 3 * s) + max_label_width(L.ya, s) + 2 * s +
              L.st.tick_len() + 1;
  L.legend = measure_legend(L.entries, L.ls, L.plot.height(), 0);
  return L;
}

// The x axis, and the plot's right edge: room for an outside legend and for
// the last x label's right half.
Axis fit_x_axis(const LineChart& chart, const LinePoints& pts, const LineLayout& L, bool outside, Rect& p) {
  const int W = chart.width_px, s = L.st.scale, pad = L.st.pad();
  const LabelRoom room_x{true, s};
  int right = 3 * pad + outside_legend_room(L.legend, L.ls, outside);
  Axis xa = linear_axis(pts.xlo, pts.xhi, W - right - p.x0, room_x);
  if (!xa.ticks.empty()) {
    const Tick& last = xa.ticks.back();
    const double frac = (last.pos - xa.lo) / (xa.hi - xa.lo);
    const double overhang = text_width(last.label, s) / 2.0 - (1 - frac) * (W - right - p.x0) + pad;
    if (overhang > right) {
      right = static_cast<int>(std::ceil(overhang));
      xa = linear_axis(pts.xlo, pts.xhi, W - right - p.x0, room_x);
    }
  }
  p.x1 = W - right;
  return xa;
}

// One series' polyline into `mask`, broken at its skipped points.
void stroke_series(Mask& mask, const std::vector<double>& xs, const std::vector<double>& ys, const Rect& p,
                   const Axis& xa, const Axis& ya, double line_w, const DashStyle& d) {
  std::vector<Point> run;
  auto flush = [&] {
    stroke_polyline(mask, run, line_w, d);
    run.clear();
  };
  for (std::size_t i = 0; i < xs.size(); ++i) {
    if (std::isnan(xs[i])) {
      flush();
      continue;
    }
    run.push_back({x_pixel(p, xa, xs[i]), y_pixel(p, ya, ys[i])});
  }
  flush();
}

// The chart with its legend inside the plot (at its best corner) or outside;
// `hidden`: the drawn data the legend covers, `total`: all drawn data,
// `plot_out`: the plot area used.
RgbImage render_line_chart(const LineChart& chart, const LinePoints& pts, const LineLayout& L, bool outside,
                           double* hidden, double* total, Rect* plot_out) {
  const int W = chart.width_px, H = chart.height_px, s = L.st.scale, pad = L.st.pad();
  Canvas canvas(W, H);
  Rect p = L.plot;
  const Axis xa = fit_x_axis(chart, pts, L, outside, p);
  *plot_out = p;

  if (!chart.title.empty()) draw_text_centred(canvas, (p.x0 + p.x1) / 2, pad, chart.title, L.title_scale, kText);
  if (!chart.x_label.empty())
    draw_text_centred(canvas, (p.x0 + p.x1) / 2, H - pad - text_height(s), chart.x_label, s, kText);
  if (!chart.y_label.empty())
    draw_text(canvas, pad, (p.y0 + p.y1) / 2 + text_width(chart.y_label, s) / 2, chart.y_label, s, kText,
              /*vertical=*/true);
  draw_grid(canvas, p, xa, L.ya);

  Mask ink(p), mask(p);
  for (std::size_t k = 0; k < pts.xs.size(); ++k) {
    mask.clear();
    DashStyle d = L.dash;
    d.dashed = chart.series[k].dashed;
    stroke_series(mask, pts.xs[k], pts.ys[k], p, xa, L.ya, L.line_w, d);
    mask.composite(canvas, series_colour(chart, k));
    ink.max_with(mask);
  }
  if (!pts.any) draw_no_data(canvas, p, s);
  draw_frame_and_ticks(canvas, p, xa, L.ya, L.st);
  const Rect box = legend_box(p, L.legend, L.ls, ink, outside, hidden);
  *total = ink.sum(p);
  paint_legend(canvas, box, L.legend, L.ls, L.entries, L.line_w, 0, L.dash);
  return canvas.take();
}

}  // namespace

RgbImage draw_line_chart(const LineChart& chart) {
  chart.check();
  const LinePoints pts = drawable_points(chart);
  const LineLayout layout = line_layout(chart, pts);
  // The legend inside the plot or, when it would hide data there, right of it.
  double hidden = 0, total = 0;
  Rect used;
  RgbImage image = render_line_chart(chart, pts, layout, false, &hidden, &total, &used);
  if (legend_should_go_outside(hidden, total, layout.legend, layout.ls, used))
    image = render_line_chart(chart, pts, layout, true, &hidden, &total, &used);
  return image;
}

// ---------------------------------------------------------------------------
// Scatter panels
// ---------------------------------------------------------------------------

namespace {

void check_panel(const ScatterPanel& p, const std::string& name) {
  TB_CHECK(p.y.size() == p.x.size(), ConfigError, "{}: y has {} values but x has {}", name, p.y.size(), p.x.size());
  TB_CHECK(p.category.size() == p.x.size(), ConfigError, "{}: category has {} values but x has {}", name,
           p.category.size(), p.x.size());
  for (std::size_t i = 0; i < p.category.size(); ++i)
    TB_CHECK(p.category[i] >= 0 && static_cast<std::size_t>(p.category[i]) < p.category_names.size(), ConfigError,
             "{}: category[{}] is {}, outside [0, {}) (category_names has {} entries)", name, i, p.category[i],
             p.category_names.size(), p.category_names.size());
}

Marker marker_of(int category) { return static_cast<Marker>((category / 10) % 4); }

// One panel drawn into an image of its own, with the legend inside the plot
// or right of it; the ink under the legend and in all decide between them.
struct PanelImage {
  RgbImage image;
  double hidden_ink = 0, total_ink = 0;
  Rect plot;
  LegendLayout legend;
};

PanelImage render_scatter_panel(int panel_px, const ScatterPanel& panel, bool outside) {
  PanelImage out;
  Canvas canvas(panel_px, panel_px);
  const Rect area{0, 0, panel_px, panel_px};
  PlotStyle st;
  st.scale = scale_for(area.width(), area.height());
  const int s = st.scale, pad = st.pad();
  const LegendStyle ls{s};
  const double r = 1.0 + s;

  std::vector<std::size_t> drawable;
  for (std::size_t i = 0; i < panel.x.size(); ++i)
    if (usable(panel.x[i], false) && usable(panel.y[i], false)) drawable.push_back(i);
  double xlo = 0, xhi = 1, ylo = 0, yhi = 1;
  if (!drawable.empty()) {
    std::vector<double> x, y;
    for (const std::size_t i : drawable) x.push_back(panel.x[i]), y.push_back(panel.y[i]);
    data_range({&x}, false, 0.04, xlo, xhi);
    data_range({&y}, false, 0.04, ylo, yhi);
  }
  std::vector<LegendEntry> entries;
  for (std::size_t c = 0; c < panel.category_names.size(); ++c)
    entries.push_back({panel.category_names[c], tab10(c), false, true, marker_of(static_cast<int>(c))});

  const int ts = title_scale(panel.title, s, area.width() - 2 * pad);
  const int top = area.y0 + pad + (panel.title.empty() ? 0 : text_height(ts) + pad) + kCapH * s / 2;
  const int bottom = st.tick_len() + 2 * s + text_height(s) + pad;
  Rect plot{0, top, 0, area.y1 - bottom};
  const LabelRoom room_y{false, s}, room_x{true, s};
  const Axis ya = linear_axis(ylo, yhi, plot.height(), room_y);
  const LegendLayout legend = measure_legend(entries, ls, plot.height(), r);
  plot.x0 = area.x0 + pad + max_label_width(ya, s) + 2 * s + st.tick_len() + 1;
  plot.x1 = area.x1 - 3 * pad - outside_legend_room(legend, ls, outside);
  const Axis xa = linear_axis(xlo, xhi, plot.width(), room_x);

  if (!panel.title.empty()) draw_text_centred(canvas, (plot.x0 + plot.x1) / 2, area.y0 + pad, panel.title, ts, kText);
  draw_grid(canvas, plot, xa, ya);

  Mask ink(plot);
  // Opaque markers in input order: each one is composited before the next.
  for (const std::size_t i : drawable) {
    const Point c{x_pixel(plot, xa, clamp_huge(panel.x[i])), y_pixel(plot, ya, clamp_huge(panel.y[i]))};
    Rect box{static_cast<int>(std::floor(c.x - r - 1)), static_cast<int>(std::floor(c.y - r - 1)),
             static_cast<int>(std::ceil(c.x + r + 2)), static_cast<int>(std::ceil(c.y + r + 2))};
    box.x0 = std::max(box.x0, plot.x0), box.y0 = std::max(box.y0, plot.y0);
    box.x1 = std::min(box.x1, plot.x1), box.y1 = std::min(box.y1, plot.y1);
    if (box.width() <= 0 || box.height() <= 0) continue;
    Mask m(box);
    stamp_marker(m, c, marker_of(panel.category[i]), r);
    m.composite(canvas, tab10(static_cast<std::size_t>(panel.category[i])));
    for (int y = box.y0; y < box.y1; ++y)
      for (int x = box.x0; x < box.x1; ++x) ink.raise(x, y, m.at(x, y));
  }
  if (drawable.empty()) draw_no_data(canvas, plot, s);
  draw_frame_and_ticks(canvas, plot, xa, ya, st);
  const Rect box = legend_box(plot, legend, ls, ink, outside, &out.hidden_ink);
  out.total_ink = ink.sum(plot);
  paint_legend(canvas, box, legend, ls, entries, 0, r, DashStyle{});
  out.image = canvas.take();
  out.plot = plot;
  out.legend = legend;
  return out;
}

RgbImage draw_scatter_panel(int panel_px, const ScatterPanel& panel) {
  PanelImage inside = render_scatter_panel(panel_px, panel, false);
  const LegendStyle ls{scale_for(panel_px, panel_px)};
  if (legend_should_go_outside(inside.hidden_ink, inside.total_ink, inside.legend, ls, inside.plot))
    return render_scatter_panel(panel_px, panel, true).image;
  return std::move(inside.image);
}

}  // namespace

void ScatterPanel::check() const { check_panel(*this, "scatter panel"); }

RgbImage draw_scatter_panels(const std::vector<ScatterPanel>& panels, int panel_px, const std::string& title) {
  TB_CHECK(!panels.empty(), ConfigError, "scatter panels: panels is empty; give at least one panel");
  TB_CHECK(panel_px >= 200 && panel_px <= 4000, ConfigError, "scatter panels: panel_px must be in [200, 4000], not {}",
           panel_px);
  TB_CHECK(panels.size() * static_cast<std::size_t>(panel_px) <= 16000, ConfigError,
           "scatter panels: {} panels of panel_px {} make an image {} px wide, more than 16000", panels.size(),
           panel_px, panels.size() * static_cast<std::size_t>(panel_px));
  for (std::size_t i = 0; i < panels.size(); ++i) check_panel(panels[i], fmt::format("scatter panels: panels[{}]", i));

  const int W = static_cast<int>(panels.size()) * panel_px;
  const int s = scale_for(panel_px, panel_px);
  const int ts = title_scale(title, s, W - 12 * s);
  const int band = title.empty() ? 0 : text_height(ts) + 6 * s;
  Canvas canvas(W, panel_px + band);
  if (!title.empty()) draw_text_centred(canvas, W / 2, 6 * s, title, ts, kText);
  for (std::size_t i = 0; i < panels.size(); ++i) {
    canvas.paste(draw_scatter_panel(panel_px, panels[i]), static_cast<int>(i) * panel_px, band);
  }
  return canvas.take();
}

}  // namespace tb
