#include "datasets/split.h"

#include <algorithm>
#include <limits>
#include <map>
#include <random>
#include <set>
#include <string_view>
#include <utility>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/json_text.h"
#include "core/strings.h"

namespace tb {

namespace detail {
const std::vector<std::pair<std::string_view, std::string_view>>& embedded_splits();
}  // namespace detail

using nlohmann::json;

const EnumNames<SplitPart>& split_part_names() {
  static const EnumNames<SplitPart> names = {
      {{"train", SplitPart::kTrain}, {"val", SplitPart::kVal}, {"test", SplitPart::kTest}},
      {{"valid", SplitPart::kVal}, {"evaluation", SplitPart::kVal}}};
  return names;
}

SplitPart parse_split_part(const std::string& name) {
  if (const auto p = split_part_names().find(name)) return *p;
  throw ConfigError(fmt::format("split part '{}': expected train, val or test", name));
}

const char* split_part_name(SplitPart part) { return split_part_names().name(part).c_str(); }

bool SplitRule::matches(const SampleInfo& info) const {
  if (!ids.empty()) return std::find(ids.begin(), ids.end(), info.id) != ids.end();
  if (!disk_part.empty() && info.part != disk_part) return false;
  if (!subject.empty() && info.subject != subject) return false;
  if (first_sentence != 0 || last_sentence != 0) {
    if (info.sentence_number < first_sentence || info.sentence_number > last_sentence) return false;
  }
  return true;
}

namespace {

std::vector<SplitRule> parse_rules(const json& j, const std::string& what, const char* part) {
  std::vector<SplitRule> rules;
  if (!j.contains(part)) return rules;
  const json& list = j.at(part);
  TB_CHECK(list.is_array(), ConfigError, "{}: '{}' must be a list of rules", what, part);
  for (std::size_t i = 0; i < list.size(); ++i) {
    const json& r = list[i];
    const std::string where = fmt::format("{}: {}[{}]", what, part, i);
    TB_CHECK(r.is_object(), ConfigError, "{}: expected an object", where);
    SplitRule rule;
    for (auto it = r.begin(); it != r.end(); ++it) {
      const std::string& key = it.key();
      if (key == "subject") {
        TB_CHECK(it->is_string(), ConfigError, "{}: 'subject' must be a string", where);
        rule.subject = it->get<std::string>();
      } else if (key == "sentences") {
        TB_CHECK(it->is_array() && it->size() == 2 && (*it)[0].is_number_integer() && (*it)[1].is_number_integer(),
                 ConfigError, "{}: 'sentences' must be [first, last]", where);
        rule.first_sentence = (*it)[0].get<int>();
        rule.last_sentence = (*it)[1].get<int>();
        TB_CHECK(rule.first_sentence >= 0 && rule.first_sentence <= rule.last_sentence, ConfigError,
                 "{}: 'sentences' [{}, {}] is not an increasing range", where, rule.first_sentence, rule.last_sentence);
      } else if (key == "ids") {
        TB_CHECK(it->is_array(), ConfigError, "{}: 'ids' must be a list of strings", where);
        for (const json& id : *it) {
          TB_CHECK(id.is_string(), ConfigError, "{}: 'ids' must be a list of strings", where);
          rule.ids.push_back(id.get<std::string>());
        }
      } else if (key == "part") {
        TB_CHECK(it->is_string(), ConfigError, "{}: 'part' must be a string", where);
        rule.disk_part = it->get<std::string>();
      } else {
        throw ConfigError(fmt::format("{}: unknown key '{}' (expected subject, sentences, ids, part)", where, key));
      }
    }
    rules.push_back(std::move(rule));
  }
  return rules;
}

std::vector<std::string> string_list(const json& j, const char* key, const std::string& what) {
  std::vector<std::string> out;
  if (!j.contains(key)) return out;
  TB_CHECK(j.at(key).is_array(), ConfigError, "{}: '{}' must be a list of strings", what, key);
  for (const json& s : j.at(key)) {
    TB_CHECK(s.is_string(), ConfigError, "{}: '{}' must be a list of strings", what, key);
    out.push_back(s.get<std::string>());
  }
  return out;
}

void check_ratio(const std::vector<int>& ratio, const std::string& what) {
  TB_CHECK(ratio.size() == 3, ConfigError, "{}: 'ratio' needs 3 percentages (train, val, test), got {}", what,
           ratio.size());
  int sum = 0;
  for (int r : ratio) {
    TB_CHECK(r >= 0, ConfigError, "{}: 'ratio' percentages must be >= 0, got {}", what, r);
    sum += r;
  }
  TB_CHECK(sum == 100, ConfigError, "{}: 'ratio' must sum to 100, got {}", what, sum);
}

// "ratio:80-10-10:seed=3:n=2000"
Split parse_ratio_spec(const std::string& spec) {
  Split s;
  s.name = spec;
  s.description = "seeded ratio split computed from the dataset";
  const std::vector<std::string> parts = split_fields(spec, ':');
  const auto number = [&](const std::string& text, const char* field) -> long long {
    TB_CHECK(!text.empty() && text.size() <= 18 &&
                 std::all_of(text.begin(), text.end(), [](char ch) { return ch >= '0' && ch <= '9'; }),
             ConfigError, "split '{}': {} must be a non-negative integer, got '{}'", spec, field, text);
    return std::stoll(text);
  };
  TB_CHECK(parts.size() >= 2, ConfigError, "split '{}': expected ratio:A-B-C[:seed=S][:n=N]", spec);
  std::size_t d = 0;
  const std::string& r = parts[1];
  while (true) {
    const std::size_t dash = r.find('-', d);
    s.ratio.push_back(static_cast<int>(number(r.substr(d, dash == std::string::npos ? std::string::npos : dash - d), "a percentage")));
    if (dash == std::string::npos || s.ratio.size() > 3) break;
    d = dash + 1;
  }
  check_ratio(s.ratio, "split '" + spec + "'");
  for (std::size_t i = 2; i < parts.size(); ++i) {
    const std::string& p = parts[i];
    if (p.rfind("seed=", 0) == 0) s.seed = static_cast<std::uint64_t>(number(p.substr(5), "seed"));
    else if (p.rfind("n=", 0) == 0) s.sample = number(p.substr(2), "n");
    else throw ConfigError(fmt::format("split '{}': unknown field '{}' (expected seed=S or n=N)", spec, p));
  }
  return s;
}

// "sentences:train=1-8:val=9-12[:test=13,14-15]": rules of sentence numbers
// for every subject. A part's ranges are comma-separated, each N or A-B
// (inclusive, 1 <= A <= B); no number may be in two parts; train and val are
// required, test may be left out (empty).
Split parse_sentences_spec(const std::string& spec) {
  Split s;
  s.name = spec;
  s.description = "whole sentences held out for every subject (by sentence number)";
  const std::string form = "sentences:train=A-B:val=C-D[:test=E-F]";
  const std::vector<std::string> parts = split_fields(spec, ':');
  const auto number = [&](const std::string& text) -> int {
    TB_CHECK(!text.empty() && text.size() <= 6 &&
                 std::all_of(text.begin(), text.end(), [](char ch) { return ch >= '0' && ch <= '9'; }),
             ConfigError, "split '{}': a sentence number must be a positive integer, got '{}' (expected {})", spec,
             text, form);
    const int n = std::stoi(text);
    TB_CHECK(n >= 1, ConfigError, "split '{}': sentence numbers start at 1, got {}", spec, n);
    return n;
  };
  std::map<int, std::string> owner;  // each number's part, for the overlap check (ranges are small)
  std::set<std::string> seen;
  for (std::size_t i = 1; i < parts.size(); ++i) {
    const std::string& p = parts[i];
    const auto eq = p.find('=');
    const std::string key = p.substr(0, eq);
    TB_CHECK(eq != std::string::npos && (key == "train" || key == "val" || key == "test"), ConfigError,
             "split '{}': unknown field '{}' (expected {})", spec, p, form);
    TB_CHECK(seen.insert(key).second, ConfigError, "split '{}': {} is given twice", spec, key);
    std::vector<SplitRule>& rules = key == "train" ? s.train : (key == "val" ? s.val : s.test);
    for (const std::string& range : split_fields(p.substr(eq + 1), ',')) {
      const auto dash = range.find('-');
      SplitRule r;
      r.first_sentence = number(range.substr(0, dash));
      r.last_sentence = dash == std::string::npos ? r.first_sentence : number(range.substr(dash + 1));
      TB_CHECK(r.first_sentence <= r.last_sentence, ConfigError, "split '{}': the range {} runs backwards", spec,
               range);
      TB_CHECK(r.last_sentence - r.first_sentence < 100000, ConfigError, "split '{}': the range {} is too long", spec,
               range);
      for (int n = r.first_sentence; n <= r.last_sentence; ++n) {
        const auto [it, fresh] = owner.emplace(n, key);
        TB_CHECK(fresh, ConfigError, "split '{}': sentence {} is in both {} and {}", spec, n, it->second, key);
      }
      rules.push_back(r);
    }
  }
  TB_CHECK(!s.train.empty() && !s.val.empty(), ConfigError, "split '{}': give train= and val= (expected {})", spec,
           form);
  return s;
}

// The candidates' positions in ds.list(), permuted and cut into 3 parts.
std::vector<std::size_t> ratio_part(const Dataset& ds, const Split& split, SplitPart part) {
  const auto& all = ds.list();
  std::vector<std::size_t> cand;
  for (std::size_t i = 0; i < all.size(); ++i) {
    if (split.subjects.empty() ||
        std::find(split.subjects.begin(), split.subjects.end(), all[i].subject) != split.subjects.end())
      cand.push_back(i);
  }
  seeded_shuffle(cand, split.seed);
  if (split.sample > 0 && static_cast<std::size_t>(split.sample) < cand.size()) cand.resize(static_cast<std::size_t>(split.sample));
  const std::size_t n = cand.size();
  const std::size_t n_train = n * static_cast<std::size_t>(split.ratio[0]) / 100;
  const std::size_t n_val = n * static_cast<std::size_t>(split.ratio[1]) / 100;
  std::size_t b = 0;
  std::size_t e = n_train;
  if (part == SplitPart::kVal) {
    b = n_train;
    e = n_train + n_val;
  } else if (part == SplitPart::kTest) {
    b = n_train + n_val;
    e = n;
  }
  std::vector<std::size_t> out(cand.begin() + static_cast<std::ptrdiff_t>(b), cand.begin() + static_cast<std::ptrdiff_t>(e));
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace

void seeded_shuffle(std::vector<std::size_t>& items, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  for (std::size_t i = items.size(); i > 1; --i) {
    const std::uint64_t bound = static_cast<std::uint64_t>(i);  // j in [0, i - 1]
    const std::uint64_t limit = std::numeric_limits<std::uint64_t>::max() - (std::numeric_limits<std::uint64_t>::max() % bound + 1) % bound;
    // limit = 2^64 - (2^64 mod bound) - 1: accept r <= limit.
    std::uint64_t r = rng();
    while (r > limit) r = rng();
    std::swap(items[i - 1], items[static_cast<std::size_t>(r % bound)]);
  }
}

Split parse_split_json(const std::string& text, const std::string& what) {
  json j;
  try {
    j = parse_json(text, what);  // the nesting depth checked first: 70,000 '[' once overflowed the stack
  } catch (const FormatError& e) {
    throw ConfigError(e.what());
  }
  TB_CHECK(j.is_object(), ConfigError, "{}: expected a JSON object", what);
  static const std::set<std::string> kKeys = {"name", "description", "layouts", "train", "val", "test",
                                              "conditions", "ratio", "seed", "sample", "subjects"};
  for (auto it = j.begin(); it != j.end(); ++it)
    TB_CHECK(kKeys.count(it.key()), ConfigError, "{}: unknown key '{}'", what, it.key());
  Split s;
  TB_CHECK(j.contains("name") && j["name"].is_string(), ConfigError, "{}: 'name' must be a string", what);
  s.name = j["name"].get<std::string>();
  if (j.contains("description")) {
    TB_CHECK(j["description"].is_string(), ConfigError, "{}: 'description' must be a string", what);
    s.description = j["description"].get<std::string>();
  }
  s.layouts = string_list(j, "layouts", what);
  s.conditions = string_list(j, "conditions", what);
  s.subjects = string_list(j, "subjects", what);
  s.train = parse_rules(j, what, "train");
  s.val = parse_rules(j, what, "val");
  s.test = parse_rules(j, what, "test");
  if (j.contains("ratio")) {
    TB_CHECK(j["ratio"].is_array(), ConfigError, "{}: 'ratio' must be a list of 3 integers", what);
    for (const json& r : j["ratio"]) {
      TB_CHECK(r.is_number_integer(), ConfigError, "{}: 'ratio' must be a list of 3 integers", what);
      s.ratio.push_back(r.get<int>());
    }
    check_ratio(s.ratio, what);
    TB_CHECK(s.train.empty() && s.val.empty() && s.test.empty(), ConfigError,
             "{}: a 'ratio' split has no train/val/test rules", what);
  } else {
    TB_CHECK(!s.train.empty() || !s.val.empty() || !s.test.empty(), ConfigError,
             "{}: expected 'train', 'val', 'test' rules or a 'ratio'", what);
  }
  if (j.contains("seed")) {
    TB_CHECK(j["seed"].is_number_unsigned(), ConfigError, "{}: 'seed' must be a non-negative integer", what);
    s.seed = j["seed"].get<std::uint64_t>();
  }
  if (j.contains("sample")) {
    TB_CHECK(j["sample"].is_number_unsigned(), ConfigError, "{}: 'sample' must be a non-negative integer", what);
    s.sample = j["sample"].get<std::int64_t>();
  }
  return s;
}

std::vector<std::string> split_names() {
  std::vector<std::string> names;
  for (const auto& [name, _] : detail::embedded_splits()) names.emplace_back(name);
  names.emplace_back("all");
  std::sort(names.begin(), names.end());
  return names;
}

Split load_split(const std::string& name) {
  if (name == "all") {
    Split s;
    s.name = "all";
    s.description = "every sample in train, val and test";
    s.all = true;
    return s;
  }
  if (name.rfind("ratio:", 0) == 0) return parse_ratio_spec(name);
  if (name.rfind("sentences:", 0) == 0) return parse_sentences_spec(name);
  for (const auto& [n, text] : detail::embedded_splits()) {
    if (n == name) return parse_split_json(std::string(text), "split " + name);
  }
  const std::vector<std::string> names = split_names();
  const std::vector<std::string> closest = closest_names(name, names, 1);
  throw ConfigError(fmt::format("unknown split '{}'; {}known: {}, or ratio:A-B-C[:seed=S][:n=N], or "
                                "sentences:train=A-B:val=C-D[:test=E-F]",
                                name,
                                closest.empty() ? "" : fmt::format("closest: {}; ", closest.front()),
                                join(names, ", ")));
}

std::vector<SampleInfo> select(const Dataset& ds, const Split& split, SplitPart part) {
  std::vector<SampleInfo> out;
  const auto& all = ds.list();
  if (split.all) return all;
  if (!split.ratio.empty()) {
    for (std::size_t i : ratio_part(ds, split, part)) out.push_back(all[i]);
    return out;
  }
  const std::vector<SplitRule>& rules =
      part == SplitPart::kTrain ? split.train : (part == SplitPart::kVal ? split.val : split.test);
  for (const SampleInfo& info : all) {
    if (std::any_of(rules.begin(), rules.end(), [&](const SplitRule& r) { return r.matches(info); })) out.push_back(info);
  }
  return out;
}

bool part_may_hold(const Split& split, SplitPart part, const SampleInfo& info) {
  if (split.all || !split.ratio.empty()) return true;
  const std::vector<SplitRule>& rules =
      part == SplitPart::kTrain ? split.train : (part == SplitPart::kVal ? split.val : split.test);
  return std::any_of(rules.begin(), rules.end(), [&](const SplitRule& r) { return r.matches(info); });
}

std::vector<std::string> condition_subjects(const Dataset& ds, const Split& split) {
  if (!split.conditions.empty()) return split.conditions;
  std::vector<std::string> out;
  const auto add = [&](const std::string& s) {
    if (!s.empty() && std::find(out.begin(), out.end(), s) == out.end()) out.push_back(s);
  };
  if (!split.all && split.ratio.empty()) {
    bool by_subject = true;
    for (const SplitRule& r : split.train) {
      if (r.subject.empty()) by_subject = false;
      add(r.subject);
    }
    if (by_subject && !out.empty()) return out;
    out.clear();
  }
  for (const SampleInfo& info : select(ds, split, SplitPart::kTrain)) add(info.subject);
  return out;
}

std::string default_split(const std::string& layout, const Dataset* dataset) {
  const LayoutEntry& row = find_layout(layout);
  const std::string ratio = "ratio:80-10-10";
  if (row.default_split.empty()) return ratio;
  if (!row.default_split_may_miss || dataset == nullptr) return row.default_split;
  const Split split = load_split(row.default_split);
  for (SplitPart part : {SplitPart::kTrain, SplitPart::kVal, SplitPart::kTest}) {
    if (!select(*dataset, split, part).empty()) return row.default_split;
  }
  return ratio;
}

}  // namespace tb
