// talkbench compare through the binary: the gate's exit codes and outputs,
// every documented option, and the worst inputs (missing, truncated, edited,
// a FIFO, a ground truth changed between the runs).
#include <sys/stat.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "datasets/dataset.h"
#include "datasets/formats/npy.h"
#include "datasets/synth/synth.h"
#include "tests/runners/cli_test_util.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

namespace fs = std::filesystem;
using namespace cli_test;

class CompareCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir();
    SynthOptions o;
    o.layout = "vocaset";
    o.subjects = 2;
    o.sentences = 3;
    o.seed = 4;
    o.progress = false;
    write_synthetic_corpus(o, corpus());
    write_preds("base", 1.0);
    write_preds("worse", 1.5);
    ASSERT_EQ(score("base", "base", "model"), 0);
    ASSERT_EQ(score("base", "same", "model"), 0);
    ASSERT_EQ(score("worse", "worse", "model"), 0);
    ASSERT_EQ(score("base", "dveronly", "model", "--metrics d_ver"), 0);
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static fs::path root() { return dir_->path(); }
  static fs::path corpus() { return root() / "voca"; }
  static fs::path run(const std::string& name) { return root() / "runs" / name; }

  // FaceFormer-layout predictions: the ground truth shifted in x by
  // factor * 1 mm * (1 + sequence index / 10).
  static void write_preds(const std::string& name, double factor, const fs::path& dataset = {}) {
    DatasetOptions d;
    d.load_audio = false;
    auto ds = open_dataset("vocaset", dataset.empty() ? corpus() : dataset, d);
    const fs::path out = root() / "preds" / name;
    fs::create_directories(out);
    int i = 0;
    for (const auto& info : ds->list()) {
      VertexSequence p = ds->load(info).vertices.copy();
      float* x = p.mutable_data();
      const auto dx = static_cast<float>(factor * 1e-3 * (1.0 + 0.1 * i++));
      for (std::size_t k = 0; k < p.size(); k += 3) x[k] += dx;
      write_npy(out / fmt::format("{}_condition_{}.npy", info.id, info.subject), p.data(),
                {p.frames(), p.vertices() * 3});
    }
  }
  static int score(const std::string& preds, const std::string& out, const std::string& label,
                   const std::string& extra = "", const fs::path& dataset = {}) {
    const auto r = talkbench(fmt::format("score --dataset vocaset:{} --pred faceformer:{}={} --bootstrap 300 --out {} {}",
                                         q(dataset.empty() ? corpus() : dataset), q(root() / "preds" / preds), label,
                                         q(run(out)), extra));
    EXPECT_EQ(r.exit_code, 0) << r.out;
    return r.exit_code;
  }
  static testing::CommandResult compare(const std::string& args) {
    return talkbench("compare " + args + " 2>&1");
  }
  static std::string runs(const std::string& a, const std::string& b) { return q(run(a)) + " " + q(run(b)); }
  static std::string last_line(const std::string& out) {
    std::string s = out;
    while (!s.empty() && s.back() == '\n') s.pop_back();
    return s.substr(s.rfind('\n') == std::string::npos ? 0 : s.rfind('\n') + 1);
  }
  static testing::TempDir* dir_;
};
testing::TempDir* CompareCli::dir_ = nullptr;

TEST_F(CompareCli, AnUnchangedRunPassesAndAWorseOneFailsWithExitThree) {
  const fs::path gate = root() / "gate_same";
  auto r = compare(runs("base", "same") + " --fail-if 'd_ver>+2%' --out " + q(gate));
  EXPECT_EQ(r.exit_code, 0) << r.out;
  EXPECT_EQ(r.out.rfind("PASS: 1 rule check passed", 0), 0u) << r.out;
  EXPECT_EQ(read_text(gate / "compare.md").rfind("**talkbench compare: PASS", 0), 0u);
  EXPECT_EQ(read_json(gate / "compare.json")["methods"][0]["metrics"][0]["change"], 0.0);

  const fs::path bad = root() / "gate_worse";
  r = compare(runs("base", "worse") + " --fail-if 'd_ver>+2%' --fail-if 'd_ver>+80%' --out " + q(bad));
  EXPECT_EQ(r.exit_code, 3) << r.out;
  EXPECT_EQ(r.out.rfind("FAIL: 1 of 2 rule checks failed (d_ver>+2% on model)", 0), 0u) << r.out;
  const auto j = read_json(bad / "compare.json");
  EXPECT_EQ(j["verdict"], "fail");
  EXPECT_EQ(j["rules"][0]["verdict"], "fail");
  EXPECT_EQ(j["rules"][1]["verdict"], "pass");  // +50% is within +80%
  // The change is +50% of BASE's d_ver: each sequence's shift grew by half.
  const auto& d = j["methods"][0]["metrics"][0];
  ASSERT_EQ(d["metric"], "d_ver");
  EXPECT_NEAR(d["change_relative"].get<double>(), 0.5, 0.01);
  const std::string md = read_text(bad / "compare.md");
  EXPECT_NE(md.find("▲ worse"), std::string::npos) << md;
  EXPECT_NE(md.find("Got worse most (d_ver)"), std::string::npos) << md;
  const std::string junit = read_text(bad / "compare.junit.xml");
  EXPECT_NE(junit.find("tests=\"3\" failures=\"1\""), std::string::npos) << junit;
  EXPECT_NE(junit.find("name=\"d_ver&gt;+2%\""), std::string::npos) << junit;
  // The change maps are written (rendering them needs --render and X).
  EXPECT_TRUE(fs::exists(bad / "change" / "model" / "maps" / "meta.json"));
  EXPECT_TRUE(fs::exists(bad / "change" / "model" / "maps" / "NEW-model.npy"));
  EXPECT_TRUE(fs::exists(bad / "change" / "model" / "maps" / "template.ply"));
  EXPECT_EQ(j["methods"][0]["change_maps_dir"], "change/model");
  EXPECT_NE(md.find("Per-vertex change maps in `change/model`"), std::string::npos) << md;
}

TEST_F(CompareCli, EveryOptionsForm) {
  // --rules FILE and the default --out (NEW/compare).
  testing::write_bytes(root() / "gate.rules", "# gate\nd_ver>+2%\nd_ver<-90%\n");
  auto r = compare(runs("base", "worse") + " --rules " + q(root() / "gate.rules"));
  EXPECT_EQ(r.exit_code, 3) << r.out;
  EXPECT_TRUE(fs::exists(run("worse") / "compare" / "compare.md"));
  // --on mean, --worst 0, --methods, --allow.
  r = compare(runs("base", "worse") + " --fail-if 'd_ver>+60%' --on mean --worst 0 --out " + q(root() / "g1"));
  EXPECT_EQ(r.exit_code, 0) << r.out;
  EXPECT_TRUE(read_json(root() / "g1" / "compare.json")["methods"][0]["worst"].empty());
  EXPECT_EQ(read_json(root() / "g1" / "compare.json")["on"], "mean");
  ASSERT_EQ(score("worse", "relabelled", "other"), 0);
  r = compare(runs("base", "relabelled") + " --out " + q(root() / "g2"));
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_NE(r.out.find("no method label is in both runs"), std::string::npos) << r.out;
  r = compare(runs("base", "relabelled") + " --methods model=other --fail-if 'd_ver>+2%' --out " + q(root() / "g2"));
  EXPECT_EQ(r.exit_code, 3) << r.out;
  ASSERT_EQ(score("base", "scaled", "model", "--scale 50"), 0);
  r = compare(runs("base", "scaled") + " --out " + q(root() / "g3"));
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_NE(r.out.find("not comparable: scale: BASE 100, NEW 50; give --allow scale"), std::string::npos) << r.out;
  r = compare(runs("base", "scaled") + " --allow scale --out " + q(root() / "g3"));
  EXPECT_EQ(r.exit_code, 0) << r.out;
  EXPECT_NE(read_text(root() / "g3" / "compare.md").find("Allowed difference: scale"), std::string::npos);
  // --render without an X display: one line before any work.
  const auto nodisplay = testing::run_command("env -u DISPLAY " + std::string(TB_TALKBENCH_BIN) + " compare " +
                                              runs("base", "same") + " --render --out " + q(root() / "g4"));
  EXPECT_EQ(nodisplay.exit_code, 1) << nodisplay.out;
  EXPECT_FALSE(fs::exists(root() / "g4" / "compare.md"));
}

TEST_F(CompareCli, MistakesAreOneLine) {
  struct Case {
    std::string args;
    int code;
    std::string says;
  };
  const std::vector<Case> cases = {
      {runs("base", "same") + " --fail-if 'd_ver>>2'", 1, "rule 'd_ver>>2'"},
      {runs("base", "dveronly") + " --fail-if 'd_lmk>+2%'", 1, "NEW has no metric d_lmk (it has d_ver"},
      {runs("base", "same") + " --fail-if 'fdd>+2%'", 1, "gate its absolute value (fdd_abs)"},
      {runs("base", "same") + " --allow splitt", 1, "--allow splitt: not a field compare checks"},
      {runs("base", "same") + " --methods model", 2, "--methods model: expected BASE_LABEL=NEW_LABEL"},
      {runs("base", "same") + " --worst 101", 2, "--worst 101 is outside [0, 100]"},
      {runs("base", "same") + " --on median", 2, "--on median: expected ci or mean"},
      {runs("base", "same") + " --bogus", 2, "unknown option --bogus"},
      {q(run("base")), 2, "missing NEW"},
      {q(root() / "nowhere") + " " + q(run("same")), 1, "BASE " + (root() / "nowhere").string() + ": not a folder"},
      {q(corpus()) + " " + q(run("same")), 1, "no summary.json"},
  };
  for (const auto& c : cases) {
    const auto r = compare(c.args);
    EXPECT_EQ(r.exit_code, c.code) << c.args << "\n" << r.out;
    EXPECT_NE(r.out.find(c.says), std::string::npos) << c.args << "\n" << r.out;
    EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << c.args << "\n" << r.out;
  }
}

TEST_F(CompareCli, DamagedTruncatedEditedAndFifoInputsAreOneLineNeverAHang) {
  auto clone = [&](const std::string& name) {
    fs::remove_all(run(name));
    fs::copy(run("same"), run(name), fs::copy_options::recursive);
    fs::remove_all(run(name) / ".talkbench.lock");
    return run(name);
  };
  // summary.json cut short.
  fs::path d = clone("truncated");
  const std::string summary = read_text(d / "summary.json");
  testing::write_bytes(d / "summary.json", summary.substr(0, summary.size() / 2));
  auto r = compare(runs("base", "truncated"));
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_NE(r.out.find("summary.json"), std::string::npos) << r.out;
  // summary.json a FIFO: refused, not read.
  d = clone("fifo");
  fs::remove(d / "summary.json");
  ASSERT_EQ(::mkfifo((d / "summary.json").c_str(), 0600), 0);
  r = testing::run_command("timeout 20 " + std::string(TB_TALKBENCH_BIN) + " compare " + runs("base", "fifo"));
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_NE(r.out.find("FIFO"), std::string::npos) << r.out;
  // results/ not kept with a baseline.
  d = clone("noresults");
  fs::remove_all(d / "results");
  r = compare(runs("noresults", "same"));
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_NE(r.out.find("a baseline keeps summary.json, metrics.csv and results/"), std::string::npos) << r.out;
  // A result edited after it was written: a number changed, still valid JSON.
  d = clone("edited");
  fs::path one;
  for (const auto& e : fs::recursive_directory_iterator(d / "results" / "model")) one = e.path();
  std::string text = read_text(one);
  const std::size_t at = text.find("\"value\":");
  ASSERT_NE(at, std::string::npos);
  text.insert(at + 8, "1");
  testing::write_bytes(one, text);
  r = compare(runs("base", "edited"));
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_NE(r.out.find("changed since talkbench wrote it"), std::string::npos) << r.out;
  // metrics.csv with a record of too few fields.
  d = clone("badcsv");
  testing::write_bytes(d / "metrics.csv", read_text(d / "metrics.csv") + "model,x\n");
  r = compare(runs("base", "badcsv"));
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_NE(r.out.find("metrics.csv: record"), std::string::npos) << r.out;
}

TEST_F(CompareCli, AGroundTruthChangedBetweenTheRunsIsRefusedUnlessAllowed) {
  const fs::path other = root() / "voca_changed";
  fs::copy(corpus(), other, fs::copy_options::recursive);
  // One sequence's ground truth moved by 1 mm: another dataset for that sequence.
  fs::path npy;
  for (const auto& e : fs::recursive_directory_iterator(other)) {
    if (e.path().extension() == ".npy" && e.path().string().find("sentence01") != std::string::npos) npy = e.path();
  }
  ASSERT_FALSE(npy.empty());
  std::string bytes = read_text(npy);
  bytes[bytes.size() - 1] ^= 0x01;
  testing::write_bytes(npy, bytes);
  ASSERT_EQ(score("base", "changed_gt", "model", "", other), 0);
  auto r = compare(runs("base", "changed_gt") + " --out " + q(root() / "g5"));
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_NE(r.out.find("dataset_files: "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("--allow dataset_files"), std::string::npos) << r.out;
  r = compare(runs("base", "changed_gt") + " --allow dataset_files --out " + q(root() / "g5"));
  EXPECT_EQ(r.exit_code, 0) << r.out;
}

TEST_F(CompareCli, SequencesOnlyOneRunScoredAreNamedAndLeftOut) {
  // NEW's predictions lack one sequence: it is named, the rest are compared.
  const fs::path partial = root() / "preds" / "partial";
  fs::copy(root() / "preds" / "base", partial, fs::copy_options::recursive);
  fs::path gone;
  for (const auto& e : fs::directory_iterator(partial)) gone = e.path();
  fs::remove(gone);
  ASSERT_EQ(score("partial", "partial", "model"), 0);
  const auto r = compare(runs("base", "partial") + " --out " + q(root() / "g6"));
  EXPECT_EQ(r.exit_code, 0) << r.out;
  const auto j = read_json(root() / "g6" / "compare.json");
  EXPECT_EQ(j["methods"][0]["only_base"].size(), 1u) << j.dump(2);
  EXPECT_EQ(j["methods"][0]["paired"], 5);
  EXPECT_NE(read_text(root() / "g6" / "compare.md").find("Only in BASE (not compared)"), std::string::npos);
}

}  // namespace
}  // namespace tb
