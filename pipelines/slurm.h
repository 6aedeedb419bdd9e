#pragma once
// Slurm batch scripts for `score --emit-slurm` and `ablate --emit-slurm`: a
// plan of jobs (job arrays and single jobs) whose dependencies are afterok,
// written as one sbatch script per job and a submit.sh that submits them in
// order, passing each job's id to the jobs that wait on it.
//
//   SlurmPlan plan;
//   plan.dir = "/shared/run1/slurm";
//   plan.jobs.push_back({"score", "1-4", {}, {"talkbench", "score", ...,
//                        "--shard", "${SLURM_ARRAY_TASK_ID}/4"}});
//   plan.jobs.push_back({"merge", "", {"score"}, {"talkbench", "merge", ...}});
//   write_slurm_plan(plan);       // slurm/score.sbatch, merge.sbatch, submit.sh
//
// Every word of a command is quoted for the shell except the ${SLURM_...}
// variables named in kSlurmVariables, which are left for the job's shell to
// expand. Files are written atomically, the scripts executable.

#include <filesystem>
#include <string>
#include <vector>

namespace tb {

struct SlurmJob {
  std::string name;                      // the script's name (letters, digits, - and _), its sbatch --job-name suffix
  std::string array;                     // "" for one job, else an sbatch --array value ("1-4", "3")
  std::vector<std::string> after;        // names of earlier jobs this one waits on (afterok)
  std::vector<std::string> command;      // the words of the command, unquoted
  int cpus = 1;                          // --cpus-per-task
  int tasks = 1;                         // --ntasks (srun'd when > 1)
  std::string time = "04:00:00";         // --time
  std::string comment;                   // a line of explanation at the top of the script
};

struct SlurmPlan {
  std::filesystem::path dir;             // where the scripts and logs/ go (shared storage)
  std::string name;                      // the job-name prefix ("talkbench-score")
  std::filesystem::path workdir;         // the jobs' working folder (#SBATCH --chdir); "" = sbatch's default
  std::vector<std::string> sbatch_extra; // more #SBATCH lines (e.g. "--partition=gpu"), from TB_SLURM_SBATCH
  std::vector<SlurmJob> jobs;            // in submission order; `after` names earlier jobs only
};

// The word quoted for a POSIX shell: unchanged when it holds only safe
// characters, else in single quotes ('\'' for a quote). A word that is one of
// kSlurmVariables ("${SLURM_ARRAY_TASK_ID}") or contains one is double-quoted
// so the variable expands. Example: shell_word("a b") == "'a b'".
std::string shell_word(const std::string& word);

// The path of the talkbench executable to put in scripts: $TB_TALKBENCH when
// set, else this process's executable when it is named talkbench, else
// "talkbench" (found on the PATH of the job).
std::string talkbench_executable();

// The text of one job's sbatch script and of submit.sh (for tests).
std::string sbatch_script(const SlurmPlan& plan, const SlurmJob& job);
std::string submit_script(const SlurmPlan& plan);

// Writes DIR/<job>.sbatch for every job, DIR/submit.sh and DIR/logs/.
// Throws ConfigError for a bad job name, an `after` that names no earlier
// job, or no job; IoError when DIR cannot be written. Returns submit.sh's path.
std::filesystem::path write_slurm_plan(const SlurmPlan& plan);

// The extra #SBATCH options a user set in TB_SLURM_SBATCH (split at spaces),
// e.g. "--partition=cpu --account=lab".
std::vector<std::string> slurm_extra_from_env();

}  // namespace tb
