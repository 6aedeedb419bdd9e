#include "core/input_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <algorithm>
#include <cstring>

#include <fmt/format.h>

#include "core/digest.h"
#include "core/error.h"

namespace tb {

std::string non_regular_kind(unsigned mode) {
  if (S_ISREG(mode)) return "";
  if (S_ISFIFO(mode)) return "a FIFO (named pipe)";
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISSOCK(mode)) return "a socket";
  if (S_ISDIR(mode)) return "a folder";
  return "not a regular file";
}

namespace {
std::string refusal(const std::filesystem::path& path, const std::string& kind) {
  return fmt::format("{}: is {}, not a regular file; talkbench reads only regular files", path.string(), kind);
}
}  // namespace

std::string regular_file_problem(const std::filesystem::path& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    return fmt::format("{}: cannot open for reading: {}", path.string(), std::strerror(errno));
  }
  const std::string kind = non_regular_kind(st.st_mode);
  return kind.empty() ? "" : refusal(path, kind);
}

void require_regular_file(const std::filesystem::path& path) {
  const std::string problem = regular_file_problem(path);
  if (!problem.empty()) throw IoError(problem);
}

InputFile& InputFile::operator=(InputFile&& o) noexcept {
  if (this != &o) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = o.fd_;
    size_bytes_ = o.size_bytes_;
    o.fd_ = -1;
  }
  return *this;
}

InputFile::~InputFile() {
  if (fd_ >= 0) ::close(fd_);
}

int InputFile::release() {
  const int fd = fd_;
  fd_ = -1;
  return fd;
}

InputFile open_input_file(const std::filesystem::path& path) {
  // O_NONBLOCK: opening a FIFO without a writer would block here.
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0) throw IoError(fmt::format("{}: cannot open for reading: {}", path.string(), std::strerror(errno)));
  InputFile f(fd, 0);
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    throw IoError(fmt::format("{}: cannot read: {}", path.string(), std::strerror(errno)));
  }
  const std::string kind = non_regular_kind(st.st_mode);
  if (!kind.empty()) throw IoError(refusal(path, kind));
  const int flags = ::fcntl(fd, F_GETFL);
  if (flags >= 0) ::fcntl(fd, F_SETFL, flags & ~O_NONBLOCK);
  return InputFile(f.release(), static_cast<std::uint64_t>(st.st_size));
}

long read_retrying(int fd, void* out, std::size_t n) {
  for (;;) {
    const ssize_t r = ::read(fd, out, n);
    if (r >= 0 || errno != EINTR) return static_cast<long>(r);
  }
}

long pread_retrying(int fd, void* out, std::size_t n, std::uint64_t offset) {
  for (;;) {
    const ssize_t r = ::pread(fd, out, n, static_cast<off_t>(offset));
    if (r >= 0 || errno != EINTR) return static_cast<long>(r);
  }
}

std::size_t read_at(int fd, void* out, std::size_t n, std::uint64_t offset, const std::string& name) {
  std::size_t done = 0;
  while (done < n) {
    const long r = pread_retrying(fd, static_cast<char*>(out) + done, n - done, offset + done);
    if (r < 0) throw IoError(fmt::format("{}: read failed: {}", name, std::strerror(errno)));
    if (r == 0) break;
    done += static_cast<std::size_t>(r);
  }
  return done;
}

std::string read_input_text(const std::filesystem::path& path, std::uint64_t max_bytes, FileDigest* digest) {
  const InputFile f = open_input_file(path);
  auto too_big = [&](std::uint64_t bytes) {
    return IoError(fmt::format("{}: {} bytes; a text input holds at most {}", path.string(), bytes, max_bytes));
  };
  if (f.size_bytes() > max_bytes) throw too_big(f.size_bytes());
  // One allocation of the size fstat gave, then read to the end (a file that
  // grew while it is read is read whole, up to the cap).
  std::string out(static_cast<std::size_t>(f.size_bytes()), '\0');
  std::size_t done = 0;
  for (;;) {
    if (done == out.size()) {
      if (done >= max_bytes) {
        char extra = 0;
        const long n = read_retrying(f.fd(), &extra, 1);
        if (n > 0) throw too_big(done + 1);
        if (n == 0) break;
        throw IoError(fmt::format("{}: read failed: {}", path.string(), std::strerror(errno)));
      }
      out.resize(static_cast<std::size_t>(std::min<std::uint64_t>(max_bytes, std::max<std::size_t>(4096, out.size() * 2))));
    }
    const long n = read_retrying(f.fd(), out.data() + done, out.size() - done);
    if (n < 0) throw IoError(fmt::format("{}: read failed: {}", path.string(), std::strerror(errno)));
    if (n == 0) break;
    done += static_cast<std::size_t>(n);
  }
  out.resize(done);
  if (digest != nullptr) *digest = FileDigest{path.string(), done, xxh3_64(out.data(), out.size())};
  return out;
}

}  // namespace tb
