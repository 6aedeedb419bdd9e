#pragma once
// Internal to core/digest_sse2.cpp and core/digest_avx2.cpp: the one body of
// an xxh3 kernel (core/digest_kernel.h), from xxHash's header inlined. Each of
// the two files includes it and is compiled with its own instruction set;
// the anonymous namespace gives each its own copy, so the two never merge.

#define XXH_INLINE_ALL
#include <xxhash.h>

#include "core/digest_kernel.h"

namespace tb::detail {
namespace {

Xxh3Kernel this_target_kernel() {
  return {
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
}

}  // namespace
}  // namespace tb::detail
