#pragma once
// Splitting text into tokens with their line numbers, for the text readers:
// index_list.cpp (ids between commas, brackets and whitespace) and
// textgrid.cpp (Praat's values: words and "quoted strings").
//
// A token is a word, a maximal run of bytes that are neither whitespace
// (space, \t, \n, \v, \f, \r) nor one of the `separators` nor the `quote`;
// or, when a quote character is given, a quoted string: from a quote to the
// next lone one, a doubled quote standing for itself, spanning lines. Its
// line is the 1-based line where it starts (lines end at \n). Whitespace and
// separators between tokens are skipped.
//
// Example:
//   TextTokens t("[0, 1,\n2]", "ids.txt", ",[]");
//   t.next() gives "0" (line 1), "1" (line 1), "2" (line 2), then nothing.
//   TextTokens q("x = \"a \"\"b\"\"\"", "a.TextGrid", "", '"');
//   q.next() gives "x", "=", then the quoted string `a "b"`.

#include <cstddef>
#include <optional>
#include <string>
#include <string_view>

namespace tb {

struct TextToken {
  std::string_view text;  // a word: a view into the text; a quoted string: its content, "" undone
  std::size_t line = 0;
  bool quoted = false;
};

class TextTokens {
 public:
  // `text` must outlive the tokens; `name` stands for the file in messages.
  TextTokens(std::string_view text, std::string name, std::string_view separators = "", char quote = '\0');

  // The next token (its text valid until the next call), or nothing at the
  // end. Throws FormatError "<name>: line N: a string that is never closed"
  // for a quote without its closing one.
  std::optional<TextToken> next();

 private:
  bool ends_word(char c) const;

  std::string_view text_;
  std::string name_;
  std::string_view separators_;
  char quote_;
  std::size_t pos_ = 0;
  std::size_t line_ = 1;
  std::string string_;  // the last quoted string's content
};

}  // namespace tb
