// The CI recipes of docs/ci/ run as written: the talkbench steps of the
// GitHub Actions workflow, in their order, on the synthetic corpus, with two
// checkpoints of one training (a copy, and one whose weights were damaged).
// The gate must pass the first and fail the second with exit code 3.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "datasets/formats/safetensors.h"
#include "datasets/synth/synth.h"
#include "tests/runners/cli_test_util.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

namespace fs = std::filesystem;
using namespace cli_test;

// The commands between the "talkbench gate" markers: GitHub's `run:` values
// or GitLab's script items.
std::vector<std::string> gate_commands(const fs::path& file, const std::string& prefix) {
  const std::string text = read_text(file);
  std::vector<std::string> out;
  bool inside = false;
  std::size_t at = 0;
  while (at < text.size()) {
    std::size_t end = text.find('\n', at);
    if (end == std::string::npos) end = text.size();
    std::string line = text.substr(at, end - at);
    at = end + 1;
    const std::size_t first = line.find_first_not_of(' ');
    line = first == std::string::npos ? "" : line.substr(first);
    if (line == "# >>> talkbench gate") inside = true;
    if (line == "# <<< talkbench gate") inside = false;
    if (inside && line.rfind(prefix, 0) == 0) out.push_back(line.substr(prefix.size()));
  }
  return out;
}

fs::path docs() { return testing::source_dir() / "docs" / "ci"; }

TEST(CiRecipeFiles, GithubAndGitlabRunTheSameGateCommands) {
  const auto gh = gate_commands(docs() / "github-actions.yml", "run: ");
  const auto gl = gate_commands(docs() / "gitlab-ci.yml", "- ");
  ASSERT_EQ(gh.size(), 3u);
  EXPECT_EQ(gh, gl);
  EXPECT_NE(gh.back().find("talkbench compare runs/base runs/new"), std::string::npos) << gh.back();
}

// A copy of the checkpoint with every weight of more than one element moved
// by half its tensor's spread: still a valid checkpoint, a much worse model.
void damage(const fs::path& from, const fs::path& to) {
  const SafeTensors st = SafeTensors::read(from);
  std::mt19937 rng(7);
  std::normal_distribution<float> noise(0.0f, 1.0f);
  std::vector<std::pair<std::string, NdArray>> tensors;
  for (const auto& info : st.tensors()) {
    NdArray a = st.tensor(info.name);
    if (a.dtype == "<f4" && a.element_count() > 1) {
      std::vector<float> v = a.to_vector<float>();
      double s = 0, s2 = 0;
      for (float x : v) {
        s += x;
        s2 += static_cast<double>(x) * x;
      }
      const double n = static_cast<double>(v.size());
      const auto sd = static_cast<float>(std::sqrt(std::max(0.0, s2 / n - (s / n) * (s / n))) + 1e-3);
      for (float& x : v) x += 0.5f * sd * noise(rng);
      a = NdArray::from_vector<float>(v, a.shape);
    }
    tensors.emplace_back(info.name, a);
  }
  write_safetensors(to, tensors, st.metadata());
}

class CiRecipe : public ::testing::Test {
 protected:
  void SetUp() override {
#ifndef TB_WITH_MODEL
    GTEST_SKIP() << "built without the model (TB_BUILD_MODEL=OFF)";
#endif
  }
};

TEST_F(CiRecipe, TheGatePassesAnUnchangedCheckpointAndFailsADamagedOne) {
  testing::TempDir dir;
  SynthOptions o;
  o.layout = "vocaset";
  o.subjects = 2;
  o.sentences = 3;
  o.seed = 11;
  o.progress = false;
  write_synthetic_corpus(o, dir.path() / "voca");
  const auto train = talkbench(fmt::format("train --stage 2 --dataset vocaset:{} --steps 60 --batch-size 2 --threads 2 "
                                           "--out {}",
                                           q(dir.path() / "voca"), q(dir.path() / "train")));
  ASSERT_EQ(train.exit_code, 0) << train.out;
  const fs::path ck = dir.path() / "train" / "checkpoint.safetensors";
  fs::copy_file(ck, dir.path() / "same.safetensors");
  damage(ck, dir.path() / "damaged.safetensors");
  const auto steps = gate_commands(docs() / "github-actions.yml", "run: ");
  ASSERT_EQ(steps.size(), 3u);
  const bool have_xvfb = std::system("command -v xvfb-run > /dev/null 2>&1") == 0;
  for (const auto& [name, expected] : {std::pair<std::string, int>{"same", 0}, {"damaged", 3}}) {
    const fs::path work = dir.path() / ("job_" + name);
    fs::create_directories(work);
    const std::string env = fmt::format(
        "cd {} && export PATH={}:\"$PATH\" TB_DATASET=vocaset:{} TB_SPLIT=all BASE_CHECKPOINT={} NEW_CHECKPOINT={} "
        "TB_GATE_RULES={} TB_PROGRESS=off && ",
        q(work), q(fs::path(TB_TALKBENCH_BIN).parent_path()), q(dir.path() / "voca"), q(ck),
        q(dir.path() / (name + ".safetensors")), q(docs() / "gate.rules"));
    for (std::size_t i = 0; i < steps.size(); ++i) {
      std::string step = steps[i];
      if (!have_xvfb && step.rfind("xvfb-run -a ", 0) == 0) {  // without an X server: the gate without pictures
        step = step.substr(12);
        step.erase(step.find(" --render"), 9);
      }
      const auto r = testing::run_command(env + step);
      EXPECT_EQ(r.exit_code, i + 1 == steps.size() ? expected : 0) << name << ": " << step << "\n" << r.out;
    }
    const std::string md = read_text(work / "runs/gate/compare.md");
    EXPECT_EQ(md.rfind(expected == 0 ? "**talkbench compare: PASS" : "**talkbench compare: FAIL", 0), 0u) << md;
    const auto j = read_json(work / "runs/gate/compare.json");
    EXPECT_EQ(j["verdict"], expected == 0 ? "pass" : "fail");
    const std::string junit = read_text(work / "runs/gate/compare.junit.xml");
    EXPECT_NE(junit.find(expected == 0 ? "failures=\"0\"" : "<failure type=\"regression\""), std::string::npos)
        << junit;
    if (have_xvfb && expected == 3) {
      // The worst sequences' heatmaps are linked from compare.md and exist.
      const auto& m = j["methods"][0];
      ASSERT_TRUE(m.contains("change_map")) << j.dump(2);
      EXPECT_TRUE(fs::exists(work / "runs/gate" / m["change_map"].get<std::string>()));
      ASSERT_FALSE(m["worst"].empty());
      for (const auto& w : m["worst"]) {
        ASSERT_TRUE(w.contains("heatmap")) << w.dump();
        EXPECT_TRUE(fs::exists(work / "runs/gate" / w["heatmap"].get<std::string>()));
        EXPECT_NE(md.find(w["heatmap"].get<std::string>()), std::string::npos);
      }
    }
  }
}

}  // namespace
}  // namespace tb
