#include "core/digest.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <vector>

#include <fmt/format.h>

#include "core/digest_kernel.h"
#include "core/error.h"
#include "core/input_file.h"

namespace tb {

namespace {
// AVX2 where the CPU has it (about twice SSE2's speed here), chosen once.
const detail::Xxh3Kernel& kernel() {
  static const detail::Xxh3Kernel& k =
      __builtin_cpu_supports("avx2") ? detail::xxh3_avx2_kernel() : detail::xxh3_sse2_kernel();
  return k;
}
}  // namespace

std::uint64_t xxh3_64(const void* data, std::size_t size) { return kernel().hash(data, size); }

struct Xxh3::State {
  void* s = kernel().create();
  ~State() {
    if (s != nullptr) kernel().destroy(s);
  }
};

Xxh3::Xxh3() : state_(std::make_unique<State>()) {
  if (state_->s == nullptr) throw std::bad_alloc();
}
Xxh3::~Xxh3() = default;

void Xxh3::update(const void* data, std::size_t size) {
  kernel().update(state_->s, data, size);
  bytes_ += size;
}

std::uint64_t Xxh3::value() const { return kernel().digest(state_->s); }

std::string FileDigest::hex() const { return fmt::format("{:016x}", xxh3); }

FileDigest digest_file(const std::filesystem::path& path) {
  const InputFile file = open_input_file(path);  // a FIFO or a device is refused here
  const int fd = file.fd();
  Xxh3 h;
  std::vector<char> buffer(std::size_t{1} << 20);
  for (;;) {
    const long n = read_retrying(fd, buffer.data(), buffer.size());
    if (n < 0) throw IoError(fmt::format("{}: read failed: {}", path.string(), std::strerror(errno)));
    if (n == 0) break;
    h.update(buffer.data(), static_cast<std::size_t>(n));
  }
  return FileDigest{path.string(), h.bytes(), h.value()};
}

}  // namespace tb
