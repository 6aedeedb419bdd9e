#include "speech/g2p.h"

#include <algorithm>
#include <fstream>
#include <memory>
#include <mutex>
#include <string>
#include <unordered_map>

extern "C" {
#include <flite/flite.h>
cst_lexicon* cmu_lex_init(void);
}

#include <fmt/format.h>

#include "core/alignment.h"
#include "core/error.h"
#include "core/strings.h"
#include "datasets/synth/speech.h"  // flite_mutex
#include "speech/text_norm.h"

namespace tb {

namespace {

constexpr std::size_t kMaxWordLetters = 100;

struct Looked {
  std::vector<std::string> phones;  // ARPABET
  bool in_lexicon = false;
};

// A flite phone ("ax0", "ih", "k") as ARPABET ("AH0", "IH0", "K").
std::string arpabet(std::string_view flite_phone) {
  std::string p(flite_phone);
  char digit = '0';
  if (!p.empty() && p.back() >= '0' && p.back() <= '2') {
    digit = p.back();
    p.pop_back();
  }
  if (p == "ax") p = "ah";
  for (char& c : p) c = static_cast<char>(c >= 'a' && c <= 'z' ? c - 'a' + 'A' : c);
  if (is_arpabet_vowel(p)) p += digit;
  return p;
}

// CMUdict as Debian's pocketsphinx-en-us ships it ("word PH PH ..." and
// "word(2) ..." lines, no stress): word -> its pronunciations, phones joined
// by spaces. Read once; empty when the file is absent.
const std::unordered_map<std::string, std::vector<std::string>>& cmudict() {
  static const auto dict = [] {
    std::unordered_map<std::string, std::vector<std::string>> d;
    std::ifstream in(kCmuDictPath);
    std::string line;
    while (std::getline(in, line)) {
      const std::size_t space = line.find(' ');
      if (space == std::string::npos || space == 0) continue;
      std::string word = line.substr(0, space);
      if (const std::size_t paren = word.find('('); paren != std::string::npos) word.resize(paren);
      std::string phones = line.substr(space + 1);
      while (!phones.empty() && (phones.back() == '\r' || phones.back() == ' ')) phones.pop_back();
      d[word].push_back(std::move(phones));
    }
    return d;
  }();
  return dict;
}

// flite's entry for `key` (letters, or a clitic such as "'ll"), holding the
// flite lock for the calls.
Looked lookup(const std::string& key) {
  std::vector<std::string> raw;
  bool in_lexicon = false;
  {
    std::lock_guard<std::mutex> lock(flite_mutex());
    static const cst_lexicon* const lex = cmu_lex_init();
    in_lexicon = in_lex(lex, key.c_str(), nullptr, nullptr) != 0;
    const std::unique_ptr<cst_val, void (*)(cst_val*)> phones(lex_lookup(lex, key.c_str(), nullptr, nullptr),
                                                              [](cst_val* v) { delete_val(v); });
    for (const cst_val* p = phones.get(); p != nullptr; p = val_cdr(p)) raw.emplace_back(val_string(val_car(p)));
  }
  Looked out;
  out.in_lexicon = in_lexicon;
  for (const auto& p : raw) out.phones.push_back(arpabet(p));
  if (!out.in_lexicon && !out.phones.empty() && key.front() != '\'') {
    // A word flite pruned from its lexicon because its rules say it as
    // CMUdict does: the rules' phones are a dictionary pronunciation.
    const auto& dict = cmudict();
    if (const auto it = dict.find(key); it != dict.end()) {
      std::string bare;
      for (const auto& p : out.phones) bare += (bare.empty() ? "" : " ") + phone_base(p);
      out.in_lexicon = std::find(it->second.begin(), it->second.end(), bare) != it->second.end();
    }
  }
  return out;
}

bool is_normalised_word(std::string_view w) {
  if (w.empty() || w.front() == '\'' || w.back() == '\'' || w.find("''") != std::string_view::npos) return false;
  for (char c : w) {
    if (!((c >= 'a' && c <= 'z') || c == '\'')) return false;
  }
  return true;
}

Pronunciation pronounce_word(const std::string& word, bool spelled_letter) {
  TB_CHECK(is_normalised_word(word), ConfigError,
           "pronounce: \"{}\" is not a normalised word (lower-case a-z and inner apostrophes; see normalise_text)",
           printable_utf8(word.substr(0, 120)));
  TB_CHECK(word.size() <= kMaxWordLetters, ConfigError, "pronounce: \"{}...\" has {} characters, more than {}",
           word.substr(0, 40), word.size(), kMaxWordLetters);
  Pronunciation out;
  out.word = word;
  if (spelled_letter && word == "a") {  // the letter's name; flite's "_a"
    out.phones = {"EY1"};
    out.in_lexicon = true;
    return out;
  }
  const std::size_t apostrophe = word.rfind('\'');
  if (apostrophe != std::string::npos) {
    const std::string base = word.substr(0, apostrophe), clitic = word.substr(apostrophe);
    if (clitic == "'s" || clitic == "'ll" || clitic == "'ve" || clitic == "'d") {
      // flite's us_tokentowords splits these off; its cmu_postlex then voices them.
      const Pronunciation b = pronounce_word(base, spelled_letter);  // "a's" of "U.S.A.'s": the letter
      out.phones = b.phones;
      out.in_lexicon = b.in_lexicon;
      const std::string last = phone_base(b.phones.back());
      static const std::vector<std::string> kSibilant = {"S", "Z", "SH", "ZH", "CH", "JH"};
      static const std::vector<std::string> kVoiceless = {"P", "T", "K", "F", "TH", "HH"};
      auto among = [&](const std::vector<std::string>& set) {
        return std::find(set.begin(), set.end(), last) != set.end();
      };
      if (clitic == "'s") {
        if (among(kSibilant)) {
          out.phones.insert(out.phones.end(), {"AH0", "Z"});
        } else {
          out.phones.push_back(among(kVoiceless) ? "S" : "Z");
        }
      } else {
        if (!is_arpabet_vowel(last)) out.phones.push_back("AH0");
        const Looked c = lookup(clitic);
        out.phones.insert(out.phones.end(), c.phones.begin(), c.phones.end());
      }
      return out;
    }
    // Any other apostrophe is dropped, as flite drops it ("don't" as "dont").
    std::string joined = base + clitic.substr(1);
    Pronunciation p = pronounce_word(joined, false);
    p.word = word;
    return p;
  }
  Looked l = lookup(word);
  out.in_lexicon = l.in_lexicon;
  out.phones = std::move(l.phones);
  if (out.phones.empty()) {
    // The rules gave nothing (never seen): spell it, letter by letter.
    for (char c : word) {
      const Looked letter = lookup(std::string(1, c));
      out.phones.insert(out.phones.end(), letter.phones.begin(), letter.phones.end());
    }
  }
  TB_CHECK(!out.phones.empty(), InternalError, "pronounce: flite gave no phones for \"{}\"", word);
  return out;
}

std::vector<Pronunciation> pronounce_all(const std::vector<NormalisedWord>& words) {
  std::vector<Pronunciation> out;
  out.reserve(words.size());
  for (const auto& w : words) out.push_back(pronounce_word(w.text, w.spelled_letter));
  // flite's the_iy_ax: "the" before a vowel.
  for (std::size_t i = 0; i + 1 < out.size(); ++i) {
    if (out[i].word == "the" && out[i].phones == std::vector<std::string>{"DH", "AH0"} &&
        is_arpabet_vowel(out[i + 1].phones.front())) {
      out[i].phones[1] = "IY0";
    }
  }
  return out;
}

std::string shortened(std::string_view text) {
  const std::string p = printable_utf8(text.substr(0, 60));
  return text.size() > 60 ? p + "..." : p;
}

}  // namespace

bool is_arpabet_vowel(std::string_view phone) {
  while (!phone.empty() && phone.back() >= '0' && phone.back() <= '9') phone.remove_suffix(1);
  static const char* const kVowels[] = {"AA", "AE", "AH", "AO", "AW", "AY", "EH", "ER",
                                        "EY", "IH", "IY", "OW", "OY", "UH", "UW"};
  for (const char* v : kVowels) {
    if (phone == v) return true;
  }
  return false;
}

const std::vector<std::string>& arpabet_phones() {
  static const std::vector<std::string> kPhones = {"AA", "AE", "AH", "AO", "AW", "AY", "B",  "CH", "D",  "DH",
                                                   "EH", "ER", "EY", "F",  "G",  "HH", "IH", "IY", "JH", "K",
                                                   "L",  "M",  "N",  "NG", "OW", "OY", "P",  "R",  "S",  "SH",
                                                   "T",  "TH", "UH", "UW", "V",  "W",  "Y",  "Z",  "ZH"};
  return kPhones;
}

Pronunciation pronounce(std::string_view word) { return pronounce_word(std::string(word), false); }

std::vector<Pronunciation> g2p(std::string_view text) { return pronounce_all(normalise_words(text)); }

std::vector<Pronunciation> g2p_nonempty(std::string_view text, const std::string& name) {
  std::vector<Pronunciation> out = pronounce_all(normalise_words(text, name));
  if (out.empty()) {
    const std::string what = fmt::format("no pronounceable word in \"{}\"", shortened(text));
    if (name.empty()) throw ConfigError("text: " + what);
    throw format_error(name, "", what);
  }
  return out;
}

std::vector<std::string> phones_of(const std::vector<Pronunciation>& words) {
  std::vector<std::string> out;
  for (const auto& w : words) out.insert(out.end(), w.phones.begin(), w.phones.end());
  return out;
}

}  // namespace tb
