#pragma once
// `talkbench ablate`: the paper's ablations re-measured (DESIGN.md section 8;
// the paper's tab:loss, tab:lossbiwi, the regularisation figure and the
// Stage-II-from-scratch numbers). One config names the corpus, the split, the
// model configuration, the training budgets, the seeds and the variants; the
// run trains every variant for every seed (sharing one Stage I run), scores
// them with the harness on the split's validation part, and writes:
//
//   OUT/corpus/<layout>/           the synthetic corpora (when synthetic)
//   OUT/stage1/                    the shared Stage I run (pipelines/training_run.h)
//   OUT/runs/<variant>/seed<S>/    each Stage II run
//   OUT/score/                     the score run of every checkpoint (label <variant>@s<S>)
//                                  and of the still template (label still-template)
//   OUT/laplacian/                 per-vertex Laplacian energy maps (a render-ready run folder)
//   OUT/ablation.json              numbers, verdicts, timings, provenance
//   OUT/tables.md, OUT/tables.tex  the tables in the paper's layout, the paper's numbers beside
//   OUT/report.html                tables, verdicts, loss curves, renders
//
// The validation part: on the synthetic corpus, by default, whole sentences
// held out for every subject (default_ablation_split: the last quarter of the
// sentences; 8 subjects x 12 sentences give 24 validation sequences, none of
// whose texts is trained on); elsewhere the config's split or the layout's
// default. ablation.json's dataset says how many sequences, which sentences,
// and whether any of them is also in training.
//
// The still template (baselines/still.h: each subject's template held still,
// the reference that does nothing) is scored beside the variants, a reference
// row of every table; a variant that does not beat it has not learned.
//
// Numbers per variant, each a seeds x sequences grid (pipelines/ablation_analysis.h):
// d_ver, d_lmk, d_close_3 (the harness's metrics, metrics/registry.h); the
// mesh-Laplacian energy of the predicted frames over the ground truth's, per
// sequence,
//   E(X) = mean over frames t of sum_v sum_c ((L (X_t - T)_c)_v)^2,  ratio E(P) / E(G),
// T the subject's template (the face's own curvature left out),
// L the uniform (graph) Laplacian of DIR/head.ply, X in the paper's units
// (the family's scale), so the measure does not depend on the Laplacian a
// variant was trained with; and the 99.9th percentile over vertices of each
// sequence's per-vertex mean error (the score run's maps/<label>/<seq>.npy).
// Means with 95% cluster-bootstrap CIs (sequences resampled, seeds nested:
// metrics/aggregate.h cluster_aggregate), paired comparisons on the same
// grid (cluster_compare). Per run, its validation d_ver curve (a pass every
// steps / 12 steps: 12 points) and whether it has flattened, with the epoch
// it converged at; Stage I's Mel loss curve and whether it has flattened.
//
// Verdicts (each claim as the paper states it, pipelines/ablation_analysis.h):
// per test the measured direction of A / B - 1 with its CI (lower, higher,
// unchanged inside the equivalence margin of +-2%, or cannot tell) and the
// paper's size beside it; the claim "supported", "contradicted", "cannot
// tell", or "not testable here (the model did not learn)" when a variant it
// names does not beat the still template; in ablation.json beside the
// numbers they use.
//
// Resume: every stage keeps its outputs; a rerun with the same OUT reuses the
// corpora, continues unfinished training runs from their resume points,
// reuses predictions and scored sequences, and recomputes the reports.
//
// Tasks (a sweep on a cluster, docs/scale_out.md "Ablation sweeps"): the same
// work cut into units that run anywhere that sees OUT, in any order and at
// the same time. For a config with variants V_1..V_n and seeds s_1..s_k:
//
//   id 0                   "stage1"         the corpora and Stage I
//   id 1 + (i-1) k + (j-1) "<V_i>@s<s_j>"   Stage II of V_i with seed s_j, then its
//                                           predictions on the validation part
//                                           (OUT/score/predictions/<label>)
//   "report"               the scoring, the analysis and the tables, from the
//                          finished tasks only
//
// variant-major, seeds in config order: the ids are stable for a given config
// (ablation_tasks). A finished task leaves OUT/stage1/ablation_task.json or
// OUT/runs/<variant>/seed<S>/ablation_task.json (rerun, it does nothing).
// Every task (and run_ablation) first records the config, after the
// overrides, in OUT/ablation_config.json, or checks it against the one there:
// one OUT, one config. Corpora and Stage I are made under a lock
// (OUT/stage1.lock, flock): the first task to take it makes them, a task that
// finds it held waits, then reuses them, so they are written once. Every other
// task writes only its own folders; OUT/score, OUT/laplacian and the reports
// are written by the report alone. With the same config and --threads, the
// report's numbers equal run_ablation's, which is task 0, then every task in
// id order, then the report, in one process.

#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "model/training_plan.h"
#include "pipelines/ablation_config.h"

namespace tb {

struct AblateOptions {
  std::filesystem::path out;
  std::string dataset;        // overrides config.dataset when set (LAYOUT:DIR or "synth")
  std::string layout;         // overrides config.synth.layout when set (vocaset | biwi)
  int seeds = 0;              // > 0: the first N seeds 0..N-1 instead of the config's
  int threads = 1;            // libtorch threads per training run
  bool render = true;         // heatmaps (needs a display; skipped with a note when there is none)
  std::vector<std::string> command;  // for provenance
  // Throws ConfigError naming the field: no out, a layout other than vocaset
  // or biwi, seeds outside [0, 100], threads outside [1, 64].
  void check() const;
};

struct AblationTask {
  int id = 0;                 // 0: the corpora and Stage I; 1..M: the (variant, seed) runs
  std::string label;          // "stage1" or "<variant>@s<seed>"
  std::string variant;        // "" for task 0
  std::uint64_t seed = 0;
  std::filesystem::path dir;  // relative to OUT: stage1 or runs/<variant>/seed<S>
};

// The config a run with these options trains: the --dataset / --layout /
// --seeds overrides applied, DIR of a LAYOUT:DIR dataset and a model file made
// absolute (the tasks of a sweep run in other folders). Throws ConfigError
// (check()).
AblationConfig effective_ablation_config(const AblationConfig& config, const AblateOptions& options);

// The tasks of an effective config: task 0, then variant-major, seeds in
// config order. Example: variants {a, b}, seeds {0, 7}: stage1, a@s0, a@s7,
// b@s0, b@s7 (ids 0..4).
std::vector<AblationTask> ablation_tasks(const AblationConfig& config);

// The task a --task value names: its id ("3"), its label ("Lap-Mod@s1") or
// "stage1" / "prepare" (0). Throws ConfigError naming the closest label and
// the range of ids.
int find_ablation_task(const std::vector<AblationTask>& tasks, const std::string& spec);

// Whether OUT holds the finished task (its ablation_task.json, of this config).
bool ablation_task_finished(const AblationConfig& effective, const std::filesystem::path& out, const AblationTask& task);

// Records the effective config in OUT/ablation_config.json (creating OUT), or
// checks it against the one recorded there. Throws ConfigError naming the
// first difference ("seeds[1]: absent there, 1 here").
void record_ablation_config(const AblationConfig& config, const AblateOptions& options);

// Runs (or resumes) the ablation; returns what ablation.json holds. Throws
// ConfigError / DatasetError / ModelError with one line, Interrupted on Ctrl-C,
// IoError when another run holds OUT or one of its tasks.
nlohmann::json run_ablation(const AblationConfig& config, const AblateOptions& options);

// Runs (or resumes) one task (its id, ablation_tasks); a finished one does
// nothing. Returns the task's record (what its ablation_task.json holds:
// id, label, wall_s, host, ...). Throws as run_ablation, and IoError when
// another process runs the same task.
nlohmann::json run_ablation_task(const AblationConfig& config, const AblateOptions& options, int task);

// The report from the finished tasks: scoring, analysis, ablation.json
// (returned). Trains nothing: throws ConfigError listing the unfinished tasks
// ("2 of 4 tasks are not finished: 1 ver_only@s0, 3 from_scratch@s0").
nlohmann::json run_ablation_report(const AblationConfig& config, const AblateOptions& options);

}  // namespace tb
