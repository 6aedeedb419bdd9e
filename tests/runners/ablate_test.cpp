// talkbench ablate, as a user runs it: the quick built-in end to end,
// killed during training and resumed to the same numbers, and bad configs;
// the sweep: task ids, --task, --task report, --emit-slurm, one config per
// folder, tasks at once building Stage I once, and the tables of a sweep equal
// to a one-machine run's.

#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "pipelines/ablation.h"
#include "tests/runners/cli_test_util.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

namespace fs = std::filesystem;
using namespace cli_test;  // talkbench(), q(), read_text(), read_json()

int lines(const std::string& s) {
  int n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

TEST(Ablate, BadConfigsAreOneLineErrors) {
  testing::TempDir dir;
  auto r = talkbench("ablate papr --out " + (dir.path() / "a").string());
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_NE(r.out.find("did you mean 'paper'"), std::string::npos) << r.out;
  EXPECT_EQ(lines(r.out), 1) << r.out;
  const fs::path cfg = dir.path() / "c.json";
  std::ofstream(cfg) << R"({"name": "x", "variants": [{"name": "a"}], "seedz": [1]})";
  r = talkbench("ablate " + cfg.string() + " --out " + (dir.path() / "b").string());
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_NE(r.out.find("did you mean 'seeds'"), std::string::npos) << r.out;
  std::ofstream(cfg) << R"({"name": "x", "variants": [{"name": "a"}], "tables": [{"id": "t", "rows": ["b"]}]})";
  r = talkbench("ablate " + cfg.string() + " --out " + (dir.path() / "b").string());
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_NE(r.out.find("'b', which is no variant"), std::string::npos) << r.out;
  r = talkbench("ablate quick --layout esd --out " + (dir.path() / "c").string());
  EXPECT_EQ(r.exit_code, 1) << r.out;
}

// Every value of a config file gets the command line's checks, named by the
// file and the key's path, before anything is made: the folder stays absent.
TEST(Ablate, ConfigValuesAreCheckedLikeTheCommandLineBeforeAnyWork) {
  testing::TempDir dir;
  const fs::path cfg = dir.path() / "cfg.json", out = dir.path() / "D";
  const std::string v = R"("variants": [{"name": "a"}, {"name": "b"}])";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {R"("seeds": [-1])", "cfg.json: seeds[0]: expects an integer in [0, 18446744073709551615], got -1"},
      {R"("seeds": [0, 1.5])", "cfg.json: seeds[1]: expects an integer in [0, 18446744073709551615], got 1.5"},
      {R"("seeds": [1e30])", "cfg.json: seeds[0]: expects an integer in [0, 18446744073709551615], got 1e+30"},
      {R"("seeds": 3)", "cfg.json: seeds: expects an array, got 3"},
      {R"("synth": {"subjects": 1099511627776})", "cfg.json: synth.subjects: 1099511627776 is outside [1, 1000]"},
      {R"("synth": {"subject": 3})", "cfg.json: synth: unknown key 'subject' (did you mean 'subjects'?)"},
      {R"("synth": {"layout": "esd"})", "cfg.json: synth.layout: 'esd' is not one of vocaset, biwi"},
      {R"("stage1_synth": {"sentences": 0})", "cfg.json: stage1_synth.sentences: 0 is outside [1, 9999]"},
      {R"("stage2": {"steps": 2.5})", "cfg.json: stage2.steps: expects an integer in [1, 100000000], got 2.5"},
      {R"("stage1": {"batch_siz": 2})", "cfg.json: stage1: unknown key 'batch_siz' (did you mean 'batch_size'?)"},
      {R"("stage2": {"loss": {}})", "cfg.json: stage2.loss: each variant gives Stage II's loss"},
      {R"("stage1": {"stage": 2})", "cfg.json: stage1.stage: 2, but these are Stage I's options"},
      {R"("model": "smal")", "cfg.json: model: no model configuration named 'smal' (did you mean 'small'?)"},
      {R"("split": "ratio:1-2")", "cfg.json: split: "},
      {R"("dataset": "vocaset:/no/such/folder")", "cfg.json: dataset: /no/such/folder is not a folder"},
      {R"("tables": [{"id": "t", "rows": ["a"], "paper_table": "ablation_losses_vocast"}])",
       "cfg.json: tables[0].paper_table: 'ablation_losses_vocast' is not one of"},
  };
  for (const auto& [extra, expected] : cases) {
    std::ofstream(cfg) << "{" << v << ", " << extra << "}";
    const auto r = talkbench("ablate " + q(cfg) + " --out " + q(out));
    EXPECT_EQ(r.exit_code, 1) << extra << ": " << r.out;
    EXPECT_EQ(lines(r.out), 1) << extra << ": " << r.out;
    EXPECT_NE(r.out.find(expected), std::string::npos) << extra << ": " << r.out;
    EXPECT_FALSE(fs::exists(out)) << extra;
  }
  // Inside a variant: an unknown key, a value out of range, a name that is no label.
  const std::vector<std::pair<std::string, std::string>> variants = {
      {R"({"name": "b", "los": {}})", "cfg.json: variants[1]: unknown key 'los' (did you mean 'loss'?)"},
      {R"({"name": "b", "loss": {"lambda": -2}})", "cfg.json: variants[1].loss.lambda: -2 is outside [0, 1000000000]"},
      {R"({"name": "b", "loss": {"regulariser": "lapmod"}})",
       "cfg.json: variants[1].loss.regulariser: 'lapmod' is not one of none, lap_mod, tikhonov (did you mean 'lap_mod'?)"},
      {R"({"name": "b,c"})", "cfg.json: variants[1].name: the variant name 'b,c' holds ','"},
      {R"({"stage1": false})", "cfg.json: variants[1]: give the variant's name"},
  };
  for (const auto& [variant, expected] : variants) {
    std::ofstream(cfg) << R"({"variants": [{"name": "a"}, )" << variant << "]}";
    const auto r = talkbench("ablate " + q(cfg) + " --out " + q(out));
    EXPECT_EQ(r.exit_code, 1) << variant << ": " << r.out;
    EXPECT_NE(r.out.find(expected), std::string::npos) << variant << ": " << r.out;
    EXPECT_FALSE(fs::exists(out)) << variant;
  }
  // About 70,000 nested '[' (the parser's recursion overflowed the stack).
  std::ofstream(cfg) << std::string(70000, '[');
  const auto r = talkbench("ablate " + q(cfg) + " --out " + q(out));
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_NE(r.out.find("cfg.json: byte 128: arrays and objects nest deeper than 128 levels"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(out));
  // --dataset is checked as the config's dataset.
  const auto d = talkbench("ablate quick --dataset biwi:" + q(dir.path() / "none") + " --out " + q(out));
  EXPECT_EQ(d.exit_code, 1) << d.out;
  EXPECT_NE(d.out.find("ablate --dataset: " + (dir.path() / "none").string() + " is not a folder"), std::string::npos)
      << d.out;
  EXPECT_FALSE(fs::exists(out));
}

std::string bin() { return TB_TALKBENCH_BIN; }

bool has(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

// Every id and label of the quick built-in, stable; a bad --task names the closest.
TEST(Ablate, TasksHaveStableIdsAndLabels) {
  auto r = talkbench("ablate quick --list-tasks");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_EQ(r.out,
            "0\tstage1\tthe corpora and Stage I\n"
            "1\tver_only@s0\tver_only seed 0\n"
            "2\tLap-Mod@s0\tLap-Mod seed 0\n"
            "3\tfrom_scratch@s0\tfrom_scratch seed 0\n"
            "report\treport\tthe scoring and the tables, from the finished tasks\n");
  // --seeds 2: variant-major, seeds in order.
  r = talkbench("ablate quick --seeds 2 --list-tasks");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_TRUE(has(r.out, "1\tver_only@s0\t") && has(r.out, "2\tver_only@s1\t") && has(r.out, "6\tfrom_scratch@s1\t"))
      << r.out;
  testing::TempDir dir;
  r = talkbench("ablate quick --out " + (dir.path() / "a").string() + " --task Lap-Mod@s9");
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_TRUE(has(r.out, "did you mean 'Lap-Mod@s0'")) << r.out;
  EXPECT_EQ(lines(r.out), 1) << r.out;
  r = talkbench("ablate quick --out " + (dir.path() / "a").string() + " --task 4");
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_TRUE(has(r.out, "0 to 3")) << r.out;
  r = talkbench("ablate quick");
  EXPECT_EQ(r.exit_code, 2) << r.out;
}

// The report of a folder whose tasks did not run refuses in one line naming
// them, and trains nothing.
TEST(Ablate, ReportRefusesUnfinishedTasksAndTrainsNothing) {
  testing::TempDir dir;
  const fs::path out = dir.path() / "a";
  const auto r = talkbench("ablate quick --no-render --out " + out.string() + " --task report");
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_EQ(lines(r.out), 1) << r.out;
  EXPECT_TRUE(has(r.out, "4 of 4 tasks are not finished")) << r.out;
  EXPECT_TRUE(has(r.out, "0 stage1, 1 ver_only@s0, 2 Lap-Mod@s0, 3 from_scratch@s0")) << r.out;
  EXPECT_FALSE(fs::exists(out / "stage1" / "train.json"));
  EXPECT_FALSE(fs::exists(out / "runs"));
  EXPECT_FALSE(fs::exists(out / "ablation.json"));
}

// --emit-slurm: three scripts, the array of the variant tasks, afterok
// dependencies, absolute paths, the options passed through; the config recorded.
TEST(Ablate, EmitSlurmWritesTheSweep) {
  testing::TempDir dir;
  const fs::path out = fs::absolute(dir.path() / "sweep");
  auto r = talkbench("ablate quick --threads 2 --no-render --emit-slurm " + out.string());
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_TRUE(has(r.out, (out / "slurm" / "submit.sh").string())) << r.out;
  const std::string s1 = read_text(out / "slurm" / "stage1.sbatch");
  const std::string vs = read_text(out / "slurm" / "variants.sbatch");
  const std::string rp = read_text(out / "slurm" / "report.sbatch");
  const std::string submit = read_text(out / "slurm" / "submit.sh");
  const std::string words = " ablate quick --out " + out.string() + " --threads 2";
  EXPECT_TRUE(has(s1, words + " --task stage1\n")) << s1;
  EXPECT_TRUE(has(vs, "#SBATCH --array=1-3\n")) << vs;
  EXPECT_TRUE(has(vs, words + " --task \"${SLURM_ARRAY_TASK_ID}\"\n")) << vs;
  EXPECT_TRUE(has(vs, "#SBATCH --cpus-per-task=2\n")) << vs;
  EXPECT_TRUE(has(rp, words + " --task report --no-render\n")) << rp;
  EXPECT_FALSE(has(s1, "--array")) << s1;
  // The executable is this build's talkbench, by its absolute path.
  EXPECT_TRUE(has(s1, "exec " + std::string(TB_TALKBENCH_BIN) + " ablate")) << s1;
  // submit.sh: stage1, then the array after it, then the report after the array.
  const auto p1 = submit.find("stage1.sbatch"), p2 = submit.find("variants.sbatch"), p3 = submit.find("report.sbatch");
  ASSERT_TRUE(p1 != std::string::npos && p2 != std::string::npos && p3 != std::string::npos) << submit;
  EXPECT_TRUE(p1 < p2 && p2 < p3) << submit;
  EXPECT_TRUE(has(submit, "--dependency=afterok:${job_stage1} ${only:+--array=$only} variants.sbatch")) << submit;
  EXPECT_TRUE(has(submit, "--dependency=afterok:${job_variants} report.sbatch")) << submit;
  EXPECT_EQ(read_text(out / "slurm" / "tasks.txt"), "0\tstage1\n1\tver_only@s0\n2\tLap-Mod@s0\n3\tfrom_scratch@s0\n");
  EXPECT_TRUE(fs::exists(out / "ablation_config.json"));
  EXPECT_FALSE(fs::exists(out / "stage1" / "train.json"));  // nothing trained
  // --out naming another folder is bad usage.
  r = talkbench("ablate quick --emit-slurm " + out.string() + " --out " + (dir.path() / "other").string());
  EXPECT_EQ(r.exit_code, 2) << r.out;
}

// One folder, one config: a task or report with other options or another
// config file is refused before it trains, naming the first difference.
TEST(Ablate, ATaskWithAnotherConfigIsRefused) {
  testing::TempDir dir;
  const fs::path out = dir.path() / "sweep";
  auto r = talkbench("ablate quick --emit-slurm " + out.string());
  ASSERT_EQ(r.exit_code, 0) << r.out;
  r = talkbench("ablate quick --seeds 2 --out " + out.string() + " --task 1");
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_EQ(lines(r.out), 1) << r.out;
  EXPECT_TRUE(has(r.out, "another config (there vs here, seeds: 1 item(s) vs 2)")) << r.out;
  nlohmann::json c = read_json(out / "ablation_config.json")["config"];
  c["stage2"]["steps"] = 5;
  const fs::path cfg = dir.path() / "quick5.json";
  std::ofstream(cfg) << c.dump(2);
  r = talkbench("ablate " + cfg.string() + " --out " + out.string() + " --task ver_only@s0");
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_TRUE(has(r.out, "stage2.steps: 6 vs 5")) << r.out;
  r = talkbench("ablate " + cfg.string() + " --out " + out.string() + " --task report");
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_TRUE(has(r.out, "stage2.steps")) << r.out;
  r = talkbench("ablate " + cfg.string() + " --out " + out.string());  // the one-machine run too
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_TRUE(has(r.out, "stage2.steps")) << r.out;
  EXPECT_FALSE(fs::exists(out / "stage1" / "train.json"));
  EXPECT_FALSE(fs::exists(out / "runs"));
  // With the recorded config, the folder's tasks are listed (none finished).
  r = talkbench("ablate quick --list-tasks --out " + out.string());
  EXPECT_TRUE(has(r.out, "0\tstage1\tthe corpora and Stage I\tnot finished")) << r.out;
}

#ifdef TB_WITH_MODEL
// The numbers of an ablation.json that do not depend on when, where or how
// the work was cut: every variant's metrics, ratios, epochs and per-seed
// values (less their training times), the Stage I summary (less its time),
// the claims with their evidence.
nlohmann::json numbers_of(nlohmann::json a) {
  nlohmann::json n = {{"variants", a["variants"]}, {"claims", a["claims"]}, {"stage1", a["stage1"]},
                      {"reference", a["reference"]}, {"stage1_curve", a["stage1_curve"]},
                      {"sequences", a["dataset"]["sequences"]}};
  for (auto& [name, v] : n["variants"].items()) {
    for (auto& [seed, s] : v["seeds"].items()) s.erase("train_s");
  }
  n["stage1"].erase("elapsed_s");
  return n;
}

// A sweep run task by task: tasks 1 and 2 started at once on a fresh folder
// make Stage I once (one training run in its train.json); the report refuses
// while task 3 is missing; then task 3, task 0 again (nothing to do) and the
// report give the tables and numbers of a one-machine run of the same config.
TEST(Ablate, SweepTaskByTaskEqualsOneMachineRun) {
  testing::TempDir dir;
  const fs::path one = dir.path() / "one", sweep = dir.path() / "sweep";
  auto r = talkbench("ablate quick --no-render --out " + one.string());
  ASSERT_EQ(r.exit_code, 0) << r.out;

  const std::string cmd = bin() + " ablate quick --no-render --out " + sweep.string() + " --task ";
  const fs::path log1 = dir.path() / "t1.log", log2 = dir.path() / "t2.log";
  r = testing::run_command(cmd + "1 >" + log1.string() + " 2>&1 & a=$!; " + cmd + "Lap-Mod@s0 >" + log2.string() +
                           " 2>&1 & b=$!; wait $a; x=$?; wait $b; y=$?; exit $((x + y))");
  ASSERT_EQ(r.exit_code, 0) << read_text(log1) << read_text(log2);
  const nlohmann::json s1 = read_json(sweep / "stage1" / "train.json");
  EXPECT_EQ(s1["runs"].size(), 1u) << "Stage I trained more than once:\n" << read_text(log1) << read_text(log2);
  EXPECT_TRUE(fs::exists(sweep / "stage1.lock"));
  EXPECT_TRUE(has(read_text(log1) + read_text(log2), "ablate task 2/3 Lap-Mod@s0"));
  EXPECT_TRUE(fs::exists(sweep / "score" / "predictions" / "Lap-Mod@s0.json"));  // each task makes its own

  r = talkbench("ablate quick --no-render --out " + sweep.string() + " --task report");
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_TRUE(has(r.out, "1 of 4 tasks are not finished")) << r.out;
  EXPECT_TRUE(has(r.out, ": 3 from_scratch@s0;")) << r.out;
  EXPECT_FALSE(fs::exists(sweep / "runs" / "from_scratch"));  // never trained by the report

  r = testing::run_command(cmd + "3");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  r = testing::run_command(cmd + "stage1");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  r = testing::run_command(cmd + "1");  // finished: nothing to do
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_TRUE(has(r.out, "ablate task 1/3 ver_only@s0: finished already")) << r.out;
  EXPECT_EQ(read_json(sweep / "stage1" / "train.json")["runs"].size(), 1u);
  r = talkbench("ablate quick --no-render --out " + sweep.string() + " --task report");
  ASSERT_EQ(r.exit_code, 0) << r.out;

  const nlohmann::json ja = read_json(one / "ablation.json"), jb = read_json(sweep / "ablation.json");
  EXPECT_EQ(numbers_of(ja), numbers_of(jb));
  EXPECT_EQ(jb["tasks"].size(), 4u);
  const std::string ma = read_text(one / "tables.md"), mb = read_text(sweep / "tables.md");
  EXPECT_EQ(ma.substr(0, ma.find("## Time")), mb.substr(0, mb.find("## Time")));
}

// The quick built-in: every stage runs; killed in the middle of a training
// run, the same command resumes and ends with the numbers of an
// uninterrupted run.
TEST(Ablate, QuickRunsEndToEndAndResumesAfterAKill) {
  testing::TempDir dir;
  // The reference run is moved aside, so the resumed run has the same command.
  const fs::path a = dir.path() / "ref", b = dir.path() / "b";
  auto r = talkbench("ablate quick --no-render --out " + b.string());
  ASSERT_EQ(r.exit_code, 0) << r.out;
  fs::rename(b, a);
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const nlohmann::json ja = read_json(a / "ablation.json");
  for (const char* v : {"ver_only", "Lap-Mod", "from_scratch"}) {
    ASSERT_TRUE(ja["variants"].contains(v)) << v;
    for (const char* m : {"d_ver", "d_lmk", "d_close_3"}) {
      EXPECT_TRUE(ja["variants"][v]["metrics"][m]["mean"].is_number()) << v << " " << m;
    }
    EXPECT_TRUE(fs::exists(a / "runs" / v / "seed0" / "checkpoint.safetensors")) << v;
    EXPECT_TRUE(fs::exists(a / "runs" / v / "seed0" / "loss_curve.png")) << v;
  }
  const std::set<std::string> verdicts = {"supported", "contradicted", "cannot tell",
                                          "not testable here (the model did not learn)"};
  ASSERT_FALSE(ja["claims"].empty());
  for (const auto& c : ja["claims"]) {
    EXPECT_EQ(verdicts.count(c["verdict"].get<std::string>()), 1u) << c.dump();
    for (const auto& t : c["tests"]) EXPECT_EQ(verdicts.count(t["verdict"].get<std::string>()), 1u) << t.dump();
  }
  // The still template is scored beside the variants, a reference row of every table.
  const nlohmann::json& still = ja["reference"]["still-template"];
  EXPECT_TRUE(still["metrics"]["d_ver"]["mean"].is_number()) << still.dump();
  EXPECT_EQ(still["metrics"]["d_ver"]["n"], ja["dataset"]["sequences"]);
  for (const char* v : {"ver_only", "Lap-Mod", "from_scratch"}) {
    EXPECT_TRUE(ja["variants"][v]["learned"]["learned"].is_boolean()) << v;
    // A validation pass every step: 6 points per curve, each assessed.
    EXPECT_EQ(ja["variants"][v]["seeds"]["0"]["validation_curve"]["points"], 6) << v;
  }
  EXPECT_TRUE(ja["stage1_curve"]["assessment"]["text"].is_string());
  // Whole sentences held out: no validation sentence is spoken in training.
  EXPECT_EQ(ja["dataset"]["split"], "sentences:train=1-3:val=4-4");
  EXPECT_TRUE(ja["dataset"]["val_sentences_in_training"].empty());
  EXPECT_EQ(ja["dataset"]["sequences"], 3);
  const std::string md = read_text(a / "tables.md");
  EXPECT_NE(md.find("not comparable"), std::string::npos);
  EXPECT_NE(md.find("stage1_halves_closure"), std::string::npos);
  EXPECT_NE(md.find("| still-template (reference) |"), std::string::npos);
  EXPECT_NE(md.find("Equivalence margin"), std::string::npos);
  EXPECT_NE(md.find("## Stage I"), std::string::npos);
  EXPECT_TRUE(fs::exists(a / "tables.tex"));
  EXPECT_TRUE(fs::exists(a / "report.html"));
  EXPECT_TRUE(fs::exists(a / "stage1" / "checkpoint.safetensors"));

  // Killed at step 3 of the first training run (Stage I), then resumed.
  r = testing::run_command("TB_TRAIN_KILL_AFTER=3 " + std::string(TB_TALKBENCH_BIN) + " ablate quick --no-render --out " +
                           b.string());
  EXPECT_NE(r.exit_code, 0);
  EXPECT_FALSE(fs::exists(b / "ablation.json"));
  EXPECT_TRUE(fs::exists(b / "stage1" / "state.safetensors"));
  r = talkbench("ablate quick --no-render --out " + b.string());
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const nlohmann::json jb = read_json(b / "ablation.json");
  EXPECT_EQ(ja["variants"]["Lap-Mod"]["metrics"], jb["variants"]["Lap-Mod"]["metrics"]);
  EXPECT_EQ(ja["variants"]["ver_only"]["metrics"], jb["variants"]["ver_only"]["metrics"]);
  EXPECT_TRUE(read_text(a / "runs" / "Lap-Mod" / "seed0" / "checkpoint.safetensors") ==
              read_text(b / "runs" / "Lap-Mod" / "seed0" / "checkpoint.safetensors"));
  // A rerun of the finished ablation trains nothing and keeps the numbers.
  r = talkbench("ablate quick --no-render --out " + b.string());
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_EQ(read_json(b / "ablation.json")["variants"]["Lap-Mod"]["metrics"], jb["variants"]["Lap-Mod"]["metrics"]);
}
#endif

}  // namespace
}  // namespace tb
