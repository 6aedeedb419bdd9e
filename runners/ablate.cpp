// talkbench ablate: the paper's ablations (pipelines/ablation.h), on one machine
// or as tasks of a sweep (--task, --emit-slurm; pipelines/ablation_sweep.h,
// docs/scale_out.md).

#include <cstdio>
#include <filesystem>

#include <fmt/format.h>

#include "core/error.h"
#include "pipelines/ablation.h"
#include "pipelines/ablation_report.h"
#include "pipelines/ablation_sweep.h"
#include "runners/cli.h"
#include "runners/commands.h"

namespace tb {

namespace fs = std::filesystem;

namespace {

const char* const kAblateEpilog =
    "Writes OUT/ablation.json, OUT/tables.md, OUT/tables.tex and OUT/report.html, beside the runs\n"
    "(OUT/stage1, OUT/runs/<variant>/seed<S>, OUT/score). Killed or interrupted, the same command\n"
    "resumes where it stopped, training included. Renders need a display (xvfb-run -a).\n"
    "\n"
    "On the synthetic corpus the validation part holds out whole sentences for every subject (8 subjects\n"
    "x 12 sentences: sentences 10-12, 24 sequences). The still template (each subject's template held\n"
    "still) is a reference row of every table: a variant whose d_ver is not below it has not learned,\n"
    "and its claims are \"not testable here\". CIs are a cluster bootstrap (sequences resampled, seeds\n"
    "nested); a verdict judges the direction (lower, higher, unchanged within +-2%, cannot tell) with the\n"
    "paper's size beside it; each validation curve (12 points) and Stage I's Mel loss say whether they\n"
    "have flattened.\n"
    "\n"
    "A sweep: task 0 makes the corpora and Stage I, tasks 1..M train one (variant, seed) each\n"
    "(variant-major, seeds in config order), --task report scores and writes the tables once all\n"
    "are finished; the tables equal a one-machine run's with the same config and --threads. Tasks\n"
    "may run at once on shared storage: the first makes Stage I, the others wait for it. One OUT\n"
    "holds one config (OUT/ablation_config.json): a task with another config or --seeds, --dataset,\n"
    "--layout is refused. --emit-slurm writes stage1.sbatch, variants.sbatch (an array 1-M) and\n"
    "report.sbatch with afterok dependencies, and submit.sh (./submit.sh K: task K again).\n"
    "Examples:\n"
    "  talkbench ablate quick --out /tmp/abl\n"
    "  xvfb-run -a talkbench ablate paper --out runs/paper\n"
    "  talkbench ablate paper-losses --layout biwi --out runs/biwi\n"
    "  talkbench ablate paper --list-tasks\n"
    "  talkbench ablate paper --out /shared/paper --task 3\n"
    "  talkbench ablate paper --emit-slurm /shared/paper && /shared/paper/slurm/submit.sh\n";

void print_lines(const std::vector<std::string>& lines) {
  for (const auto& l : lines) std::printf("%s\n", l.c_str());
}

}  // namespace

int run_ablate(const Args& args) {
  AblateOptions o;
  std::string spec, task;
  fs::path emit_slurm;
  bool list_tasks = false;
  ArgParser p("ablate", "Train every variant of an ablation for every seed, score them, and write the paper's tables "
                        "with verdicts; on one machine, or task by task on a cluster.");
  p.positional("CONFIG|NAME", "a built-in (paper, paper-losses, paper-regularisation, paper-from-scratch, quick) or a "
                              "JSON file", &spec);
  p.option("--out", "DIR", "the ablation folder (a rerun resumes it)", &o.out);
  p.option("--dataset", "synth|LAYOUT:DIR", "the Stage II corpus (default: the config's, the synthetic corpus)",
           &o.dataset);
  p.option("--layout", "vocaset|biwi", "the synthetic corpus's layout (default vocaset)", &o.layout);
  p.option("--seeds", "N", "seeds 0..N-1 instead of the config's", &o.seeds, Range{1, 100});
  p.option("--threads", "N", "libtorch threads per training run (default {}; the numbers depend on it)", &o.threads,
           Range{1, 64});
  p.option("--task", "K|LABEL|report", "run one task of the sweep: 0 or stage1 (corpora and Stage I), 1..M or "
                                       "VARIANT@sSEED, or report (the tables from the finished tasks)", &task);
  p.flag("--list-tasks", "print the tasks' ids and labels (and, with --out, which are finished)", &list_tasks);
  p.option("--emit-slurm", "DIR", "write Slurm scripts for the sweep into DIR/slurm (DIR: the ablation folder, as --out)",
           &emit_slurm);
  p.flag("--no-render", "no heatmaps", &o.render, false);
  p.epilog(kAblateEpilog);
  if (!p.parse(args)) return 0;
  if (!emit_slurm.empty()) {
    if (!o.out.empty() && fs::absolute(o.out).lexically_normal() != fs::absolute(emit_slurm).lexically_normal()) {
      throw UsageError(fmt::format("ablate: --emit-slurm {} and --out {} name two folders; --emit-slurm DIR is the "
                                   "ablation folder (give one of them)",
                                   emit_slurm.string(), o.out.string()));
    }
    if (!task.empty()) throw UsageError("ablate: --emit-slurm writes every task's script; leave out --task");
    o.out = emit_slurm;
  }
  if (o.out.empty() && !list_tasks) throw UsageError("ablate: give --out DIR (or --emit-slurm DIR)");
  const AblationConfig config = AblationConfig::from_spec(spec);
  o.command = {"talkbench", "ablate"};
  o.command.insert(o.command.end(), args.begin(), args.end());

  if (list_tasks) {
    print_lines(ablation_task_lines(config, o));
    return 0;
  }
  if (!emit_slurm.empty()) {
    print_lines(write_ablation_slurm(config, o, spec));
    return 0;
  }
  if (task.empty() || task == "report") {
    const nlohmann::json a = task.empty() ? run_ablation(config, o) : run_ablation_report(config, o);
    write_ablation_reports(o.out, a);
    std::printf("%s\n", ablation_report_line(o.out, a).c_str());
    return 0;
  }
  const std::vector<AblationTask> tasks = ablation_tasks(effective_ablation_config(config, o));
  const int k = find_ablation_task(tasks, task);
  const nlohmann::json r = run_ablation_task(config, o, k);
  const AblationTask& t = tasks[static_cast<std::size_t>(k)];
  std::printf("%s (ablate task %d/%zu %s, %.0f s)\n", (o.out / t.dir).c_str(), k, tasks.size() - 1, t.label.c_str(),
              r.value("wall_s", 0.0));
  return 0;
}

}  // namespace tb
