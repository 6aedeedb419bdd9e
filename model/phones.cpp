#include "model/phones.h"

#include <cctype>
#include <unordered_map>

#include <fmt/format.h>

#include "core/alignment.h"
#include "core/error.h"
#include "core/strings.h"
#include "speech/g2p.h"

namespace tb {

namespace {

struct Vocabulary {
  std::vector<std::string> labels;                         // index = id
  std::unordered_map<std::string, std::int64_t> by_label;  // upper-case label -> id
};

const Vocabulary& vocabulary() {
  static const Vocabulary kVocabulary = [] {
    Vocabulary v;
    v.labels = {"<pad>", "<sil>"};
    for (const std::string& phone : arpabet_phones()) {
      if (is_arpabet_vowel(phone)) {
        for (const char stress : {'0', '1', '2'}) v.labels.push_back(phone + stress);
      } else {
        v.labels.push_back(phone);
      }
    }
    for (std::size_t id = 0; id < v.labels.size(); ++id) {
      std::string key = v.labels[id];
      for (char& c : key) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
      v.by_label.emplace(std::move(key), static_cast<std::int64_t>(id));
    }
    // A vowel without a stress digit: its stress-1 id.
    for (const std::string& phone : arpabet_phones()) {
      if (is_arpabet_vowel(phone)) v.by_label.emplace(phone, v.by_label.at(phone + '1'));
    }
    return v;
  }();
  return kVocabulary;
}

}  // namespace

int phone_vocabulary_size() { return static_cast<int>(vocabulary().labels.size()); }

std::int64_t phone_id(std::string_view label) {
  if (is_silence(label)) return kSilencePhoneId;
  const Vocabulary& v = vocabulary();
  std::string key(label);
  for (char& c : key) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  if (const auto it = v.by_label.find(key); it != v.by_label.end()) return it->second;
  const std::vector<std::string> candidates(v.labels.begin() + 2, v.labels.end());
  const std::vector<std::string> near = closest_names(key, candidates);
  const std::string hint = near.empty() ? std::string() : fmt::format(" (closest: {})", join(near, ", "));
  throw ConfigError(fmt::format("phone label \"{}\" is not an ARPABET phone{}", printable_utf8(label), hint));
}

std::string phone_label(std::int64_t id) {
  const Vocabulary& v = vocabulary();
  TB_CHECK_RANGE(id, std::int64_t{0}, static_cast<std::int64_t>(v.labels.size()), ShapeError, "phone id");
  return v.labels[static_cast<std::size_t>(id)];
}

const std::vector<std::string>& phone_labels() { return vocabulary().labels; }

}  // namespace tb
