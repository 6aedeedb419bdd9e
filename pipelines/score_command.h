#pragma once
// `talkbench score` as one call: the --pred values turned into methods
// (model: and torchscript: ones are run first, pipelines/model_predictions.h),
// the run folder checked and locked, evaluation/score.h's score_run; and its
// scale-out form, the Slurm scripts of `--emit-slurm N DIR`.
//
//   ScoreCommand c;  c.options.dataset_dir = "voca";  c.options.out = "run";
//   c.preds = {"faceformer:ff/result=FF", "model:ck.safetensors=Ours"};
//   run_score_command(c, [](const ScoreResult& r) { write_run_reports(...); });

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "evaluation/inputs.h"
#include "evaluation/score_result.h"

namespace tb {

struct ScoreCommand {
  ScoreOptions options;              // preds: set from `preds` by the calls below
  std::vector<std::string> preds;    // the --pred values, in order (ADAPTER:DIR[=LABEL], model:CKPT, ...)
  std::string style_audio = "self";  // model: and torchscript: methods: the style's reference audio
};

// Checks the options and the run folder (evaluation/run_dir.h check_run_folder),
// locks it, runs the model methods on the split (their predictions in
// OUT/predictions/), scores, then calls `then` with the result while the lock
// is held (the tables, report.html, renders). Throws UsageError when no --pred
// is given, and what the steps throw.
ScoreResult run_score_command(ScoreCommand command, const std::function<void(const ScoreResult&)>& then);

// --emit-slurm N DIR: DIR/slurm/score.sbatch (an array of `shards` tasks, task
// I scoring `score_args` with --shard I/N into DIR/shards/I; --out and
// --threads of score_args replaced), merge.sbatch (afterok: the shards merged
// into DIR) and submit.sh, after the options and folders are checked as a run
// would check them. Returns the lines that say what was written.
std::vector<std::string> write_score_slurm(ScoreCommand command, int shards, const std::filesystem::path& dir,
                                           const std::vector<std::string>& score_args);

}  // namespace tb
