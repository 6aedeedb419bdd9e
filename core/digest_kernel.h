#pragma once
// Internal to core/digest.cpp: XXH3_64bits compiled twice from xxHash's
// header (Debian's libxxhash-dev, XXH_INLINE_ALL), once for SSE2 and once for
// AVX2 (digest_avx2.cpp is built with -mavx2); digest.cpp picks one at run
// time. Both give the same hashes (xxHash's results do not depend on the
// vector width). A state is made and used by one kernel only.

#include <cstddef>
#include <cstdint>

namespace tb::detail {

struct Xxh3Kernel {
  std::uint64_t (*hash)(const void* data, std::size_t size);
  void* (*create)();                                          // a reset streaming state
  void (*update)(void* state, const void* data, std::size_t size);
  std::uint64_t (*digest)(const void* state);
  void (*destroy)(void* state);
};

const Xxh3Kernel& xxh3_sse2_kernel();
const Xxh3Kernel& xxh3_avx2_kernel();

}  // namespace tb::detail
