#include "datasets/formats/text_tokens.h"

#include <fmt/format.h>

#include "core/error.h"

namespace tb {

namespace {
bool is_space(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\v' || c == '\f' || c == '\r'; }
}  // namespace

TextTokens::TextTokens(std::string_view text, std::string name, std::string_view separators, char quote)
    : text_(text), name_(std::move(name)), separators_(separators), quote_(quote) {}

bool TextTokens::ends_word(char c) const {
  return is_space(c) || (quote_ != '\0' && c == quote_) || separators_.find(c) != std::string_view::npos;
}

std::optional<TextToken> TextTokens::next() {
  while (pos_ < text_.size()) {
    const char c = text_[pos_];
    if (c == '\n') ++line_;
    if (!is_space(c) && separators_.find(c) == std::string_view::npos) break;
    ++pos_;
  }
  if (pos_ >= text_.size()) return std::nullopt;
  TextToken t;
  t.line = line_;
  if (quote_ == '\0' || text_[pos_] != quote_) {
    const std::size_t start = pos_;
    while (pos_ < text_.size() && !ends_word(text_[pos_])) ++pos_;
    t.text = text_.substr(start, pos_ - start);
    return t;
  }
  string_.clear();
  ++pos_;
  while (pos_ < text_.size()) {
    if (text_[pos_] == quote_) {
      if (pos_ + 1 < text_.size() && text_[pos_ + 1] == quote_) {
        string_.push_back(quote_);
        pos_ += 2;
        continue;
      }
      ++pos_;
      t.text = string_;
      t.quoted = true;
      return t;
    }
    if (text_[pos_] == '\n') ++line_;
    string_.push_back(text_[pos_]);
    ++pos_;
  }
  throw format_error(name_, fmt::format("line {}", t.line), "a string that is never closed");
}

}  // namespace tb
