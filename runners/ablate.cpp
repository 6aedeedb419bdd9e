// talkbench ablate: the paper's ablations (pipelines/ablation.h), on one machine
// or as tasks of a sweep (--task, --emit-slurm; docs/scale_out.md).

#include <algorithm>
#include <cstdio>
#include <filesystem>

#include <fmt/format.h>

#include "core/atomic_file.h"
#include "core/error.h"
#include "core/strings.h"
#include "pipelines/ablation.h"
#include "pipelines/ablation_report.h"
#include "runners/cli.h"
#include "runners/commands.h"
#include "pipelines/slurm.h"

namespace tb {

namespace fs = std::filesystem;

namespace {

void print_report_done(const std::string& out, const nlohmann::json& a) {
  std::string verdicts;
  for (const auto& c : a["claims"]) verdicts += fmt::format("\n  {}: {}", c.value("id", ""), c.value("verdict", ""));
  std::printf("%s/ablation.json, %s/tables.md, %s/tables.tex, %s/report.html (%.0f s)%s\n", out.c_str(), out.c_str(),
              out.c_str(), out.c_str(), a["timing_s"].value("total_s", 0.0), verdicts.c_str());
}

}  // namespace

int run_ablate(const Args& args) {
  std::string spec, out, dataset, layout, seeds, threads = "1", task, emit_slurm;
  bool no_render = false, list_tasks = false;
  ArgParser p("ablate", "Train every variant of an ablation for every seed, score them, and write the paper's tables "
                        "with verdicts; on one machine, or task by task on a cluster.");
  p.positional("CONFIG|NAME", "a built-in (paper, paper-losses, paper-regularisation, paper-from-scratch, quick) or a "
                              "JSON file", &spec);
  p.option("--out", "DIR", "the ablation folder (a rerun resumes it)", &out);
  p.option("--dataset", "synth|LAYOUT:DIR", "the Stage II corpus (default: the config's, the synthetic corpus)", &dataset);
  p.option("--layout", "vocaset|biwi", "the synthetic corpus's layout (default vocaset)", &layout);
  p.option("--seeds", "N", "seeds 0..N-1 instead of the config's", &seeds);
  p.option("--threads", "N", "libtorch threads per training run (default 1; the numbers depend on it)", &threads);
  p.option("--task", "K|LABEL|report", "run one task of the sweep: 0 or stage1 (corpora and Stage I), 1..M or "
                                       "VARIANT@sSEED, or report (the tables from the finished tasks)", &task);
  p.flag("--list-tasks", "print the tasks' ids and labels (and, with --out, which are finished)", &list_tasks);
  p.option("--emit-slurm", "DIR", "write Slurm scripts for the sweep into DIR/slurm (DIR: the ablation folder, as --out)",
           &emit_slurm);
  p.flag("--no-render", "no heatmaps", &no_render);
  p.epilog(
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
      "  talkbench ablate paper --emit-slurm /shared/paper && /shared/paper/slurm/submit.sh\n");
  if (!p.parse(args)) return 0;
  if (!layout.empty()) {
    TB_CHECK(layout == "vocaset" || layout == "biwi", ConfigError, "ablate: --layout {}: vocaset or biwi", layout);
  }
  if (!emit_slurm.empty()) {
    if (!out.empty() && fs::absolute(out).lexically_normal() != fs::absolute(emit_slurm).lexically_normal()) {
      throw UsageError(fmt::format("ablate: --emit-slurm {} and --out {} name two folders; --emit-slurm DIR is the "
                                   "ablation folder (give one of them)",
                                   emit_slurm, out));
    }
    if (!task.empty()) throw UsageError("ablate: --emit-slurm writes every task's script; leave out --task");
    out = emit_slurm;
  }
  if (out.empty() && !list_tasks) throw UsageError("ablate: give --out DIR (or --emit-slurm DIR)");
  AblationConfig config = AblationConfig::from_spec(spec);
  AblateOptions o;
  o.out = out;
  o.dataset = dataset;
  o.layout = layout;
  if (!seeds.empty()) o.seeds = static_cast<int>(p.to_int("--seeds", seeds, 1, 100));
  o.threads = static_cast<int>(p.to_int("--threads", threads, 1, 64));
  o.render = !no_render;
  o.command = {"talkbench", "ablate"};
  o.command.insert(o.command.end(), args.begin(), args.end());
  const AblationConfig effective = effective_ablation_config(config, o);
  const std::vector<AblationTask> tasks = ablation_tasks(effective);

  if (list_tasks) {
    const bool status = !out.empty() && fs::is_directory(out);
    for (const auto& t : tasks) {
      const std::string what = t.id == 0 ? "the corpora and Stage I" : fmt::format("{} seed {}", t.variant, t.seed);
      std::printf("%d\t%s\t%s%s\n", t.id, t.label.c_str(), what.c_str(),
                  status ? (ablation_task_finished(effective, out, t) ? "\tfinished" : "\tnot finished") : "");
    }
    std::printf("report\treport\tthe scoring and the tables, from the finished tasks\n");
    return 0;
  }

  if (!emit_slurm.empty()) {
    record_ablation_config(config, o);  // a later task with another config is refused
    const fs::path dir = fs::absolute(out).lexically_normal();
    const auto& names = AblationConfig::builtin_names();
    const bool builtin = std::find(names.begin(), names.end(), spec) != names.end();
    std::vector<std::string> base = {talkbench_executable(), "ablate",
                                     builtin ? spec : fs::absolute(spec).lexically_normal().string(), "--out",
                                     dir.string(), "--threads", std::to_string(o.threads)};
    if (!dataset.empty()) base.insert(base.end(), {"--dataset", effective.dataset});
    if (!layout.empty()) base.insert(base.end(), {"--layout", layout});
    if (!seeds.empty()) base.insert(base.end(), {"--seeds", std::to_string(o.seeds)});
    const int m = static_cast<int>(tasks.size()) - 1;
    auto with = [&](std::vector<std::string> extra) {
      std::vector<std::string> c = base;
      c.insert(c.end(), extra.begin(), extra.end());
      return c;
    };
    SlurmPlan plan;
    plan.dir = dir / "slurm";
    plan.name = "talkbench-ablate";
    plan.sbatch_extra = slurm_extra_from_env();
    auto job = [](std::string name, std::string array, std::vector<std::string> after, std::vector<std::string> command,
                  int cpus, std::string comment) {
      SlurmJob j;
      j.name = std::move(name);
      j.array = std::move(array);
      j.after = std::move(after);
      j.command = std::move(command);
      j.cpus = cpus;
      j.comment = std::move(comment);
      return j;
    };
    std::vector<std::string> report_extra = {"--task", "report"};
    if (no_render) report_extra.push_back("--no-render");
    const SlurmJob s1 = job("stage1", "", {}, with({"--task", "stage1"}), o.threads,
                            "Task 0: the corpora and the shared Stage I.");
    const SlurmJob vs = job("variants", fmt::format("1-{}", m), {"stage1"}, with({"--task", "${SLURM_ARRAY_TASK_ID}"}),
                            o.threads, fmt::format("Tasks 1-{}: Stage II of one (variant, seed) each; tasks.txt names them.", m));
    const SlurmJob rp = job("report", "", {"variants"}, with(report_extra), std::max(2, o.threads),
                            "The scoring, the analysis and the tables, from the finished tasks.");
    plan.jobs = {s1, vs, rp};
    const fs::path submit = write_slurm_plan(plan);
    std::string list;
    for (const auto& t : tasks) list += fmt::format("{}\t{}\n", t.id, t.label);
    write_file_atomic(plan.dir / "tasks.txt", list);
    std::printf("%s/stage1.sbatch    task 0: the corpora and Stage I\n", plan.dir.c_str());
    std::printf("%s/variants.sbatch  array 1-%d: %s%s\n", plan.dir.c_str(), m, tasks[1].label.c_str(),
                m > 1 ? fmt::format(" .. {}", tasks.back().label).c_str() : "");
    std::printf("%s/report.sbatch    after them: the scoring and the tables\n", plan.dir.c_str());
    std::printf("%s/tasks.txt        the ids and labels\n", plan.dir.c_str());
    std::printf("Submit: %s   (one task again, e.g. a failed 3: %s 3; logs in %s/logs)\n", submit.c_str(),
                submit.c_str(), plan.dir.c_str());
    return 0;
  }

  if (task == "report") {
    const nlohmann::json a = run_ablation_report(config, o);
    write_ablation_reports(out, a);
    print_report_done(out, a);
    return 0;
  }
  if (!task.empty()) {
    const int k = find_ablation_task(tasks, task);
    const nlohmann::json r = run_ablation_task(config, o, k);
    const AblationTask& t = tasks[static_cast<std::size_t>(k)];
    std::printf("%s (ablate task %d/%zu %s, %.0f s)\n", (fs::path(out) / t.dir).c_str(), k, tasks.size() - 1,
                t.label.c_str(), r.value("wall_s", 0.0));
    return 0;
  }
  const nlohmann::json a = run_ablation(config, o);
  write_ablation_reports(out, a);
  print_report_done(out, a);
  return 0;
}

}  // namespace tb
