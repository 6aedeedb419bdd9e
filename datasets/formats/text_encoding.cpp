#include "datasets/formats/text_encoding.h"

namespace tb {

void append_utf8(std::string& out, std::uint32_t cp) {
  if (cp < 0x80) {
    out += static_cast<char>(cp);
  } else if (cp < 0x800) {
    out += static_cast<char>(0xC0 | (cp >> 6));
    out += static_cast<char>(0x80 | (cp & 0x3F));
  } else if (cp < 0x10000) {
    out += static_cast<char>(0xE0 | (cp >> 12));
    out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
    out += static_cast<char>(0x80 | (cp & 0x3F));
  } else {
    out += static_cast<char>(0xF0 | (cp >> 18));
    out += static_cast<char>(0x80 | ((cp >> 12) & 0x3F));
    out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
    out += static_cast<char>(0x80 | (cp & 0x3F));
  }
}

std::string latin1_to_utf8(std::string_view bytes) {
  std::string out;
  out.reserve(bytes.size() + bytes.size() / 8);
  for (const char c : bytes) append_utf8(out, static_cast<unsigned char>(c));
  return out;
}

bool utf8_to_latin1(std::string_view text, std::string* out) {
  out->clear();
  out->reserve(text.size());
  for (std::size_t i = 0; i < text.size(); ++i) {
    const auto c = static_cast<unsigned char>(text[i]);
    if (c < 0x80) {
      *out += static_cast<char>(c);
      continue;
    }
    // U+0080..U+00FF are C2 80..C3 BF.
    if ((c != 0xC2 && c != 0xC3) || i + 1 >= text.size()) return false;
    const auto cc = static_cast<unsigned char>(text[++i]);
    if ((cc & 0xC0) != 0x80) return false;
    *out += static_cast<char>(((c & 0x03) << 6) | (cc & 0x3F));
  }
  return true;
}

Utf16Text utf16_to_utf8(std::string_view bytes, bool big_endian) {
  Utf16Text r;
  if (bytes.size() % 2 != 0) {
    r.problem = Utf16Problem::kOddLength;
    r.problem_byte = bytes.size() - 1;
    return r;
  }
  r.utf8.reserve(bytes.size());
  const auto unit = [&](std::size_t i) -> std::uint32_t {
    const auto a = static_cast<unsigned char>(bytes[i]);
    const auto b = static_cast<unsigned char>(bytes[i + 1]);
    return big_endian ? (std::uint32_t{a} << 8 | b) : (std::uint32_t{b} << 8 | a);
  };
  for (std::size_t i = 0; i < bytes.size(); i += 2) {
    std::uint32_t cp = unit(i);
    if (cp >= 0xD800 && cp <= 0xDBFF) {
      if (i + 3 >= bytes.size() || unit(i + 2) < 0xDC00 || unit(i + 2) > 0xDFFF) {
        r.problem = Utf16Problem::kUnpairedHigh;
        r.problem_byte = i;
        return r;
      }
      cp = 0x10000 + ((cp - 0xD800) << 10) + (unit(i + 2) - 0xDC00);
      i += 2;
    } else if (cp >= 0xDC00 && cp <= 0xDFFF) {
      r.problem = Utf16Problem::kUnpairedLow;
      r.problem_byte = i;
      return r;
    }
    append_utf8(r.utf8, cp);
  }
  return r;
}

SniffedEncoding sniff_text_encoding(std::string_view head) {
  const auto byte = [&](std::size_t i) { return static_cast<unsigned char>(head[i]); };
  if (head.size() >= 3 && byte(0) == 0xEF && byte(1) == 0xBB && byte(2) == 0xBF) return {TextEncoding::kUtf8, 3};
  if (head.size() >= 2 && byte(0) == 0xFF && byte(1) == 0xFE) return {TextEncoding::kUtf16Le, 2};
  if (head.size() >= 2 && byte(0) == 0xFE && byte(1) == 0xFF) return {TextEncoding::kUtf16Be, 2};
  if (head.size() >= 4) {
    const auto ascii = [](unsigned char c) { return c >= 0x01 && c <= 0x7F; };
    if (ascii(byte(0)) && byte(1) == 0 && ascii(byte(2)) && byte(3) == 0) return {TextEncoding::kUtf16Le, 0};
    if (byte(0) == 0 && ascii(byte(1)) && byte(2) == 0 && ascii(byte(3))) return {TextEncoding::kUtf16Be, 0};
  }
  return {TextEncoding::kUtf8, 0};
}

}  // namespace tb
