#include "pipelines/ablation_sweep.h"

#include <algorithm>
#include <filesystem>

#include <fmt/format.h>

#include "core/atomic_file.h"
#include "pipelines/slurm.h"

namespace tb {

namespace fs = std::filesystem;

std::vector<std::string> ablation_task_lines(const AblationConfig& config, const AblateOptions& options) {
  AblateOptions checked = options;  // every check but --out's: the list needs no folder
  if (checked.out.empty()) checked.out = ".";
  checked.check();
  const AblationConfig effective = effective_ablation_config(config, options);
  const bool status = !options.out.empty() && fs::is_directory(options.out);
  std::vector<std::string> lines;
  for (const auto& t : ablation_tasks(effective)) {
    const std::string what = t.id == 0 ? "the corpora and Stage I" : fmt::format("{} seed {}", t.variant, t.seed);
    lines.push_back(fmt::format(
        "{}\t{}\t{}{}", t.id, t.label, what,
        status ? (ablation_task_finished(effective, options.out, t) ? "\tfinished" : "\tnot finished") : ""));
  }
  lines.push_back("report\treport\tthe scoring and the tables, from the finished tasks");
  return lines;
}

namespace {

SlurmJob job(std::string name, std::string array, std::vector<std::string> after, std::vector<std::string> command,
             int cpus, std::string comment) {
  SlurmJob j;
  j.name = std::move(name);
  j.array = std::move(array);
  j.after = std::move(after);
  j.command = std::move(command);
  j.cpus = cpus;
  j.comment = std::move(comment);
  return j;
}

}  // namespace

std::vector<std::string> write_ablation_slurm(const AblationConfig& config, const AblateOptions& o,
                                              const std::string& spec) {
  o.check();
  const AblationConfig effective = effective_ablation_config(config, o);
  const std::vector<AblationTask> tasks = ablation_tasks(effective);
  record_ablation_config(config, o);  // a later task with another config is refused
  const fs::path dir = fs::absolute(o.out).lexically_normal();
  const auto& names = AblationConfig::builtin_names();
  const bool builtin = std::find(names.begin(), names.end(), spec) != names.end();
  std::vector<std::string> base = {talkbench_executable(),
                                   "ablate",
                                   builtin ? spec : fs::absolute(spec).lexically_normal().string(),
                                   "--out",
                                   dir.string(),
                                   "--threads",
                                   std::to_string(o.threads)};
  if (!o.dataset.empty()) base.insert(base.end(), {"--dataset", effective.dataset});
  if (!o.layout.empty()) base.insert(base.end(), {"--layout", o.layout});
  if (o.seeds > 0) base.insert(base.end(), {"--seeds", std::to_string(o.seeds)});
  auto with = [&](std::vector<std::string> extra) {
    std::vector<std::string> c = base;
    c.insert(c.end(), extra.begin(), extra.end());
    return c;
  };
  const int m = static_cast<int>(tasks.size()) - 1;
  SlurmPlan plan;
  plan.dir = dir / "slurm";
  plan.name = "talkbench-ablate";
  plan.sbatch_extra = slurm_extra_from_env();
  std::vector<std::string> report_extra = {"--task", "report"};
  if (!o.render) report_extra.push_back("--no-render");
  plan.jobs = {
      job("stage1", "", {}, with({"--task", "stage1"}), o.threads, "Task 0: the corpora and the shared Stage I."),
      job("variants", fmt::format("1-{}", m), {"stage1"}, with({"--task", "${SLURM_ARRAY_TASK_ID}"}), o.threads,
          fmt::format("Tasks 1-{}: Stage II of one (variant, seed) each; tasks.txt names them.", m)),
      job("report", "", {"variants"}, with(report_extra), std::max(2, o.threads),
          "The scoring, the analysis and the tables, from the finished tasks.")};
  const fs::path submit = write_slurm_plan(plan);
  std::string list;
  for (const auto& t : tasks) list += fmt::format("{}\t{}\n", t.id, t.label);
  write_file_atomic(plan.dir / "tasks.txt", list);
  const std::string d = plan.dir.string(), s = submit.string();
  return {fmt::format("{}/stage1.sbatch    task 0: the corpora and Stage I", d),
          fmt::format("{}/variants.sbatch  array 1-{}: {}{}", d, m, tasks[1].label,
                      m > 1 ? fmt::format(" .. {}", tasks.back().label) : ""),
          fmt::format("{}/report.sbatch    after them: the scoring and the tables", d),
          fmt::format("{}/tasks.txt        the ids and labels", d),
          fmt::format("Submit: {}   (one task again, e.g. a failed 3: {} 3; logs in {}/logs)", s, s, d)};
}

std::string ablation_report_line(const fs::path& out, const nlohmann::json& a) {
  const std::string o = out.string();
  std::string verdicts;
  for (const auto& c : a["claims"]) verdicts += fmt::format("\n  {}: {}", c.value("id", ""), c.value("verdict", ""));
  return fmt::format("{}/ablation.json, {}/tables.md, {}/tables.tex, {}/report.html ({:.0f} s){}", o, o, o, o,
                     a["timing_s"].value("total_s", 0.0), verdicts);
}

}  // namespace tb
