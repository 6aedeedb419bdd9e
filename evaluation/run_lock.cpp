#include "evaluation/run_lock.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <system_error>

#include <fmt/format.h>

#include "core/error.h"
#include "evaluation/run_dir.h"

namespace tb {

namespace fs = std::filesystem;

RunLock::RunLock(const fs::path& run_dir, const std::string& what) {
  std::error_code ec;
  fs::create_directories(run_dir, ec);
  if (ec) throw IoError(fmt::format("{}: cannot create the run folder: {}", run_dir.string(), ec.message()));
  const fs::path file = RunDir(run_dir).lock_file();
  fd_ = ::open(file.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0)
    throw IoError(fmt::format("{}: cannot write in the run folder: {}", run_dir.string(), std::strerror(errno)));
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    const int err = errno;
    char buf[256] = {};
    const ssize_t n = ::pread(fd_, buf, sizeof buf - 1, 0);
    std::string holder = n > 0 ? std::string(buf, static_cast<std::size_t>(n)) : std::string("pid unknown");
    while (!holder.empty() && (holder.back() == '\n' || holder.back() == ' ')) holder.pop_back();
    ::close(fd_);
    fd_ = -1;
    if (err == EWOULDBLOCK)
      throw IoError(fmt::format("{}: in use by another talkbench run ({}); wait for it to end or give another --out",
                                run_dir.string(), holder));
    throw IoError(fmt::format("{}: cannot lock {}: {}", run_dir.string(), file.string(), std::strerror(err)));
  }
  const std::string line = fmt::format("pid {}, {}\n", ::getpid(), what);
  if (::ftruncate(fd_, 0) != 0 || ::pwrite(fd_, line.data(), line.size(), 0) != static_cast<ssize_t>(line.size())) {
    const int err = errno;
    ::close(fd_);
    fd_ = -1;
    throw IoError(fmt::format("{}: cannot write in the run folder: {}", run_dir.string(), std::strerror(err)));
  }
}

RunLock::~RunLock() {
  if (fd_ >= 0) ::close(fd_);  // closing releases the lock; the file stays for the next run
}

}  // namespace tb
