#pragma once
// Train / val / test splits: JSON files under datasets/splits/, embedded in
// the library at build time (an installed binary needs no source tree), read
// by name, plus splits computed on the fly.
//
//   Split s = load_split("vocaset-faceformer");
//   auto test = select(*ds, s, SplitPart::kTest);   // SampleInfos, in list() order
//   condition_subjects(*ds, s);                      // one-hot order = train order
//
// Named splits (split_names()):
//   vocaset-faceformer      FaceFormer's: 8 train subjects (sentences 1-40),
//                           2 val and 2 test subjects (sentences 21-40)
//   vocaset-paper-80-10-10  the paper's: every sample of the 12 subjects,
//                           shuffled with seed 0, 80-10-10
//   biwi-test-a             train subjects F2 F3 F4 M3 M4 M5, sentences 37-40
//   biwi-test-b             F1 F5 F6 F7 F8 M1 M2 M6, sentences 37-40
//   esd-default             the folders: train, evaluation (val), test
//   ljspeech-2k             2000 clips drawn with seed 0, then 80-10-10
//   all                     every sample in train, val and test
// and computed names:
//   ratio:A-B-C[:seed=S][:n=N]   every sample (or a seeded sample of N),
//                                shuffled with seed S (default 0), split A-B-C
//                                percent; for corpora with their own subjects.
//   sentences:train=A-B:val=C-D[:test=E-F]
//                                whole sentences held out for every subject:
//                                each part the samples whose sentence number is
//                                in its comma-separated ranges (N or A-B,
//                                inclusive), whatever the subject; no number
//                                in two parts; test empty when left out. In a
//                                corpus whose sentence N has one text for
//                                every subject (BIWI, the synthetic corpus),
//                                no validation text is ever trained on.
//                                Example: sentences:train=1-9:val=10-12 on 8
//                                subjects x 12 sentences: 72 train, 24 val.
//
// The JSON shape (datasets/splits/<name>.json):
//   {"name": .., "description": .., "layouts": ["vocaset", ...],
//    "train": [rule...], "val": [rule...], "test": [rule...],
//    "conditions": [subject...]}          // optional; default: train subjects in order
// where a rule is {"subject": "F2", "sentences": [37, 40]} (inclusive; no
// "sentences" = all), {"ids": [..]} or {"part": "evaluation"} (ESD folders);
// or, for a seeded split: {"name": .., "ratio": [80, 10, 10], "seed": 0,
//   "sample": 2000 (optional), "subjects": [..] (optional filter)}.
//
// The seeded shuffle (the same on every platform and standard library): the
// candidates in list() order, std::mt19937_64(seed), then Fisher-Yates from
// the back: for i = n-1 down to 1, j = uniform(0..i) by rejection sampling
// on the raw 64-bit outputs (draw r; accept when r < 2^64 - (2^64 mod (i+1));
// j = r mod (i+1)), swap(a[i], a[j]). With "sample" N the first N are kept.
// Then train = the first floor(n A / 100), val = the next floor(n B / 100),
// test = the rest; each part is returned in list() order.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/enum_names.h"
#include "datasets/dataset.h"

namespace tb {

enum class SplitPart { kTrain, kVal, kTest };
// "train", "val" ("evaluation", "valid"), "test"; throws ConfigError.
const EnumNames<SplitPart>& split_part_names();
SplitPart parse_split_part(const std::string& name);
const char* split_part_name(SplitPart part);

struct SplitRule {
  std::string subject;            // "" = any subject
  int first_sentence = 0;         // inclusive range on SampleInfo::sentence_number;
  int last_sentence = 0;          //   0, 0 = every sentence
  std::vector<std::string> ids;   // explicit sample ids (then subject/range unused)
  std::string disk_part;          // matches SampleInfo::part ("evaluation"); "" = unused
  bool matches(const SampleInfo& info) const;
};

struct Split {
  std::string name;
  std::string description;
  std::vector<std::string> layouts;  // layouts it is meant for; empty = any
  std::vector<SplitRule> train, val, test;
  std::vector<std::string> conditions;  // one-hot order; empty = train subjects in rule order
  // Seeded splits (ratio non-empty): computed from the dataset at select().
  std::vector<int> ratio;               // percentages, 3 of them, sum 100
  std::uint64_t seed = 0;
  std::int64_t sample = 0;              // 0 = all candidates
  std::vector<std::string> subjects;    // candidate filter; empty = all
  bool all = false;                     // "all": every sample in every part
};

// The embedded split names, sorted, plus "all".
std::vector<std::string> split_names();
// A named split or a "ratio:..." spec. Throws ConfigError naming the closest
// known names for an unknown one, or the bad field of a malformed spec.
Split load_split(const std::string& name);
// Parses the JSON text of a split (the embedded files use this). Throws
// ConfigError naming `what` and the bad field.
Split parse_split_json(const std::string& text, const std::string& what);

// The samples of one part, in ds.list() order.
std::vector<SampleInfo> select(const Dataset& ds, const Split& split, SplitPart part);
// Whether `info` (a sample the loader skipped, say) would belong to the part:
// "all" and seeded splits (whose parts depend on every listed sample) always
// say true; rule splits say whether a rule matches.
bool part_may_hold(const Split& split, SplitPart part, const SampleInfo& info);
// Subjects in one-hot condition order: split.conditions, else the subjects of
// the train rules in order, else (seeded splits, "all") the subjects of the
// train part in list() order.
std::vector<std::string> condition_subjects(const Dataset& ds, const Split& split);

// The split training uses when none is named: the layout's row's
// default_split (LayoutEntry, datasets/dataset.h), "ratio:80-10-10" when it
// has none, or when it may miss and selects no sample of `dataset` in any
// part (a synthetic VOCAset, whose subjects are not the paper's). Without a
// dataset the row's split is returned unchecked. Throws ConfigError for an
// unknown layout.
//   default_split("esd") == "esd-default"; default_split("biwi") == "ratio:80-10-10"
std::string default_split(const std::string& layout, const Dataset* dataset = nullptr);

// The seeded permutation described above: shuffles `items` in place.
void seeded_shuffle(std::vector<std::size_t>& items, std::uint64_t seed);

}  // namespace tb
