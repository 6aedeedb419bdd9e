// libFuzzer target for the text front end (speech/text_norm.h, speech/g2p.h):
// any bytes either give words of a-z and inner apostrophes, each with CMU
// phones, or throw ConfigError (invalid UTF-8). Anything else is a finding.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <string_view>

#include "core/alignment.h"
#include "core/error.h"
#include "speech/g2p.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size > 512) return 0;  // transcripts are sentences; keeps each run fast
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    for (const tb::Pronunciation& p : tb::g2p(text)) {
      if (p.word.empty() || p.word.front() == '\'' || p.word.back() == '\'' || p.phones.empty()) std::abort();
      for (char c : p.word)
        if (!((c >= 'a' && c <= 'z') || c == '\'')) std::abort();
      for (const auto& ph : p.phones) {
        const std::string base = tb::phone_base(ph);
        bool known = false;
        for (const auto& a : tb::arpabet_phones()) known = known || a == base;
        if (!known) std::abort();
      }
    }
  } catch (const tb::ConfigError&) {
  }
  return 0;
}
