// XXH3_64bits for any x86-64 (SSE2) (core/digest_kernel.h).
#include "core/digest_kernel_body.h"

namespace tb::detail {

const Xxh3Kernel& xxh3_sse2_kernel() {
  static const Xxh3Kernel k = this_target_kernel();
  return k;
}

}  // namespace tb::detail
