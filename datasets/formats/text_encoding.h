#pragma once
// Text encodings the readers meet: strict UTF-8 (RFC 3629), UTF-16 LE/BE and
// latin-1 (ISO 8859-1), converted to and from UTF-8. These functions throw
// nothing: they say where input went wrong, and each reader words its own
// FormatError with the file and the byte offset or line (core/error.h).

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "core/strings.h"

namespace tb {

// Appends code point `cp` to `out` as 1 to 4 UTF-8 bytes:
//   cp < 0x80: 0xxxxxxx;  < 0x800: 110xxxxx 10xxxxxx;
//   < 0x10000: 1110xxxx + 2 continuation bytes;  else 11110xxx + 3.
// cp must be at most U+10FFFF and not a surrogate (U+D800..U+DFFF): callers
// check that, nothing is checked here.
// Example: 0x41 appends "A"; 0xE9 appends "\xC3\xA9"; 0x20AC appends
// "\xE2\x82\xAC"; 0x1F600 appends "\xF0\x9F\x98\x80".
void append_utf8(std::string& out, std::uint32_t cp);

// invalid_utf8_at and is_valid_utf8 are in core/strings.h.

// Latin-1 bytes to UTF-8: each byte b becomes code point U+00bb (bytes below
// 0x80 stay as they are, the others take two bytes). Never fails.
// Example: "caf\xE9" gives "caf\xC3\xA9"; "\xFF" gives "\xC3\xBF".
std::string latin1_to_utf8(std::string_view bytes);

// UTF-8 text back to latin-1 bytes, the inverse of latin1_to_utf8: true and
// `out` set when every character is at most U+00FF; false (out unspecified)
// for a character above it or a malformed two-byte sequence.
// Example: "caf\xC3\xA9" gives "caf\xE9"; "\xE2\x82\xAC" (U+20AC) gives false.
bool utf8_to_latin1(std::string_view text, std::string* out);

// Why utf16_to_utf8 stopped.
enum class Utf16Problem {
  kNone,          // decoded to the end
  kOddLength,     // the byte count is odd (nothing decoded)
  kUnpairedHigh,  // a high surrogate D800..DBFF not followed by a low one
  kUnpairedLow,   // a low surrogate DC00..DFFF without a high one before it
};

// The outcome of utf16_to_utf8.
struct Utf16Text {
  std::string utf8;                            // the text, or the part before the problem
  Utf16Problem problem = Utf16Problem::kNone;  // kNone when all of the input decoded
  std::size_t problem_byte = 0;                // offset in the input of the bad unit; kOddLength: the last byte
  bool ok() const { return problem == Utf16Problem::kNone; }
};

// UTF-16 code units (two bytes each, little- or big-endian, no BOM: strip it
// first) to UTF-8. A surrogate pair (hi, lo) is the code point
//   0x10000 + ((hi - 0xD800) << 10) + (lo - 0xDC00).
// Stops at the first problem (see Utf16Problem) and says where.
// Example: LE "\x41\x00\x3D\xD8\x00\xDE" is "A" + U+1F600 ("A\xF0\x9F\x98\x80");
// LE "\x41\x00\x3D\xD8" stops with kUnpairedHigh at byte 2, utf8 "A".
Utf16Text utf16_to_utf8(std::string_view bytes, bool big_endian);

// The encoding of a text file, told from its first bytes.
enum class TextEncoding { kUtf8, kUtf16Le, kUtf16Be };
struct SniffedEncoding {
  TextEncoding encoding = TextEncoding::kUtf8;
  std::size_t bom_bytes = 0;  // bytes to skip before the text: 3, 2 or 0
};

// A BOM decides: EF BB BF is UTF-8, FF FE UTF-16 LE, FE FF UTF-16 BE. Without
// one, text whose first two characters are ASCII (U+0001..U+007F) in UTF-16
// is UTF-16: a NUL in every other byte of the first four, "F\0i\0" LE,
// "\0F\0i" BE (UTF-8 text holds no NUL there). Anything else is UTF-8, BOM 0.
// Example: "\xFF\xFEF\0" gives {kUtf16Le, 2}; "F\0i\0l\0" gives {kUtf16Le, 0};
// "\0F\0i" gives {kUtf16Be, 0}; "File" and "F\0" give {kUtf8, 0}.
SniffedEncoding sniff_text_encoding(std::string_view head);

}  // namespace tb
