#pragma once
// NdArray: an n-dimensional array as numpy stores it (npy files, pickled
// arrays): a dtype descriptor, a shape, the memory order and the raw bytes.
//
// dtype descriptors are numpy's: "<f4" "<f8" "<i4" "<i8" "|u1" "<u2" (and
// "|b1" "|i1" "<i2" "<u4" "<u8", which pickles also carry: VOCAset's audio is
// int16). The bytes are little-endian as read; an
// NdArray may own them or view memory kept alive by `owner` (a mapped file).
//
// Example:
//   NdArray a = NdArray::from_vector<float>({1, 2, 3, 4}, {2, 2});
//   a.to_vector<double>() == {1, 2, 3, 4}; a.element_count() == 4

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace tb {

struct NdArray {
  std::string dtype;                 // numpy descriptor, e.g. "<f4"
  std::vector<std::int64_t> shape;   // () for a 0-d array
  bool fortran_order = false;
  std::shared_ptr<const void> owner; // keeps `data` alive
  const std::byte* data = nullptr;
  std::size_t nbytes = 0;

  std::int64_t element_count() const;
  // 4 for "<f4", ...; throws FormatError on an unsupported dtype.
  std::size_t item_size() const;

  // Elements converted to T in C (row-major) order, whatever the source dtype
  // and memory order. Throws FormatError on an unsupported dtype.
  template <typename T>
  std::vector<T> to_vector() const;

  // An owned array of T ("<f4" for float, "<f8" double, "<i8" int64, "<i4"
  // int32, "|u1" uint8, "<u2" uint16) in C order.
  template <typename T>
  static NdArray from_vector(const std::vector<T>& values, std::vector<std::int64_t> shape);
};

// "<f4" etc. for a C++ element type (float double int64 int32 int16 uint8 uint16).
template <typename T>
const char* dtype_of();

// True for the descriptors listed above (normalised spelling).
bool is_supported_dtype(const std::string& dtype);
// numpy's spelling variants to one: "=f4" and "|f4" -> "<f4", "<u1" -> "|u1",
// "f8" -> "<f8", "O" and "O8" -> "|O" (Python objects); ">f4" stays (and is
// unsupported).
std::string normalise_dtype(const std::string& descr);

// The float an IEEE 754 half (binary16: 1 sign, 5 exponent, 10 mantissa bits;
// float16 of torch and safetensors' F16) stands for, exactly:
//   e = bits 14..10, m = bits 9..0, s = (-1)^bit 15
//   e = 0:       s * m * 2^-24                  (zero and subnormals)
//   e = 31:      s * infinity (m = 0), NaN otherwise
//   otherwise:   s * (1024 + m) * 2^(e - 25)
// Example: half_to_float(0x3C00) == 1.0f, half_to_float(0x7BFF) == 65504.0f,
// half_to_float(0x0001) == 2^-24, half_to_float(0xC000) == -2.0f.
float half_to_float(std::uint16_t h);
// The float a bfloat16 (the top 16 bits of a float: 1 sign, 8 exponent, 7
// mantissa bits; torch's BFloat16, safetensors' BF16) stands for, exactly:
// the float whose bits are b << 16.
// Example: bf16_to_float(0x3F80) == 1.0f, bf16_to_float(0xC040) == -3.0f.
float bf16_to_float(std::uint16_t b);

}  // namespace tb
