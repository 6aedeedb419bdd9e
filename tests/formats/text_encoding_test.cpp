#include "datasets/formats/text_encoding.h"

#include <cstdint>
#include <string>
#include <string_view>

#include <gtest/gtest.h>

namespace tb {
namespace {

constexpr std::size_t kNpos = std::string_view::npos;

// Bytes with embedded NULs from a literal.
template <std::size_t N>
std::string bytes(const char (&s)[N]) {
  return std::string(s, N - 1);
}

std::string utf8_of(std::uint32_t cp) {
  std::string out;
  append_utf8(out, cp);
  return out;
}

TEST(TextEncoding, AppendUtf8HeaderExamplesAndBoundaries) {
  EXPECT_EQ(utf8_of(0x41), "A");
  EXPECT_EQ(utf8_of(0xE9), "\xC3\xA9");
  EXPECT_EQ(utf8_of(0x20AC), "\xE2\x82\xAC");
  EXPECT_EQ(utf8_of(0x1F600), "\xF0\x9F\x98\x80");
  EXPECT_EQ(utf8_of(0x00), bytes("\x00"));
  EXPECT_EQ(utf8_of(0x7F), "\x7F");
  EXPECT_EQ(utf8_of(0x80), "\xC2\x80");
  EXPECT_EQ(utf8_of(0x7FF), "\xDF\xBF");
  EXPECT_EQ(utf8_of(0x800), "\xE0\xA0\x80");
  EXPECT_EQ(utf8_of(0xFFFF), "\xEF\xBF\xBF");
  EXPECT_EQ(utf8_of(0x10000), "\xF0\x90\x80\x80");
  EXPECT_EQ(utf8_of(0x10FFFF), "\xF4\x8F\xBF\xBF");
  std::string s = "x";
  append_utf8(s, 0x259);
  EXPECT_EQ(s, "x\xC9\x99");  // appends, keeps what was there
}

TEST(TextEncoding, InvalidUtf8HeaderExamples) {
  EXPECT_EQ(invalid_utf8_at("ab\xC0\xAF"), 2u);
  EXPECT_EQ(invalid_utf8_at("h\xC3\xA9"), kNpos);
  EXPECT_EQ(invalid_utf8_at("\xE2\x82"), 0u);
  EXPECT_TRUE(is_valid_utf8("caf\xC3\xA9"));
  EXPECT_FALSE(is_valid_utf8("\xED\xA0\x80"));
}

TEST(TextEncoding, ValidUtf8AtEveryLengthBoundary) {
  EXPECT_EQ(invalid_utf8_at(""), kNpos);
  EXPECT_EQ(invalid_utf8_at(bytes("a\x00z")), kNpos);
  EXPECT_EQ(invalid_utf8_at("\x7F"), kNpos);
  EXPECT_EQ(invalid_utf8_at("\xC2\x80"), kNpos);          // U+0080
  EXPECT_EQ(invalid_utf8_at("\xDF\xBF"), kNpos);          // U+07FF
  EXPECT_EQ(invalid_utf8_at("\xE0\xA0\x80"), kNpos);      // U+0800
  EXPECT_EQ(invalid_utf8_at("\xED\x9F\xBF"), kNpos);      // U+D7FF, just below the surrogates
  EXPECT_EQ(invalid_utf8_at("\xEE\x80\x80"), kNpos);      // U+E000, just above them
  EXPECT_EQ(invalid_utf8_at("\xEF\xBF\xBF"), kNpos);      // U+FFFF
  EXPECT_EQ(invalid_utf8_at("\xF0\x90\x80\x80"), kNpos);  // U+10000
  EXPECT_EQ(invalid_utf8_at("\xF4\x8F\xBF\xBF"), kNpos);  // U+10FFFF
}

TEST(TextEncoding, OverlongFormsAreInvalid) {
  EXPECT_EQ(invalid_utf8_at("\xC0\x80"), 0u);              // U+0000 in two bytes
  EXPECT_EQ(invalid_utf8_at("\xC1\xBF"), 0u);              // U+007F in two bytes
  EXPECT_EQ(invalid_utf8_at("\xE0\x80\x80"), 0u);          // U+0000 in three
  EXPECT_EQ(invalid_utf8_at("\xE0\x9F\xBF"), 0u);          // U+07FF in three
  EXPECT_EQ(invalid_utf8_at("\xF0\x80\x80\x80"), 0u);      // U+0000 in four
  EXPECT_EQ(invalid_utf8_at("\xF0\x8F\xBF\xBF"), 0u);      // U+FFFF in four
  EXPECT_EQ(invalid_utf8_at("ok \xC3\xA9\xC0\xAF"), 5u);   // the offset of the lead byte
}

TEST(TextEncoding, SurrogatesAreInvalid) {
  EXPECT_EQ(invalid_utf8_at("\xED\xA0\x80"), 0u);              // U+D800
  EXPECT_EQ(invalid_utf8_at("\xED\xAF\xBF"), 0u);              // U+DBFF
  EXPECT_EQ(invalid_utf8_at("\xED\xB0\x80"), 0u);              // U+DC00
  EXPECT_EQ(invalid_utf8_at("ab\xED\xBF\xBF"), 2u);            // U+DFFF
  EXPECT_EQ(invalid_utf8_at("\xED\xA0\xBD\xED\xB8\x80"), 0u);  // CESU-8 pair for U+1F600
}

TEST(TextEncoding, AboveU10FFFFIsInvalid) {
  EXPECT_EQ(invalid_utf8_at("\xF4\x90\x80\x80"), 0u);  // U+110000
  EXPECT_EQ(invalid_utf8_at("\xF7\xBF\xBF\xBF"), 0u);  // U+1FFFFF
  EXPECT_EQ(invalid_utf8_at("a\xF8\x88\x80\x80\x80"), 1u);  // a five-byte lead
  EXPECT_EQ(invalid_utf8_at("a\xFE"), 1u);
  EXPECT_EQ(invalid_utf8_at("a\xFF"), 1u);
}

TEST(TextEncoding, TruncatedAndStraySequencesAreInvalid) {
  EXPECT_EQ(invalid_utf8_at("\xC3"), 0u);
  EXPECT_EQ(invalid_utf8_at("abc\xF0\x9F\x98"), 3u);  // three of four bytes at the end
  EXPECT_EQ(invalid_utf8_at("\xE2\x82" "A"), 0u);     // cut short by a non-continuation byte
  EXPECT_EQ(invalid_utf8_at("\xC3\x28"), 0u);
  EXPECT_EQ(invalid_utf8_at("\x80"), 0u);             // a continuation byte without a lead
  EXPECT_EQ(invalid_utf8_at("\xC3\xA9\xA9"), 2u);     // one continuation byte too many
}

TEST(TextEncoding, Latin1HeaderExamples) {
  EXPECT_EQ(latin1_to_utf8("caf\xE9"), "caf\xC3\xA9");
  EXPECT_EQ(latin1_to_utf8("\xFF"), "\xC3\xBF");
  EXPECT_EQ(latin1_to_utf8(""), "");
  std::string back;
  EXPECT_TRUE(utf8_to_latin1("caf\xC3\xA9", &back));
  EXPECT_EQ(back, "caf\xE9");
  EXPECT_FALSE(utf8_to_latin1("\xE2\x82\xAC", &back));  // U+20AC
}

TEST(TextEncoding, Latin1RoundTripOfAllBytes) {
  std::string all;
  for (int b = 0; b < 256; ++b) all += static_cast<char>(b);
  const std::string utf8 = latin1_to_utf8(all);
  EXPECT_EQ(utf8.size(), 128u + 2u * 128u);
  EXPECT_EQ(utf8.substr(0, 128), all.substr(0, 128));
  EXPECT_EQ(utf8.substr(128, 4), "\xC2\x80\xC2\x81");
  EXPECT_EQ(utf8.substr(utf8.size() - 2), "\xC3\xBF");
  EXPECT_TRUE(is_valid_utf8(utf8));
  std::string back = "stale";
  ASSERT_TRUE(utf8_to_latin1(utf8, &back));
  EXPECT_EQ(back, all);
}

TEST(TextEncoding, Utf8ToLatin1RefusesWhatLatin1CannotHold) {
  std::string out;
  EXPECT_FALSE(utf8_to_latin1("\xC4\x80", &out));          // U+0100, the first above U+00FF
  EXPECT_FALSE(utf8_to_latin1("a\xF0\x9F\x98\x80", &out));  // U+1F600
  EXPECT_FALSE(utf8_to_latin1("\xC3", &out));              // truncated
  EXPECT_FALSE(utf8_to_latin1("\xC3" "A", &out));          // not a continuation byte
  EXPECT_FALSE(utf8_to_latin1("\xA9", &out));              // a stray continuation byte
}

// sniff_text_encoding's header examples, and what does not count as UTF-16.
TEST(TextEncoding, SniffsBomsAndUtf16WithoutABom) {
  const auto is = [](const std::string& head, TextEncoding e, std::size_t bom) {
    const SniffedEncoding got = sniff_text_encoding(head);
    EXPECT_EQ(got.encoding, e) << head.size() << "-byte head";
    EXPECT_EQ(got.bom_bytes, bom) << head.size() << "-byte head";
  };
  is(bytes("\xEF\xBB\xBF" "File"), TextEncoding::kUtf8, 3);
  is(bytes("\xFF\xFE" "F\0"), TextEncoding::kUtf16Le, 2);
  is(bytes("\xFE\xFF\0F"), TextEncoding::kUtf16Be, 2);
  is(bytes("F\0i\0l\0e\0"), TextEncoding::kUtf16Le, 0);
  is(bytes("\0F\0i\0l\0e"), TextEncoding::kUtf16Be, 0);
  is(bytes("F\0i\0"), TextEncoding::kUtf16Le, 0);
  is("File type", TextEncoding::kUtf8, 0);
  is("", TextEncoding::kUtf8, 0);
  is(bytes("F\0"), TextEncoding::kUtf8, 0);               // too short to tell
  is(bytes("F\0\xE9\0"), TextEncoding::kUtf8, 0);        // a non-ASCII character first
  is(bytes("\0\0\0\0"), TextEncoding::kUtf8, 0);        // NULs are not characters
  is(bytes("Fi\0\0"), TextEncoding::kUtf8, 0);
  is("caf\xC3\xA9", TextEncoding::kUtf8, 0);
}

TEST(TextEncoding, Utf16HeaderExample) {
  const Utf16Text t = utf16_to_utf8(bytes("\x41\x00\x3D\xD8\x00\xDE"), false);
  EXPECT_TRUE(t.ok());
  EXPECT_EQ(t.utf8, "A\xF0\x9F\x98\x80");
  const Utf16Text cut = utf16_to_utf8(bytes("\x41\x00\x3D\xD8"), false);
  EXPECT_EQ(cut.problem, Utf16Problem::kUnpairedHigh);
  EXPECT_EQ(cut.problem_byte, 2u);
  EXPECT_EQ(cut.utf8, "A");
}

TEST(TextEncoding, Utf16BothEndiannessesWithSurrogatePairs) {
  // "A", U+00E9, U+20AC, U+1F600 (D83D DE00), U+10FFFF (DBFF DFFF).
  const std::string want = "A\xC3\xA9\xE2\x82\xAC\xF0\x9F\x98\x80\xF4\x8F\xBF\xBF";
  const Utf16Text le = utf16_to_utf8(bytes("\x41\x00\xE9\x00\xAC\x20\x3D\xD8\x00\xDE\xFF\xDB\xFF\xDF"), false);
  ASSERT_TRUE(le.ok());
  EXPECT_EQ(le.utf8, want);
  const Utf16Text be = utf16_to_utf8(bytes("\x00\x41\x00\xE9\x20\xAC\xD8\x3D\xDE\x00\xDB\xFF\xDF\xFF"), true);
  ASSERT_TRUE(be.ok());
  EXPECT_EQ(be.utf8, want);
  // The same two bytes read either way.
  EXPECT_EQ(utf16_to_utf8(bytes("\x00\x41"), false).utf8, "\xE4\x84\x80");  // U+4100
  EXPECT_EQ(utf16_to_utf8(bytes("\x00\x41"), true).utf8, "A");
  const Utf16Text empty = utf16_to_utf8("", false);
  EXPECT_TRUE(empty.ok());
  EXPECT_EQ(empty.utf8, "");
}

TEST(TextEncoding, Utf16UnpairedSurrogates) {
  // A high surrogate followed by a plain unit, by another high one, or by nothing.
  Utf16Text t = utf16_to_utf8(bytes("\x3D\xD8\x41\x00"), false);
  EXPECT_EQ(t.problem, Utf16Problem::kUnpairedHigh);
  EXPECT_EQ(t.problem_byte, 0u);
  t = utf16_to_utf8(bytes("\x00\x42\xD8\x3D\xD8\x3D"), true);
  EXPECT_EQ(t.problem, Utf16Problem::kUnpairedHigh);
  EXPECT_EQ(t.problem_byte, 2u);
  EXPECT_EQ(t.utf8, "B");
  t = utf16_to_utf8(bytes("\xDB\xFF"), true);
  EXPECT_EQ(t.problem, Utf16Problem::kUnpairedHigh);
  EXPECT_EQ(t.problem_byte, 0u);
  // A low surrogate alone, and a pair in the wrong order.
  t = utf16_to_utf8(bytes("\x41\x00\x0A\x00\x00\xDE"), false);
  EXPECT_EQ(t.problem, Utf16Problem::kUnpairedLow);
  EXPECT_EQ(t.problem_byte, 4u);
  EXPECT_EQ(t.utf8, "A\n");
  t = utf16_to_utf8(bytes("\xDE\x00\xD8\x3D"), true);
  EXPECT_EQ(t.problem, Utf16Problem::kUnpairedLow);
  EXPECT_EQ(t.problem_byte, 0u);
  EXPECT_EQ(t.utf8, "");
}

TEST(TextEncoding, Utf16OddLength) {
  const Utf16Text t = utf16_to_utf8(bytes("\x41\x00\x42"), false);
  EXPECT_EQ(t.problem, Utf16Problem::kOddLength);
  EXPECT_EQ(t.problem_byte, 2u);
  EXPECT_EQ(t.utf8, "");
  EXPECT_FALSE(t.ok());
}

}  // namespace
}  // namespace tb
