#include "datasets/formats/textgrid.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <string>
#include <string_view>

#include "core/atomic_file.h"
#include "core/error.h"
#include "core/input_file.h"
#include "core/strings.h"
#include "datasets/formats/inspect.h"
#include "datasets/formats/text_encoding.h"
#include "datasets/formats/text_tokens.h"

namespace tb {

namespace {

// Times may disagree by this much (Praat and MFA round tier ends differently).
constexpr double kSlack_s = 1e-6;

std::size_t count_lines(std::string_view text, std::size_t upto) {
  return 1 + static_cast<std::size_t>(std::count(text.begin(), text.begin() + static_cast<std::ptrdiff_t>(upto), '\n'));
}

// UTF-16 text after its BOM (`bom_bytes`: 2, or 0 without one) to UTF-8; a
// problem is named by its line (odd length: by its byte offset in the file,
// BOM included).
std::string textgrid_utf16(std::string_view bytes, bool big_endian, std::size_t bom_bytes, const std::string& name) {
  Utf16Text t = utf16_to_utf8(bytes, big_endian);
  if (t.problem == Utf16Problem::kOddLength) {
    throw format_error(name, fmt::format("byte {}", bom_bytes + t.problem_byte),
                       "UTF-16 text with an odd number of bytes");
  }
  if (!t.ok()) throw format_error(name, fmt::format("line {}", count_lines(t.utf8, t.utf8.size())), "an unpaired UTF-16 surrogate");
  return std::move(t.utf8);
}

// Praat's text formats are a stream of values: numbers, "strings" (with ""
// for a quote, possibly over several lines) and <flags>. Keys ("xmin =",
// "item [1]:", "intervals: size =") are words that are neither and are
// skipped, which is how the long and the short format read alike.
struct Token {
  enum Kind { kNumber, kString, kFlag } kind;
  std::string text;
  double number = 0.0;
  std::size_t line = 0;
};

std::vector<Token> tokenize(std::string_view text, const std::string& name) {
  std::vector<Token> out;
  TextTokens tokens(text, name, "", '"');
  while (const auto t = tokens.next()) {
    const std::string_view word = t->text;
    if (t->quoted) {
      out.push_back(Token{Token::kString, std::string(word), 0.0, t->line});
    } else if (word.size() >= 2 && word.front() == '<' && word.back() == '>') {
      out.push_back(Token{Token::kFlag, std::string(word), 0.0, t->line});
    } else {
      // A number, or a word that reads as one but is not finite (nan, inf,
      // -inf, 1e999): kept as a number token so that the reader of the field
      // names it. Other words are keys and are skipped.
      double v = 0.0;
      const char* first = word.data() + (word[0] == '+' ? 1 : 0);
      auto r = std::from_chars(first, word.data() + word.size(), v);
      if (r.ptr == word.data() + word.size() && (r.ec == std::errc() || r.ec == std::errc::result_out_of_range)) {
        // Out of range: strtod rounds it (to +-inf, or to 0 for 1e-400).
        if (r.ec != std::errc()) v = std::strtod(std::string(word).c_str(), nullptr);
        out.push_back(Token{Token::kNumber, std::string(word), v, t->line});
      }
    }
  }
  return out;
}

class TokenReader {
 public:
  TokenReader(std::vector<Token> tokens, const std::string& name) : tokens_(std::move(tokens)), name_(name) {}

  const Token& next(Token::Kind kind, const char* what) {
    if (pos_ >= tokens_.size()) {
      throw format_error(name_, fmt::format("line {}", tokens_.empty() ? 1 : tokens_.back().line),
                         fmt::format("the file ends where {} was expected", what));
    }
    const Token& t = tokens_[pos_];
    if (t.kind != kind) {
      throw format_error(name_, fmt::format("line {}", t.line), fmt::format("expected {}, got '{}'", what, t.text.substr(0, 40)));
    }
    ++pos_;
    return t;
  }
  double number(const char* what) {
    const Token& t = next(Token::kNumber, what);
    if (!std::isfinite(t.number)) {
      throw format_error(name_, fmt::format("line {}", t.line), fmt::format("{} '{}' is not a finite number", what, t.text.substr(0, 40)));
    }
    return t.number;
  }
  std::string string(const char* what) {
    const Token& t = next(Token::kString, what);
    if (invalid_utf8_at(t.text) != std::string_view::npos) {
      throw format_error(name_, fmt::format("line {}", t.line), fmt::format("{} is not valid UTF-8", what));
    }
    return t.text;
  }
  std::size_t count(const char* what) {
    const Token& t = next(Token::kNumber, what);
    if (!std::isfinite(t.number) || t.number < 0 || t.number != std::floor(t.number)) {
      throw format_error(name_, fmt::format("line {}", t.line), fmt::format("{} must be a whole number, got {}", what, t.text));
    }
    // Each item takes at least one more token: a count beyond them is a lie.
    if (t.number > static_cast<double>(tokens_.size() - pos_)) {
      throw format_error(name_, fmt::format("line {}", t.line), fmt::format("{} {} exceeds what the file holds", what, t.text));
    }
    return static_cast<std::size_t>(t.number);
  }
  bool peek_flag() const { return pos_ < tokens_.size() && tokens_[pos_].kind == Token::kFlag; }
  std::size_t line() const { return pos_ == 0 ? 1 : tokens_[pos_ - 1].line; }
  bool at_end() const { return pos_ >= tokens_.size(); }

 private:
  std::vector<Token> tokens_;
  const std::string& name_;
  std::size_t pos_ = 0;
};

std::string quote(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"') out += "\"\"";
    else out.push_back(c);
  }
  out.push_back('"');
  return out;
}

bool ends_with(std::string_view s, std::string_view suffix) {
  return s.size() >= suffix.size() && s.substr(s.size() - suffix.size()) == suffix;
}

const TextGridTier* find_mfa_tier(const TextGrid& grid, const char* kind) {
  const std::string suffix = std::string(" - ") + kind;
  for (const auto& t : grid.tiers) {
    const std::string n = ascii_lower(t.name);
    if (n == kind || ends_with(n, suffix)) return &t;
  }
  return nullptr;
}

}  // namespace

const TextGridTier* TextGrid::find_tier(const std::string& name) const {
  for (const auto& t : tiers) {
    if (t.name == name) return &t;
  }
  return nullptr;
}

TextGrid parse_textgrid(std::string_view bytes, const std::string& name) {
  std::string text;
  const SniffedEncoding enc = sniff_text_encoding(bytes);
  bytes.remove_prefix(enc.bom_bytes);
  if (enc.encoding == TextEncoding::kUtf8) {
    text = std::string(bytes);
  } else {
    text = textgrid_utf16(bytes, enc.encoding == TextEncoding::kUtf16Be, enc.bom_bytes, name);
  }
  if (const std::size_t bad = invalid_utf8_at(text); bad != std::string_view::npos) {
    throw format_error(name, fmt::format("line {}", count_lines(text, bad)), fmt::format("invalid UTF-8 at byte {}", bad));
  }
  TokenReader in(tokenize(text, name), name);
  const std::string file_type = in.string("File type = \"ooTextFile\"");
  if (file_type != "ooTextFile" && file_type != "ooTextFile short") {
    throw format_error(name, "line 1", fmt::format("expected File type \"ooTextFile\", got \"{}\"", file_type.substr(0, 40)));
  }
  const std::string object_class = in.string("Object class = \"TextGrid\"");
  if (object_class != "TextGrid") {
    throw format_error(name, fmt::format("line {}", in.line()), fmt::format("expected Object class \"TextGrid\", got \"{}\"", object_class.substr(0, 40)));
  }
  TextGrid grid;
  grid.xmin = in.number("xmin");
  grid.xmax = in.number("xmax");
  if (grid.xmax < grid.xmin) throw format_error(name, fmt::format("line {}", in.line()), fmt::format("xmax {} < xmin {}", grid.xmax, grid.xmin));
  const std::string flag = in.next(Token::kFlag, "<exists> or <absent>").text;
  if (flag == "<absent>") return grid;
  if (flag != "<exists>") throw format_error(name, fmt::format("line {}", in.line()), fmt::format("expected <exists>, got {}", flag));
  const std::size_t num_tiers = in.count("the tier count");
  for (std::size_t k = 0; k < num_tiers; ++k) {
    TextGridTier tier;
    tier.tier_class = in.string("a tier class");
    const std::size_t tier_line = in.line();
    tier.name = in.string("a tier name");
    tier.xmin = in.number("the tier's xmin");
    tier.xmax = in.number("the tier's xmax");
    const auto where = [&] { return fmt::format("line {}", in.line()); };
    const auto tier_what = [&](const std::string& what) { return fmt::format("tier {} \"{}\": {}", k + 1, tier.name, what); };
    if (tier.xmax < tier.xmin) throw format_error(name, where(), tier_what(fmt::format("xmax {} < xmin {}", tier.xmax, tier.xmin)));
    if (tier.xmin < grid.xmin - kSlack_s || tier.xmax > grid.xmax + kSlack_s) {
      throw format_error(name, where(), tier_what(fmt::format("[{}, {}] is outside the grid's [{}, {}]", tier.xmin, tier.xmax, grid.xmin, grid.xmax)));
    }
    if (tier.tier_class == "IntervalTier") {
      const std::size_t n = in.count("the interval count");
      double previous_end = tier.xmin;
      for (std::size_t i = 0; i < n; ++i) {
        Interval iv;
        iv.start_s = in.number("an interval's xmin");
        iv.end_s = in.number("an interval's xmax");
        iv.label = in.string("an interval's text");
        if (iv.end_s < iv.start_s) throw format_error(name, where(), tier_what(fmt::format("interval {} ends ({}) before it starts ({})", i + 1, iv.end_s, iv.start_s)));
        if (iv.start_s < previous_end - kSlack_s) {
          throw format_error(name, where(), tier_what(fmt::format("interval {} starts at {}, before the previous one ends ({})", i + 1, iv.start_s, previous_end)));
        }
        if (iv.end_s > tier.xmax + kSlack_s) {
          throw format_error(name, where(), tier_what(fmt::format("interval {} ends at {}, after the tier's xmax {}", i + 1, iv.end_s, tier.xmax)));
        }
        previous_end = iv.end_s;
        tier.intervals.push_back(std::move(iv));
      }
    } else if (tier.tier_class == "TextTier") {
      const std::size_t n = in.count("the point count");
      double previous = tier.xmin;
      for (std::size_t i = 0; i < n; ++i) {
        TextGridPoint p;
        p.time_s = in.number("a point's time");
        p.mark = in.string("a point's mark");
        if (p.time_s < previous - kSlack_s || p.time_s > tier.xmax + kSlack_s) {
          throw format_error(name, where(), tier_what(fmt::format("point {} at {} is out of order or outside [{}, {}]", i + 1, p.time_s, tier.xmin, tier.xmax)));
        }
        previous = p.time_s;
        tier.points.push_back(std::move(p));
      }
    } else {
      throw format_error(name, fmt::format("line {}", tier_line),
                         fmt::format("tier class \"{}\" (expected \"IntervalTier\" or \"TextTier\")", tier.tier_class.substr(0, 40)));
    }
    grid.tiers.push_back(std::move(tier));
  }
  return grid;
}

TextGrid read_textgrid(const std::filesystem::path& path, FileDigest* digest) {
  return parse_textgrid(read_input_text(path, kMaxTextInputBytes, digest), path.string());
}

namespace {
template <typename... A>
void put_to(std::string& out, fmt::format_string<A...> f, A&&... args) {
  fmt::format_to(std::back_inserter(out), f, std::forward<A>(args)...);
}
}  // namespace

#define put(...) put_to(out, __VA_ARGS__)

std::string textgrid_text(const TextGrid& grid) {
  std::string out;
  put("File type = \"ooTextFile\"\nObject class = \"TextGrid\"\n\n");
  put("xmin = {} \nxmax = {} \n", grid.xmin, grid.xmax);
  if (grid.tiers.empty()) {
    put("tiers? <absent> \n");
    return out;
  }
  put("tiers? <exists> \nsize = {} \nitem []: \n", grid.tiers.size());
  for (std::size_t k = 0; k < grid.tiers.size(); ++k) {
    const auto& t = grid.tiers[k];
    const bool points = t.tier_class == "TextTier";
    TB_CHECK(points || t.tier_class == "IntervalTier", FormatError, "write_textgrid: tier \"{}\" has class \"{}\"", t.name, t.tier_class);
    put("    item [{}]:\n        class = {} \n        name = {} \n        xmin = {} \n        xmax = {} \n", k + 1,
        quote(t.tier_class), quote(t.name), t.xmin, t.xmax);
    if (points) {
      put("        points: size = {} \n", t.points.size());
      for (std::size_t i = 0; i < t.points.size(); ++i) {
        put("        points [{}]:\n            number = {} \n            mark = {} \n", i + 1, t.points[i].time_s, quote(t.points[i].mark));
      }
    } else {
      put("        intervals: size = {} \n", t.intervals.size());
      for (std::size_t i = 0; i < t.intervals.size(); ++i) {
        const auto& iv = t.intervals[i];
        put("        intervals [{}]:\n            xmin = {} \n            xmax = {} \n            text = {} \n", i + 1, iv.start_s, iv.end_s,
            quote(iv.label));
      }
    }
  }
  return out;
}

#undef put

void write_textgrid(const std::filesystem::path& path, const TextGrid& grid) { write_file_atomic(path, textgrid_text(grid)); }

Alignment read_textgrid_alignment(const std::filesystem::path& path, FileDigest* digest) {
  return to_alignment(read_textgrid(path, digest), path.string());
}

Alignment to_alignment(const TextGrid& grid, const std::string& name) {
  const TextGridTier* phones = find_mfa_tier(grid, "phones");
  if (phones == nullptr || phones->tier_class != "IntervalTier") {
    std::string names;
    for (const auto& t : grid.tiers) names += (names.empty() ? "\"" : ", \"") + t.name + "\"";
    throw format_error(name, "", fmt::format("no interval tier \"phones\" or \"<speaker> - phones\" (tiers: {})", names.empty() ? "none" : names));
  }
  Alignment a;
  a.phones = phones->intervals;
  const TextGridTier* words = find_mfa_tier(grid, "words");
  if (words != nullptr && words->tier_class == "IntervalTier") a.words = words->intervals;
  return a;
}

namespace {
// Intervals covering [0, end_s] with empty labels in the gaps, as Praat wants.
std::vector<Interval> cover(const std::vector<Interval>& in, double end_s) {
  std::vector<Interval> out;
  double t = 0.0;
  for (const auto& iv : in) {
    if (iv.start_s > t + kSlack_s) out.push_back(Interval{t, iv.start_s, ""});
    out.push_back(iv);
    t = std::max(t, iv.end_s);
  }
  if (end_s > t + kSlack_s) out.push_back(Interval{t, end_s, ""});
  return out;
}
}  // namespace

TextGrid from_alignment(const Alignment& alignment, double duration_s) {
  TextGrid g;
  g.xmin = 0.0;
  g.xmax = std::max(duration_s, alignment.duration_s());
  g.tiers.push_back(TextGridTier{"words", "IntervalTier", 0.0, g.xmax, cover(alignment.words, g.xmax), {}});
  g.tiers.push_back(TextGridTier{"phones", "IntervalTier", 0.0, g.xmax, cover(alignment.phones, g.xmax), {}});
  return g;
}

nlohmann::json inspect_textgrid(const std::filesystem::path& path) {
  const TextGrid g = read_textgrid(path);
  nlohmann::json tiers = nlohmann::json::array();
  for (const auto& t : g.tiers) {
    tiers.push_back({{"name", t.name},
                     {"class", t.tier_class},
                     {"intervals", t.tier_class == "TextTier" ? t.points.size() : t.intervals.size()}});
  }
  return nlohmann::json{{"format", "textgrid"}, {"xmin", g.xmin}, {"xmax", g.xmax}, {"tiers", tiers}};
}

}  // namespace tb
