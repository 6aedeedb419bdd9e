// PLY and OBJ readers of our own, not OpenMesh's.
//
// OpenMesh (9.0, Debian 12) reads the four reference files, but it cannot be
// used as the reader here:
//  - it trusts the header: a PLY claiming 10^12 vertices makes it reserve()
//    and die with std::bad_alloc (checked by hand), where we must throw a
//    FormatError before allocating;
//  - its half-edge kernel refuses non-manifold ("complex edge") faces and
//    duplicates vertices to repair them, and it hands back each face starting
//    from its halfedge, so face order and corner order are not guaranteed to
//    be the file's; the metrics index faces and vertices exactly as the file;
//  - its errors carry no byte offset or line, and it cannot read from memory
//    (the fuzz targets need parse_ply/parse_obj on a byte buffer).
// tests/formats/mesh_test.cpp cross-checks our faces against OpenMesh's on
// the real files.

#include "datasets/formats/mesh.h"

#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <string_view>

#include "core/atomic_file.h"
#include "core/error.h"
#include "core/strings.h"
#include "datasets/formats/inspect.h"

namespace tb {

namespace {

bool is_mesh_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v'; }

// ---------------------------------------------------------------- PLY

enum class PlyType { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

bool ply_type_from(std::string_view s, PlyType& t) {
  if (s == "char" || s == "int8") t = PlyType::kInt8;
  else if (s == "uchar" || s == "uint8") t = PlyType::kUint8;
  else if (s == "short" || s == "int16") t = PlyType::kInt16;
  else if (s == "ushort" || s == "uint16") t = PlyType::kUint16;
  else if (s == "int" || s == "int32") t = PlyType::kInt32;
  else if (s == "uint" || s == "uint32") t = PlyType::kUint32;
  else if (s == "float" || s == "float32") t = PlyType::kFloat32;
  else if (s == "double" || s == "float64") t = PlyType::kFloat64;
  else return false;
  return true;
}

std::size_t ply_size(PlyType t) {
  switch (t) {
    case PlyType::kInt8:
    case PlyType::kUint8: return 1;
    case PlyType::kInt16:
    case PlyType::kUint16: return 2;
    case PlyType::kInt32:
    case PlyType::kUint32:
    case PlyType::kFloat32: return 4;
    case PlyType::kFloat64: return 8;
  }
  return 1;
}

bool ply_is_integer(PlyType t) { return t != PlyType::kFloat32 && t != PlyType::kFloat64; }

struct PlyProperty {
  std::string name;
  bool is_list = false;
  PlyType count_type = PlyType::kUint8;
  PlyType type = PlyType::kFloat32;
};

struct PlyElement {
  std::string name;
  std::uint64_t count = 0;
  std::vector<PlyProperty> properties;
  std::size_t header_line = 0;
};

enum class PlyFormat { kAscii, kBinaryLe, kBinaryBe };

// Reads values from the body of a PLY file, binary or ascii, with bounds checks.
class PlyBody {
 public:
  PlyBody(std::string_view bytes, std::size_t start, PlyFormat format, const std::string& name)
      : bytes_(bytes), pos_(start), format_(format), name_(name) {}

  std::size_t remaining() const { return bytes_.size() - pos_; }
  std::size_t pos() const { return pos_; }

  double read(PlyType t) {
    return format_ == PlyFormat::kAscii ? read_ascii(t) : read_binary(t);
  }

  [[noreturn]] void fail(const std::string& what) const {
    throw format_error(name_, fmt::format("byte {}", pos_), what);
  }

 private:
  template <typename T>
  T take() {
    T value;
    std::memcpy(&value, bytes_.data() + pos_, sizeof(T));
    const bool big = format_ == PlyFormat::kBinaryBe;
    if (big != (std::endian::native == std::endian::big) && sizeof(T) > 1) {
      unsigned char b[sizeof(T)];
      std::memcpy(b, &value, sizeof(T));
      std::reverse(b, b + sizeof(T));
      std::memcpy(&value, b, sizeof(T));
    }
    pos_ += sizeof(T);
    return value;
  }

  double read_binary(PlyType t) {
    const std::size_t n = ply_size(t);
    if (remaining() < n) fail(fmt::format("file ends inside the data (expected {} more bytes)", n));
    switch (t) {
      case PlyType::kInt8: return take<std::int8_t>();
      case PlyType::kUint8: return take<std::uint8_t>();
      case PlyType::kInt16: return take<std::int16_t>();
      case PlyType::kUint16: return take<std::uint16_t>();
      case PlyType::kInt32: return take<std::int32_t>();
      case PlyType::kUint32: return take<std::uint32_t>();
      case PlyType::kFloat32: return take<float>();
      case PlyType::kFloat64: return take<double>();
    }
    return 0.0;
  }

  double read_ascii(PlyType t) {
    while (pos_ < bytes_.size() && is_mesh_space(bytes_[pos_])) ++pos_;
    if (pos_ >= bytes_.size()) fail("file ends inside the data (expected a number)");
    std::size_t end = pos_;
    while (end < bytes_.size() && !is_mesh_space(bytes_[end])) ++end;
    const char* first = bytes_.data() + pos_;
    const char* last = bytes_.data() + end;
    double value = 0.0;
    if (ply_is_integer(t)) {
      long long v = 0;
      auto r = std::from_chars(first, last, v);
      if (r.ec != std::errc() || r.ptr != last) fail(fmt::format("expected an integer, got '{}'", std::string(first, std::min<std::size_t>(last - first, 32))));
      value = static_cast<double>(v);
    } else {
      auto r = std::from_chars(first, last, value);
      if (r.ec != std::errc() || r.ptr != last) fail(fmt::format("expected a number, got '{}'", std::string(first, std::min<std::size_t>(last - first, 32))));
    }
    pos_ = end;
    return value;
  }

  std::string_view bytes_;
  std::size_t pos_;
  PlyFormat format_;
  const std::string& name_;
};

std::vector<std::string_view> split_words(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && is_mesh_space(line[i])) ++i;
    std::size_t j = i;
    while (j < line.size() && !is_mesh_space(line[j])) ++j;
    if (j > i) out.push_back(line.substr(i, j - i));
    i = j;
  }
  return out;
}

bool parse_u64(std::string_view s, std::uint64_t& v) {
  auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

// Fan-triangulates a polygon of 0-based `corners`, all in range (the caller
// checks). `written`: the same corners as the file writes them (PLY: the same
// 0-based ids; OBJ: 1-based or negative), which is what messages show.
void add_polygon(const std::vector<std::int64_t>& corners, const std::vector<std::int64_t>& written,
                 std::vector<Topology::Face>& faces, const std::string& name, const std::string& where) {
  if (corners.size() < 3) throw format_error(name, where, fmt::format("a face with {} corners (expected 3 or more)", corners.size()));
  for (std::size_t k = 1; k + 1 < corners.size(); ++k) {
    Topology::Face f{static_cast<std::int32_t>(corners[0]), static_cast<std::int32_t>(corners[k]),
                     static_cast<std::int32_t>(corners[k + 1])};
    if (f[0] == f[1] || f[1] == f[2] || f[0] == f[2]) {
      throw format_error(name, where, fmt::format("face repeats a vertex ({}, {}, {})", written[0], written[k], written[k + 1]));
    }
    faces.push_back(f);
  }
}

// The header: the lines up to "end_header".
struct PlyHeader {
  PlyFormat format = PlyFormat::kAscii;
  std::vector<PlyElement> elements;
  std::size_t body_at = 0;  // the first byte after end_header's line
};

// A "property <type> <name>" or "property list <count type> <type> <name>" line's words.
PlyProperty ply_property(const std::vector<std::string_view>& words, const std::string& name, const std::string& where) {
  PlyProperty p;
  if (words.size() == 5 && words[1] == "list") {
    p.is_list = true;
    if (!ply_type_from(words[2], p.count_type) || !ply_is_integer(p.count_type) || !ply_type_from(words[3], p.type)) {
      throw format_error(name, where, "expected 'property list <integer type> <type> <name>'");
    }
    p.name = std::string(words[4]);
  } else if (words.size() == 3) {
    if (!ply_type_from(words[1], p.type)) throw format_error(name, where, fmt::format("unknown property type '{}'", std::string(words[1])));
    p.name = std::string(words[2]);
  } else {
    throw format_error(name, where, "expected 'property <type> <name>'");
  }
  return p;
}

PlyHeader parse_ply_header(std::string_view bytes, const std::string& name) {
  PlyHeader h;
  std::size_t line_no = 0;
  auto next_line = [&](std::string_view& line) {
    if (h.body_at >= bytes.size()) return false;
    std::size_t end = bytes.find('\n', h.body_at);
    if (end == std::string_view::npos) end = bytes.size();
    line = bytes.substr(h.body_at, end - h.body_at);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    h.body_at = std::min(bytes.size(), end + 1);
    ++line_no;
    return true;
  };
  auto where = [&] { return fmt::format("line {}", line_no); };

  std::string_view line;
  if (!next_line(line) || line != "ply") throw format_error(name, "byte 0", "expected the magic 'ply'");
  bool have_format = false;
  bool ended = false;
  while (!ended && next_line(line)) {
    const auto words = split_words(line);
    if (words.empty()) continue;
    const std::string_view key = words[0];
    if (key == "end_header") {
      ended = true;
    } else if (key == "comment" || key == "obj_info") {
      continue;
    } else if (key == "format") {
      if (words.size() != 3) throw format_error(name, where(), "expected 'format <kind> 1.0'");
      if (words[1] == "ascii") h.format = PlyFormat::kAscii;
      else if (words[1] == "binary_little_endian") h.format = PlyFormat::kBinaryLe;
      else if (words[1] == "binary_big_endian") h.format = PlyFormat::kBinaryBe;
      else throw format_error(name, where(), fmt::format("unknown format '{}'", std::string(words[1])));
      have_format = true;
    } else if (key == "element") {
      std::uint64_t count = 0;
      if (words.size() != 3 || !parse_u64(words[2], count)) throw format_error(name, where(), "expected 'element <name> <count>'");
      h.elements.push_back(PlyElement{std::string(words[1]), count, {}, line_no});
    } else if (key == "property") {
      if (h.elements.empty()) throw format_error(name, where(), "a property before any element");
      h.elements.back().properties.push_back(ply_property(words, name, where()));
    } else {
      throw format_error(name, where(), fmt::format("unknown header keyword '{}'", std::string(key.substr(0, 32))));
    }
  }
  if (!ended) throw format_error(name, where(), "the header has no end_header");
  if (!have_format) throw format_error(name, "header", "no format line");
  return h;
}

// Every element must fit in what is left of the file before anything is
// allocated: a binary element takes at least the sum of its scalar sizes and
// list-count sizes; an ascii value at least two bytes ("0 ").
void check_ply_body_size(const PlyHeader& h, std::size_t file_bytes, const std::string& name) {
  const std::size_t left = file_bytes - h.body_at;
  long double needed = 0;
  for (const auto& e : h.elements) {
    std::size_t min_bytes = 0;
    for (const auto& p : e.properties) {
      if (h.format == PlyFormat::kAscii) min_bytes += 2;
      else min_bytes += p.is_list ? ply_size(p.count_type) : ply_size(p.type);
    }
    needed += static_cast<long double>(e.count) * static_cast<long double>(min_bytes);
  }
  // The very last ascii value needs no separator.
  if (needed > static_cast<long double>(left) + (h.format == PlyFormat::kAscii ? 1 : 0)) {
    throw format_error(name, fmt::format("byte {}", h.body_at),
                       fmt::format("the header's element counts need at least {:.0f} bytes of data, the file has {}",
                                   static_cast<double>(needed), left));
  }
}

// The mesh being read from a PLY body, element by element.
struct PlyMesh {
  Mesh mesh;
  std::vector<Topology::Face> faces;
  std::int64_t num_vertices = -1;  // -1 until the vertex element
};

// Which properties of an element the mesh takes: x, y, z of "vertex", the
// vertex_indices list of "face"; none of any other element.
struct PlyLayout {
  bool is_vertex = false;
  bool is_face = false;
  int xyz[3] = {-1, -1, -1};
  int face_list = -1;
};

// The layout of element `e`, checked against what came before it; sizes the
// vertex positions (counted against the file's size already).
PlyLayout ply_layout(const PlyElement& e, PlyMesh& m, const std::string& name) {
  PlyLayout l;
  l.is_vertex = e.name == "vertex";
  l.is_face = e.name == "face";
  const std::string where = fmt::format("line {}", e.header_line);
  if (l.is_vertex) {
    if (m.num_vertices >= 0) throw format_error(name, where, "a second vertex element");
    for (std::size_t i = 0; i < e.properties.size(); ++i) {
      const auto& p = e.properties[i];
      if (p.is_list) continue;
      if (p.name == "x") l.xyz[0] = static_cast<int>(i);
      if (p.name == "y") l.xyz[1] = static_cast<int>(i);
      if (p.name == "z") l.xyz[2] = static_cast<int>(i);
    }
    if (l.xyz[0] < 0 || l.xyz[1] < 0 || l.xyz[2] < 0) throw format_error(name, where, "the vertex element lacks x, y or z");
    if (e.count > static_cast<std::uint64_t>(std::numeric_limits<std::int32_t>::max())) {
      throw format_error(name, where, fmt::format("{} vertices (at most 2^31 - 1)", e.count));
    }
    m.mesh.positions.resize(static_cast<std::size_t>(e.count) * 3);
    m.num_vertices = static_cast<std::int64_t>(e.count);
  }
  if (l.is_face) {
    if (m.num_vertices < 0) throw format_error(name, where, "the face element comes before the vertex element");
    for (std::size_t i = 0; i < e.properties.size(); ++i) {
      const auto& p = e.properties[i];
      if (p.is_list && (p.name == "vertex_indices" || p.name == "vertex_index") && l.face_list < 0) l.face_list = static_cast<int>(i);
    }
    if (l.face_list < 0) throw format_error(name, where, "the face element has no vertex_indices list");
    if (!ply_is_integer(e.properties[l.face_list].type)) throw format_error(name, where, "vertex_indices must be an integer list");
    m.faces.reserve(static_cast<std::size_t>(e.count));
  }
  return l;
}

// One list property of row `r`: its items read; a face's corners checked and triangulated.
void read_ply_list(PlyBody& body, const PlyProperty& p, bool is_faces, std::uint64_t r, PlyFormat format, PlyMesh& m,
                   std::vector<std::int64_t>& corners, const std::string& name) {
  const double n_d = body.read(p.count_type);
  if (n_d < 0) body.fail(fmt::format("negative list length {}", n_d));
  const auto n = static_cast<std::uint64_t>(n_d);
  // Each item needs at least its size (binary) or one byte (ascii).
  const std::size_t item_min = format == PlyFormat::kAscii ? 1 : ply_size(p.type);
  if (n > body.remaining() / item_min) body.fail(fmt::format("a list of {} items runs past the end of the file", n));
  if (is_faces) corners.clear();
  for (std::uint64_t k = 0; k < n; ++k) {
    const double v = body.read(p.type);
    if (is_faces) corners.push_back(static_cast<std::int64_t>(v));
  }
  if (!is_faces) return;
  const std::string where = fmt::format("face {} (byte {})", r, body.pos());
  for (const std::int64_t c : corners) {
    if (c < 0 || c >= m.num_vertices) {
      throw format_error(name, where, fmt::format("face names vertex {}, outside [0, {}) (PLY indices are 0-based)", c, m.num_vertices));
    }
  }
  add_polygon(corners, corners, m.faces, name, where);
}

// The rows of element `e`, ascii or binary (PlyBody reads either).
void read_ply_rows(PlyBody& body, const PlyElement& e, const PlyLayout& l, PlyFormat format, PlyMesh& m,
                   const std::string& name) {
  if (e.properties.empty()) return;  // nothing stored per element
  std::vector<std::int64_t> corners;
  for (std::uint64_t r = 0; r < e.count; ++r) {
    for (std::size_t i = 0; i < e.properties.size(); ++i) {
      const auto& p = e.properties[i];
      if (p.is_list) {
        read_ply_list(body, p, l.is_face && static_cast<int>(i) == l.face_list, r, format, m, corners, name);
        continue;
      }
      const double v = body.read(p.type);
      if (!l.is_vertex) continue;
      if (!(std::fabs(v) <= std::numeric_limits<float>::max())) {
        body.fail(fmt::format("vertex {} has a coordinate {} that is not a finite float", r, v));
      }
      for (int a = 0; a < 3; ++a) {
        if (l.xyz[a] == static_cast<int>(i)) m.mesh.positions[r * 3 + a] = static_cast<float>(v);
      }
    }
  }
}

}  // namespace

Mesh parse_ply(std::string_view bytes, const std::string& name) {
  const PlyHeader header = parse_ply_header(bytes, name);
  check_ply_body_size(header, bytes.size(), name);
  PlyMesh m;
  PlyBody body(bytes, header.body_at, header.format, name);
  for (const auto& e : header.elements) {
    const PlyLayout layout = ply_layout(e, m, name);
    read_ply_rows(body, e, layout, header.format, m, name);
  }
  if (m.num_vertices < 0) throw format_error(name, "header", "no vertex element");
  m.mesh.topology = Topology(m.num_vertices, std::move(m.faces));
  return std::move(m.mesh);
}

Mesh parse_obj(std::string_view bytes, const std::string& name) {
  Mesh mesh;
  std::vector<Topology::Face> faces;
  // Corners as 0-based ids, resolved as they are read (a negative one
  // against the vertices before it, checked there); positive ones are checked
  // at the end against the final vertex count (a face may precede later
  // vertices). `all_written` keeps each index as the file writes it, for messages.
  std::vector<std::int64_t> corners, written;
  std::vector<std::pair<std::size_t, std::size_t>> face_spans;  // (first corner, line)
  std::vector<std::int64_t> all_corners, all_written;
  std::vector<std::size_t> face_sizes;
  std::size_t pos = 0;
  std::size_t line_no = 0;
  while (pos < bytes.size()) {
    std::size_t end = bytes.find('\n', pos);
    if (end == std::string_view::npos) end = bytes.size();
    std::string_view line = bytes.substr(pos, end - pos);
    pos = end + 1;
    ++line_no;
    const std::size_t hash = line.find('#');
    if (hash != std::string_view::npos) line = line.substr(0, hash);
    const auto words = split_words(line);
    if (words.empty()) continue;
    const auto where = [&] { return fmt::format("line {}", line_no); };
    if (words[0] == "v") {
      if (words.size() < 4) throw format_error(name, where(), "expected 'v x y z'");
      for (int a = 1; a <= 3; ++a) {
        double v = 0;
        auto r = std::from_chars(words[a].data(), words[a].data() + words[a].size(), v);
        if (r.ec != std::errc() || r.ptr != words[a].data() + words[a].size()) {
          throw format_error(name, where(), fmt::format("expected a number, got '{}'", std::string(words[a].substr(0, 32))));
        }
        if (!(std::fabs(v) <= std::numeric_limits<float>::max())) {
          throw format_error(name, where(), fmt::format("coordinate {} is not a finite float", v));
        }
        mesh.positions.push_back(static_cast<float>(v));
      }
      if (mesh.positions.size() / 3 > static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max())) {
        throw format_error(name, where(), "more than 2^31 - 1 vertices");
      }
    } else if (words[0] == "f") {
      if (words.size() < 4) throw format_error(name, where(), fmt::format("a face with {} corners (expected 3 or more)", words.size() - 1));
      const auto count = static_cast<std::int64_t>(mesh.positions.size() / 3);
      for (std::size_t k = 1; k < words.size(); ++k) {
        std::string_view w = words[k];
        const std::size_t slash = w.find('/');
        if (slash != std::string_view::npos) w = w.substr(0, slash);
        long long id = 0;
        auto r = std::from_chars(w.data(), w.data() + w.size(), id);
        if (w.empty() || r.ec != std::errc() || r.ptr != w.data() + w.size() || id == 0) {
          throw format_error(name, where(), fmt::format("expected a vertex index (1-based or negative), got '{}'", std::string(words[k].substr(0, 32))));
        }
        if (id < 0 && count + id < 0) {
          throw format_error(name, where(), fmt::format("face names vertex {} (counted back from the last vertex), but only {} vertices come before this line",
                                                        id, count));
        }
        all_corners.push_back(id > 0 ? id - 1 : count + id);
        all_written.push_back(id);
      }
      face_sizes.push_back(words.size() - 1);
      face_spans.push_back({all_corners.size() - (words.size() - 1), line_no});
    }
    // vt, vn, g, o, s, usemtl, mtllib, l, p and others carry nothing we need.
  }
  const auto num_vertices = static_cast<std::int64_t>(mesh.positions.size() / 3);
  for (std::size_t f = 0; f < face_sizes.size(); ++f) {
    const auto first = static_cast<std::ptrdiff_t>(face_spans[f].first);
    const auto last = first + static_cast<std::ptrdiff_t>(face_sizes[f]);
    corners.assign(all_corners.begin() + first, all_corners.begin() + last);
    written.assign(all_written.begin() + first, all_written.begin() + last);
    const std::string where = fmt::format("line {}", face_spans[f].second);
    for (std::size_t k = 0; k < corners.size(); ++k) {
      if (corners[k] >= num_vertices) {
        throw format_error(name, where, fmt::format("face names vertex {}, but the file has {} vertices (OBJ indices are 1-based)",
                                                    written[k], num_vertices));
      }
    }
    add_polygon(corners, written, faces, name, where);
  }
  mesh.topology = Topology(num_vertices, std::move(faces));
  return mesh;
}

Mesh read_ply(const std::filesystem::path& path, FileDigest* digest) { return parse_ply(read_file(path, digest), path.string()); }
Mesh read_obj(const std::filesystem::path& path, FileDigest* digest) { return parse_obj(read_file(path, digest), path.string()); }

Mesh read_mesh(const std::filesystem::path& path, FileDigest* digest) {
  const std::string ext = ascii_lower(path.extension().string());
  if (ext == ".ply") return read_ply(path, digest);
  if (ext == ".obj") return read_obj(path, digest);
  throw format_error(path.string(), "", fmt::format("unknown mesh extension '{}' (expected .ply or .obj)", ext));
}

namespace {
template <typename T>
void put_le(std::string& out, T value) {
  unsigned char b[sizeof(T)];
  std::memcpy(b, &value, sizeof(T));
  if constexpr (std::endian::native == std::endian::big) std::reverse(b, b + sizeof(T));
  out.append(reinterpret_cast<const char*>(b), sizeof(T));
}

void check_write_args(const std::filesystem::path& path, const std::vector<float>& positions_v3, const Topology& topology,
                      const std::vector<std::uint8_t>& colors_rgb) {
  TB_CHECK(positions_v3.size() % 3 == 0, ShapeError, "{}: positions size {} is not a multiple of 3", path.string(), positions_v3.size());
  const auto v = static_cast<std::int64_t>(positions_v3.size() / 3);
  TB_CHECK(topology.num_vertices() == v || topology.num_faces() == 0, ShapeError,
           "{}: topology has {} vertices, positions {}", path.string(), topology.num_vertices(), v);
  TB_CHECK(colors_rgb.empty() || colors_rgb.size() == positions_v3.size(), ShapeError,
           "{}: colors size {} (expected 0 or {})", path.string(), colors_rgb.size(), positions_v3.size());
}
}  // namespace

void write_ply(const std::filesystem::path& path, const std::vector<float>& positions_v3, const Topology& topology,
               const std::vector<std::uint8_t>& colors_rgb) {
  check_write_args(path, positions_v3, topology, colors_rgb);
  const std::size_t v = positions_v3.size() / 3;
  const bool color = !colors_rgb.empty();
  std::string out = fmt::format("ply\nformat binary_little_endian 1.0\ncomment talkbench\nelement vertex {}\n"
                                "property float x\nproperty float y\nproperty float z\n",
                                v);
  if (color) out += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  out += fmt::format("element face {}\nproperty list uchar int vertex_indices\nend_header\n", topology.num_faces());
  out.reserve(out.size() + v * (color ? 15 : 12) + topology.faces().size() * 13);
  for (std::size_t i = 0; i < v; ++i) {
    for (int a = 0; a < 3; ++a) put_le<float>(out, positions_v3[i * 3 + a]);
    if (color) {
      for (int a = 0; a < 3; ++a) out.push_back(static_cast<char>(colors_rgb[i * 3 + a]));
    }
  }
  for (const auto& f : topology.faces()) {
    out.push_back(3);
    for (int a = 0; a < 3; ++a) put_le<std::int32_t>(out, f[a]);
  }
  write_file_atomic(path, out);
}

void write_obj(const std::filesystem::path& path, const std::vector<float>& positions_v3, const Topology& topology) {
  check_write_args(path, positions_v3, topology, {});
  std::string out;
  const std::size_t v = positions_v3.size() / 3;
  out.reserve(v * 36 + topology.faces().size() * 24);
  for (std::size_t i = 0; i < v; ++i) {
    // {} prints the shortest text that reads back to the same float.
    fmt::format_to(std::back_inserter(out), "v {} {} {}\n", positions_v3[i * 3], positions_v3[i * 3 + 1], positions_v3[i * 3 + 2]);
  }
  for (const auto& f : topology.faces()) fmt::format_to(std::back_inserter(out), "f {} {} {}\n", f[0] + 1, f[1] + 1, f[2] + 1);
  write_file_atomic(path, out);
}

nlohmann::json inspect_mesh(const std::filesystem::path& path) {
  const Mesh mesh = read_mesh(path);
  std::array<float, 3> lo{0, 0, 0}, hi{0, 0, 0};
  for (std::int64_t i = 0; i < mesh.num_vertices(); ++i) {
    for (int a = 0; a < 3; ++a) {
      const float x = mesh.positions[i * 3 + a];
      if (i == 0 || x < lo[a]) lo[a] = x;
      if (i == 0 || x > hi[a]) hi[a] = x;
    }
  }
  const std::string ext = ascii_lower(path.extension().string());
  return nlohmann::json{{"format", ext == ".obj" ? "obj" : "ply"},
                        {"vertices", mesh.num_vertices()},
                        {"faces", mesh.topology.num_faces()},
                        {"bbox", {{lo[0], lo[1], lo[2]}, {hi[0], hi[1], hi[2]}}}};
}

}  // namespace tb
