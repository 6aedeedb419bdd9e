#pragma once
// The .npy format, versions 1.0, 2.0 and 3.0.
//
// Layout: magic "\x93NUMPY", major, minor, header length (uint16 for 1.0,
// uint32 for 2.0 and 3.0), an ASCII (3.0: UTF-8) Python dict literal
// {'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), } padded with
// spaces and a newline to a multiple of 64 bytes, then the raw data.
//
// Supported dtypes: f4 f8 i4 i8 u1 u2 (little-endian or '|'; also i1 i2 u4
// u8 b1, see ndarray.h); others ('>f4', '<c16', '<U3', structured) are
// refused with a FormatError that names the dtype. Headers longer than 1 MiB
// are refused. Every header field is
// validated, and the data size must match the file size exactly, so a header
// that claims 10^12 elements fails before anything is allocated.

#include <filesystem>
#include <string_view>

#include "core/atomic_file.h"
#include "core/digest.h"
#include "core/vertex_sequence.h"
#include "datasets/formats/ndarray.h"
#include "datasets/formats/pickle.h"

namespace tb {

struct NpyHeader {
  int major = 1;
  int minor = 0;
  std::string dtype;
  bool fortran_order = false;
  std::vector<std::int64_t> shape;
  std::size_t data_offset = 0;  // bytes from the start of the file
};

// Parses and validates the header of a file. Throws FormatError (file, byte
// offset, what was expected) or IoError.
NpyHeader read_npy_header(const std::filesystem::path& path);

// Reads the whole file into memory in one read (never mapped: a file that
// shrinks meanwhile is a FormatError, not a signal). With `digest`, its byte
// count and xxh3, hashed as read (core/digest.h). An object array (dtype '|O', a pickle
// after the header, as numpy writes dicts) is handed to the safe pickle
// reader, so a refused global is named (torch._utils._rebuild_tensor_v2);
// when it parses, read_npy still throws FormatError, since an NdArray holds
// numbers only: "a.npy: byte 128: holds Python objects (dtype '|O'), not a
// numeric array; talkbench reads numeric arrays only: save it with numpy as a
// float array (...)".
NdArray read_npy(const std::filesystem::path& path, FileDigest* digest = nullptr);
// The same from bytes in memory (`name` stands for the file in messages).
NdArray parse_npy(std::string_view bytes, const std::string& name);
// The pickled payload of an object array (dtype '|O'), read by the safe
// pickle reader: a 0-d array gives its element, an n-d one a flat list in the
// file's order. Throws FormatError for a numeric array ("holds a numeric
// array (dtype '<f4', shape (2, 3)), not the pickled Python objects ...").
Pickle read_npy_object(const std::filesystem::path& path);
// Every `step`-th row of the first axis (rows 0, step, 2 step, ...) of a
// C-order npy file, read with pread into a pooled buffer (core/buffer_pool.h):
// VOCAset's 60 fps files at 30 fps read half their bytes. With `digest`, the
// header and the rows read are hashed ("<file>[rows 0, 2, 4, ...]"). step 1 is
// read_npy. Throws as NpyRowReader and read_rows do.
NdArray read_npy_every_nth(const std::filesystem::path& path, std::int64_t step, FileDigest* digest = nullptr);

// Rows of the first axis of a C-order npy file, read on demand with pread
// into the caller's buffer: an 8 GB file (VOCAset's data_verts.npy) costs
// only the rows read. Nothing is mapped, so a file that shrinks while it is
// read is a FormatError naming the rows, never SIGBUS.
//
//   NpyRowReader r("data_verts.npy");           // (N, 5023, 3) float32
//   std::vector<float> frame(r.row_bytes() / 4);
//   r.read_rows(7, 1, reinterpret_cast<std::byte*>(frame.data()));
//
// The constructor validates the header (FormatError as read_npy_header; an
// object array is refused as read_npy refuses it, naming a refused global;
// unsupported dtypes, 0-d arrays and Fortran-order arrays of more than one
// dimension are refused) and keeps the file open.
class NpyRowReader {
 public:
  explicit NpyRowReader(const std::filesystem::path& path);
  ~NpyRowReader();
  NpyRowReader(const NpyRowReader&) = delete;
  NpyRowReader& operator=(const NpyRowReader&) = delete;

  const NpyHeader& header() const { return header_; }
  const std::filesystem::path& path() const { return path_; }
  std::int64_t rows() const { return header_.shape.front(); }
  std::size_t row_bytes() const { return row_bytes_; }
  // Rows [first, first + count) into `out` (count * row_bytes() bytes), fed to
  // `hash` when given. Throws ShapeError outside [0, rows()), FormatError when
  // the file holds fewer bytes than its header promised, IoError.
  void read_rows(std::int64_t first, std::int64_t count, std::byte* out, Xxh3* hash = nullptr) const;

 private:
  std::filesystem::path path_;
  NpyHeader header_;
  std::size_t row_bytes_ = 0;
  int fd_ = -1;
};

// Writes an array atomically, format 1.0 (2.0 when the header needs it),
// header padded to 64 bytes as numpy does; `fortran_order` is written as
// given. dtype: any supported one ("<f4", "<f8", "<i8", ...).
void write_npy(const std::filesystem::path& path, const NdArray& array, Durability durability = Durability::kDurable);
void write_npy(const std::filesystem::path& path, const float* data, const std::vector<std::int64_t>& shape,
               Durability durability = Durability::kDurable);

// Interprets a float32 C-order array of shape (T, 3V) or (T, V, 3) as a
// sequence without copying (a view sharing the array's owner); other dtypes
// or Fortran order are converted into an owned copy. Throws ShapeError naming
// `what` on any other shape.
VertexSequence to_vertex_sequence(const NdArray& array, double fps, const std::string& units,
                                  const std::string& what);

}  // namespace tb
