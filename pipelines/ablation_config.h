#pragma once
// An ablation's config (pipelines/ablation.h runs it): the corpus, the split,
// the model configuration, the training budgets, the seeds, the variants and
// the tables; the built-ins (paper-losses, paper-regularisation,
// paper-from-scratch, paper, quick) and the JSON form a user writes.
//
//   AblationConfig c = AblationConfig::from_spec("paper");   // or "cfg.json"
//   c.seeds = {0};
//   c.check();

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "model/training_plan.h"

namespace tb {

// Validation passes per training run: each curve has this many points.
constexpr std::int64_t kAblationCurvePoints = 12;

struct AblationVariant {
  std::string name;        // a method label: letters, digits and . _ + - @
  bool stage1 = true;      // start from the shared Stage I checkpoint (false: Stage II from scratch)
  StageTwoLoss loss;
};

struct AblationTableSpec {
  std::string id;                  // "losses", "regularisation", "from_scratch"
  std::string title;
  std::string paper_table;         // reports/paper_tables.json id ("" for none)
  std::vector<std::string> rows;   // variant names; "variant=Label" shows it as Label
};

struct SynthCorpusSpec {
  std::string layout = "vocaset";
  int subjects = 4;
  int sentences = 8;
  std::uint64_t seed = 0;
};

struct AblationConfig {
  std::string name = "custom";
  std::string description;
  std::string dataset = "synth";          // "synth" or LAYOUT:DIR (Stage II corpus)
  // The synthetic Stage II corpus: 8 subjects x 12 sentences, so the default
  // split's validation part holds 8 x 3 = 24 sequences.
  SynthCorpusSpec synth{"vocaset", 8, 12, 0};
  std::string stage1_dataset = "synth";   // "synth" or LAYOUT:DIR (esd or ljspeech)
  // The synthetic Stage I corpus: 3 speakers x 5 emotions x 12 sentences;
  // ESD's split gives each speaker and emotion 10 training sentences, one
  // validation and one test sentence (150 / 15 / 15 utterances).
  SynthCorpusSpec stage1_synth{"esd", 3, 12, 0};
  // "": on a synthetic corpus, default_ablation_split (whole sentences held
  // out for every subject), else the layout's default.
  std::string split;
  std::string model = "small";            // a model preset or a JSON file
  TrainOptions stage1, stage2;            // stage2's loss is replaced by each variant's
  std::vector<std::uint64_t> seeds{0, 1, 2};
  std::vector<AblationVariant> variants;
  std::vector<AblationTableSpec> tables;

  // paper-losses, paper-regularisation, paper-from-scratch, paper, quick.
  static AblationConfig builtin(const std::string& name);
  static const std::vector<std::string>& builtin_names();
  // A built-in name or a JSON file of the shape to_json() writes (keys as
  // the fields; unknown keys are a ConfigError naming them).
  static AblationConfig from_spec(const std::string& spec);
  static AblationConfig from_json(const nlohmann::json& j, const std::string& what);
  nlohmann::json to_json() const;
  // Throws ConfigError naming the field: no variant, no seed, duplicate or
  // invalid names, a table row that is not a variant.
  void check() const;
};

// The default split of a synthetic corpus of `sentences` sentences per
// subject: the last quarter of the sentences (at least one) held out for
// every subject, "sentences:train=1-(N-h):val=(N-h+1)-N" with h = ceil(N / 4),
// so no validation sentence is spoken by anyone in training (the synthetic
// corpus gives sentence n one text for every subject; datasets/synth/synth.h).
// Example: 12 sentences: "sentences:train=1-9:val=10-12". Throws ConfigError
// for fewer than 2 sentences (nothing is left to train on).
std::string default_ablation_split(int sentences);

// A variant's loss as the config's JSON holds it.
nlohmann::json ablation_loss_json(const StageTwoLoss& loss);

// "synth", or LAYOUT:DIR / DIR naming a folder (of a layout with vertices
// when `vertices`, for Stage II). `where` names the value ("cfg.json:
// dataset", "ablate --dataset"). Throws ConfigError.
void check_ablation_dataset_spec(const std::string& spec, const std::string& where, bool vertices);

}  // namespace tb
