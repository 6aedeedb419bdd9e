#include "datasets/formats/vl.h"

#include <cmath>
#include <cstring>
#include <limits>
#include <string>

#include "core/atomic_file.h"
#include "core/error.h"
#include "datasets/formats/inspect.h"

namespace tb {

namespace {
template <typename T>
T load_le(const char* p) {
  unsigned char b[sizeof(T)];
  std::memcpy(b, p, sizeof(T));
  T v = 0;
  for (std::size_t i = 0; i < sizeof(T); ++i) v |= static_cast<T>(b[i]) << (8 * i);
  return v;
}

float load_float_le(const char* p) {
  const std::uint32_t u = load_le<std::uint32_t>(p);
  float f;
  std::memcpy(&f, &u, 4);
  return f;
}

template <typename T>
void put_vl_le(std::string& out, T v) {
  for (std::size_t i = 0; i < sizeof(T); ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xFF));
}
}  // namespace

std::vector<float> parse_vl(std::string_view bytes, const std::string& name) {
  const std::size_t size = bytes.size();
  std::size_t header = 0;
  std::uint64_t count = 0;
  if (size >= 4 && (size - 4) % 12 == 0) {
    header = 4;
    count = load_le<std::uint32_t>(bytes.data());
  } else if (size >= 8 && (size - 8) % 12 == 0) {
    header = 8;
    count = load_le<std::uint64_t>(bytes.data());
  } else {
    throw format_error(name, "byte 0",
                       fmt::format("a file of {} bytes fits neither a uint32 nor a uint64 count header followed by 12-byte vertices "
                                   "(expected 4 + 12 n or 8 + 12 n bytes)",
                                   size));
  }
  const std::uint64_t fits = (size - header) / 12;
  if (count != fits) {
    throw format_error(name, "byte 0",
                       fmt::format("the uint{} header says {} vertices, the file holds {}", header * 8, count, fits));
  }
  std::vector<float> out(static_cast<std::size_t>(count) * 3);
  for (std::size_t i = 0; i < out.size(); ++i) {
    out[i] = load_float_le(bytes.data() + header + 4 * i);
    if (!std::isfinite(out[i])) {
      throw format_error(name, fmt::format("byte {}", header + 4 * i), fmt::format("vertex {} has a non-finite coordinate", i / 3));
    }
  }
  return out;
}

std::vector<float> read_vl(const std::filesystem::path& path, FileDigest* digest) {
  return parse_vl(read_file(path, digest), path.string());
}

void write_vl(const std::filesystem::path& path, const std::vector<float>& positions_v3, bool uint64_header) {
  TB_CHECK(positions_v3.size() % 3 == 0, ShapeError, "{}: positions size {} is not a multiple of 3", path.string(),
           positions_v3.size());
  const std::uint64_t n = positions_v3.size() / 3;
  TB_CHECK(uint64_header || n <= std::numeric_limits<std::uint32_t>::max(), ShapeError,
           "{}: {} vertices do not fit a uint32 header", path.string(), n);
  std::string out;
  out.reserve(8 + positions_v3.size() * 4);
  if (uint64_header) put_vl_le<std::uint64_t>(out, n);
  else put_vl_le<std::uint32_t>(out, static_cast<std::uint32_t>(n));
  for (float f : positions_v3) {
    std::uint32_t u;
    std::memcpy(&u, &f, 4);
    put_vl_le<std::uint32_t>(out, u);
  }
  write_file_atomic(path, out);
}

nlohmann::json inspect_vl(const std::filesystem::path& path) {
  const std::vector<float> p = read_vl(path);
  const std::size_t n = p.size() / 3;
  float lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};
  for (std::size_t i = 0; i < n; ++i) {
    for (int a = 0; a < 3; ++a) {
      const float x = p[i * 3 + a];
      if (i == 0 || x < lo[a]) lo[a] = x;
      if (i == 0 || x > hi[a]) hi[a] = x;
    }
  }
  return nlohmann::json{{"format", "vl"}, {"vertices", n}, {"bbox", {{lo[0], lo[1], lo[2]}, {hi[0], hi[1], hi[2]}}}};
}

}  // namespace tb
