#pragma once
// Text normalisation for the lexicon: a transcript in UTF-8 becomes the list
// of lower-case words a speaker says, as an MFA-style word tier writes them.
//
// What is rewritten (each is a row of the table in tests/speech/text_norm_test.cpp):
//   case and punctuation   "Hello, World!"      -> hello world
//   cardinals              "42", "1,234"        -> forty two; one thousand two hundred thirty four
//   years (4 digits,       "1999", "1905"       -> nineteen ninety nine; nineteen oh five
//     1100-2099)           "2005", "2024"       -> two thousand five; twenty twenty four
//   ordinals               "21st", "100th"      -> twenty first; one hundredth
//   decimals               "3.14"               -> three point one four
//   signs, percentages     "-5", "50%"          -> minus five; fifty percent
//   currency ($ £ € ¥)     "$5.50", "£1", "€2"  -> five dollars fifty cents; one pound; two euros
//                          "$2 million"         -> two million dollars
//   telephone numbers      "555-1234"           -> five five five one two three four
//   decades, ranges, times "1990s", "10-20"     -> nineteen nineties; ten to twenty
//                          "3:05"               -> three oh five
//   abbreviations          Mr. Mrs. Ms. Dr. St. vs. etc. e.g. i.e. Jr. Sr. Prof. Mt. No. 5 ...
//                          (St. and Dr. read as saint/doctor before a capitalised word, else
//                          street/drive)
//   dotted acronyms        "U.S.A.", "U.S.'s"   -> u s a; u s's (spelled letters)
//   possessives, clitics   "John's", "don't"    -> john's; don't (one word each)
//   hyphens                "well-known"         -> well known
//   Unicode punctuation    ’ ‘ “ ” « » – — … and non-breaking spaces; Latin letters with
//                          diacritics lose them ("café" -> cafe); "1990–1995" -> ... to ...
//   symbols                & @ + #5 °           -> and; at; plus; number five; degrees
//
// Every other character (other scripts, emoji, control characters) separates
// words and is dropped. Output words hold only a-z and the apostrophe (never
// first or last), and are never empty. Roman numerals, fractions and
// all-capital acronyms are left as words ("WWII" -> wwii).
//
// Errors: invalid UTF-8 throws ConfigError ("text: invalid UTF-8 at byte 3:
// \"ab\xFF...\"") from the one-argument form, and FormatError naming the
// input from the `name` form ("a.txt: byte 3: invalid UTF-8 ..."). Nothing
// else throws (but bad_alloc); text without words gives an empty list.
//
// Example: normalise_text("Mr. Brown paid $5.50 in 1999.") is
//   {"mister", "brown", "paid", "five", "dollars", "fifty", "cents", "in", "nineteen", "ninety", "nine"}.

#include <string>
#include <string_view>
#include <vector>

namespace tb {

// One normalised word and how it arose.
struct NormalisedWord {
  std::string text;             // lower case: a-z and inner apostrophes
  bool spelled_letter = false;  // a letter of a spelled acronym ("u.s.a.", "u.s.a.'s" -> u s a's): say its name
};

std::vector<std::string> normalise_text(std::string_view text);
// The same; invalid UTF-8 is a FormatError naming `name` (a file, "ESD 0011_000001").
std::vector<std::string> normalise_text(std::string_view text, const std::string& name);
// The words with their kinds. `name` empty: errors as normalise_text(text).
std::vector<NormalisedWord> normalise_words(std::string_view text, const std::string& name = {});

// Number readings used above, exposed for their own tests.
// cardinal_words(2005) == "two thousand five"; defined for 0 <= n < 10^18.
std::string cardinal_words(unsigned long long n);
// ordinal_words(21) == "twenty first"; ordinal_words(12) == "twelfth".
std::string ordinal_words(unsigned long long n);
// year_words(1999) == "nineteen ninety nine", (1905) "nineteen oh five",
// (1900) "nineteen hundred", (2005) "two thousand five", (2024) "twenty twenty four";
// other values read as cardinals.
std::string year_words(unsigned long long n);

}  // namespace tb
