#include "datasets/formats/text_tokens.h"

#include <ostream>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.h"
#include "tests/formats/format_error_of.h"

namespace tb {
namespace {

using ::tb::testing::format_error_of;

struct Got {
  std::string text;
  std::size_t line;
  bool quoted;
  bool operator==(const Got&) const = default;
};
std::ostream& operator<<(std::ostream& os, const Got& g) {
  return os << "{\"" << g.text << "\", line " << g.line << (g.quoted ? ", quoted}" : "}");
}

std::vector<Got> tokens_of(std::string_view text, std::string_view separators = "", char quote = '\0') {
  TextTokens t(text, "t.txt", separators, quote);
  std::vector<Got> out;
  while (const auto token = t.next()) out.push_back({std::string(token->text), token->line, token->quoted});
  return out;
}

// The header's examples.
TEST(TextTokens, HeaderExamples) {
  EXPECT_EQ(tokens_of("[0, 1,\n2]", ",[]"), (std::vector<Got>{{"0", 1, false}, {"1", 1, false}, {"2", 2, false}}));
  EXPECT_EQ(tokens_of("x = \"a \"\"b\"\"\"", "", '"'),
            (std::vector<Got>{{"x", 1, false}, {"=", 1, false}, {"a \"b\"", 1, true}}));
}

TEST(TextTokens, WhitespaceSeparatesWordsAndOnlyNewlinesCountLines) {
  EXPECT_TRUE(tokens_of("").empty());
  EXPECT_TRUE(tokens_of(" \t\r\n\v\f").empty());
  EXPECT_EQ(tokens_of("a\tb\rc\vd\fe\n\nf"), (std::vector<Got>{{"a", 1, false},
                                                              {"b", 1, false},
                                                              {"c", 1, false},
                                                              {"d", 1, false},
                                                              {"e", 1, false},
                                                              {"f", 3, false}}));
  // Other bytes (commas without separators, NUL, UTF-8, a quote without quoting) belong to words.
  EXPECT_EQ(tokens_of(std::string("a,b \xc3\xa9\x00z \"q\"", 12)),
            (std::vector<Got>{{"a,b", 1, false}, {std::string("\xc3\xa9\x00z", 4), 1, false}, {"\"q\"", 1, false}}));
}

TEST(TextTokens, SeparatorsEndWordsAndAreSkipped) {
  EXPECT_EQ(tokens_of("[5,7],,\r\n ]8[", ",[]"),
            (std::vector<Got>{{"5", 1, false}, {"7", 1, false}, {"8", 2, false}}));
  EXPECT_TRUE(tokens_of(",,[ ],", ",[]").empty());
}

TEST(TextTokens, QuotedStringsSpanLinesAndEndWords) {
  // A quote ends a word; a string keeps its line breaks and starts on its first line.
  EXPECT_EQ(tokens_of("ab\"c d\"e\n\"two\nlines\" z \"\"", "", '"'), (std::vector<Got>{{"ab", 1, false},
                                                                                      {"c d", 1, true},
                                                                                      {"e", 1, false},
                                                                                      {"two\nlines", 2, true},
                                                                                      {"z", 3, false},
                                                                                      {"", 3, true}}));
  // """" is one quote; the text of each string is its own.
  TextTokens t("\"\"\"\" \"b\"", "t.txt", "", '"');
  const auto first = t.next();
  ASSERT_TRUE(first);
  EXPECT_EQ(first->text, "\"");
  const auto second = t.next();
  ASSERT_TRUE(second);
  EXPECT_EQ(second->text, "b");
  EXPECT_FALSE(t.next());
}

TEST(TextTokens, AStringNeverClosedNamesTheFileAndItsLine) {
  EXPECT_EQ(format_error_of([] { tokens_of("a\n\"open\nstill", "", '"'); }),
            "t.txt: line 2: a string that is never closed");
  EXPECT_EQ(format_error_of([] { tokens_of("\"x\"\"", "", '"'); }), "t.txt: line 1: a string that is never closed");
}

}  // namespace
}  // namespace tb
