#pragma once
// Digests of what was read: a file's (or a part's) byte count and its XXH3
// 64-bit hash (xxHash, seed 0), computed on the bytes as they are read.
// A per-sequence result records the digests of every input it read, so a
// rerun reuses it only while every input holds the same bytes (a file
// rewritten with the same size and modification time is noticed).
//
//   FileDigest d;
//   const std::string bytes = read_file("a.npy", &d);   // d.bytes == bytes.size()
//   digest_file("a.npy") == d;                         // the same, read in chunks
//   Xxh3 h; h.update(p, n); h.update(q, m); h.value() == xxh3_64 of p then q
//
// xxh3 of "" is 0x2d06800538d394c2 (xxHash's reference value).

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace tb {

// XXH3_64bits of `size` bytes, seed 0.
std::uint64_t xxh3_64(const void* data, std::size_t size);

// Streaming XXH3_64bits: the hash of the concatenation of every update().
class Xxh3 {
 public:
  Xxh3();
  ~Xxh3();
  Xxh3(const Xxh3&) = delete;
  Xxh3& operator=(const Xxh3&) = delete;
  void update(const void* data, std::size_t size);
  std::uint64_t value() const;
  std::uint64_t bytes() const { return bytes_; }

 private:
  struct State;
  std::unique_ptr<State> state_;
  std::uint64_t bytes_ = 0;
};

struct FileDigest {
  std::string path;         // the file, as the reader named it; a part adds its range ("data_verts.npy[rows 0..99]")
  std::uint64_t bytes = 0;  // bytes hashed
  std::uint64_t xxh3 = 0;   // XXH3_64bits of them
  bool operator==(const FileDigest& other) const = default;
  // "2d06800538d394c2": 16 lower-case hex digits.
  std::string hex() const;
};
using FileDigests = std::vector<FileDigest>;

// The digest of a whole file, read in 1 MiB chunks. Throws IoError naming the
// file when it cannot be opened or read.
FileDigest digest_file(const std::filesystem::path& path);

}  // namespace tb
