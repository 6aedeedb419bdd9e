// talkbench ablate, as a user runs it: the quick built-in end to end,
// killed during training and resumed to the same numbers, and bad configs.

#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/support/test_support.h"

namespace tb {
namespace {

namespace fs = std::filesystem;

testing::CommandResult talkbench(const std::string& args) {
  return testing::run_command(std::string(TB_TALKBENCH_BIN) + " " + args);
}

nlohmann::json read_json(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return nlohmann::json::parse(ss.str());
}

std::string read_text(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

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

#ifdef TB_WITH_MODEL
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
  const std::set<std::string> verdicts = {"holds", "does not hold", "within noise"};
  ASSERT_FALSE(ja["claims"].empty());
  for (const auto& c : ja["claims"]) EXPECT_EQ(verdicts.count(c["verdict"].get<std::string>()), 1u) << c.dump();
  const std::string md = read_text(a / "tables.md");
  EXPECT_NE(md.find("not comparable"), std::string::npos);
  EXPECT_NE(md.find("stage1_halves_closure"), std::string::npos);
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
