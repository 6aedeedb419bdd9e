#include "pipelines/slurm.h"

#include <cctype>
#include <cstdlib>
#include <set>

#include <fmt/format.h>

#include "core/atomic_file.h"
#include "core/error.h"
#include "core/provenance.h"

namespace tb {

namespace fs = std::filesystem;

namespace {

// The variables a job's shell expands in a command.
const char* const kSlurmVariables[] = {"${SLURM_ARRAY_TASK_ID}", "${SLURM_ARRAY_TASK_COUNT}", "${SLURM_JOB_ID}",
                                       "${SLURM_CPUS_PER_TASK}"};

bool has_slurm_variable(const std::string& word) {
  for (const char* v : kSlurmVariables)
    if (word.find(v) != std::string::npos) return true;
  return false;
}

bool valid_job_name(const std::string& name) {
  if (name.empty()) return false;
  for (const char c : name)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '-' && c != '_') return false;
  return true;
}

std::string command_line(const std::vector<std::string>& words) {
  std::string out;
  for (const auto& w : words) out += (out.empty() ? "" : " ") + shell_word(w);
  return out;
}

// The shell variable holding a job's id in submit.sh.
std::string id_var(const std::string& job) {
  std::string v = "job_";
  for (const char c : job) v += c == '-' ? '_' : c;
  return v;
}

}  // namespace

std::string shell_word(const std::string& word) {
  if (word.empty()) return "''";
  if (has_slurm_variable(word)) {
    // Double quotes: the variables expand; everything else that a double
    // quote would expand is escaped.
    std::string out = "\"";
    for (std::size_t i = 0; i < word.size(); ++i) {
      const char c = word[i];
      const bool variable = c == '$' && word.compare(i, 8, "${SLURM_") == 0;
      if ((c == '$' && !variable) || c == '"' || c == '\\' || c == '`') out += '\\';
      out += c;
    }
    return out + "\"";
  }
  bool safe = true;
  for (const char c : word) {
    if (!std::isalnum(static_cast<unsigned char>(c)) && std::string_view("@%+=:,./_-").find(c) == std::string_view::npos)
      safe = false;
  }
  if (safe) return word;
  std::string out = "'";
  for (const char c : word) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

std::string talkbench_executable() {
  if (const char* env = std::getenv("TB_TALKBENCH"); env != nullptr && *env != '\0') return env;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec && exe.filename() == "talkbench") return exe.string();
  return "talkbench";
}

std::vector<std::string> slurm_extra_from_env() {
  std::vector<std::string> out;
  const char* env = std::getenv("TB_SLURM_SBATCH");
  if (env == nullptr) return out;
  std::string word;
  for (const char* p = env;; ++p) {
    if (*p == '\0' || *p == ' ' || *p == '\t') {
      if (!word.empty()) out.push_back(word);
      word.clear();
      if (*p == '\0') break;
    } else {
      word += *p;
    }
  }
  return out;
}

std::string sbatch_script(const SlurmPlan& plan, const SlurmJob& job) {
  const fs::path logs = fs::absolute(plan.dir) / "logs";
  std::string s = "#!/bin/bash\n";
  s += fmt::format("# {} job '{}' of {}, written by talkbench {}.\n", plan.name, job.name,
                   fs::absolute(plan.dir).string(), version());
  if (!job.comment.empty()) s += fmt::format("# {}\n", job.comment);
  s += "# Submit the whole plan with submit.sh beside this file (it sets the dependencies).\n";
  s += fmt::format("#SBATCH --job-name={}-{}\n", plan.name, job.name);
  s += fmt::format("#SBATCH --output={}/{}-{}.out\n", logs.string(), job.name, job.array.empty() ? "%j" : "%A_%a");
  if (!plan.workdir.empty()) s += fmt::format("#SBATCH --chdir={}\n", fs::absolute(plan.workdir).string());
  s += fmt::format("#SBATCH --ntasks={}\n", job.tasks);
  s += fmt::format("#SBATCH --cpus-per-task={}\n", job.cpus);
  s += fmt::format("#SBATCH --time={}\n", job.time);
  if (!job.array.empty()) s += fmt::format("#SBATCH --array={}\n", job.array);
  for (const auto& e : plan.sbatch_extra) s += fmt::format("#SBATCH {}\n", e);
  s += "set -euo pipefail\n";
  s += "export TB_PROGRESS=plain\n";
  s += fmt::format("echo \"talkbench {}: job ${{SLURM_JOB_ID:-?}} task ${{SLURM_ARRAY_TASK_ID:-none}} on "
                   "$(hostname) at $(date -u +%FT%TZ)\"\n",
                   job.name);
  s += (job.tasks > 1 ? "srun " : "exec ") + command_line(job.command) + "\n";
  return s;
}

std::string submit_script(const SlurmPlan& plan) {
  std::string s = "#!/bin/bash\n";
  s += fmt::format("# Submits {}'s jobs in order, each waiting (afterok) on the jobs it needs.\n", plan.name);
  s += "#   ./submit.sh          every job, every array task\n";
  s += "#   ./submit.sh 3        array task 3 only (e.g. after it failed), then the jobs that wait on it\n";
  s += "# SBATCH=... replaces the sbatch command (e.g. to add options).\n";
  s += "set -euo pipefail\n";
  s += "cd \"$(dirname \"$0\")\"\n";
  s += "SBATCH=${SBATCH:-sbatch}\n";
  s += "only=${1:-}\n";
  for (const SlurmJob& job : plan.jobs) {
    std::string deps;
    for (const auto& a : job.after) deps += (deps.empty() ? "afterok:" : ":") + fmt::format("${{{}}}", id_var(a));
    std::string args = "--parsable";
    if (!deps.empty()) args += " --dependency=" + deps;
    if (!job.array.empty()) args += " ${only:+--array=$only}";
    s += fmt::format("{}=$($SBATCH {} {}.sbatch)\n", id_var(job.name), args, job.name);
    s += fmt::format("{0}=${{{0}%%;*}}\n", id_var(job.name));
    s += fmt::format("echo \"{}: job ${{{}}}{}\"\n", job.name, id_var(job.name),
                     job.array.empty() ? "" : fmt::format(" (array ${{only:-{}}})", job.array));
  }
  return s;
}

fs::path write_slurm_plan(const SlurmPlan& plan) {
  TB_CHECK(!plan.jobs.empty(), ConfigError, "slurm: no job to write into {}", plan.dir.string());
  std::set<std::string> seen;
  for (const SlurmJob& job : plan.jobs) {
    TB_CHECK(valid_job_name(job.name), ConfigError, "slurm: job name '{}' may hold only letters, digits, - and _",
             job.name);
    TB_CHECK(!seen.count(job.name), ConfigError, "slurm: two jobs are named '{}'", job.name);
    for (const auto& a : job.after)
      TB_CHECK(seen.count(a), ConfigError, "slurm: job '{}' waits on '{}', which is not an earlier job", job.name, a);
    TB_CHECK(!job.command.empty(), ConfigError, "slurm: job '{}' has no command", job.name);
    seen.insert(job.name);
  }
  std::error_code ec;
  fs::create_directories(plan.dir / "logs", ec);
  TB_CHECK(!ec, IoError, "{}: cannot create the folder: {}", (plan.dir / "logs").string(), ec.message());
  const auto executable = fs::perms::owner_exec | fs::perms::group_exec | fs::perms::others_exec;
  for (const SlurmJob& job : plan.jobs) {
    const fs::path p = plan.dir / (job.name + ".sbatch");
    write_file_atomic(p, sbatch_script(plan, job));
    fs::permissions(p, executable, fs::perm_options::add, ec);
  }
  const fs::path submit = plan.dir / "submit.sh";
  write_file_atomic(submit, submit_script(plan));
  fs::permissions(submit, executable, fs::perm_options::add, ec);
  return submit;
}

}  // namespace tb
