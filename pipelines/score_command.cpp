#include "pipelines/score_command.h"

#include <optional>

#include <fmt/format.h>

#include "core/error.h"
#include "evaluation/run_dir.h"
#include "evaluation/run_lock.h"
#include "evaluation/score.h"
#include "pipelines/model_predictions.h"
#include "pipelines/slurm.h"

namespace tb {

namespace fs = std::filesystem;

namespace {

// options.preds from the --pred values, in order: a model method's PredSpec
// holds its label until the model has run (then write_model_predictions's);
// the model methods, at their places.
std::vector<std::optional<ModelPredSpec>> set_methods(ScoreCommand& c) {
  std::vector<std::optional<ModelPredSpec>> models;
  c.options.preds.clear();
  for (const auto& v : c.preds) {
    models.push_back(parse_model_pred(v));
    PredSpec p;
    if (models.back()) {
      p.adapter = models.back()->kind;
      p.label = models.back()->label;
    } else {
      p = parse_pred_spec(v);
    }
    c.options.preds.push_back(p);
  }
  return models;
}

// The words of `args` without OPTION and its value.
std::vector<std::string> without_option(const std::vector<std::string>& args, const std::string& option) {
  std::vector<std::string> out;
  for (std::size_t i = 0; i < args.size(); ++i) {
    if (args[i] == option) {
      ++i;
      continue;
    }
    if (args[i].rfind(option + "=", 0) == 0) continue;
    out.push_back(args[i]);
  }
  return out;
}

}  // namespace

ScoreResult run_score_command(ScoreCommand c, const std::function<void(const ScoreResult&)>& then) {
  const auto models = set_methods(c);
  ScoreOptions& o = c.options;
  check_run_folder(o.out, "score");
  const RunLock lock(o.out, "score");  // held through `then` too
  o.lock_run_dir = false;
  for (std::size_t i = 0; i < models.size(); ++i) {
    if (models[i]) o.preds[i] = write_model_predictions(o, *models[i], c.style_audio, o.threads);
  }
  const ScoreResult r = score_run(o);
  then(r);
  return r;
}

std::vector<std::string> write_score_slurm(ScoreCommand c, int shards, const fs::path& run_dir,
                                           const std::vector<std::string>& score_args) {
  set_methods(c);
  const ScoreOptions& o = c.options;
  o.check();
  TB_CHECK(fs::is_directory(o.dataset_dir), DatasetError, "{}: no such dataset folder", o.dataset_dir.string());
  check_run_folder(o.out, "score");  // DIR gets slurm/, shards/ and the merged run

  const fs::path dir = fs::absolute(run_dir).lexically_normal();
  SlurmPlan plan;
  plan.dir = dir / "slurm";
  plan.name = "talkbench-score";
  plan.workdir = fs::current_path();
  plan.sbatch_extra = slurm_extra_from_env();
  const std::string exe = talkbench_executable();
  SlurmJob score;
  score.name = "score";
  score.array = fmt::format("1-{}", shards);
  score.comment = fmt::format("One shard of {} of the split's sequences per array task, into {}/shards/<task>.", shards,
                              dir.string());
  score.command = {exe, "score"};
  for (const auto& a : without_option(without_option(score_args, "--out"), "--threads")) score.command.push_back(a);
  score.command.insert(score.command.end(), {"--threads", "${SLURM_CPUS_PER_TASK}", "--shard",
                                             fmt::format("${{SLURM_ARRAY_TASK_ID}}/{}", shards), "--out",
                                             (dir / "shards").string() + "/${SLURM_ARRAY_TASK_ID}"});
  score.cpus = 2;
  SlurmJob merge;
  merge.name = "merge";
  merge.after = {"score"};
  merge.comment = "Joins the shards into the run folder; fails naming the missing sequences when a shard failed.";
  merge.command = {exe, "merge"};
  for (int i = 1; i <= shards; ++i) merge.command.push_back((dir / "shards" / std::to_string(i)).string());
  merge.command.insert(merge.command.end(), {"--out", dir.string()});
  merge.time = "01:00:00";
  plan.jobs = {score, merge};
  const fs::path submit = write_slurm_plan(plan);
  return {fmt::format("wrote {}/{{score.sbatch, merge.sbatch, submit.sh}}: {} shard(s) into {}/shards/, merged into {}",
                      plan.dir.string(), shards, dir.string(), dir.string()),
          fmt::format("submit: {}   (a failed shard K: {} K)", submit.string(), submit.string())};
}

}  // namespace tb
