#include "speech/text_norm.h"

#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/strings.h"

namespace tb {
namespace {

std::string normalised(std::string_view text) { return join(normalise_text(text), " "); }

struct Example {
  const char* input;
  const char* words;  // the expected words, joined by spaces
};

// The table: every rule of the header, with its edge cases.
const Example kExamples[] = {
    // case and punctuation
    {"Hello, World!", "hello world"},
    {"  Tabs\tand\nnew lines  ", "tabs and new lines"},
    {"What?! (Really) [yes]; {no}: <maybe>", "what really yes no maybe"},
    {"...", ""},
    {"", ""},
    // cardinals
    {"0", "zero"},
    {"7 days", "seven days"},
    {"42", "forty two"},
    {"100", "one hundred"},
    {"115", "one hundred fifteen"},
    {"1,234", "one thousand two hundred thirty four"},
    {"1,000,000", "one million"},
    {"12345", "twelve thousand three hundred forty five"},
    {"1000000000001", "one trillion one"},
    {"007", "zero zero seven"},
    {"1,2", "one two"},
    // years
    {"1999", "nineteen ninety nine"},
    {"1905", "nineteen oh five"},
    {"1900", "nineteen hundred"},
    {"2000", "two thousand"},
    {"2005", "two thousand five"},
    {"2010", "twenty ten"},
    {"2024", "twenty twenty four"},
    {"1066", "one thousand sixty six"},
    // ordinals
    {"1st", "first"},
    {"2nd", "second"},
    {"3rd", "third"},
    {"4th", "fourth"},
    {"12th", "twelfth"},
    {"21st", "twenty first"},
    {"30th", "thirtieth"},
    {"100th", "one hundredth"},
    {"the 4th-grade class", "the fourth grade class"},
    // decimals and signs
    {"3.14", "three point one four"},
    {"0.5", "zero point five"},
    {".5", "point five"},
    {"-5", "minus five"},
    {"\xE2\x88\x92"
     "2.5",
     "minus two point five"},  // U+2212 minus sign
    // percentages
    {"50%", "fifty percent"},
    {"3.5%", "three point five percent"},
    {"100 %", "one hundred percent"},
    // currency
    {"$5.50", "five dollars fifty cents"},
    {"$5", "five dollars"},
    {"$1", "one dollar"},
    {"$1.01", "one dollar one cent"},
    {"$0.99", "ninety nine cents"},
    {"$5.00", "five dollars"},
    {"$1,000", "one thousand dollars"},
    {"$3.5", "three point five dollars"},
    {"$2 million", "two million dollars"},
    {"It costs $1.5 billion.", "it costs one point five billion dollars"},
    {"-$5", "minus five dollars"},
    {"\xC2\xA3"
     "3",
     "three pounds"},  // £
    {"\xC2\xA3"
     "1.20",
     "one pound twenty pence"},
    {"\xC2\xA3"
     "0.01",
     "one penny"},
    {"\xE2\x82\xAC"
     "2.50",
     "two euros fifty cents"},  // €
    {"\xE2\x82\xAC"
     "1",
     "one euro"},
    {"\xC2\xA5"
     "500",
     "five hundred yen"},  // ¥
    // decades, ranges, times
    {"the 1990s", "the nineteen nineties"},
    {"the 80s", "the eighties"},
    {"the 1960's", "the nineteen sixties"},
    {"10-20", "ten to twenty"},
    {"call 555-1234", "call five five five one two three four"},
    {"1990\xE2\x80\x93"
     "1995",
     "nineteen ninety to nineteen ninety five"},  // en dash
    {"3:05", "three oh five"},
    {"10:30", "ten thirty"},
    {"12:00", "twelve"},
    // abbreviations
    {"Mr. Brown", "mister brown"},
    {"Mrs. Smith", "missus smith"},
    {"Mr Brown", "mister brown"},
    {"Ms. Jones", "miz jones"},
    {"Dr. Who", "doctor who"},
    {"the dr. said", "the doctor said"},
    {"Mulholland Dr.", "mulholland drive"},
    {"St. Louis", "saint louis"},
    {"Baker St.", "baker street"},
    {"apples, pears, etc.", "apples pears et cetera"},
    {"Ali vs. Frazier", "ali versus frazier"},
    {"fruit, e.g. apples", "fruit for example apples"},
    {"i.e. this", "that is this"},
    {"Martin Luther King Jr.", "martin luther king junior"},
    {"Prof. Plum", "professor plum"},
    {"Mt. Everest", "mount everest"},
    {"No. 5", "number five"},
    {"No.", "no"},
    {"the prof said", "the prof said"},  // no period: a word, not an abbreviation
    {"#1", "number one"},
    // dotted acronyms
    {"the U.S.A.", "the u s a"},
    {"at 5 p.m.", "at five p m"},
    {"the U.S.A.'s flag", "the u s a's flag"},
    // possessives and clitics
    {"John's", "john's"},
    {"JOHN'S book", "john's book"},
    {"the students' books", "the students books"},
    {"don't", "don't"},
    {"I'm sure it'll work", "i'm sure it'll work"},
    {"'quoted'", "quoted"},
    // hyphens
    {"well-known", "well known"},
    {"twenty-one", "twenty one"},
    {"a -- b", "a b"},
    // Unicode quotes, dashes and spaces
    {"John\xE2\x80\x99s", "john's"},                          // ’
    {"\xE2\x80\x9CHi,\xE2\x80\x9D she said", "hi she said"},  // “ ”
    {"\xE2\x80\x98quoted\xE2\x80\x99", "quoted"},             // ‘ ’
    {"wait\xE2\x80\x94what", "wait what"},                    // —
    {"yes \xE2\x80\x93 no", "yes no"},                        // –
    {"and\xE2\x80\xA6 then", "and then"},                     // …
    {"non\xC2\xA0"
     "breaking",
     "non breaking"},                            // U+00A0
    {"caf\xC3\xA9 na\xC3\xAFve", "cafe naive"},  // é ï
    {"\xC3\x86sop Stra\xC3\x9F"
     "e",
     "aesop strasse"},  // Æ ß
    {"\xC5\x81\xC3\xB3"
     "d\xC5\xBA",
     "lodz"},                                            // Ł ó ź
    {"\xEF\xBB\xBFhello", "hello"},                      // BOM
    {"\xCE\xB1\xCE\xB2 beta \xF0\x9F\x98\x80", "beta"},  // Greek, emoji
    // symbols
    {"salt & pepper", "salt and pepper"},
    {"me@home", "me at home"},
    {"1+1", "one plus one"},
    {"-3.5\xC2\xB0" "C", "minus three point five degrees c"},  // U+00B0
    {"and/or", "and or"},
    {"24/7", "twenty four seven"},
    // letters and digits together
    {"5km", "five km"},
    {"mp3", "mp three"},
};

TEST(TextNorm, TableOfExamples) {
  ASSERT_GE(std::size(kExamples), 40u);
  for (const auto& e : kExamples) {
    EXPECT_EQ(normalised(e.input), e.words) << "input: " << printable_utf8(e.input);
  }
}

TEST(TextNorm, HeaderExample) {
  EXPECT_EQ(normalise_text("Mr. Brown paid $5.50 in 1999."),
            (std::vector<std::string>{"mister", "brown", "paid", "five", "dollars", "fifty", "cents", "in", "nineteen",
                                      "ninety", "nine"}));
}

TEST(TextNorm, OutputIsLowerCaseLettersAndInnerApostrophes) {
  for (const auto& e : kExamples) {
    for (const auto& w : normalise_text(e.input)) {
      ASSERT_FALSE(w.empty()) << e.input;
      EXPECT_NE(w.front(), '\'') << w;
      EXPECT_NE(w.back(), '\'') << w;
      for (char c : w) EXPECT_TRUE((c >= 'a' && c <= 'z') || c == '\'') << "'" << w << "' from " << e.input;
    }
  }
}

TEST(TextNorm, SpelledLettersAreMarked) {
  const auto w = normalise_words("a U.S.A. map");
  ASSERT_EQ(w.size(), 5u);
  EXPECT_EQ(w[0].text, "a");
  EXPECT_FALSE(w[0].spelled_letter);  // the article
  EXPECT_EQ(w[3].text, "a");
  EXPECT_TRUE(w[3].spelled_letter);  // the letter
  EXPECT_FALSE(w[4].spelled_letter);
}

TEST(TextNorm, NumberWords) {
  EXPECT_EQ(cardinal_words(0), "zero");
  EXPECT_EQ(cardinal_words(13), "thirteen");
  EXPECT_EQ(cardinal_words(90), "ninety");
  EXPECT_EQ(cardinal_words(101), "one hundred one");
  EXPECT_EQ(cardinal_words(2005), "two thousand five");
  EXPECT_EQ(cardinal_words(1'000'010), "one million ten");
  EXPECT_EQ(cardinal_words(999'999'999'999'999'999ULL),
            "nine hundred ninety nine quadrillion nine hundred ninety nine trillion nine hundred ninety nine "
            "billion nine hundred ninety nine million nine hundred ninety nine thousand nine hundred ninety nine");
  EXPECT_THROW(cardinal_words(1'000'000'000'000'000'000ULL), InternalError);
  EXPECT_EQ(ordinal_words(0), "zeroth");
  EXPECT_EQ(ordinal_words(11), "eleventh");
  EXPECT_EQ(ordinal_words(12), "twelfth");
  EXPECT_EQ(ordinal_words(20), "twentieth");
  EXPECT_EQ(ordinal_words(21), "twenty first");
  EXPECT_EQ(ordinal_words(1000), "one thousandth");
  EXPECT_EQ(year_words(1999), "nineteen ninety nine");
  EXPECT_EQ(year_words(1905), "nineteen oh five");
  EXPECT_EQ(year_words(1100), "eleven hundred");
  EXPECT_EQ(year_words(2009), "two thousand nine");
  EXPECT_EQ(year_words(2099), "twenty ninety nine");
  EXPECT_EQ(year_words(2100), "two thousand one hundred");  // outside 1100..2099: a cardinal
}

TEST(TextNorm, LongDigitStringsAreReadDigitByDigit) {
  EXPECT_EQ(normalised("12345678901234567890"),
            "one two three four five six seven eight nine zero one two three four five six seven eight nine zero");
  EXPECT_EQ(normalised("123456789012345678"), cardinal_words(123456789012345678ULL));
}

TEST(TextNorm, InvalidUtf8IsAnErrorNamingWhere) {
  try {
    normalise_text(
        "ab\xFF"
        "cd");
    FAIL() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("invalid UTF-8 at byte 2"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("ab\\xFFcd"), std::string::npos) << e.what();
  }
  try {
    normalise_text("ok \xC3", "transcripts/0011.txt");
    FAIL() << "no error";
  } catch (const FormatError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("transcripts/0011.txt: byte 3: invalid UTF-8", 0), 0u) << e.what();
  }
  EXPECT_THROW(normalise_text("\xED\xA0\x80"), ConfigError);      // a surrogate
  EXPECT_THROW(normalise_text("\xC0\xAF"), ConfigError);          // overlong '/'
  EXPECT_THROW(normalise_text("\xF4\x90\x80\x80"), ConfigError);  // above U+10FFFF
}

// Hostile input: every byte value, long runs of symbols and digits; the
// normaliser must end without a crash and give only well-formed words.
TEST(TextNorm, HostileInputGivesWellFormedWords) {
  std::string all;
  for (int c = 1; c < 128; ++c) all += static_cast<char>(c);
  std::string punct(2000, '.');
  punct += std::string(2000, '-') + std::string(2000, '$') + std::string(500, '%') + "'''''" + std::string(3000, '9');
  for (const std::string& text : {all, punct, std::string("$$$5...5---5%%%"), std::string("-$-$-5"),
                                  std::string("5:99 25:00 1:2:3 1-2-3 $1.2.3 ''a''b''")}) {
    for (const auto& w : normalise_text(text)) {
      ASSERT_FALSE(w.empty());
      for (char c : w) ASSERT_TRUE((c >= 'a' && c <= 'z') || c == '\'') << w;
      ASSERT_NE(w.front(), '\'');
      ASSERT_NE(w.back(), '\'');
    }
  }
  EXPECT_EQ(normalised("5:99"), "five ninety nine");
  EXPECT_EQ(normalised("''a''b''"), "a'b");
}

}  // namespace
}  // namespace tb
