// XXH3_64bits for AVX2 (this file is compiled with -mavx2; used only where the CPU has it) (core/digest_kernel.h).
#define XXH_INLINE_ALL
#include <xxhash.h>

#include "core/digest_kernel.h"

namespace tb::detail {

const Xxh3Kernel& xxh3_avx2_kernel() {
  static const Xxh3Kernel k = {
      [](const void* data, std::size_t size) -> std::uint64_t { return XXH3_64bits(data, size); },
      []() -> void* {
        XXH3_state_t* s = XXH3_createState();
        if (s != nullptr) XXH3_64bits_reset(s);
        return s;
      },
      [](void* s, const void* data, std::size_t size) { XXH3_64bits_update(static_cast<XXH3_state_t*>(s), data, size); },
      [](const void* s) -> std::uint64_t { return XXH3_64bits_digest(static_cast<const XXH3_state_t*>(s)); },
      [](void* s) { XXH3_freeState(static_cast<XXH3_state_t*>(s)); },
  };
  return k;
}

}  // namespace tb::detail
