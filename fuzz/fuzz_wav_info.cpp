// libFuzzer target for the WAV header walker that lists dataset audio
// without reading samples (datasets/formats/wav.h parse_wav_info).
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "core/error.h"
#include "datasets/formats/wav.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  try {
    const tb::WavInfo w = tb::parse_wav_info(bytes, "fuzz.wav");
    (void)w.duration_s();
  } catch (const tb::FormatError&) {
  }
  return 0;
}
