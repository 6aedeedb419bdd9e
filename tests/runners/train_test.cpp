// talkbench train, run as a user runs it (the real binary, which opens the
// model plugin): kill -9 and resume, a rerun of a finished run, changed
// options, bad inputs, inference on the trained checkpoint, and Stage I;
// data-parallel runs: the environment's ranks and rendezvous, two ranks
// through a file:// rendezvous, and the one-line errors of bad ranks.
// Tiny runs (small configuration, batch 2, 4 training items, 8 steps) on
// synthetic corpora.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "datasets/formats/npy.h"
#include "datasets/synth/synth.h"
#include "pipelines/training_run.h"
#include "tests/runners/cli_test_util.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

namespace fs = std::filesystem;
using namespace cli_test;  // talkbench(), q(), read_text(), read_json()

// The lines of a command's output that start with "talkbench:" (its errors).
std::vector<std::string> error_lines(const std::string& out) {
  std::vector<std::string> lines;
  std::istringstream in(out);
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("talkbench:", 0) == 0) lines.push_back(line);
  }
  return lines;
}

// A safetensors file split in what determines the network (the header's
// tensor entries, the byte buffer, the metadata but the provenance) and the
// provenance (the command line and its start time).
struct CheckpointParts {
  nlohmann::json tensors, metadata;
  std::string buffer, provenance;
};

CheckpointParts parts_of(const fs::path& p) {
  const std::string b = read_text(p);
  CheckpointParts c;
  if (b.size() < 8) return c;
  std::uint64_t n = 0;
  std::memcpy(&n, b.data(), 8);
  if (8 + n > b.size()) return c;
  nlohmann::json h = nlohmann::json::parse(b.substr(8, n));
  c.metadata = h["__metadata__"];
  h.erase("__metadata__");
  c.tensors = h;
  c.provenance = c.metadata.value("talkbench.provenance", "");
  c.metadata.erase("talkbench.provenance");
  c.buffer = b.substr(8 + n);
  return c;
}

double train_mean_of(const std::vector<float>& v) {
  double s = 0;
  for (const float x : v) s += x;
  return v.empty() ? NAN : s / static_cast<double>(v.size());
}

const std::string kTrainSeq = "FaceTalk_190101_10017_TA_sentence01";
// The options every Stage II run here shares (the default vocaset split does
// not fit 10 sequences).
const std::string kRun =
    " --split ratio:80-10-10 --steps 8 --batch-size 2 --max-items 4 --checkpoint-every 3";

// The corpora and the reference run are made when a test first needs them:
// ctest runs every test in a process of its own, and most need neither.
class TrainCommand : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { dir_ = new testing::TempDir(); }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  void SetUp() override {
#ifndef TB_WITH_MODEL
    GTEST_SKIP() << "built without the model (TB_BUILD_MODEL=OFF)";
#endif
  }
  static fs::path synthetic(const std::string& layout, int subjects, int sentences) {
    const fs::path p = dir_->path() / layout;
    if (!fs::exists(p)) {
      SynthOptions o;
      o.layout = layout;
      o.subjects = subjects;
      o.sentences = sentences;
      o.seed = 11;
      o.progress = false;
      write_synthetic_corpus(o, p);
    }
    return p;
  }
  // 2 subjects x 5 sentences (10 sequences, VOCAset's layout and head).
  static fs::path voca() { return synthetic("vocaset", 2, 5); }
  // 1 speaker x 5 emotions x 2 sentences.
  static fs::path esd() { return synthetic("esd", 1, 2); }
  static std::string train_args(const fs::path& out) {
    return "train --dataset vocaset:" + q(voca()) + kRun + " --out " + q(out);
  }
  // The uninterrupted run of train_args: its folder, or "" (and a failure
  // with the command's output) when it did not train.
  static fs::path reference() {
    const fs::path p = dir_->path() / "reference";
    if (!fs::exists(p / "checkpoint.safetensors")) {
      const auto r = talkbench(train_args(p));
      if (r.exit_code != 0) {
        ADD_FAILURE() << "the reference run failed: " << r.out;
        return {};
      }
    }
    return p;
  }
  // A copy of the reference run folder (so a test may change it).
  static fs::path copy_of_reference(const testing::TempDir& tmp) {
    const fs::path from = reference();
    if (from.empty()) return {};
    const fs::path to = tmp / "run";
    fs::copy(from, to, fs::copy_options::recursive);
    return to;
  }
  static inline testing::TempDir* dir_ = nullptr;
};

TEST_F(TrainCommand, KilledByASignalAndRerunItEndsWithTheTensorsOfAnUninterruptedRun) {
  const fs::path reference = TrainCommand::reference();
  ASSERT_FALSE(reference.empty());
  testing::TempDir tmp;
  const fs::path out = tmp / "killed";
  // The hook raises SIGKILL after step 5; the last resume point is step 3.
  // The shell reports a child killed by signal 9 as 128 + 9.
  const auto killed = testing::run_command("{ TB_TRAIN_KILL_AFTER=5 " + std::string(TB_TALKBENCH_BIN) + " " +
                                           train_args(out) + "; echo \"exit status $?\"; }");
  EXPECT_NE(killed.out.find("exit status 137"), std::string::npos) << killed.out;
  EXPECT_TRUE(fs::exists(out / "state.safetensors"));
  EXPECT_FALSE(fs::exists(out / "checkpoint.safetensors"));
  EXPECT_FALSE(fs::exists(out / "train.json"));  // written when the command ends, which it did not
  EXPECT_FALSE(fs::exists(out / "loss_curve.png"));

  const auto resumed = talkbench(train_args(out));
  ASSERT_EQ(resumed.exit_code, 0) << resumed.out;
  EXPECT_NE(resumed.out.find("trained to step 8/8 (completed)"), std::string::npos) << resumed.out;

  // The network, bit for bit; only the provenance (this command's --out and
  // start time) differs.
  const CheckpointParts a = parts_of(reference / "checkpoint.safetensors");
  const CheckpointParts b = parts_of(out / "checkpoint.safetensors");
  ASSERT_FALSE(a.buffer.empty());
  EXPECT_EQ(a.tensors, b.tensors);
  EXPECT_TRUE(a.buffer == b.buffer) << "the trained tensors differ";
  EXPECT_EQ(a.metadata, b.metadata);
  EXPECT_NE(b.provenance.find("killed"), std::string::npos);

  // One start each: the killed command wrote no train.json.
  const auto ref = read_json(reference / "train.json");
  ASSERT_EQ(ref["runs"].size(), 1u) << ref["runs"].dump();
  EXPECT_EQ(ref["runs"][0]["resumed_from"], -1);
  const auto report = read_json(out / "train.json");
  ASSERT_EQ(report["runs"].size(), 1u) << report["runs"].dump();
  EXPECT_EQ(report["runs"][0]["resumed_from"], 3);
  EXPECT_EQ(report["runs"][0]["stopped_at"], 8);
  EXPECT_EQ(report["status"], "completed");
  // The history restored from the resume point and continued: every loss as
  // the uninterrupted run's.
  EXPECT_EQ(report["history"]["train"], ref["history"]["train"]);
  EXPECT_EQ(report["history"]["val"], ref["history"]["val"]);
  EXPECT_EQ(report["history"]["train"].size(), 8u);
}

TEST_F(TrainCommand, ARerunOfAFinishedRunTrainsNothingAndLeavesTheCheckpointAsItWas) {
  testing::TempDir tmp;
  const fs::path out = copy_of_reference(tmp);
  ASSERT_FALSE(out.empty());
  const std::string checkpoint = read_text(out / "checkpoint.safetensors");
  const std::string state = read_text(out / "state.safetensors");
  const std::string report = read_text(out / "train.json");
  const auto r = talkbench(train_args(out));
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_NE(r.out.find("trained to step 8/8 (completed)"), std::string::npos) << r.out;
  EXPECT_TRUE(read_text(out / "checkpoint.safetensors") == checkpoint) << "the checkpoint was rewritten";
  EXPECT_TRUE(read_text(out / "state.safetensors") == state) << "the resume point was rewritten";
  EXPECT_FALSE(fs::exists(out / "checkpoint.safetensors.finished"));
  // train.json reports this very end already: kept, with its one start.
  EXPECT_TRUE(read_text(out / "train.json") == report);
  EXPECT_EQ(read_json(out / "train.json")["runs"].size(), 1u);
  // Without its train.json and loss curve (killed after the checkpoint), the
  // rerun writes them again and lists its start.
  fs::remove(out / "train.json");
  fs::remove(out / "loss_curve.png");
  const auto again = talkbench(train_args(out));
  ASSERT_EQ(again.exit_code, 0) << again.out;
  EXPECT_TRUE(read_text(out / "checkpoint.safetensors") == checkpoint);
  EXPECT_TRUE(fs::exists(out / "loss_curve.png"));
  const auto j = read_json(out / "train.json");
  EXPECT_EQ(j["history"], read_json(reference() / "train.json")["history"]);
  ASSERT_EQ(j["runs"].size(), 1u) << j["runs"].dump();
  EXPECT_EQ(j["runs"][0]["resumed_from"], 8);
}

// On a full disk (no file may grow past 1 KiB: ulimit -f with SIGXFSZ
// ignored, so a write fails with EFBIG as with ENOSPC), a rerun of the
// finished run trains nothing and writes nothing: exit 0, every file as it
// was (it once failed rewriting the checkpoint it did not need to write).
TEST_F(TrainCommand, ARerunOfAFinishedRunOnAFullDiskWritesNothing) {
  testing::TempDir tmp;
  const fs::path out = copy_of_reference(tmp);
  ASSERT_FALSE(out.empty());
  std::map<std::string, std::pair<std::string, fs::file_time_type>> before;
  for (const auto& e : fs::directory_iterator(out)) {
    before[e.path().filename().string()] = {read_text(e.path()), fs::last_write_time(e.path())};
  }
  ASSERT_GT(before.at("checkpoint.safetensors").first.size(), 100000u);
  const auto r = testing::run_command("trap '' XFSZ; ulimit -f 1; " + std::string(TB_TALKBENCH_BIN) + " " +
                                      train_args(out));
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_NE(r.out.find("trained to step 8/8 (completed)"), std::string::npos) << r.out;
  std::map<std::string, std::pair<std::string, fs::file_time_type>> after;
  for (const auto& e : fs::directory_iterator(out)) {
    after[e.path().filename().string()] = {read_text(e.path()), fs::last_write_time(e.path())};
  }
  ASSERT_EQ(after.size(), before.size());
  for (const auto& [name, file] : before) {
    ASSERT_TRUE(after.count(name)) << name;
    EXPECT_TRUE(after.at(name).first == file.first) << name << " was rewritten";
    EXPECT_TRUE(after.at(name).second == file.second) << name << " was written";
  }
}

// libtorch's sums depend on the thread count: a run killed with one and
// continued with another would match no uninterrupted run, so it is refused
// naming both; a finished run reran with another trains nothing and is fine.
TEST_F(TrainCommand, AResumeWithAnotherThreadCountIsRefusedNamingBoth) {
  testing::TempDir tmp;
  const fs::path out = tmp / "killed";
  const auto killed = testing::run_command("TB_TRAIN_KILL_AFTER=5 " + std::string(TB_TALKBENCH_BIN) + " " +
                                           train_args(out) + " --threads 1");
  EXPECT_NE(killed.exit_code, 0) << killed.out;
  const std::string state = read_text(out / "state.safetensors");
  ASSERT_FALSE(state.empty()) << killed.out;
  const auto r = talkbench(train_args(out) + " --threads 2");
  EXPECT_EQ(r.exit_code, 1) << r.out;
  const auto errors = error_lines(r.out);
  ASSERT_EQ(errors.size(), 1u) << r.out;
  EXPECT_NE(errors[0].find("the run was trained to step 3 with --threads 1; continued with --threads 2 it would "
                           "match no uninterrupted run"),
            std::string::npos)
      << errors[0];
  EXPECT_NE(errors[0].find("give --threads 1"), std::string::npos) << errors[0];
  EXPECT_TRUE(read_text(out / "state.safetensors") == state);
  EXPECT_FALSE(fs::exists(out / "checkpoint.safetensors"));
  EXPECT_FALSE(fs::exists(out / "train.json"));

  // With its own count it continues; finished, another count trains nothing and is fine.
  const auto resumed = talkbench(train_args(out) + " --threads 1");
  ASSERT_EQ(resumed.exit_code, 0) << resumed.out;
  const std::string checkpoint = read_text(out / "checkpoint.safetensors");
  const auto rerun = talkbench(train_args(out) + " --threads 2");
  ASSERT_EQ(rerun.exit_code, 0) << rerun.out;
  EXPECT_TRUE(read_text(out / "checkpoint.safetensors") == checkpoint);
}

TEST_F(TrainCommand, ChangedOptionsWithTheSameOutAreRefusedNamingTheOption) {
  testing::TempDir tmp;
  const fs::path out = copy_of_reference(tmp);
  ASSERT_FALSE(out.empty());
  const std::string checkpoint = read_text(out / "checkpoint.safetensors");
  const std::string report = read_text(out / "train.json");
  const auto r = talkbench(train_args(out) + " --lambda 10");
  EXPECT_EQ(r.exit_code, 1) << r.out;
  const auto errors = error_lines(r.out);
  ASSERT_EQ(errors.size(), 1u) << r.out;
  EXPECT_NE(errors[0].find("options.loss.lambda differs"), std::string::npos) << errors[0];
  EXPECT_NE(errors[0].find("give another --out"), std::string::npos) << errors[0];
  EXPECT_TRUE(read_text(out / "checkpoint.safetensors") == checkpoint);
  EXPECT_TRUE(read_text(out / "train.json") == report);
  EXPECT_FALSE(fs::exists(out / "checkpoint.safetensors.finished"));
}

TEST_F(TrainCommand, StageTwoOnACorpusWithoutVerticesIsOneLineNamingStageOne) {
  testing::TempDir tmp;
  const auto r = talkbench("train --dataset esd:" + q(esd()) + kRun + " --out " + q(tmp / "s2"));
  EXPECT_EQ(r.exit_code, 1) << r.out;
  const auto errors = error_lines(r.out);
  ASSERT_EQ(errors.size(), 1u) << r.out;
  EXPECT_NE(errors[0].find("Stage II trains on vertices; the esd layout has none"), std::string::npos) << errors[0];
  EXPECT_NE(errors[0].find("--stage 1"), std::string::npos) << errors[0];
  EXPECT_FALSE(fs::exists(tmp / "s2"));
}

TEST_F(TrainCommand, StageOneWithAnInitialCheckpointIsOneLine) {
  testing::TempDir tmp;
  const auto r = talkbench("train --stage 1 --dataset esd:" + q(esd()) + kRun + " --init " +
                           q(tmp / "stage1.safetensors") + " --out " + q(tmp / "s1"));
  EXPECT_EQ(r.exit_code, 1) << r.out;
  const auto errors = error_lines(r.out);
  ASSERT_EQ(errors.size(), 1u) << r.out;
  EXPECT_EQ(errors[0], "talkbench: train: --init is for Stage II (it names the Stage I checkpoint)");
}

TEST_F(TrainCommand, ADatasetFolderThatDoesNotExistIsOneLine) {
  testing::TempDir tmp;
  const fs::path missing = tmp / "nowhere";
  const auto r = talkbench("train --dataset vocaset:" + q(missing) + kRun + " --out " + q(tmp / "run"));
  EXPECT_EQ(r.exit_code, 1) << r.out;
  const auto errors = error_lines(r.out);
  ASSERT_EQ(errors.size(), 1u) << r.out;
  EXPECT_NE(errors[0].find(missing.string() + ": not a folder"), std::string::npos) << errors[0];
}

// --options: the checks of the flags on the same values, naming the file and
// the key; nesting deep enough to overflow the parser's stack is one line.
TEST(TrainOptionsFile, ValuesAreCheckedLikeTheFlagsAndDeepNestingIsOneLine) {
  testing::TempDir tmp;
  const fs::path o = tmp / "o.json";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {R"({"seed": -1})", "seed: expects an integer in [0, 18446744073709551615], got -1"},
      {R"({"steps": 1e30})", "steps: expects an integer in [1, 100000000], got 1e+30"},
      {R"({"loss": {"lamda": 1}})", "loss: unknown key 'lamda' (did you mean 'lambda'?)"},
      {std::string(70000, '['), "byte 128: arrays and objects nest deeper than 128 levels"},
  };
  for (const auto& [text, expected] : cases) {
    std::ofstream(o) << text;
    const auto r = talkbench("train --options " + q(o) + " --dataset vocaset:" + q(tmp / "corpus") + " --out " +
                             q(tmp / "run"));
    EXPECT_EQ(r.exit_code, 1) << r.out;
    const auto errors = error_lines(r.out);
    ASSERT_EQ(errors.size(), 1u) << r.out;
    EXPECT_EQ(errors[0], "talkbench: " + o.string() + ": " + expected);
    EXPECT_FALSE(fs::exists(tmp / "run"));
  }
}

TEST_F(TrainCommand, ZeroStepsIsAUsageError) {
  testing::TempDir tmp;
  const auto r = talkbench("train --dataset vocaset:" + q(tmp / "corpus") + " --steps 0 --out " + q(tmp / "run"));
  EXPECT_EQ(r.exit_code, 2) << r.out;
  const auto errors = error_lines(r.out);
  ASSERT_EQ(errors.size(), 1u) << r.out;
  EXPECT_EQ(errors[0], "talkbench: train: --steps 0 is outside [1, 100000000]");
}

TEST_F(TrainCommand, ACorpusWithoutAlignmentsSaysNoItemIsUsableAndWhy) {
  testing::TempDir tmp;
  // The corpus without its alignments/ folder (links to the rest).
  const fs::path bare = tmp / "bare";
  fs::create_directories(bare);
  for (const auto& e : fs::directory_iterator(voca())) {
    if (e.path().filename() != "alignments") fs::create_symlink(e.path(), bare / e.path().filename());
  }
  const auto r = talkbench("train --dataset vocaset:" + q(bare) + kRun + " --out " + q(tmp / "run"));
  EXPECT_EQ(r.exit_code, 1) << r.out;
  const auto errors = error_lines(r.out);
  ASSERT_EQ(errors.size(), 1u) << r.out;
  EXPECT_NE(errors[0].find("no usable training item in the ratio:80-10-10 split (5 left out; first: " + kTrainSeq +
                           ": no alignment (alignments/<id>.TextGrid; 'talkbench align' makes them))"),
            std::string::npos)
      << errors[0];
}

TEST_F(TrainCommand, InferenceOnTheTrainedCheckpointGivesVerticesInMetres) {
  // Training scaled VOCAset by 100; the checkpoint records it and inference divides.
  const fs::path reference = TrainCommand::reference();
  ASSERT_FALSE(reference.empty());
  const auto report = read_json(reference / "train.json");
  EXPECT_EQ(report["target_scale"], 100.0);
  EXPECT_EQ(report["units"], "m");
  const CheckpointParts ck = parts_of(reference / "checkpoint.safetensors");
  EXPECT_EQ(nlohmann::json::parse(ck.metadata.value("talkbench.training", "{}"))["target_scale"], 100.0);

  testing::TempDir out;
  const auto r = talkbench("infer --checkpoint " + q(reference / "checkpoint.safetensors") + " --audio " +
                           q(voca() / "wav" / (kTrainSeq + ".wav")) + " --alignment " +
                           q(voca() / "alignments" / (kTrainSeq + ".TextGrid")) + " --template " +
                           q((voca() / "templates.pkl").string() + ":" + kTrainSeq.substr(0, kTrainSeq.rfind("_sentence"))) +
                           " --out " + q(out.path()));
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const NdArray pred = read_npy(out / (kTrainSeq + "_condition_" + kTrainSeq + ".npy"));
  ASSERT_EQ(pred.shape.size(), 2u);
  EXPECT_EQ(pred.shape[1], 3 * 5023);
  const std::vector<float> p = pred.to_vector<float>();
  const std::vector<float> g = read_npy(voca() / "vertices_npy" / (kTrainSeq + ".npy")).to_vector<float>();
  float p_max = 0, g_max = 0;
  for (const float x : p) p_max = std::max(p_max, std::abs(x));
  for (const float x : g) g_max = std::max(g_max, std::abs(x));
  EXPECT_LT(p_max, 1.0f);  // undivided, the head would lie about 10 units out
  EXPECT_LT(g_max, 1.0f);
  EXPECT_NEAR(train_mean_of(p), train_mean_of(g), 0.05);
  EXPECT_GT(p_max, 0.1f * g_max);  // a head, not zeros
}

TEST_F(TrainCommand, StageOneOnATinyEsdCorpusCompletesAndWritesItsReports) {
  testing::TempDir tmp;
  const fs::path out = tmp / "s1";
  const auto r = talkbench("train --stage 1 --dataset esd:" + q(esd()) +
                           " --split ratio:60-20-20 --steps 4 --batch-size 2 --max-items 4 --out " + q(out));
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_NE(r.out.find("trained to step 4/4 (completed)"), std::string::npos) << r.out;
  EXPECT_TRUE(fs::exists(out / "checkpoint.safetensors"));
  EXPECT_EQ(read_text(out / "loss_curve.png").substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  const auto report = read_json(out / "train.json");
  EXPECT_EQ(report["status"], "completed");
  EXPECT_EQ(report["step"], 4);
  EXPECT_EQ(report["train_items"], 4);
  EXPECT_EQ(report["target_scale"], 1.0);
  ASSERT_EQ(report["history"]["train"].size(), 4u);
  for (std::size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(report["history"]["train"][i][0], i + 1);
    EXPECT_TRUE(std::isfinite(report["history"]["train"][i][1].get<double>()));
  }
}

// Data-parallel training: the environment as resolve_distribution reads it.
struct Env {
  std::map<std::string, std::string> vars;
  EnvLookup lookup() const {
    return [this](const char* name) -> const char* {
      const auto it = vars.find(name);
      return it == vars.end() ? nullptr : it->second.c_str();
    };
  }
};

TrainDistribution resolve(const Env& env, const std::string& rendezvous = "") {
  return resolve_distribution(rendezvous, 300, "/runs/s2", env.lookup());
}

std::string config_error(const Env& env, const std::string& rendezvous = "") {
  try {
    resolve(env, rendezvous);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "(accepted)";
}

TEST(TrainDistribution, NoVariablesIsOneProcess) {
  const TrainDistribution d = resolve({});
  EXPECT_FALSE(d.enabled());
  EXPECT_EQ(d.rank, 0);
  EXPECT_EQ(d.world_size, 1);
  EXPECT_EQ(d.rendezvous, "");
  // World size 1 is one process whatever else is set.
  EXPECT_FALSE(resolve({{{"RANK", "0"}, {"WORLD_SIZE", "1"}, {"MASTER_ADDR", "x"}}}).enabled());
  // A Slurm batch script (no srun step) is one process.
  EXPECT_FALSE(resolve({{{"SLURM_PROCID", "0"}, {"SLURM_NTASKS", "4"}, {"SLURM_JOB_ID", "7"}}}).enabled());
}

TEST(TrainDistribution, TorchrunVariablesGiveATcpRendezvous) {
  const TrainDistribution d =
      resolve({{{"RANK", "1"}, {"WORLD_SIZE", "2"}, {"MASTER_ADDR", "node0"}, {"MASTER_PORT", "29500"}}});
  EXPECT_EQ(d.rank, 1);
  EXPECT_EQ(d.world_size, 2);
  EXPECT_EQ(d.rendezvous, "tcp://node0:29500");
  EXPECT_EQ(d.agent_store_prefix, "");
  EXPECT_EQ(d.to_json()["rendezvous"], "tcp://node0:29500");
  // Under torchrun's agent store every rank is a client, keys under the attempt's prefix.
  const TrainDistribution a = resolve({{{"RANK", "0"}, {"WORLD_SIZE", "2"}, {"MASTER_ADDR", "::1"},
                                        {"MASTER_PORT", "29500"}, {"TORCHELASTIC_USE_AGENT_STORE", "True"},
                                        {"TORCHELASTIC_RESTART_COUNT", "3"}}});
  EXPECT_EQ(a.rendezvous, "tcp://[::1]:29500");
  EXPECT_EQ(a.agent_store_prefix, "/worker/attempt_3");
}

TEST(TrainDistribution, TheOptionComesFirstThenTheMasterThenSlurmsFileStore) {
  const Env torchrun{{{"RANK", "0"}, {"WORLD_SIZE", "2"}, {"MASTER_ADDR", "node0"}, {"MASTER_PORT", "29500"}}};
  EXPECT_EQ(resolve(torchrun, "file:///shared/rdv").rendezvous, "file:///shared/rdv");
  const Env srun{{{"SLURM_PROCID", "3"}, {"SLURM_NTASKS", "4"}, {"SLURM_STEP_ID", "2"}, {"SLURM_JOB_ID", "7"}}};
  const TrainDistribution s = resolve(srun);
  EXPECT_EQ(s.rank, 3);
  EXPECT_EQ(s.world_size, 4);
  EXPECT_EQ(s.rendezvous, "file:///runs/s2/.rendezvous-7.2");
  EXPECT_EQ(s.source, "SLURM_PROCID, SLURM_NTASKS");
  Env with_master = srun;
  with_master.vars["MASTER_ADDR"] = "node3";
  with_master.vars["MASTER_PORT"] = "1234";
  EXPECT_EQ(resolve(with_master).rendezvous, "tcp://node3:1234");
  // RANK / WORLD_SIZE win over Slurm's.
  Env both = with_master;
  both.vars["RANK"] = "1";
  both.vars["WORLD_SIZE"] = "2";
  EXPECT_EQ(resolve(both).rank, 1);
  EXPECT_EQ(resolve(both).world_size, 2);
}

TEST(TrainDistribution, BadValuesAreOneLineNamingTheVariable) {
  const std::string m = "MASTER_ADDR";
  EXPECT_NE(config_error({{{"RANK", "2"}, {"WORLD_SIZE", "2"}, {m, "a"}, {"MASTER_PORT", "1"}}})
                .find("rank 2 is outside [0, 2) (the world size; from RANK, WORLD_SIZE)"),
            std::string::npos);
  EXPECT_NE(config_error({{{"RANK", "one"}, {"WORLD_SIZE", "2"}}}).find("RANK='one' is not a whole number"),
            std::string::npos);
  EXPECT_NE(config_error({{{"RANK", "-1"}, {"WORLD_SIZE", "2"}}}).find("RANK='-1' is not a whole number"),
            std::string::npos);
  EXPECT_NE(config_error({{{"RANK", "0"}, {"WORLD_SIZE", "0"}}}).find("is 0, not at least 1"), std::string::npos);
  EXPECT_NE(config_error({{{"RANK", "0"}}}).find("needs both RANK and WORLD_SIZE; only RANK=0 is set"),
            std::string::npos);
  EXPECT_NE(config_error({{{"RANK", "0"}, {"WORLD_SIZE", "2"}, {m, "a"}}}).find("only MASTER_ADDR=a is set"),
            std::string::npos);
  EXPECT_NE(config_error({{{"RANK", "0"}, {"WORLD_SIZE", "2"}, {m, "a"}, {"MASTER_PORT", "70000"}}})
                .find("MASTER_PORT=70000 is outside [1, 65535]"),
            std::string::npos);
  EXPECT_NE(config_error({{{"RANK", "0"}, {"WORLD_SIZE", "2"}}}).find("2 ranks (RANK, WORLD_SIZE) but no rendezvous"),
            std::string::npos);
  EXPECT_NE(config_error({{{"RANK", "0"}, {"WORLD_SIZE", "2"}}}, "nfs://x").find("not file://PATH or tcp://HOST:PORT"),
            std::string::npos);
  EXPECT_NE(config_error({}, "file:///tmp/rdv").find("--rendezvous file:///tmp/rdv: no world size"), std::string::npos);
  EXPECT_THROW(resolve_distribution("", 0, "/runs", Env{}.lookup()), ConfigError);
}

TEST(TrainDistribution, ARankOutsideTheWorldIsOneLineOfTheCommand) {
  testing::TempDir tmp;
  const auto r = testing::run_command("RANK=2 WORLD_SIZE=2 " + std::string(TB_TALKBENCH_BIN) +
                                      " train --dataset vocaset:" + q(tmp / "corpus") + " --out " + q(tmp / "run"));
  EXPECT_EQ(r.exit_code, 1) << r.out;
  const auto errors = error_lines(r.out);
  ASSERT_EQ(errors.size(), 1u) << r.out;
  EXPECT_NE(errors[0].find("rank 2 is outside [0, 2)"), std::string::npos) << errors[0];
  EXPECT_FALSE(fs::exists(tmp / "run"));
}

TEST_F(TrainCommand, ARankWhosePeerNeverComesFailsWithOneLineNamingTheRendezvous) {
  testing::TempDir tmp;
  const std::string rdv = "file://" + (tmp / "rdv").string();
  const auto r = testing::run_command("RANK=1 WORLD_SIZE=2 " + std::string(TB_TALKBENCH_BIN) + " " +
                                      train_args(tmp / "run") + " --rendezvous " + rdv + " --rendezvous-timeout 1");
  EXPECT_EQ(r.exit_code, 1) << r.out;
  const auto errors = error_lines(r.out);
  ASSERT_EQ(errors.size(), 1u) << r.out;
  EXPECT_NE(errors[0].find("rank 1 of 2: no rendezvous with the other ranks at " + rdv + " within 1 s"),
            std::string::npos)
      << errors[0];
  EXPECT_FALSE(fs::exists(tmp / "run"));  // rank 1 writes nothing there
}

TEST_F(TrainCommand, TwoRanksThroughAFileRendezvousWriteOneRunFolder) {
  testing::TempDir tmp;
  const fs::path out = tmp / "run";
  const std::string rdv = "file://" + (tmp / "rdv").string();
  const std::string cmd = std::string(TB_TALKBENCH_BIN) + " " + train_args(out) + " --rendezvous " + rdv +
                          " --rendezvous-timeout 60";
  const auto r = testing::run_command("{ RANK=1 WORLD_SIZE=2 " + cmd + " > " + q(tmp / "rank1.log") +
                                      " 2>&1 & RANK=0 WORLD_SIZE=2 " + cmd + "; echo \"rank 0 exit $?\"; wait $!; " +
                                      "echo \"rank 1 exit $?\"; }");
  const std::string rank1 = read_text(tmp / "rank1.log");
  EXPECT_NE(r.out.find("rank 0 exit 0"), std::string::npos) << r.out << rank1;
  EXPECT_NE(r.out.find("rank 1 exit 0"), std::string::npos) << r.out << rank1;
  EXPECT_NE(r.out.find("trained to step 8/8 (completed)"), std::string::npos) << r.out;
  EXPECT_NE(rank1.find("rank 1 of 2: trained to step 8/8 (completed); rank 0 writes"), std::string::npos) << rank1;
  EXPECT_TRUE(fs::exists(out / "checkpoint.safetensors"));
  EXPECT_TRUE(fs::exists(out / "loss_curve.png"));
  EXPECT_FALSE(fs::exists(tmp / "rdv"));
  const auto report = read_json(out / "train.json");
  EXPECT_EQ(report["distributed"]["world_size"], 2);
  EXPECT_EQ(report["distributed"]["rendezvous"], rdv);
  EXPECT_EQ(report["runs"].size(), 1u);
  EXPECT_EQ(report["history"]["train"].size(), 8u);
}

}  // namespace
}  // namespace tb
