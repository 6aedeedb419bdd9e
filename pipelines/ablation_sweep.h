#pragma once
// `talkbench ablate` as a sweep of tasks (pipelines/ablation.h
// ablation_tasks): their list with what is finished, and the Slurm scripts
// that run them on a cluster (pipelines/slurm.h; docs/scale_out.md).
//
//   const auto lines = write_ablation_slurm(config, options, "paper");
//   // OUT/slurm/{stage1,variants,report}.sbatch, submit.sh, tasks.txt

#include <string>
#include <vector>

#include "pipelines/ablation.h"

namespace tb {

// One line per task, "ID<TAB>LABEL<TAB>WHAT" ("0\tstage1\tthe corpora and
// Stage I"), with "\tfinished" / "\tnot finished" when options.out is a
// folder, then the report's line.
std::vector<std::string> ablation_task_lines(const AblationConfig& config, const AblateOptions& options);

// Records the config in options.out (a later task with another one is
// refused) and writes OUT/slurm/: stage1.sbatch (task 0), variants.sbatch (an
// array 1-M, one (variant, seed) each), report.sbatch (the scoring and the
// tables), with afterok dependencies, submit.sh (./submit.sh K: task K again)
// and tasks.txt (ids and labels). Each script runs `talkbench ablate SPEC
// --out OUT --threads T` with the given --dataset, --layout, --seeds (and
// --no-render for the report). Returns the lines that say what was written.
std::vector<std::string> write_ablation_slurm(const AblationConfig& config, const AblateOptions& options,
                                              const std::string& spec);

// "OUT/ablation.json, OUT/tables.md, OUT/tables.tex, OUT/report.html (12 s)",
// then one line per claim: its id and verdict.
std::string ablation_report_line(const std::filesystem::path& out, const nlohmann::json& ablation);

}  // namespace tb
