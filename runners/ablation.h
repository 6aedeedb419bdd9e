#pragma once
// `talkbench ablate`: the paper's ablations re-measured (DESIGN.md section 8;
// the paper's tab:loss, tab:lossbiwi, the regularisation figure and the
// Stage-II-from-scratch numbers). One config names the corpus, the split, the
// model configuration, the training budgets, the seeds and the variants; the
// run trains every variant for every seed (sharing one Stage I run), scores
// them with the harness on the split's validation part, and writes:
//
//   OUT/corpus/<layout>/           the synthetic corpora (when synthetic)
//   OUT/stage1/                    the shared Stage I run (runners/training_run.h)
//   OUT/runs/<variant>/seed<S>/    each Stage II run
//   OUT/score/                     the score run of every checkpoint (label <variant>@s<S>)
//   OUT/laplacian/                 per-vertex Laplacian energy maps (a render-ready run folder)
//   OUT/ablation.json              numbers, verdicts, timings, provenance
//   OUT/tables.md, OUT/tables.tex  the tables in the paper's layout, the paper's numbers beside
//   OUT/report.html                tables, verdicts, loss curves, renders
//
// Numbers per variant: d_ver, d_lmk, d_close_3 (the harness's metrics,
// metrics/registry.h) as mean and 95% bootstrap CI over the (seed, sequence)
// items (metrics/aggregate.h, sequence pooling); paired comparisons between
// variants on the same (seed, sequence) items; the epoch at which validation
// d_ver first comes within 1% of its final value; the mesh-Laplacian energy
// of the predicted frames over the ground truth's,
//   E(X) = mean over frames t of sum_v sum_c ((L (X_t - T)_c)_v)^2,  ratio E(P) / E(G),
// T the subject's template (the face's own curvature left out),
// L the uniform (graph) Laplacian of DIR/head.ply, X in the paper's units
// (the family's scale), so the measure does not depend on the Laplacian a
// variant was trained with;
// and the 99.9th percentile over vertices of the per-vertex mean error
// (the score run's maps/<label>.npy).
//
// Verdicts (each claim as the paper states it): "holds", "does not hold" or
// "within noise", by the rules in ablation.cpp's claims table, written into
// ablation.json beside the numbers they use.
//
// Resume: every stage keeps its outputs; a rerun with the same OUT reuses the
// corpora, continues unfinished training runs from their resume points,
// reuses predictions and scored sequences, and recomputes the reports.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "model/training_plan.h"

namespace tb {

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
  SynthCorpusSpec synth;
  std::string stage1_dataset = "synth";   // "synth" or LAYOUT:DIR (esd or ljspeech)
  SynthCorpusSpec stage1_synth{"esd", 3, 3, 0};
  std::string split;                      // "": ratio:75-25-0 on synthetic corpora, else the layout's default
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

struct AblateOptions {
  std::filesystem::path out;
  std::string dataset;        // overrides config.dataset when set (LAYOUT:DIR or "synth")
  std::string layout;         // overrides config.synth.layout when set (vocaset | biwi)
  int seeds = 0;              // > 0: the first N seeds 0..N-1 instead of the config's
  int threads = 1;            // libtorch threads per training run
  bool render = true;         // heatmaps (needs a display; skipped with a note when there is none)
  std::vector<std::string> command;  // for provenance
};

// Runs (or resumes) the ablation; returns what ablation.json holds. Throws
// ConfigError / DatasetError / ModelError with one line, Interrupted on Ctrl-C.
nlohmann::json run_ablation(const AblationConfig& config, const AblateOptions& options);

}  // namespace tb
