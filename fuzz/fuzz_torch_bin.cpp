// libFuzzer target for the torch.save reader (datasets/formats/torch_bin.h):
// any bytes parse into tensors whose every element lies within the input, or
// raise FormatError.
#include <cstddef>
#include <cstdint>
#include <string>

#include "core/error.h"
#include "datasets/formats/torch_bin.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const auto sd = tb::parse_torch_state_dict(std::string(reinterpret_cast<const char*>(data), size), "fuzz");
    for (const auto& [name, a] : sd) {
      if (a.element_count() < 4096) (void)a.to_vector<double>();
    }
  } catch (const tb::FormatError&) {
  }
  return 0;
}
