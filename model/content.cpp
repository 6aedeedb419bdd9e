#include "model/content.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <unordered_map>
#include <utility>

#include <fmt/format.h>

#include "core/error.h"
#include "core/strings.h"
#include "model/phones.h"
#include "speech/g2p.h"
#include "speech/text_norm.h"

extern "C" {
#include <flite/flite.h>
// libflite_usenglish: mean and standard deviation of each phone's duration (s).
extern const dur_stat* const us_dur_stats[];
}

namespace tb {

namespace {

constexpr double kTouchS = 1e-6;  // boundaries closer than this are one boundary
constexpr const char* kSilenceLabel = "sil";

// Finite, non-negative times, end >= start, each interval starting no earlier
// than the previous one ends (less kTouchS).
void check_tier(const std::vector<Interval>& tier, const char* what, const std::string& name) {
  for (std::size_t i = 0; i < tier.size(); ++i) {
    const Interval& v = tier[i];
    TB_CHECK(std::isfinite(v.start_s) && std::isfinite(v.end_s), ConfigError,
             "{}: {} {} \"{}\": its times {} and {} are not both finite", name, what, i, printable_utf8(v.label),
             v.start_s, v.end_s);
    TB_CHECK(v.start_s >= 0.0 && v.end_s >= v.start_s, ConfigError,
             "{}: {} {} \"{}\": [{}, {}] s is not an interval of non-negative times", name, what, i,
             printable_utf8(v.label), v.start_s, v.end_s);
    if (i > 0) {
      const Interval& u = tier[i - 1];
      TB_CHECK(v.start_s >= u.end_s - kTouchS, ConfigError,
               "{}: {} {} \"{}\" starts at {} s, before {} {} \"{}\" ends at {} s (out of order or overlapping)", name,
               what, i, printable_utf8(v.label), v.start_s, what, i - 1, printable_utf8(u.label), u.end_s);
    }
  }
}

std::string quoted_words(const std::vector<std::string>& words) { return "\"" + join(words, " ") + "\""; }

}  // namespace

PhoneTrack phone_track(const Alignment& alignment, std::int64_t total_frames, double frame_s, const std::string& name) {
  TB_CHECK(total_frames >= 1, ConfigError, "{}: phone track: total_frames must be >= 1, got {}", name, total_frames);
  TB_CHECK(std::isfinite(frame_s) && frame_s > 0.0, ConfigError,
           "{}: phone track: frame_s must be finite and > 0, got {}", name, frame_s);
  const std::vector<Interval>& phones = alignment.phones;
  TB_CHECK(!phones.empty(), ConfigError, "{}: the alignment has no phone intervals", name);
  check_tier(phones, "phone", name);

  struct Segment {
    std::int64_t id;
    std::string label;
    double start_s;
  };
  std::vector<Segment> segments;
  const auto push = [&segments](std::int64_t id, std::string label, double start_s) {
    if (id == kSilencePhoneId && !segments.empty() && segments.back().id == kSilencePhoneId) return;  // merge
    segments.push_back({id, std::move(label), start_s});
  };
  double cursor = 0.0;
  for (std::size_t i = 0; i < phones.size(); ++i) {
    const Interval& p = phones[i];
    std::int64_t id = 0;
    try {
      id = phone_id(p.label);
    } catch (const ConfigError& e) {
      throw ConfigError(fmt::format("{}: phone {} at {} s: {}", name, i, p.start_s, e.what()));
    }
    TB_CHECK(id != kPadPhoneId, ConfigError, "{}: phone {} at {} s: \"{}\" is padding, not a phone", name, i, p.start_s,
             p.label);
    if (p.start_s > cursor + kTouchS) push(kSilencePhoneId, kSilenceLabel, cursor);
    push(id, id == kSilencePhoneId ? std::string(kSilenceLabel) : p.label, p.start_s);
    cursor = std::max(cursor, p.end_s);
  }
  push(kSilencePhoneId, kSilenceLabel, cursor);  // to the audio's end (dropped below when it gets no frame)

  // Boundaries from absolute times; the first is 0 and the last total_frames.
  const std::size_t n = segments.size();
  std::vector<std::int64_t> bounds(n + 1);
  bounds[0] = 0;
  for (std::size_t k = 1; k < n; ++k) {
    const double b = std::round(segments[k].start_s / frame_s);
    const auto clamped = b >= static_cast<double>(total_frames) ? total_frames : static_cast<std::int64_t>(b);
    bounds[k] = std::max(bounds[k - 1], clamped);
  }
  bounds[n] = total_frames;

  PhoneTrack track;
  track.total_frames = total_frames;
  for (std::size_t k = 0; k < n; ++k) {
    const std::int64_t frames = bounds[k + 1] - bounds[k];
    if (segments[k].id == kSilencePhoneId) {
      if (frames == 0) continue;
      if (!track.ids.empty() && track.ids.back() == kSilencePhoneId) {
        track.frames.back() += frames;
        continue;
      }
    }
    track.ids.push_back(segments[k].id);
    track.frames.push_back(frames);
    track.labels.push_back(segments[k].label);
  }
  return track;
}

namespace {

std::vector<std::string> normalised_side(std::string_view side, std::string_view spec, const char* kind,
                                         const char* which) {
  std::vector<std::string> words = normalise_text(side);
  TB_CHECK(!words.empty(), ConfigError, "{} \"{}\": no word {}", kind, spec, which);
  return words;
}

void check_utf8(std::string_view spec, const char* kind) {
  const std::size_t at = invalid_utf8_at(spec);
  TB_CHECK(at == std::string_view::npos, ConfigError, "{} \"{}\": invalid UTF-8 at byte {}", kind, printable_utf8(spec),
           at);
}

}  // namespace

ContentEdit parse_replace(std::string_view spec) {
  check_utf8(spec, "replace");
  const std::size_t eq = spec.find('=');
  TB_CHECK(eq != std::string_view::npos, ConfigError,
           "replace \"{}\": no '=' between the words and their replacement (\"old words=new words\")", spec);
  TB_CHECK(spec.find('=', eq + 1) == std::string_view::npos, ConfigError,
           "replace \"{}\": more than one '=' (\"old words=new words\")", spec);
  ContentEdit edit;
  edit.words = normalised_side(spec.substr(0, eq), spec, "replace", "before '='");
  edit.replacement = normalised_side(spec.substr(eq + 1), spec, "replace", "after '='");
  return edit;
}

ContentEdit parse_mute(std::string_view spec) {
  check_utf8(spec, "mute");
  TB_CHECK(spec.find('=') == std::string_view::npos, ConfigError,
           "mute \"{}\": a mute takes words only; '=' is for a replacement", spec);
  ContentEdit edit;
  edit.words = normalised_side(spec, spec, "mute", "to mute");
  edit.mute = true;
  return edit;
}

double lexicon_duration_s(std::string_view phone) {
  static const std::unordered_map<std::string, double> kMeans = [] {
    std::unordered_map<std::string, double> m;
    for (std::size_t i = 0; us_dur_stats[i] != nullptr; ++i) {
      m.emplace(us_dur_stats[i]->phone, static_cast<double>(us_dur_stats[i]->mean));
    }
    return m;
  }();
  if (is_silence(phone)) return kMeans.at("pau");
  const std::int64_t id = phone_id(phone);  // throws ConfigError on a label that is not ARPABET
  TB_CHECK(id != kPadPhoneId, ConfigError, "lexicon duration: \"{}\" is padding, not a phone", phone);
  std::string key = ascii_lower(phone_base(phone));
  if (key == "ah" && phone.back() == '0') key = "ax";
  const auto it = kMeans.find(key);
  TB_CHECK(it != kMeans.end(), InternalError, "lexicon duration: flite's us_dur_stats has no \"{}\"", key);
  return it->second;
}

namespace {

// One normalised word of the words tier and the interval it came from.
struct Token {
  std::string text;
  std::size_t interval = 0;
  bool first = false;  // the first word of its interval's label
  bool last = false;   // the last word of its interval's label
};

std::vector<Token> word_tokens(const std::vector<Interval>& words, const std::string& name) {
  std::vector<Token> tokens;
  for (std::size_t i = 0; i < words.size(); ++i) {
    if (is_silence(words[i].label)) continue;
    const std::vector<std::string> parts = normalise_text(words[i].label, name);
    for (std::size_t k = 0; k < parts.size(); ++k) tokens.push_back({parts[k], i, k == 0, k + 1 == parts.size()});
  }
  return tokens;
}

// The range of word intervals [first, last] of the phrase's first occurrence.
std::optional<std::pair<std::size_t, std::size_t>> find_phrase(const std::vector<Token>& tokens,
                                                               const std::vector<std::string>& phrase) {
  if (phrase.empty() || phrase.size() > tokens.size()) return std::nullopt;
  for (std::size_t p = 0; p + phrase.size() <= tokens.size(); ++p) {
    if (!tokens[p].first || !tokens[p + phrase.size() - 1].last) continue;
    bool match = true;
    for (std::size_t k = 0; k < phrase.size() && match; ++k) match = tokens[p + k].text == phrase[k];
    if (match) return std::make_pair(tokens[p].interval, tokens[p + phrase.size() - 1].interval);
  }
  return std::nullopt;
}

[[noreturn]] void phrase_not_found(const std::vector<Token>& tokens, const std::vector<std::string>& phrase,
                                   const char* kind, const std::string& name) {
  std::vector<std::string> vocabulary;
  for (const Token& t : tokens) {
    if (std::find(vocabulary.begin(), vocabulary.end(), t.text) == vocabulary.end()) vocabulary.push_back(t.text);
  }
  for (const std::string& w : phrase) {
    if (std::find(vocabulary.begin(), vocabulary.end(), w) != vocabulary.end()) continue;
    const std::vector<std::string> near = closest_names(w, vocabulary);
    throw ConfigError(
        fmt::format("{}: cannot {} {}: the alignment has no word \"{}\" ({})", name, kind, quoted_words(phrase), w,
                    near.empty() ? std::string("no word of it is close") : "closest: " + join(near, ", ")));
  }
  throw ConfigError(
      fmt::format("{}: cannot {} {}: the alignment has these words, but never in this order "
                  "as whole consecutive words",
                  name, kind, quoted_words(phrase)));
}

struct Located {
  std::size_t edit = 0;
  std::size_t first = 0, last = 0;  // word intervals
  double start_s = 0.0, end_s = 0.0;
};

// The parts of `p` outside every span (spans sorted by time, disjoint); parts
// of at most kTouchS are dropped. A phone touching no span is returned as it is.
void subtract_spans(const Interval& p, const std::vector<Located>& spans, std::vector<Interval>* out) {
  double from = p.start_s;
  bool cut = false;
  for (const Located& s : spans) {
    if (p.end_s <= s.start_s + kTouchS || p.start_s >= s.end_s - kTouchS) continue;  // no overlap
    cut = true;
    if (s.start_s - from > kTouchS) out->push_back({from, s.start_s, p.label});
    from = std::max(from, s.end_s);
  }
  if (!cut) {
    out->push_back(p);
  } else if (p.end_s - from > kTouchS) {
    out->push_back({from, p.end_s, p.label});
  }
}

void sort_by_start(std::vector<Interval>* tier) {
  std::stable_sort(tier->begin(), tier->end(),
                   [](const Interval& a, const Interval& b) { return a.start_s < b.start_s; });
}

}  // namespace

EditResult apply_edits(const Alignment& alignment, const std::vector<ContentEdit>& edits, const std::string& name) {
  check_tier(alignment.words, "word", name);
  check_tier(alignment.phones, "phone", name);
  const std::vector<Token> tokens = word_tokens(alignment.words, name);

  // Find every edit's words, then refuse overlaps.
  std::vector<std::vector<std::string>> phrases(edits.size()), replacements(edits.size());
  std::vector<Located> located;
  for (std::size_t e = 0; e < edits.size(); ++e) {
    const ContentEdit& edit = edits[e];
    const char* kind = edit.mute ? "mute" : "replace";
    phrases[e] = normalise_text(join(edit.words, " "));
    TB_CHECK(!phrases[e].empty(), ConfigError, "{}: edit {} ({}) has no words to find", name, e, kind);
    if (edit.mute) {
      TB_CHECK(edit.replacement.empty(), ConfigError, "{}: mute {} has replacement words {}", name,
               quoted_words(phrases[e]), quoted_words(edit.replacement));
    } else {
      replacements[e] = normalise_text(join(edit.replacement, " "));
      TB_CHECK(!replacements[e].empty(), ConfigError, "{}: replace {} has no replacement words", name,
               quoted_words(phrases[e]));
    }
    const auto range = find_phrase(tokens, phrases[e]);
    if (!range) phrase_not_found(tokens, phrases[e], kind, name);
    located.push_back(
        {e, range->first, range->second, alignment.words[range->first].start_s, alignment.words[range->second].end_s});
  }
  std::vector<Located> sorted = located;
  std::sort(sorted.begin(), sorted.end(), [](const Located& a, const Located& b) { return a.first < b.first; });
  for (std::size_t k = 1; k < sorted.size(); ++k) {
    const Located& a = sorted[k - 1];
    const Located& b = sorted[k];
    TB_CHECK(b.first > a.last, ConfigError, "{}: the edits {} ({}-{} s) and {} ({}-{} s) overlap", name,
             quoted_words(phrases[a.edit]), a.start_s, a.end_s, quoted_words(phrases[b.edit]), b.start_s, b.end_s);
  }

  EditResult result;
  Alignment& out = result.alignment;
  for (const Interval& p : alignment.phones) subtract_spans(p, sorted, &out.phones);
  for (std::size_t i = 0; i < alignment.words.size(); ++i) {
    const bool edited =
        std::any_of(sorted.begin(), sorted.end(), [i](const Located& s) { return i >= s.first && i <= s.last; });
    if (!edited) out.words.push_back(alignment.words[i]);
  }

  result.spans.resize(edits.size());
  for (const Located& s : located) {
    const ContentEdit& edit = edits[s.edit];
    EditedSpan& span = result.spans[s.edit];
    span.start_s = s.start_s;
    span.end_s = s.end_s;
    if (edit.mute) {
      span.description = "mute " + quoted_words(phrases[s.edit]);
      out.phones.push_back({s.start_s, s.end_s, kSilenceLabel});
      continue;
    }
    span.description =
        fmt::format("replace {} with {}", quoted_words(phrases[s.edit]), quoted_words(replacements[s.edit]));
    const std::vector<Pronunciation> said = g2p(join(replacements[s.edit], " "));
    TB_CHECK(!said.empty(), InternalError, "{}: no phones for {}", name, quoted_words(replacements[s.edit]));
    double total = 0.0;
    for (const Pronunciation& w : said) {
      for (const std::string& ph : w.phones) total += lexicon_duration_s(ph);
    }
    const double length_s = s.end_s - s.start_s;
    double cumulative = 0.0;
    std::size_t left = 0;
    for (const Pronunciation& w : said) left += w.phones.size();
    for (const Pronunciation& w : said) {
      const double word_start = s.start_s + length_s * cumulative / total;
      for (const std::string& ph : w.phones) {
        const double start = s.start_s + length_s * cumulative / total;
        cumulative += lexicon_duration_s(ph);
        const double end = --left == 0 ? s.end_s : s.start_s + length_s * cumulative / total;
        out.phones.push_back({start, end, ph});
      }
      const double word_end = left == 0 ? s.end_s : s.start_s + length_s * cumulative / total;
      out.words.push_back({word_start, word_end, w.word});
    }
  }
  sort_by_start(&out.phones);
  sort_by_start(&out.words);
  return result;
}

}  // namespace tb
