#include "datasets/formats/ndarray.h"

#include <cmath>
#include <cstring>
#include <limits>

#include "core/error.h"

namespace tb {

namespace {

enum class Kind { kBool, kInt, kUInt, kFloat };

struct DtypeInfo {
  Kind kind;
  std::size_t size;
};

// The supported descriptors, normalised ("<f4", "|u1", ...).
bool lookup_dtype(const std::string& dtype, DtypeInfo* info) {
  static const struct {
    const char* name;
    Kind kind;
    std::size_t size;
  } kTable[] = {
      {"|b1", Kind::kBool, 1},  {"|i1", Kind::kInt, 1},   {"|u1", Kind::kUInt, 1},
      {"<i2", Kind::kInt, 2},   {"<u2", Kind::kUInt, 2},  {"<i4", Kind::kInt, 4},
      {"<u4", Kind::kUInt, 4},  {"<i8", Kind::kInt, 8},   {"<u8", Kind::kUInt, 8},
      {"<f4", Kind::kFloat, 4}, {"<f8", Kind::kFloat, 8},
  };
  for (const auto& e : kTable) {
    if (dtype == e.name) {
      *info = {e.kind, e.size};
      return true;
    }
  }
  return false;
}

DtypeInfo require_dtype(const std::string& dtype) {
  DtypeInfo info{};
  if (!lookup_dtype(dtype, &info)) {
    throw FormatError(fmt::format(
        "unsupported dtype '{}' (supported: <f4 <f8 <i2 <i4 <i8 |u1 <u2 <u4 <u8 |i1 |b1)", dtype));
  }
  return info;
}

template <typename Src>
Src load(const std::byte* p) {
  Src v;
  std::memcpy(&v, p, sizeof(Src));
  return v;
}

template <typename T>
T element(const std::byte* p, const DtypeInfo& info) {
  switch (info.kind) {
    case Kind::kBool:
      return static_cast<T>(load<std::uint8_t>(p) != 0);
    case Kind::kInt:
      switch (info.size) {
        case 1: return static_cast<T>(load<std::int8_t>(p));
        case 2: return static_cast<T>(load<std::int16_t>(p));
        case 4: return static_cast<T>(load<std::int32_t>(p));
        default: return static_cast<T>(load<std::int64_t>(p));
      }
    case Kind::kUInt:
      switch (info.size) {
        case 1: return static_cast<T>(load<std::uint8_t>(p));
        case 2: return static_cast<T>(load<std::uint16_t>(p));
        case 4: return static_cast<T>(load<std::uint32_t>(p));
        default: return static_cast<T>(load<std::uint64_t>(p));
      }
    case Kind::kFloat:
      if (info.size == 4) return static_cast<T>(load<float>(p));
      return static_cast<T>(load<double>(p));
  }
  return T{};
}

}  // namespace

std::int64_t NdArray::element_count() const {
  std::int64_t n = 1;
  for (const std::int64_t d : shape) {
    TB_CHECK(d >= 0, FormatError, "negative dimension {} in an array shape", d);
    TB_CHECK(!__builtin_mul_overflow(n, d, &n), FormatError, "array shape overflows 64 bits");
  }
  return n;
}

std::size_t NdArray::item_size() const { return require_dtype(dtype).size; }

template <typename T>
std::vector<T> NdArray::to_vector() const {
  const DtypeInfo info = require_dtype(dtype);
  const std::int64_t n = element_count();
  TB_CHECK(static_cast<std::size_t>(n) <= nbytes / info.size && nbytes == static_cast<std::size_t>(n) * info.size,
           FormatError, "array of {} elements of '{}' needs {} bytes, holds {}", n, dtype,
           static_cast<std::size_t>(n) * info.size, nbytes);
  std::vector<T> out(static_cast<std::size_t>(n));
  if (n == 0) return out;
  if (!fortran_order || shape.size() < 2) {
    for (std::size_t i = 0; i < out.size(); ++i) out[i] = element<T>(data + i * info.size, info);
    return out;
  }
  // Fortran order: walk memory in order (first index fastest) and place each
  // element at its row-major position.
  const std::size_t ndim = shape.size();
  std::vector<std::int64_t> c_stride(ndim, 1);
  for (std::size_t k = ndim - 1; k-- > 0;) c_stride[k] = c_stride[k + 1] * shape[k + 1];
  std::vector<std::int64_t> index(ndim, 0);
  std::int64_t c_pos = 0;
  for (std::int64_t i = 0; i < n; ++i) {
    out[static_cast<std::size_t>(c_pos)] = element<T>(data + static_cast<std::size_t>(i) * info.size, info);
    for (std::size_t k = 0; k < ndim; ++k) {
      if (++index[k] < shape[k]) {
        c_pos += c_stride[k];
        break;
      }
      c_pos -= c_stride[k] * (shape[k] - 1);
      index[k] = 0;
    }
  }
  return out;
}

template <typename T>
NdArray NdArray::from_vector(const std::vector<T>& values, std::vector<std::int64_t> shape) {
  NdArray a;
  a.dtype = dtype_of<T>();
  a.shape = std::move(shape);
  TB_CHECK(static_cast<std::size_t>(a.element_count()) == values.size(), ShapeError,
           "from_vector: shape holds {} elements, got {} values", a.element_count(), values.size());
  auto buffer = std::make_shared<std::vector<T>>(values);
  a.data = reinterpret_cast<const std::byte*>(buffer->data());
  a.nbytes = values.size() * sizeof(T);
  a.owner = std::move(buffer);
  return a;
}

template <> const char* dtype_of<float>() { return "<f4"; }
template <> const char* dtype_of<double>() { return "<f8"; }
template <> const char* dtype_of<std::int64_t>() { return "<i8"; }
template <> const char* dtype_of<std::int32_t>() { return "<i4"; }
template <> const char* dtype_of<std::int16_t>() { return "<i2"; }
template <> const char* dtype_of<std::uint8_t>() { return "|u1"; }
template <> const char* dtype_of<std::uint16_t>() { return "<u2"; }

bool is_supported_dtype(const std::string& dtype) {
  DtypeInfo info{};
  return lookup_dtype(dtype, &info);
}

std::string normalise_dtype(const std::string& descr) {
  if (descr == "O" || descr == "|O" || descr == "O8" || descr == "<O" || descr == "=O") return "|O";
  if (descr.size() < 2) return descr;
  char order = descr[0];
  std::string code = descr.substr(1);
  if (order != '<' && order != '>' && order != '|' && order != '=') {
    order = '=';
    code = descr;
  }
  const bool single = code.size() == 2 && code[1] == '1';
  if (single) return "|" + code;
  if (order == '=' || order == '|') order = '<';  // this library runs on little-endian hosts
  return std::string(1, order) + code;
}

float half_to_float(std::uint16_t h) {
  const std::uint32_t sign = static_cast<std::uint32_t>(h & 0x8000u) << 16;
  const std::uint32_t exp = (h >> 10) & 0x1Fu, mant = h & 0x3FFu;
  float f;
  if (exp == 0) {
    f = std::ldexp(static_cast<float>(mant), -24);  // zero and subnormals
  } else if (exp == 31) {
    f = mant == 0 ? std::numeric_limits<float>::infinity() : std::numeric_limits<float>::quiet_NaN();
  } else {
    f = std::ldexp(static_cast<float>(mant | 0x400u), static_cast<int>(exp) - 25);
  }
  std::uint32_t bits;
  std::memcpy(&bits, &f, 4);
  bits |= sign;
  std::memcpy(&f, &bits, 4);
  return f;
}

float bf16_to_float(std::uint16_t b) {
  const std::uint32_t bits = static_cast<std::uint32_t>(b) << 16;
  float f;
  std::memcpy(&f, &bits, 4);
  return f;
}

#define TB_NDARRAY_INSTANTIATE(T)                                                    \
  template std::vector<T> NdArray::to_vector<T>() const;                             \
  template NdArray NdArray::from_vector<T>(const std::vector<T>&, std::vector<std::int64_t>);
TB_NDARRAY_INSTANTIATE(float)
TB_NDARRAY_INSTANTIATE(double)
TB_NDARRAY_INSTANTIATE(std::int64_t)
TB_NDARRAY_INSTANTIATE(std::int32_t)
TB_NDARRAY_INSTANTIATE(std::int16_t)
TB_NDARRAY_INSTANTIATE(std::uint8_t)
TB_NDARRAY_INSTANTIATE(std::uint16_t)
#undef TB_NDARRAY_INSTANTIATE

}  // namespace tb
