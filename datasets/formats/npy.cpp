#include "datasets/formats/npy.h"

#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <limits>
#include <optional>

#include <fmt/ranges.h>

#include "core/atomic_file.h"
#include "core/buffer_pool.h"
#include "core/error.h"
#include "core/input_file.h"
#include "datasets/formats/text_encoding.h"

namespace tb {

namespace {

constexpr std::size_t kMaxHeaderBytes = 1 << 20;
constexpr char kMagic[] = "\x93NUMPY";

// A recursive-descent reader of the header's Python dict literal.
class HeaderParser {
 public:
  HeaderParser(std::string_view text, std::size_t base, const std::string& name)
      : text_(text), base_(base), name_(name) {}

  NpyHeader parse() {
    NpyHeader h;
    bool have_descr = false, have_order = false, have_shape = false;
    expect('{');
    while (true) {
      skip_space();
      if (peek() == '}') {
        ++pos_;
        break;
      }
      const std::size_t key_at = pos_;
      const std::string key = string_literal();
      expect(':');
      skip_space();
      if (key == "descr") {
        if (peek() == '[') fail(pos_, "structured dtypes (a list 'descr') are not supported");
        const std::size_t at = pos_;
        h.dtype = string_literal();
        descr_at_ = at;
        have_descr = true;
      } else if (key == "fortran_order") {
        h.fortran_order = boolean();
        have_order = true;
      } else if (key == "shape") {
        h.shape = shape();
        have_shape = true;
      } else {
        fail(key_at, fmt::format("unexpected header key '{}' (expected descr, fortran_order, shape)", key));
      }
      skip_space();
      if (peek() == ',') {
        ++pos_;
        continue;
      }
      expect('}');
      break;
    }
    skip_space();
    if (pos_ != text_.size()) fail(pos_, "unexpected text after the header dict");
    if (!have_descr || !have_order || !have_shape) {
      fail(0, "the header dict needs the keys 'descr', 'fortran_order' and 'shape'");
    }
    return h;
  }

  std::size_t descr_at() const { return base_ + descr_at_; }

  [[noreturn]] void fail(std::size_t at, const std::string& what) const {
    throw format_error(name_, fmt::format("byte {}", base_ + at), what);
  }

 private:
  char peek() const { return pos_ < text_.size() ? text_[pos_] : '\0'; }
  void skip_space() {
    while (pos_ < text_.size() && (text_[pos_] == ' ' || text_[pos_] == '\t' || text_[pos_] == '\n' || text_[pos_] == '\r')) {
      ++pos_;
    }
  }
  void expect(char c) {
    skip_space();
    if (peek() != c) fail(pos_, fmt::format("expected '{}' in the header dict", c));
    ++pos_;
  }
  std::string string_literal() {
    skip_space();
    const char quote = peek();
    if (quote != '\'' && quote != '"') fail(pos_, "expected a quoted string in the header dict");
    const std::size_t start = ++pos_;
    while (pos_ < text_.size() && text_[pos_] != quote) {
      if (text_[pos_] == '\\') fail(pos_, "escapes in header strings are not supported");
      ++pos_;
    }
    if (pos_ >= text_.size()) fail(start - 1, "unterminated string in the header dict");
    return std::string(text_.substr(start, pos_++ - start));
  }
  bool boolean() {
    if (text_.substr(pos_, 4) == "True") {
      pos_ += 4;
      return true;
    }
    if (text_.substr(pos_, 5) == "False") {
      pos_ += 5;
      return false;
    }
    fail(pos_, "expected True or False for 'fortran_order'");
  }
  std::vector<std::int64_t> shape() {
    std::vector<std::int64_t> dims;
    expect('(');
    while (true) {
      skip_space();
      if (peek() == ')') {
        ++pos_;
        break;
      }
      if (peek() < '0' || peek() > '9') fail(pos_, "expected a non-negative integer in 'shape'");
      std::int64_t v = 0;
      while (peek() >= '0' && peek() <= '9') {
        if (__builtin_mul_overflow(v, 10, &v) || __builtin_add_overflow(v, peek() - '0', &v)) {
          fail(pos_, "a dimension in 'shape' overflows 64 bits");
        }
        ++pos_;
      }
      if (peek() == 'L') ++pos_;  // Python 2 long
      dims.push_back(v);
      if (dims.size() > 64) fail(pos_, "more than 64 dimensions in 'shape'");
      skip_space();
      if (peek() == ',') {
        ++pos_;
        continue;
      }
      expect(')');
      break;
    }
    return dims;
  }

  std::string_view text_;
  std::size_t base_;
  const std::string& name_;
  std::size_t pos_ = 0;
  std::size_t descr_at_ = 0;
};

// Parses the header in `head` (the file's first bytes, possibly all of it) of
// a file of `file_size` bytes.
NpyHeader parse_npy_header(std::string_view head, std::uint64_t file_size, const std::string& name) {
  if (head.size() < 8 || head.substr(0, 6) != std::string_view(kMagic, 6)) {
    throw format_error(name, "byte 0", "expected the magic \\x93NUMPY (not an npy file)");
  }
  NpyHeader h;
  h.major = static_cast<unsigned char>(head[6]);
  h.minor = static_cast<unsigned char>(head[7]);
  if (h.major < 1 || h.major > 3 || h.minor != 0) {
    throw format_error(name, "byte 6", fmt::format("unsupported npy version {}.{} (expected 1.0, 2.0 or 3.0)", h.major, h.minor));
  }
  const std::size_t prefix = h.major == 1 ? 10 : 12;
  if (head.size() < prefix) throw format_error(name, "byte 8", "truncated before the header length");
  std::uint64_t hlen = 0;
  if (h.major == 1) {
    hlen = static_cast<unsigned char>(head[8]) | (static_cast<unsigned>(static_cast<unsigned char>(head[9])) << 8);
  } else {
    for (int k = 3; k >= 0; --k) hlen = (hlen << 8) | static_cast<unsigned char>(head[8 + static_cast<std::size_t>(k)]);
  }
  if (hlen > kMaxHeaderBytes) {
    throw format_error(name, "byte 8", fmt::format("header length {} exceeds the limit of {} bytes", hlen, kMaxHeaderBytes));
  }
  if (prefix + hlen > file_size || prefix + hlen > head.size()) {
    throw format_error(name, "byte 8",
                       fmt::format("truncated: the header claims {} bytes, the file has {} after byte {}", hlen,
                                   file_size < prefix ? 0 : file_size - prefix, prefix));
  }
  const std::string_view text = head.substr(prefix, static_cast<std::size_t>(hlen));
  if (h.major < 3) {
    for (std::size_t i = 0; i < text.size(); ++i) {
      if (static_cast<unsigned char>(text[i]) >= 0x80) {
        throw format_error(name, fmt::format("byte {}", prefix + i),
                           fmt::format("non-ASCII byte 0x{:02x} in an npy {}.0 header", static_cast<unsigned char>(text[i]), h.major));
      }
    }
  } else {
    const std::size_t bad = invalid_utf8_at(text);
    if (bad != std::string_view::npos) throw format_error(name, fmt::format("byte {}", prefix + bad), "invalid UTF-8 in the npy 3.0 header");
  }
  HeaderParser parser(text, prefix, name);
  NpyHeader parsed = parser.parse();
  h.fortran_order = parsed.fortran_order;
  h.shape = std::move(parsed.shape);
  h.data_offset = prefix + static_cast<std::size_t>(hlen);
  const std::string descr = parsed.dtype;
  h.dtype = normalise_dtype(descr);
  const std::uint64_t data_bytes = file_size - h.data_offset;
  if (h.dtype == "|O") return h;  // a pickle follows; its length is its own
  if (!is_supported_dtype(h.dtype)) {
    throw format_error(name, fmt::format("byte {}", parser.descr_at()),
                       fmt::format("unsupported dtype '{}' (supported: <f4 <f8 <i4 <i8 |u1 <u2, also <i2 <u4 <u8 |i1 |b1)", descr));
  }
  NdArray probe;
  probe.dtype = h.dtype;
  probe.shape = h.shape;
  std::int64_t count = 0;
  try {
    count = probe.element_count();
  } catch (const FormatError&) {
    throw format_error(name, "header", fmt::format("the shape {} overflows 64 bits", fmt::join(h.shape, " x ")));
  }
  std::uint64_t need = 0;
  if (__builtin_mul_overflow(static_cast<std::uint64_t>(count), static_cast<std::uint64_t>(probe.item_size()), &need)) {
    throw format_error(name, "header", fmt::format("the shape {} overflows 64 bits in bytes", fmt::join(h.shape, " x ")));
  }
  if (need != data_bytes) {
    throw format_error(name, fmt::format("byte {}", h.data_offset),
                       fmt::format("the header's shape ({}) of '{}' needs {} data bytes, the file holds {}",
                                   fmt::join(h.shape, ", "), h.dtype, need, data_bytes));
  }
  return h;
}

NdArray array_from(const NpyHeader& h, std::shared_ptr<const void> owner, const std::byte* data, std::size_t nbytes) {
  NdArray a;
  a.dtype = h.dtype;
  a.shape = h.shape;
  a.fortran_order = h.fortran_order;
  a.owner = std::move(owner);
  a.data = data;
  a.nbytes = nbytes;
  return a;
}

// An object array read as numbers: the payload goes through the safe pickle
// reader first, so a refused global inside it is what the user is told.
[[noreturn]] void refuse_object(const std::string& name, std::string_view payload, std::size_t offset) {
  parse_pickle(payload, fmt::format("{} (object payload at byte {})", name, offset));
  throw format_error(name, fmt::format("byte {}", offset),
                     "holds Python objects (dtype '|O'), not a numeric array; talkbench reads numeric arrays only: "
                     "save it with numpy as a float array (np.save(path, np.asarray(x, dtype=np.float32)))");
}

std::string header_text(const NdArray& a, int* major) {
  std::string shape = "(";
  for (std::size_t i = 0; i < a.shape.size(); ++i) {
    shape += fmt::format("{}{}", i ? ", " : "", a.shape[i]);
  }
  if (a.shape.size() == 1) shape += ",";
  shape += ")";
  std::string dict = fmt::format("{{'descr': '{}', 'fortran_order': {}, 'shape': {}, }}", a.dtype,
                                 a.fortran_order ? "True" : "False", shape);
  *major = 1;
  std::size_t prefix = 10;
  if ((prefix + dict.size() + 1 + 63) / 64 * 64 - prefix > 65535) {
    *major = 2;
    prefix = 12;
  }
  const std::size_t total = (prefix + dict.size() + 1 + 63) / 64 * 64;
  dict.append(total - prefix - dict.size() - 1, ' ');
  dict += '\n';
  return dict;
}

}  // namespace

NpyHeader read_npy_header(const std::filesystem::path& path) {
  const InputFile fd = open_input_file(path);  // a FIFO or a device is refused here, before a read
  const std::uint64_t size = fd.size_bytes();
  std::string head(static_cast<std::size_t>(std::min<std::uint64_t>(size, 12)), '\0');
  read_at(fd.fd(), reinterpret_cast<std::byte*>(head.data()), head.size(), 0, path.string());
  if (head.size() >= 12 && head.substr(0, 6) == std::string_view(kMagic, 6)) {
    const int major = static_cast<unsigned char>(head[6]);
    std::uint64_t hlen = 0;
    if (major == 1) {
      hlen = static_cast<unsigned char>(head[8]) | (static_cast<unsigned>(static_cast<unsigned char>(head[9])) << 8);
    } else {
      for (int k = 3; k >= 0; --k) hlen = (hlen << 8) | static_cast<unsigned char>(head[8 + static_cast<std::size_t>(k)]);
    }
    const std::uint64_t want = std::min<std::uint64_t>(size, 12 + std::min<std::uint64_t>(hlen, kMaxHeaderBytes));
    head.resize(static_cast<std::size_t>(want));
    read_at(fd.fd(), reinterpret_cast<std::byte*>(head.data()), head.size(), 0, path.string());
  }
  return parse_npy_header(head, size, path.string());
}

NdArray parse_npy(std::string_view bytes, const std::string& name) {
  const NpyHeader h = parse_npy_header(bytes, bytes.size(), name);
  const std::string_view data = bytes.substr(h.data_offset);
  if (h.dtype == "|O") refuse_object(name, data, h.data_offset);
  auto buffer = std::make_shared<std::string>(data);
  const auto* p = reinterpret_cast<const std::byte*>(buffer->data());
  return array_from(h, std::move(buffer), p, data.size());
}

NdArray read_npy(const std::filesystem::path& path, FileDigest* digest) {
  const std::string name = path.string();
  const InputFile fd = open_input_file(path);
  const std::uint64_t size = fd.size_bytes();
  // One read of the whole file into a buffer that is not zero-filled; the
  // header is parsed from it and the array views it.
  const auto total = static_cast<std::size_t>(size);
  std::shared_ptr<std::byte[]> buffer = pooled_buffer(total);
  // Read in 1 MiB pieces, each hashed while it is still in the cache.
  constexpr std::size_t kPiece = std::size_t{1} << 20;
  std::optional<Xxh3> hash;
  if (digest != nullptr) hash.emplace();
  for (std::size_t at = 0; at < total; at += kPiece) {
    const std::size_t n = std::min(kPiece, total - at);
    if (read_at(fd.fd(), buffer.get() + at, n, at, name) != n)
      throw format_error(name, "", "the file shrank while it was read");
    if (hash) hash->update(buffer.get() + at, n);
  }
  if (digest != nullptr) *digest = FileDigest{name, total, total ? hash->value() : xxh3_64("", 0)};
  const NpyHeader h =
      parse_npy_header(std::string_view(reinterpret_cast<const char*>(buffer.get()), total), size, name);
  const std::size_t nbytes = total - static_cast<std::size_t>(h.data_offset);
  const std::byte* p = buffer.get() + h.data_offset;
  if (h.dtype == "|O") refuse_object(name, std::string_view(reinterpret_cast<const char*>(p), nbytes), h.data_offset);
  return array_from(h, std::move(buffer), p, nbytes);
}

Pickle read_npy_object(const std::filesystem::path& path) {
  const std::string name = path.string();
  const NpyHeader h = read_npy_header(path);
  if (h.dtype != "|O") {
    throw format_error(name, fmt::format("byte {}", h.data_offset),
                       fmt::format("holds a numeric array (dtype '{}', shape ({})), not the pickled Python objects "
                                   "(dtype '|O', as np.save writes a dict) expected here",
                                   h.dtype, fmt::join(h.shape, ", ")));
  }
  const std::string bytes = read_file(path);
  return parse_pickle(std::string_view(bytes).substr(h.data_offset),
                      fmt::format("{} (object payload at byte {})", name, h.data_offset));
}

NpyRowReader::NpyRowReader(const std::filesystem::path& path) : path_(path) {
  const std::string name = path.string();
  header_ = read_npy_header(path);
  if (header_.dtype == "|O") {
    const std::string bytes = read_file(path);
    refuse_object(name, std::string_view(bytes).substr(std::min(bytes.size(), header_.data_offset)),
                  header_.data_offset);
  }
  TB_CHECK(is_supported_dtype(header_.dtype), FormatError, "{}: dtype '{}' is not supported", name, header_.dtype);
  if (header_.shape.empty()) throw format_error(name, "", "a 0-d array has no rows");
  if (header_.fortran_order && header_.shape.size() > 1)
    throw format_error(name, "", "Fortran order: its rows are not contiguous; save it in C order to read it by rows");
  NdArray probe;
  probe.dtype = header_.dtype;
  row_bytes_ = probe.item_size();
  for (std::size_t k = 1; k < header_.shape.size(); ++k) row_bytes_ *= static_cast<std::size_t>(header_.shape[k]);
  fd_ = open_input_file(path).release();
}

NdArray read_npy_every_nth(const std::filesystem::path& path, std::int64_t step, FileDigest* digest) {
  TB_CHECK(step >= 1, ShapeError, "{}: step {} must be >= 1", path.string(), step);
  if (step == 1) return read_npy(path, digest);
  const NpyRowReader rows(path);
  const NpyHeader& h = rows.header();
  const std::int64_t kept = (rows.rows() + step - 1) / step;
  const std::size_t row = rows.row_bytes();
  std::shared_ptr<std::byte[]> buffer = pooled_buffer(static_cast<std::size_t>(kept) * row);
  Xxh3 hash;
  if (digest != nullptr) {  // the header too: a changed shape or dtype changes the digest
    std::string head(h.data_offset, '\0');
    const InputFile fd = open_input_file(path);
    if (read_at(fd.fd(), reinterpret_cast<std::byte*>(head.data()), head.size(), 0, path.string()) != head.size())
      throw format_error(path.string(), "", "the file shrank while it was read");
    hash.update(head.data(), head.size());
  }
  for (std::int64_t k = 0; k < kept; ++k)
    rows.read_rows(k * step, 1, buffer.get() + static_cast<std::size_t>(k) * row, digest != nullptr ? &hash : nullptr);
  if (digest != nullptr)
    *digest = FileDigest{fmt::format("{}[rows 0, {}, {}, ...]", path.string(), step, 2 * step), hash.bytes(), hash.value()};
  NdArray a;
  a.dtype = h.dtype;
  a.shape = h.shape;
  a.shape[0] = kept;
  a.fortran_order = h.fortran_order;
  a.owner = buffer;
  a.data = buffer.get();
  a.nbytes = static_cast<std::size_t>(kept) * row;
  return a;
}

NpyRowReader::~NpyRowReader() {
  if (fd_ >= 0) ::close(fd_);
}

void NpyRowReader::read_rows(std::int64_t first, std::int64_t count, std::byte* out, Xxh3* hash) const {
  const std::string name = path_.string();
  TB_CHECK(first >= 0 && count >= 0 && first + count <= rows(), ShapeError, "{}: rows [{}, {}) outside its {} rows",
           name, first, first + count, rows());
  const std::size_t n = static_cast<std::size_t>(count) * row_bytes_;
  const std::uint64_t at = header_.data_offset + static_cast<std::uint64_t>(first) * row_bytes_;
  if (read_at(fd_, out, n, at, name) != n)
    throw format_error(name, fmt::format("byte {}", at), fmt::format("the file shrank while rows {}..{} were read",
                                                                      first, first + count - 1));
  if (hash != nullptr) hash->update(out, n);
}

void write_npy(const std::filesystem::path& path, const NdArray& array, Durability durability) {
  TB_CHECK(is_supported_dtype(array.dtype), FormatError, "{}: write_npy: unsupported dtype '{}'", path.string(), array.dtype);
  const std::int64_t count = array.element_count();
  TB_CHECK(static_cast<std::size_t>(count) * array.item_size() == array.nbytes, ShapeError,
           "{}: write_npy: shape needs {} bytes, the array holds {}", path.string(),
           static_cast<std::size_t>(count) * array.item_size(), array.nbytes);
  int major = 1;
  const std::string header = header_text(array, &major);
  std::string prefix(kMagic, 6);
  prefix += static_cast<char>(major);
  prefix += '\0';
  const std::size_t hlen = header.size();
  prefix += static_cast<char>(hlen & 0xFF);
  prefix += static_cast<char>((hlen >> 8) & 0xFF);
  if (major >= 2) {
    prefix += static_cast<char>((hlen >> 16) & 0xFF);
    prefix += static_cast<char>((hlen >> 24) & 0xFF);
  }
  std::string bytes;
  bytes.reserve(prefix.size() + header.size() + array.nbytes);
  bytes += prefix;
  bytes += header;
  if (array.nbytes) bytes.append(reinterpret_cast<const char*>(array.data), array.nbytes);
  write_file_atomic(path, bytes, durability);
}

void write_npy(const std::filesystem::path& path, const float* data, const std::vector<std::int64_t>& shape,
               Durability durability) {
  NdArray a;
  a.dtype = "<f4";
  a.shape = shape;
  a.data = reinterpret_cast<const std::byte*>(data);
  a.nbytes = static_cast<std::size_t>(a.element_count()) * sizeof(float);
  write_npy(path, a, durability);
}

VertexSequence to_vertex_sequence(const NdArray& array, double fps, const std::string& units, const std::string& what) {
  std::int64_t frames = 0, vertices = 0;
  if (array.shape.size() == 2 && array.shape[1] % 3 == 0) {
    frames = array.shape[0];
    vertices = array.shape[1] / 3;
  } else if (array.shape.size() == 3 && array.shape[2] == 3) {
    frames = array.shape[0];
    vertices = array.shape[1];
  } else {
    throw ShapeError(fmt::format("{}: expected an array of shape (T, 3V) or (T, V, 3), got ({})", what,
                                 fmt::join(array.shape, ", ")));
  }
  const bool aligned = reinterpret_cast<std::uintptr_t>(array.data) % alignof(float) == 0;
  if (array.dtype == "<f4" && !array.fortran_order && aligned) {
    const std::size_t need = static_cast<std::size_t>(array.element_count()) * sizeof(float);
    TB_CHECK(array.nbytes == need, ShapeError, "{}: array holds {} bytes, its shape needs {}", what, array.nbytes, need);
    return VertexSequence::view(reinterpret_cast<const float*>(array.data), frames, vertices, fps, units, array.owner);
  }
  const std::vector<float> values = array.to_vector<float>();
  VertexSequence seq(frames, vertices, fps, units);
  if (!values.empty()) std::memcpy(seq.mutable_data(), values.data(), values.size() * sizeof(float));
  return seq;
}

}  // namespace tb
