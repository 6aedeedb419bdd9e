#include "speech/text_norm.h"

#include <array>
#include <cstdint>
#include <optional>

#include <fmt/format.h>

#include "core/error.h"
#include "core/strings.h"

namespace tb {

namespace {

// Currency symbols outside ASCII become these bytes in the folded text (real
// control characters have become spaces by then, so nothing collides).
constexpr char kPound = '\x01';
constexpr char kEuro = '\x02';
constexpr char kYen = '\x03';

bool is_digit(char c) { return c >= '0' && c <= '9'; }
bool is_alpha(char c) { return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z'); }
bool is_upper(char c) { return c >= 'A' && c <= 'Z'; }
bool is_currency(char c) { return c == '$' || c == kPound || c == kEuro || c == kYen; }
bool all_digits(std::string_view s) {
  if (s.empty()) return false;
  for (char c : s) {
    if (!is_digit(c)) return false;
  }
  return true;
}

// --- UTF-8 -------------------------------------------------------------------

[[noreturn]] void throw_invalid_utf8(std::string_view text, std::size_t at, const std::string& name) {
  const std::size_t from = at >= 12 ? at - 12 : 0;
  const std::string context = printable_utf8(text.substr(from, 24));
  if (name.empty()) {
    throw ConfigError(fmt::format("text: invalid UTF-8 at byte {}: \"{}{}\"", at, from > 0 ? "..." : "", context));
  }
  throw format_error(name, fmt::format("byte {}", at),
                     fmt::format("invalid UTF-8 in \"{}{}\"", from > 0 ? "..." : "", context));
}

// Decodes well-formed UTF-8 (checked before) into code points.
std::vector<char32_t> decode_utf8(std::string_view s) {
  std::vector<char32_t> out;
  out.reserve(s.size());
  for (std::size_t i = 0; i < s.size();) {
    const auto b = static_cast<unsigned char>(s[i]);
    int extra = 0;
    char32_t cp = b;
    if (b >= 0xF0) {
      extra = 3;
      cp = b & 0x07;
    } else if (b >= 0xE0) {
      extra = 2;
      cp = b & 0x0F;
    } else if (b >= 0xC0) {
      extra = 1;
      cp = b & 0x1F;
    }
    for (int k = 1; k <= extra; ++k) cp = (cp << 6) | (static_cast<unsigned char>(s[i + k]) & 0x3F);
    out.push_back(cp);
    i += static_cast<std::size_t>(extra) + 1;
  }
  return out;
}

// U+00C0..U+00FF without diacritics ("" for the two signs, x and /).
constexpr std::array<const char*, 64> kLatin1 = {
    "A", "A", "A", "A", "A", "A", "AE", "C", "E", "E", "E", "E", "I", "I", "I",  "I",   // C0
    "D", "N", "O", "O", "O", "O", "O",  "",  "O", "U", "U", "U", "U", "Y", "TH", "ss",  // D0
    "a", "a", "a", "a", "a", "a", "ae", "c", "e", "e", "e", "e", "i", "i", "i",  "i",   // E0
    "d", "n", "o", "o", "o", "o", "o",  "",  "o", "u", "u", "u", "u", "y", "th", "y",   // F0
};
// U+0100..U+017F (Latin Extended-A) without diacritics; '#' is IJ/ij, '%' OE/oe.
constexpr char kLatinA[] =
    "AaAaAaCcCcCcCcDdDdEeEeEeEeEeGgGgGgGgHhHhIiIiIiIiIi##JjKkkLlLlLlLlLlNnNnNnnNnOoOoOo%%RrRrRrSsSsSsSsTtTtTt"
    "UuUuUuUuUuUuWwYyYZzZzZzs";
static_assert(sizeof(kLatinA) == 129, "one letter per code point of U+0100..U+017F");

// The code point at k as ASCII (what normalisation reads), "" to drop it.
std::string fold(const std::vector<char32_t>& cps, std::size_t k) {
  const char32_t c = cps[k];
  const bool digit_before = k > 0 && cps[k - 1] >= '0' && cps[k - 1] <= '9';
  const bool digit_after = k + 1 < cps.size() && cps[k + 1] >= '0' && cps[k + 1] <= '9';
  if (c < 0x80) {
    if (c < 0x20 || c == 0x7F) return " ";
    return std::string(1, static_cast<char>(c));
  }
  if (c >= 0xC0 && c <= 0xFF) {
    const char* s = kLatin1[c - 0xC0];
    return *s != '\0' ? s : " ";
  }
  if (c >= 0x100 && c <= 0x17F) {
    const char l = kLatinA[c - 0x100];
    const bool upper = (c % 2) == 0;
    if (l == '#') return upper ? "IJ" : "ij";
    if (l == '%') return upper ? "OE" : "oe";
    return std::string(1, l);
  }
  switch (c) {
    case 0x00AD:
    case 0x200B:
    case 0x200C:
    case 0x200D:
    case 0x2060:
    case 0xFEFF:
      return "";  // soft hyphen, zero-width characters, BOM
    case 0x2018:
    case 0x2019:
    case 0x201A:
    case 0x201B:
    case 0x2032:
    case 0x02BC:
      return "'";
    case 0x2010:
    case 0x2011:
      return "-";  // hyphen, non-breaking hyphen
    case 0x2012:
    case 0x2013:
      return digit_before && digit_after ? "-" : " ";  // figure and en dash: a range between numbers
    case 0x2212:
      return digit_after ? "-" : " ";  // minus sign
    case 0x00B0:
      return " degrees ";
    case 0x00A3:
      return std::string(1, kPound);
    case 0x20AC:
      return std::string(1, kEuro);
    case 0x00A5:
      return std::string(1, kYen);
    default:
      return " ";  // other scripts, quotes, dashes, spaces, symbols
  }
}

// ASCII punctuation that never belongs to a word becomes spaces; & @ + #N
// become words. Kept: letters, digits, ' - . % $ and the currency bytes, and
// , : between digits.
std::string spell_symbols(const std::string& s) {
  std::string out;
  out.reserve(s.size() + 16);
  for (std::size_t i = 0; i < s.size(); ++i) {
    const char c = s[i];
    const bool digit_before = i > 0 && is_digit(s[i - 1]);
    const bool digit_after = i + 1 < s.size() && is_digit(s[i + 1]);
    if (is_alpha(c) || is_digit(c) || c == '\'' || c == '-' || c == '.' || c == '%' || is_currency(c) || c == ' ') {
      out += c;
    } else if (c == ',' || c == ':') {
      out += digit_before && digit_after ? c : ' ';
    } else if (c == '&') {
      out += " and ";
    } else if (c == '@') {
      out += " at ";
    } else if (c == '+') {
      out += " plus ";
    } else if (c == '#') {
      out += digit_after ? " number " : " ";
    } else {
      out += ' ';
    }
  }
  return out;
}

std::vector<std::string> split_spaces(std::string_view s) {
  std::vector<std::string> out;
  std::size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && s[i] == ' ') ++i;
    std::size_t j = i;
    while (j < s.size() && s[j] != ' ') ++j;
    if (j > i) out.emplace_back(s.substr(i, j - i));
    i = j;
  }
  return out;
}

// --- number words ------------------------------------------------------------

constexpr std::array<const char*, 20> kOnes = {
    "zero", "one",    "two",    "three",    "four",     "five",    "six",     "seven",     "eight",    "nine",
    "ten",  "eleven", "twelve", "thirteen", "fourteen", "fifteen", "sixteen", "seventeen", "eighteen", "nineteen"};
constexpr std::array<const char*, 10> kTens = {"",      "",      "twenty",  "thirty", "forty",
                                               "fifty", "sixty", "seventy", "eighty", "ninety"};
constexpr std::array<const char*, 6> kScales = {"", "thousand", "million", "billion", "trillion", "quadrillion"};
constexpr unsigned long long kMaxCardinal = 999'999'999'999'999'999ULL;

void append_below_thousand(unsigned g, std::string& out) {
  auto add = [&](const char* w) {
    if (!out.empty()) out += ' ';
    out += w;
  };
  if (g >= 100) {
    add(kOnes[g / 100]);
    add("hundred");
    g %= 100;
  }
  if (g >= 20) {
    add(kTens[g / 10]);
    if (g % 10 != 0) add(kOnes[g % 10]);
  } else if (g > 0) {
    add(kOnes[g]);
  }
}

std::string last_word_replaced(const std::string& words, const std::string& last) {
  const std::size_t sp = words.rfind(' ');
  return (sp == std::string::npos ? std::string() : words.substr(0, sp + 1)) + last;
}

std::string last_word(const std::string& words) {
  const std::size_t sp = words.rfind(' ');
  return sp == std::string::npos ? words : words.substr(sp + 1);
}

// "nineteen ninety" -> "nineteen nineties".
std::string pluralised(const std::string& words) {
  const std::string w = last_word(words);
  if (w.back() == 'y') return last_word_replaced(words, w.substr(0, w.size() - 1) + "ies");
  if (w.back() == 'x') return words + "es";
  return words + "s";
}

std::string digit_by_digit(std::string_view digits) {
  std::string out;
  for (char c : digits) {
    if (!out.empty()) out += ' ';
    out += kOnes[static_cast<std::size_t>(c - '0')];
  }
  return out;
}

std::optional<unsigned long long> parse_digits(std::string_view d) {
  if (!all_digits(d) || d.size() > 18) return std::nullopt;
  unsigned long long v = 0;
  for (char c : d) v = v * 10 + static_cast<unsigned long long>(c - '0');
  return v;
}

// Digits with well-placed thousands commas ("1,234,567") without them; nullopt otherwise.
std::optional<std::string> without_commas(std::string_view s) {
  if (s.find(',') == std::string_view::npos)
    return all_digits(s) ? std::optional<std::string>(std::string(s)) : std::nullopt;
  const std::vector<std::string> groups = split_fields(s, ',');
  std::string out;
  for (std::size_t g = 0; g < groups.size(); ++g) {
    const bool ok = g == 0 ? (groups[g].size() >= 1 && groups[g].size() <= 3) : groups[g].size() == 3;
    if (!ok || !all_digits(groups[g])) return std::nullopt;
    out += groups[g];
  }
  return out;
}

// An integer amount (money, percentages, signed numbers): cardinal, or digit
// by digit beyond 18 digits.
std::string amount_words(std::string_view digits) {
  const auto v = parse_digits(digits);
  return v ? cardinal_words(*v) : digit_by_digit(digits);
}

// A bare integer: leading zeros digit by digit ("007"), 1100..2099 as a year,
// else a cardinal.
std::string integer_words(std::string_view digits) {
  if (digits.size() > 1 && digits[0] == '0') return digit_by_digit(digits);
  const auto v = parse_digits(digits);
  if (!v) return digit_by_digit(digits);
  if (digits.size() == 4 && *v >= 1100 && *v <= 2099) return year_words(*v);
  return cardinal_words(*v);
}

// "[int][.frac]" with optional thousands commas in int: an amount, decimal as
// "point d d"; nullopt when not a number. `bare`: a lone integer may be a year.
std::optional<std::string> number_words(std::string_view s, bool bare) {
  const std::size_t dot = s.find('.');
  const std::string_view int_part = s.substr(0, dot);
  const std::string_view frac = dot == std::string_view::npos ? std::string_view() : s.substr(dot + 1);
  if (dot != std::string_view::npos && !all_digits(frac)) return std::nullopt;
  std::string words;
  if (!int_part.empty()) {
    const auto plain = without_commas(int_part);
    if (!plain) return std::nullopt;
    const bool had_commas = plain->size() != int_part.size();
    words = bare && !had_commas && dot == std::string_view::npos ? integer_words(*plain) : amount_words(*plain);
  } else if (dot == std::string_view::npos) {
    return std::nullopt;
  }
  if (dot != std::string_view::npos) {
    words += words.empty() ? "point " : " point ";
    words += digit_by_digit(frac);
  }
  return words;
}

// --- abbreviations -----------------------------------------------------------

struct Abbreviation {
  const char* key;  // lower case, inner dots kept ("e.g")
  const char* expansion;
  bool needs_period;  // only when written with its period ("prof." but not "prof")
};
constexpr Abbreviation kAbbreviations[] = {
    {"mr", "mister", false},   {"mrs", "missus", false},          {"ms", "miz", false},
    {"vs", "versus", false},   {"etc", "et cetera", false},       {"e.g", "for example", false},
    {"i.e", "that is", false}, {"a.k.a", "also known as", false}, {"jr", "junior", true},
    {"sr", "senior", true},    {"prof", "professor", true},       {"mt", "mount", true},
    {"ave", "avenue", true},   {"dept", "department", true},      {"approx", "approximately", true},
    {"fig", "figure", true},   {"inc", "incorporated", true},     {"ltd", "limited", true},
    {"gen", "general", true},  {"gov", "governor", true},         {"sgt", "sergeant", true},
    {"capt", "captain", true}, {"lt", "lieutenant", true},        {"col", "colonel", true},
    {"rev", "reverend", true}, {"vol", "volume", true},           {"govt", "government", true},
};

bool starts_upper(const std::string* token) {
  if (token == nullptr) return false;
  for (char c : *token) {
    if (is_alpha(c)) return is_upper(c);
    if (c != '\'' && c != '.') return false;
  }
  return false;
}

// "U.S.A" (the trailing period already stripped): letters each followed by a period.
bool is_dotted_acronym(std::string_view t) {
  if (t.size() < 3 || t.size() % 2 == 0) return false;
  for (std::size_t i = 0; i < t.size(); ++i) {
    if (i % 2 == 0 ? !is_alpha(t[i]) : t[i] != '.') return false;
  }
  return true;
}

class Normaliser {
 public:
  explicit Normaliser(std::vector<std::string> tokens) : tokens_(std::move(tokens)) {}

  std::vector<NormalisedWord> run() {
    for (i_ = 0; i_ < tokens_.size(); ++i_) token(tokens_[i_], /*top=*/true, 0);
    return std::move(out_);
  }

 private:
  void emit_words(const std::string& words, bool spelled = false) {
    for (auto& w : split_spaces(words)) out_.push_back({std::move(w), spelled});
  }
  const std::string* prev() const { return i_ > 0 ? &tokens_[i_ - 1] : nullptr; }
  const std::string* next() const { return i_ + 1 < tokens_.size() ? &tokens_[i_ + 1] : nullptr; }

  // One whitespace-separated token (`top`), or a piece of one at `depth`.
  // Pieces of pieces ("-$-$-5") are bounded: beyond kMaxDepth only the
  // letters are kept, so hostile input cannot recurse without end.
  void token(std::string t, bool top, int depth) {
    if (depth > kMaxDepth) {
      letters_only(t);
      return;
    }
    const bool had_period = trim(t);
    if (t.empty()) return;
    const std::string low = ascii_lower(t);
    if (abbreviation_or_acronym(t, low, top, had_period)) return;
    if (numeric(t, low, top, depth)) return;
    if (pieces(t, depth)) return;
    word(low);
  }

  // The letters of `t` as lower-case words, everything else a break.
  void letters_only(const std::string& t) {
    std::string w;
    for (char c : t + " ") {
      if (is_alpha(c)) {
        w += static_cast<char>(c | 0x20);
      } else if (!w.empty()) {
        out_.push_back({std::move(w), false});
        w.clear();
      }
    }
  }

  // Leading quotes and stray dashes or dots off `t` (a sign or a decimal
  // point before a digit stays), then trailing quotes, dashes and dots;
  // whether a trailing period was among them.
  static bool trim(std::string& t) {
    std::size_t b = 0;
    while (b < t.size()) {
      const char c = t[b];
      const bool before_number =
          b + 1 < t.size() && (is_digit(t[b + 1]) || (c == '-' && (is_currency(t[b + 1]) || t[b + 1] == '.')));
      if (c == '\'' || ((c == '-' || c == '.') && !before_number)) {
        ++b;
      } else {
        break;
      }
    }
    t.erase(0, b);
    bool had_period = false;
    while (!t.empty() && (t.back() == '\'' || t.back() == '-' || t.back() == '.')) {
      had_period = had_period || t.back() == '.';
      t.pop_back();
    }
    return had_period;
  }

  // "St", "Dr" and "No." by their neighbours (whole tokens only), the
  // abbreviations, dotted acronyms ("U.S.A", "U.S.A.'s"); false when `t` is
  // none of them.
  bool abbreviation_or_acronym(const std::string& t, const std::string& low, bool top, bool had_period) {
    if (top) {
      if (low == "st" || low == "dr") {
        const bool title = starts_upper(next()) || !starts_upper(prev());
        if (low == "st")
          emit_words(starts_upper(next()) ? "saint" : "street");
        else
          emit_words(title ? "doctor" : "drive");
        return true;
      }
      if (low == "no" && had_period && next() != nullptr && !next()->empty() && is_digit((*next())[0])) {
        emit_words("number");
        return true;
      }
    }
    for (const auto& a : kAbbreviations) {
      if (low == a.key && (had_period || !a.needs_period)) {
        emit_words(a.expansion);
        return true;
      }
    }
    if (is_dotted_acronym(t)) {
      for (std::size_t k = 0; k < low.size(); k += 2) out_.push_back({std::string(1, low[k]), true});
      return true;
    }
    // "U.S.A.'s": the letters, the last one possessive ("a's", still a spelled letter).
    if (low.size() > 2 && low.ends_with("'s")) {
      std::string stem = t.substr(0, t.size() - 2);
      if (!stem.empty() && stem.back() == '.') stem.pop_back();
      if (is_dotted_acronym(stem)) {
        const std::string letters = ascii_lower(stem);
        for (std::size_t k = 0; k < letters.size(); k += 2) out_.push_back({std::string(1, letters[k]), true});
        out_.back().text += "'s";
        return true;
      }
    }
    return false;
  }

  // Pieces: hyphenated words, words joined by periods, letters next to
  // digits, each a token at depth + 1; a lone "%" says "percent", other
  // symbols nothing; digits with misplaced commas each group alone. False
  // when `t` is one run of letters and apostrophes (a word).
  bool pieces(const std::string& t, int depth) {
    for (const char sep : {'-', '.'}) {
      if (t.find(sep) != std::string::npos) {
        for (const auto& piece : split_fields(t, sep)) token(piece, false, depth + 1);
        return true;
      }
    }
    std::vector<std::string> runs;
    int kind = -1;  // 0 letters and apostrophes, 1 digits and commas, 2 other
    for (char c : t) {
      const int k = is_alpha(c) || c == '\'' ? 0 : (is_digit(c) || c == ',') ? 1 : 2;
      if (k != kind) runs.emplace_back();
      kind = k;
      runs.back() += c;
    }
    if (runs.size() > 1) {
      for (const auto& r : runs) token(r, false, depth + 1);
      return true;
    }
    if (kind == 2) {
      if (t == "%") emit_words("percent");  // "50 %"; a lone currency symbol says nothing
      return true;
    }
    if (kind == 1) {  // digits with misplaced commas: each group alone
      for (const auto& piece : split_fields(t, ',')) token(piece, false, depth + 1);
      return true;
    }
    return false;
  }

  // A word: inner runs of apostrophes become one; none first or last.
  void word(const std::string& low) {
    std::string w;
    for (char c : low) {
      if (c == '\'' && (w.empty() || w.back() == '\'')) continue;
      w += c;
    }
    while (!w.empty() && w.back() == '\'') w.pop_back();
    if (!w.empty()) out_.push_back({w, false});
  }

  // Money, percentages, signs, ordinals, decades, times, ranges and plain
  // numbers; false when `t` is none of them.
  bool numeric(const std::string& t, const std::string& low, bool top, int depth) {
    if (!is_digit(t[0]) && !is_currency(t[0]) && t[0] != '-' && t[0] != '.') return false;
    if (t[0] == '-' && t.size() > 1) {
      const std::string rest = t.substr(1);
      if (is_currency(rest[0]) || (rest.find('-') == std::string::npos &&
                                   number_words(rest.back() == '%' ? rest.substr(0, rest.size() - 1) : rest, false))) {
        emit_words("minus");
        token(rest, false, depth + 1);
        return true;
      }
      return false;
    }
    if (is_currency(t[0])) {
      money(t[0], t.substr(1), top, depth);
      return true;
    }
    if (t.back() == '%') {
      const std::string amount = t.substr(0, t.size() - 1);
      if (auto w = number_words(amount, false)) {
        emit_words(*w + " percent");
        return true;
      }
      return false;
    }
    if (auto w = number_words(t, /*bare=*/true)) {
      emit_words(*w);
      return true;
    }
    // 21st, 2nd, 3rd, 100th
    if (low.size() > 2) {
      const std::string digits = low.substr(0, low.size() - 2), suffix = low.substr(low.size() - 2);
      if ((suffix == "st" || suffix == "nd" || suffix == "rd" || suffix == "th") && all_digits(digits)) {
        const auto v = parse_digits(digits);
        emit_words(v ? ordinal_words(*v) : digit_by_digit(digits));
        return true;
      }
    }
    // 1990s, 80s, 1990's
    for (const std::string_view suffix : {std::string_view("'s"), std::string_view("s")}) {
      if (low.size() > suffix.size() && low.ends_with(suffix)) {
        const std::string digits = low.substr(0, low.size() - suffix.size());
        if (all_digits(digits) && digits.size() <= 4) {
          emit_words(pluralised(integer_words(digits)));
          return true;
        }
      }
    }
    // 3:05 (h:mm)
    if (const auto colon = t.find(':'); colon != std::string::npos) {
      const std::string h = t.substr(0, colon), m = t.substr(colon + 1);
      if (all_digits(h) && h.size() <= 2 && all_digits(m) && m.size() == 2 && std::stoi(h) <= 24 &&
          std::stoi(m) <= 59) {
        std::string w = cardinal_words(static_cast<unsigned long long>(std::stoi(h)));
        const int mm = std::stoi(m);
        if (mm > 0 && mm < 10) w += std::string(" oh ") + kOnes[static_cast<std::size_t>(mm)];
        if (mm >= 10) w += " " + cardinal_words(static_cast<unsigned long long>(mm));
        emit_words(w);
        return true;
      }
      for (const auto& piece : split_fields(t, ':')) token(piece, false, depth + 1);
      return true;
    }
    // 10-20, 1990-1995
    if (const auto dash = t.find('-'); dash != std::string::npos) {
      const std::string a = t.substr(0, dash), b = t.substr(dash + 1);
      if (all_digits(a) && all_digits(b)) {
        if (a.size() == 3 && b.size() == 4) {  // 555-1234: a telephone number, digit by digit
          emit_words(digit_by_digit(a) + " " + digit_by_digit(b));
        } else {
          emit_words(integer_words(a) + " to " + integer_words(b));
        }
        return true;
      }
    }
    return false;
  }

  // $5.50, £1, €2.5, $2 million; `amount` follows the symbol.
  void money(char symbol, const std::string& amount, bool top, int depth) {
    struct Unit {
      const char *one, *many, *cent_one, *cent_many;
    };
    const Unit u = symbol == '$'      ? Unit{"dollar", "dollars", "cent", "cents"}
                   : symbol == kPound ? Unit{"pound", "pounds", "penny", "pence"}
                   : symbol == kEuro  ? Unit{"euro", "euros", "cent", "cents"}
                                      : Unit{"yen", "yen", nullptr, nullptr};
    const std::size_t dot = amount.find('.');
    const std::string whole = amount.substr(0, dot);
    const std::string frac = dot == std::string::npos ? "" : amount.substr(dot + 1);
    const auto plain = without_commas(whole.empty() ? "0" : whole);
    if (amount.empty() || !plain || (dot != std::string::npos && !all_digits(frac))) {
      token(amount, false, depth + 1);  // not an amount: read what follows the symbol
      return;
    }
    // "$2 million", "$1.5 billion": the scale word comes before the unit.
    const std::string* n = top ? next() : nullptr;
    if (n != nullptr) {
      std::string scale = ascii_lower(*n);
      while (!scale.empty() && (scale.back() == '.' || scale.back() == '\'')) scale.pop_back();
      if (scale == "thousand" || scale == "million" || scale == "billion" || scale == "trillion") {
        emit_words(*number_words(amount, false) + " " + scale + " " + u.many);
        ++i_;
        return;
      }
    }
    const auto w = parse_digits(*plain);
    const bool one = w && *w == 1;
    if (frac.empty() || frac.size() != 2 || u.cent_one == nullptr) {
      if (frac.empty())
        emit_words(amount_words(*plain) + " " + (one ? u.one : u.many));
      else
        emit_words(*number_words(amount, false) + " " + u.many);
      return;
    }
    const int cents = std::stoi(frac);
    std::string words;
    if (!(w && *w == 0) || cents == 0) words = amount_words(*plain) + " " + (one ? u.one : u.many);
    if (cents > 0) {
      if (!words.empty()) words += ' ';
      words += cardinal_words(static_cast<unsigned long long>(cents)) + " " + (cents == 1 ? u.cent_one : u.cent_many);
    }
    emit_words(words);
  }

  static constexpr int kMaxDepth = 16;
  std::vector<std::string> tokens_;
  std::size_t i_ = 0;
  std::vector<NormalisedWord> out_;
};

}  // namespace

std::string cardinal_words(unsigned long long n) {
  TB_CHECK(n <= kMaxCardinal, InternalError, "cardinal_words: {} is beyond 10^18 - 1", n);
  if (n == 0) return "zero";
  std::array<unsigned, 6> groups{};
  for (std::size_t g = 0; g < groups.size(); ++g) {
    groups[g] = static_cast<unsigned>(n % 1000);
    n /= 1000;
  }
  std::string out;
  for (std::size_t g = groups.size(); g-- > 0;) {
    if (groups[g] == 0) continue;
    append_below_thousand(groups[g], out);
    if (g > 0) {
      out += ' ';
      out += kScales[g];
    }
  }
  return out;
}

std::string ordinal_words(unsigned long long n) {
  const std::string words = cardinal_words(n);
  const std::string w = last_word(words);
  static const std::array<std::pair<const char*, const char*>, 7> kIrregular = {{{"one", "first"},
                                                                                 {"two", "second"},
                                                                                 {"three", "third"},
                                                                                 {"five", "fifth"},
                                                                                 {"eight", "eighth"},
                                                                                 {"nine", "ninth"},
                                                                                 {"twelve", "twelfth"}}};
  for (const auto& [card, ord] : kIrregular) {
    if (w == card) return last_word_replaced(words, ord);
  }
  if (w.back() == 'y') return last_word_replaced(words, w.substr(0, w.size() - 1) + "ieth");
  return words + "th";
}

std::string year_words(unsigned long long n) {
  if (n < 1100 || n > 2099) return cardinal_words(n);
  if (n >= 2000 && n <= 2009) return cardinal_words(n);  // two thousand five
  const unsigned long long hi = n / 100, lo = n % 100;
  if (lo == 0) return cardinal_words(hi) + " hundred";
  if (lo < 10) return cardinal_words(hi) + " oh " + kOnes[lo];
  return cardinal_words(hi) + " " + cardinal_words(lo);
}

std::vector<NormalisedWord> normalise_words(std::string_view text, const std::string& name) {
  if (const std::size_t bad = invalid_utf8_at(text); bad != std::string_view::npos) {
    throw_invalid_utf8(text, bad, name);
  }
  const std::vector<char32_t> cps = decode_utf8(text);
  std::string folded;
  folded.reserve(cps.size());
  for (std::size_t k = 0; k < cps.size(); ++k) folded += fold(cps, k);
  return Normaliser(split_spaces(spell_symbols(folded))).run();
}

std::vector<std::string> normalise_text(std::string_view text, const std::string& name) {
  std::vector<std::string> out;
  for (auto& w : normalise_words(text, name)) out.push_back(std::move(w.text));
  return out;
}

std::vector<std::string> normalise_text(std::string_view text) { return normalise_text(text, std::string()); }

}  // namespace tb
