#pragma once
// Opening what a user names as input. talkbench reads regular files only: a
// FIFO would block the open or the read forever (no writer, or one that never
// ends), a character device (/dev/zero, /dev/urandom) would be read without
// end, and a socket or a folder is no file at all. Every reader opens its
// input through these, so each refusal is one line, before a byte is read.
//
//   InputFile f = open_input_file("pred/a.npy");     // fd(), size_bytes()
//   std::string t = read_input_text("lips.txt", kMaxTextInputBytes);
//
// Throws IoError naming the file and what it is ("a FIFO (named pipe)",
// "a character device", "a socket", "a folder"), or why it cannot be opened.

#include <cstdint>
#include <filesystem>
#include <string>

namespace tb {

struct FileDigest;

// The most a text input without a length field of its own may hold (vertex
// lists, transcripts, JSON configurations, TextGrids): far beyond any real
// one (FLAME's largest mask list is 40 kB, a long TextGrid 1 MB).
inline constexpr std::uint64_t kMaxTextInputBytes = std::uint64_t{256} << 20;

// "a FIFO (named pipe)", "a character device", ...; "" for a regular file.
// `mode` is a stat st_mode.
std::string non_regular_kind(unsigned mode);

// Throws IoError unless `path` (symbolic links followed) is a regular file.
// Opens nothing, so a FIFO is refused without blocking. Example message:
// "in.npy: is a FIFO (named pipe), not a regular file; talkbench reads only regular files".
void require_regular_file(const std::filesystem::path& path);
// The message require_regular_file would throw, "" for a regular file: for a
// listing that skips an entry with its reason instead of stopping.
std::string regular_file_problem(const std::filesystem::path& path);

// An open regular file (read only, close-on-exec), closed by the destructor.
class InputFile {
 public:
  InputFile() = default;
  InputFile(int fd, std::uint64_t size_bytes) : fd_(fd), size_bytes_(size_bytes) {}
  InputFile(InputFile&& o) noexcept : fd_(o.fd_), size_bytes_(o.size_bytes_) { o.fd_ = -1; }
  InputFile& operator=(InputFile&& o) noexcept;
  InputFile(const InputFile&) = delete;
  InputFile& operator=(const InputFile&) = delete;
  ~InputFile();
  int fd() const { return fd_; }
  // The size fstat gave at the open.
  std::uint64_t size_bytes() const { return size_bytes_; }
  // Gives up ownership (the caller closes it).
  int release();

 private:
  int fd_ = -1;
  std::uint64_t size_bytes_ = 0;
};

// Opens `path` without blocking (O_NONBLOCK, cleared after the check), then
// refuses anything but a regular file. Throws IoError.
InputFile open_input_file(const std::filesystem::path& path);

// One read(2), or pread(2) at `offset`, retried when a signal interrupts it
// (EINTR): the bytes read, 0 at the end of the file, or -1 with errno set.
// Every read loop of talkbench goes through these two.
long read_retrying(int fd, void* out, std::size_t n);
long pread_retrying(int fd, void* out, std::size_t n, std::uint64_t offset);

// Reads `n` bytes at `offset` of an open file with pread (retried on EINTR);
// fewer only at the end of the file. Returns how many were read. Throws
// IoError "<name>: read failed: ..." (`name` names the file).
std::size_t read_at(int fd, void* out, std::size_t n, std::uint64_t offset, const std::string& name);

// The whole file, which must be a regular file of at most `max_bytes`
// (checked before reading: "lips.txt: 5368709120 bytes; a text input holds at
// most 268435456"). With `digest`, its byte count and xxh3. Throws IoError.
std::string read_input_text(const std::filesystem::path& path, std::uint64_t max_bytes = kMaxTextInputBytes,
                            FileDigest* digest = nullptr);

}  // namespace tb
