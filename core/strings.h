#pragma once
// Small string helpers that several layers share: splitting a line into
// fields and joining them, ASCII case folding, and the edit distance behind "unknown name;
// closest: ..." messages.

#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

namespace tb {

// Splits `text` at every `sep`: n separators give n + 1 fields, empty ones
// kept, nothing trimmed. Throws nothing.
// Example: split_fields("a|b||c", '|') is {"a", "b", "", "c"};
// split_fields("x,", ',') is {"x", ""}; split_fields("", ',') is {""}.
std::vector<std::string> split_fields(std::string_view text, char sep);

// The items with `sep` between each two (none before the first or after the last).
// Example: join({"a", "b", "c"}, ", ") == "a, b, c"; join({}, ", ") == "";
// join({"", "x"}, "|") == "|x".
std::string join(const std::vector<std::string>& items, std::string_view sep);

// `s` with A-Z made a-z; every other byte (UTF-8 included) is kept.
// Example: ascii_lower(".PLY") == ".ply"; ascii_lower("Caf\xC3\x89") == "caf\xC3\x89".
std::string ascii_lower(std::string_view s);

// Levenshtein distance: the fewest single-byte insertions, deletions and
// substitutions that turn `a` into `b` (bytes, case-sensitive).
// O(|a| |b|) time, O(|b|) memory. Throws nothing.
// Example: edit_distance("kitten", "sitting") == 3; edit_distance("", "abc") == 3;
// edit_distance("d_lmk", "d_lmk") == 0.
std::size_t edit_distance(std::string_view a, std::string_view b);

}  // namespace tb
