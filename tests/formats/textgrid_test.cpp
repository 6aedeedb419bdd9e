#include "datasets/formats/textgrid.h"

#include <string>

#include <gtest/gtest.h>

#include "core/atomic_file.h"
#include "core/error.h"
#include "datasets/formats/inspect.h"
#include "tests/formats/format_error_of.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

using ::tb::testing::format_error_of;
using ::tb::testing::TempDir;
using ::tb::testing::write_bytes;

const char* kLong = R"(File type = "ooTextFile"
Object class = "TextGrid"

xmin = 0 
xmax = 2.5 
tiers? <exists> 
size = 2 
item []: 
    item [1]:
        class = "IntervalTier" 
        name = "spk1 - words" 
        xmin = 0 
        xmax = 2.5 
        intervals: size = 2 
        intervals [1]:
            xmin = 0 
            xmax = 1.25 
            text = "say ""hi""" 
        intervals [2]:
            xmin = 1.25 
            xmax = 2.5 
            text = "" 
    item [2]:
        class = "TextTier" 
        name = "events" 
        xmin = 0 
        xmax = 2.5 
        points: size = 1 
        points [1]:
            number = 0.5 
            mark = "click" 
)";

TEST(TextGrid, LongFormatWithEscapesAndPointTier) {
  const TextGrid g = parse_textgrid(kLong, "long.TextGrid");
  EXPECT_EQ(g.xmin, 0.0);
  EXPECT_EQ(g.xmax, 2.5);
  ASSERT_EQ(g.tiers.size(), 2u);
  EXPECT_EQ(g.tiers[0].name, "spk1 - words");
  EXPECT_EQ(g.tiers[0].tier_class, "IntervalTier");
  ASSERT_EQ(g.tiers[0].intervals.size(), 2u);
  EXPECT_EQ(g.tiers[0].intervals[0].label, "say \"hi\"");
  EXPECT_EQ(g.tiers[0].intervals[0].end_s, 1.25);
  EXPECT_EQ(g.tiers[1].tier_class, "TextTier");
  ASSERT_EQ(g.tiers[1].points.size(), 1u);
  EXPECT_EQ(g.tiers[1].points[0].time_s, 0.5);
  EXPECT_EQ(g.tiers[1].points[0].mark, "click");
  EXPECT_NE(g.find_tier("events"), nullptr);
  EXPECT_EQ(g.find_tier("nope"), nullptr);
}

TEST(TextGrid, ShortFormatWithLabelOverTwoLines) {
  const char* s = "File type = \"ooTextFile\"\nObject class = \"TextGrid\"\n\n0\n1\n<exists>\n1\n\"IntervalTier\"\n\"words\"\n0\n1\n2\n"
                  "0\n0.5\n\"two\nlines\"\n0.5\n1\n\"\"\n";
  const TextGrid g = parse_textgrid(s, "short.TextGrid");
  ASSERT_EQ(g.tiers.size(), 1u);
  ASSERT_EQ(g.tiers[0].intervals.size(), 2u);
  EXPECT_EQ(g.tiers[0].intervals[0].label, "two\nlines");
}

std::string to_utf16(const std::string& utf8, bool big_endian) {
  // Test text is ASCII plus U+0259 (ə, 2 bytes in UTF-8) and U+1F600 (4 bytes).
  std::u32string cps;
  for (std::size_t i = 0; i < utf8.size();) {
    const auto c = static_cast<unsigned char>(utf8[i]);
    std::uint32_t cp;
    int n;
    if (c < 0x80) cp = c, n = 1;
    else if ((c & 0xE0) == 0xC0) cp = c & 0x1F, n = 2;
    else if ((c & 0xF0) == 0xE0) cp = c & 0x0F, n = 3;
    else cp = c & 0x07, n = 4;
    for (int k = 1; k < n; ++k) cp = (cp << 6) | (static_cast<unsigned char>(utf8[i + k]) & 0x3F);
    cps.push_back(cp);
    i += static_cast<std::size_t>(n);
  }
  std::string out = big_endian ? "\xFE\xFF" : "\xFF\xFE";
  auto unit = [&](std::uint32_t u) {
    const char hi = static_cast<char>(u >> 8), lo = static_cast<char>(u & 0xFF);
    if (big_endian) out += {hi, lo};
    else out += {lo, hi};
  };
  for (std::uint32_t cp : cps) {
    if (cp >= 0x10000) {
      unit(0xD800 + ((cp - 0x10000) >> 10));
      unit(0xDC00 + ((cp - 0x10000) & 0x3FF));
    } else {
      unit(cp);
    }
  }
  return out;
}

TEST(TextGrid, Utf16WithBomBothEndiannesses) {
  std::string text = kLong;
  text.replace(text.find("click"), 5, "\xC9\x99 \xF0\x9F\x98\x80");
  for (bool be : {false, true}) {
    TempDir dir;
    write_bytes(dir / "u16.TextGrid", to_utf16(text, be));
    const TextGrid g = read_textgrid(dir / "u16.TextGrid");
    ASSERT_EQ(g.tiers.size(), 2u);
    EXPECT_EQ(g.tiers[1].points[0].mark, "\xC9\x99 \xF0\x9F\x98\x80");
  }
  EXPECT_THROW(parse_textgrid(std::string("\xFF\xFE\x00\xD8\x41\x00", 6), "lone.TextGrid"), FormatError);
  // An odd byte count is named by the offset of the last byte in the file, BOM included.
  try {
    parse_textgrid(std::string("\xFF\xFE\x41\x00\x42", 5), "odd.TextGrid");
    FAIL() << "no throw";
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("odd.TextGrid: byte 4:"), std::string::npos) << e.what();
  }
}

// Without a BOM, ASCII text in UTF-16 has a NUL in every other byte; it is
// decoded as UTF-16 (LE "F\0i\0l\0e\0", BE "\0F\0i\0l\0e"), not cut at the first NUL.
TEST(TextGrid, Utf16WithoutBomBothEndiannesses) {
  std::string text = kLong;
  text.replace(text.find("click"), 5, "\xC9\x99 \xF0\x9F\x98\x80");
  const TextGrid want = parse_textgrid(text, "u8.TextGrid");
  for (bool be : {false, true}) {
    SCOPED_TRACE(be ? "BE" : "LE");
    const std::string bytes = to_utf16(text, be).substr(2);  // drop the BOM
    ASSERT_EQ(bytes.substr(0, 4), be ? std::string("\0F\0i", 4) : std::string("F\0i\0", 4));
    TempDir dir;
    write_bytes(dir / "u16.TextGrid", bytes);
    const TextGrid g = read_textgrid(dir / "u16.TextGrid");
    ASSERT_EQ(g.tiers.size(), 2u);
    EXPECT_EQ(g.tiers[0].name, "spk1 - words");
    ASSERT_EQ(g.tiers[0].intervals.size(), 2u);
    EXPECT_EQ(g.tiers[0].intervals[0].label, "say \"hi\"");
    EXPECT_EQ(g.tiers[0].intervals[1].end_s, 2.5);
    ASSERT_EQ(g.tiers[1].points.size(), 1u);
    EXPECT_EQ(g.tiers[1].points[0].mark, "\xC9\x99 \xF0\x9F\x98\x80");
    EXPECT_EQ(textgrid_text(g), textgrid_text(want));
    // inspect finds it by content too (no extension).
    write_bytes(dir / "grid", bytes);
    EXPECT_EQ(inspect_file(dir / "grid")["format"], "textgrid");
  }
  // An odd byte count: no BOM, so the offset of the last byte is the file's own.
  const std::string odd = format_error_of([] { parse_textgrid(std::string("F\0i\0l", 5), "odd.TextGrid"); });
  EXPECT_NE(odd.find("odd.TextGrid: byte 4: UTF-16 text with an odd number of bytes"), std::string::npos) << odd;
}

TEST(TextGrid, WriteThenReadRoundTrips) {
  TempDir dir;
  TextGrid g = parse_textgrid(kLong, "long.TextGrid");
  g.tiers[0].intervals[0].end_s = 1.0 / 3.0;
  g.tiers[0].intervals[1].start_s = 1.0 / 3.0;
  g.tiers[0].intervals[1].label = "\xC9\x99 ok";
  write_textgrid(dir / "a.TextGrid", g);
  const TextGrid b = read_textgrid(dir / "a.TextGrid");
  ASSERT_EQ(b.tiers.size(), 2u);
  EXPECT_EQ(b.tiers[0].intervals[0].end_s, 1.0 / 3.0);
  EXPECT_EQ(b.tiers[0].intervals[0].label, "say \"hi\"");
  EXPECT_EQ(b.tiers[0].intervals[1].label, "\xC9\x99 ok");
  EXPECT_EQ(b.tiers[1].points[0].mark, "click");
  EXPECT_EQ(textgrid_text(b), textgrid_text(g));
}

TEST(TextGrid, AlignmentBothWays) {
  const TextGrid g = parse_textgrid(kLong, "long.TextGrid");
  EXPECT_THROW(to_alignment(g, "long.TextGrid"), FormatError);  // no phones tier
  Alignment a;
  a.words = {{0.1, 0.4, "hi"}};
  a.phones = {{0.1, 0.2, "HH"}, {0.2, 0.4, "AY1"}};
  const TextGrid t = from_alignment(a, 0.5);
  EXPECT_EQ(t.xmax, 0.5);
  ASSERT_EQ(t.tiers.size(), 2u);
  // Gaps filled with empty labels: [0, 0.1) "", HH, AY1, [0.4, 0.5) "".
  ASSERT_EQ(t.tiers[1].intervals.size(), 4u);
  EXPECT_EQ(t.tiers[1].intervals[0].label, "");
  EXPECT_EQ(t.tiers[1].intervals[2].label, "AY1");
  TempDir dir;
  write_textgrid(dir / "a.TextGrid", t);
  const Alignment back = to_alignment(read_textgrid(dir / "a.TextGrid"), "a");
  ASSERT_EQ(back.phones.size(), 4u);
  EXPECT_EQ(back.phones[1].label, "HH");
  EXPECT_EQ(back.phones[1].start_s, 0.1);
  ASSERT_EQ(back.words.size(), 3u);
  EXPECT_EQ(back.words[1].label, "hi");
  // "<speaker> - phones" names are found too.
  TextGrid s = t;
  s.tiers[0].name = "Speaker A - words";
  s.tiers[1].name = "Speaker A - phones";
  EXPECT_EQ(to_alignment(s, "s").phones.size(), 4u);
  EXPECT_EQ(to_alignment(s, "s").words.size(), 3u);
}

TEST(TextGrid, InspectJson) {
  TempDir dir;
  write_bytes(dir / "a.TextGrid", kLong);
  EXPECT_EQ(inspect_textgrid(dir / "a.TextGrid"), nlohmann::json::parse(R"({"format":"textgrid","xmin":0.0,"xmax":2.5,
    "tiers":[{"name":"spk1 - words","class":"IntervalTier","intervals":2},{"name":"events","class":"TextTier","intervals":1}]})"));
}

void expect_error(const std::string& text, const std::string& needle) {
  try {
    parse_textgrid(text, "bad.TextGrid");
    ADD_FAILURE() << "parsed: " << needle;
  } catch (const FormatError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("bad.TextGrid"), std::string::npos) << what;
    EXPECT_NE(what.find(needle), std::string::npos) << what;
  }
}

TEST(TextGrid, HostileInput) {
  const std::string s(kLong);
  auto replaced = [&](const std::string& from, const std::string& to) {
    std::string t = s;
    t.replace(t.find(from), from.size(), to);
    return t;
  };
  expect_error("", "File type");
  expect_error("File type = \"ooTextFile\"\nObject class = \"Sound\"\n", "TextGrid");
  expect_error(s.substr(0, s.size() / 2), "the file ends");
  expect_error(replaced("intervals: size = 2", "intervals: size = 1000000000000"), "exceeds");
  expect_error(replaced("size = 2 \nitem", "size = -2 \nitem"), "whole number");
  expect_error(replaced("say \"\"hi\"\"", "say \xC3\x28"), "line 18");
  expect_error(replaced("say \"\"hi\"\"", "say \xC3\x28"), "UTF-8");
  expect_error(replaced("            xmin = 1.25", "            xmin = 1.0"), "before the previous one ends");
  expect_error(replaced("            xmax = 2.5 \n            text = \"\"", "            xmax = 2.75 \n            text = \"\""), "after the tier's xmax");
  expect_error(replaced("number = 0.5", "number = 9"), "point 1");
  expect_error(replaced("\"TextTier\"", "\"WeirdTier\""), "WeirdTier");
  expect_error(replaced("\"click\"", "\"click"), "never closed");
  expect_error(replaced("xmin = 0 \nxmax = 2.5 \ntiers", "xmin = 0 \nxmax = 2 \ntiers"), "outside the grid");
}

// `text` with the value of line `line` (after "= " in the long format, the
// whole line in the short one) replaced by `value`.
std::string with_value(const std::string& text, std::size_t line, const std::string& value) {
  std::size_t begin = 0;
  for (std::size_t k = 1; k < line; ++k) begin = text.find('\n', begin) + 1;
  const std::size_t end = text.find('\n', begin);
  const std::size_t eq = text.find("= ", begin);
  const std::size_t from = eq != std::string::npos && eq < end ? eq + 2 : begin;
  std::string out = text;
  out.replace(from, end - from, value);
  return out;
}

// A short-format grid with an interval tier and a point tier, one value a line.
const char* kShort =
    "File type = \"ooTextFile\"\nObject class = \"TextGrid\"\n\n0\n1\n<exists>\n2\n"
    "\"IntervalTier\"\n\"words\"\n0\n1\n1\n0\n1\n\"hi\"\n"
    "\"TextTier\"\n\"events\"\n0\n1\n1\n0.5\n\"click\"\n";

TEST(TextGrid, NonFiniteTimesAreNamedWithTheirFieldAndLine) {
  ASSERT_EQ(parse_textgrid(kShort, "short.TextGrid").tiers.size(), 2u);
  struct Case {
    const char* text;
    std::size_t line;
    const char* field;
  };
  const std::vector<Case> cases = {
      {kLong, 4, "xmin"},
      {kLong, 5, "xmax"},
      {kLong, 12, "the tier's xmin"},
      {kLong, 13, "the tier's xmax"},
      {kLong, 16, "an interval's xmin"},
      {kLong, 17, "an interval's xmax"},
      {kLong, 30, "a point's time"},
      {kShort, 4, "xmin"},
      {kShort, 5, "xmax"},
      {kShort, 10, "the tier's xmin"},
      {kShort, 11, "the tier's xmax"},
      {kShort, 13, "an interval's xmin"},
      {kShort, 14, "an interval's xmax"},
      {kShort, 18, "the tier's xmin"},
      {kShort, 19, "the tier's xmax"},
      {kShort, 21, "a point's time"},
  };
  for (const Case& c : cases) {
    for (const char* bad : {"nan", "inf", "-inf", "+inf", "NaN", "1e999", "-1e999"}) {
      const std::string text = with_value(c.text, c.line, bad);
      const std::string message = format_error_of([&] { parse_textgrid(text, "bad.TextGrid"); });
      const std::string want = fmt::format("line {}: {} '{}' is not a finite number", c.line, c.field, bad);
      EXPECT_NE(message.find("bad.TextGrid: "), std::string::npos) << message;
      EXPECT_NE(message.find(want), std::string::npos) << want << "\n" << message;
    }
  }
  // The line helper changes what it is told to: 0.5 -> 0.75 reads back.
  EXPECT_EQ(parse_textgrid(with_value(kLong, 30, "0.75 "), "p.TextGrid").tiers[1].points[0].time_s, 0.75);
  EXPECT_EQ(parse_textgrid(with_value(kShort, 21, "0.75"), "p.TextGrid").tiers[1].points[0].time_s, 0.75);
  // A count that is not finite is not a whole number.
  const std::string count = format_error_of([] { parse_textgrid(with_value(kLong, 14, "inf "), "bad.TextGrid"); });
  EXPECT_NE(count.find("line 14: the interval count must be a whole number, got inf"), std::string::npos) << count;
  // Below the smallest double is 0, a finite number.
  EXPECT_EQ(parse_textgrid(with_value(kLong, 16, "1e-400 "), "tiny.TextGrid").tiers[0].intervals[0].start_s, 0.0);
}

// UTF-16 files written by Python's codecs (tests/fixtures/make_format_seeds.py).
TEST(TextGrid, PythonWrittenUtf16Fixtures) {
  for (const char* f : {"textgrid/utf16le_bom.TextGrid", "textgrid/utf16be_bom.TextGrid"}) {
    const TextGrid g = read_textgrid(::tb::testing::fixture(f));
    const Alignment a = to_alignment(g, f);
    ASSERT_EQ(a.phones.size(), 2u) << f;
    EXPECT_EQ(a.phones[0].label, "\xC9\x99 \"q\"") << f;
    ASSERT_EQ(g.tiers[1].points.size(), 1u);
    EXPECT_EQ(g.tiers[1].points[0].time_s, 0.25);
  }
}

// --- real files ---

TEST(TextGridAssets, EveryFileParses) {
  TB_ASSET_OR_SKIP(dir, "textgrid");
  int files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    if (entry.path().extension() != ".TextGrid") continue;
    ++files;
    const TextGrid g = read_textgrid(entry.path());
    EXPECT_FALSE(g.tiers.empty()) << entry.path();
    EXPECT_GT(g.xmax, g.xmin) << entry.path();
  }
  EXPECT_EQ(files, 5);
}

TEST(TextGridAssets, MfaWordsAndIpaPhones) {
  TB_ASSET_OR_SKIP(path, "textgrid/mfa_michael.TextGrid");
  const TextGrid g = read_textgrid(path);
  const Alignment a = to_alignment(g, path.string());
  EXPECT_FALSE(a.words.empty());
  EXPECT_GT(a.phones.size(), a.words.size());
  bool non_ascii = false;
  for (const auto& p : a.phones) {
    for (char c : p.label) non_ascii |= static_cast<unsigned char>(c) >= 0x80;
  }
  EXPECT_TRUE(non_ascii);  // IPA
  // Round trip of a real file.
  TempDir dir;
  write_textgrid(dir / "m.TextGrid", g);
  EXPECT_EQ(textgrid_text(read_textgrid(dir / "m.TextGrid")), textgrid_text(g));
}

TEST(TextGridAssets, ShortFormatLabelOverTwoLinesAndPraatOutput) {
  TB_ASSET_OR_SKIP(short_tg, "textgrid/michaelandsickmichael_short_tg.TextGrid");
  TB_ASSET_OR_SKIP(long_tg, "textgrid/michaelandsickmichael.TextGrid");
  TB_ASSET_OR_SKIP(praat, "textgrid/praat_espeak_s1.TextGrid");
  const TextGrid s = read_textgrid(short_tg);
  ASSERT_EQ(s.tiers.size(), 2u);
  EXPECT_EQ(s.tiers[0].name, "michael");
  ASSERT_EQ(s.tiers[0].intervals.size(), 7u);
  EXPECT_NE(s.tiers[0].intervals[1].label.find("who\ncares"), std::string::npos);
  const TextGrid l = read_textgrid(long_tg);
  ASSERT_EQ(l.tiers.size(), s.tiers.size());
  EXPECT_EQ(l.tiers[1].intervals.size(), s.tiers[1].intervals.size());
  const TextGrid p = read_textgrid(praat);
  ASSERT_EQ(p.tiers.size(), 4u);
  EXPECT_EQ(p.tiers[0].name, "sentence");
  EXPECT_EQ(p.tiers[0].intervals[0].label, "gregory and tom chose to watch cartoons in the afternoon");
  EXPECT_EQ(p.tiers[3].name, "phoneme");
}

}  // namespace
}  // namespace tb
