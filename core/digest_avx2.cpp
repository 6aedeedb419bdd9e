// XXH3_64bits for AVX2 (this file is compiled with -mavx2; used only where the CPU has it) (core/digest_kernel.h).
#include "core/digest_kernel_body.h"

namespace tb::detail {

const Xxh3Kernel& xxh3_avx2_kernel() {
  static const Xxh3Kernel k = this_target_kernel();
  return k;
}

}  // namespace tb::detail
