// libFuzzer target for the safetensors reader (datasets/formats/safetensors.h):
// any bytes parse and every tensor reads within the file, or FormatError.
#include <cstddef>
#include <cstdint>
#include <string>

#include "core/error.h"
#include "datasets/formats/safetensors.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const tb::SafeTensors st = tb::SafeTensors::parse(std::string(reinterpret_cast<const char*>(data), size), "fuzz");
    for (const auto& t : st.tensors()) {
      const tb::NdArray a = st.tensor(t.name);
      if (a.element_count() > 0 && a.element_count() < 4096) (void)a.to_vector<double>();
    }
  } catch (const tb::FormatError&) {
  }
  return 0;
}
