#pragma once
// Atomic file writes: write to a temporary file beside the target, flush and
// fsync it, then rename it over the target. A reader sees the old file or the
// new one, never half of one; an interrupted writer leaves the old file.
//
// Example:
//   write_file_atomic("out/summary.json", json.dump(2));
//   AtomicFile f("out/metrics.csv"); f.stream() << "a,b\n"; f.commit();
//
// Throws IoError naming the path when the directory cannot be written.

#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>

namespace tb {

// How hard a write tries to last:
//   kDurable      the temporary file is fsynced before the rename: the file
//                 survives a power loss or an OS crash (summaries, reports);
//   kResumePoint  no fsync: the file survives kill -9 and any crash of the
//                 process (the kernel holds it), and a power loss may lose it
//                 or leave it empty, which a reader treats as absent (the
//                 per-sequence results and maps of a score run: losing one
//                 means scoring that sequence again).
enum class Durability { kDurable, kResumePoint };

void write_file_atomic(const std::filesystem::path& path, std::string_view contents,
                       Durability durability = Durability::kDurable);
void write_file_atomic(const std::filesystem::path& path, const void* data, std::size_t size,
                       Durability durability = Durability::kDurable);

struct FileDigest;
// Reads a whole file; throws IoError naming it when it cannot be read. With
// `digest`, also its byte count and xxh3, hashed as it is read (core/digest.h).
std::string read_file(const std::filesystem::path& path, FileDigest* digest = nullptr);

class AtomicFile {
 public:
  // Creates parent directories as needed.
  explicit AtomicFile(std::filesystem::path path, bool binary = true);
  ~AtomicFile();  // discards the temporary file unless commit() ran
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  std::ofstream& stream() { return out_; }
  const std::filesystem::path& temp_path() const { return temp_; }
  // Flush, fsync, rename. Throws IoError when any step fails.
  void commit();

 private:
  std::filesystem::path path_;
  std::filesystem::path temp_;
  std::ofstream out_;
  bool committed_ = false;
};

}  // namespace tb
