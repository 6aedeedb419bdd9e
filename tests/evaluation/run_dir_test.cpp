#include "evaluation/run_dir.h"

#include <set>
#include <string>

#include <gtest/gtest.h>

namespace tb {
namespace {

TEST(RunDir, PathComponentKeepsSafeBytesAndEscapesTheRest) {
  EXPECT_EQ(path_component("FaceTalk_170809_00138_TA_sentence21"), "FaceTalk_170809_00138_TA_sentence21");
  EXPECT_EQ(path_component("sim lag/2"), "sim~20lag~2F2");
  EXPECT_EQ(path_component("A+B"), "A~2BB");
  EXPECT_EQ(path_component("A@B"), "A~40B");
  EXPECT_EQ(path_component("a.b-c"), "a.b-c");
  EXPECT_EQ(path_component(".x"), "~2Ex");
  EXPECT_EQ(path_component(".."), "~2E.");
  EXPECT_EQ(path_component(""), "~");
  EXPECT_EQ(path_component("~"), "~7E");
  EXPECT_EQ(path_component("\xC3\xA9"), "~C3~A9");  // each byte of a UTF-8 character
  EXPECT_EQ(path_component(std::string("a\0b", 3)), "a~00b");
}

TEST(RunDir, PathComponentIsInjective) {
  // Names that a lossy mapping would merge: + and _, accented letters, the
  // escape character itself, a leading dot, invalid UTF-8.
  const std::vector<std::string> names = {"A+B", "A_B", "A@B", "A B", "X\xC3\xA9", "X\xC3\xBC", "X~C3~A9", "X~",
                                          ".x", "~2Ex", "x", "", "~", "\xFF", "\xFE", "A/B", "A~2FB"};
  std::set<std::string> seen;
  for (const auto& n : names) {
    const std::string c = path_component(n);
    EXPECT_TRUE(seen.insert(c).second) << "'" << n << "' -> '" << c << "' collides";
    EXPECT_NE(c, ".");
    EXPECT_NE(c, "..");
    EXPECT_EQ(c.find('/'), std::string::npos);
    EXPECT_EQ(c.find('='), std::string::npos);  // result_file's separator
  }
}

TEST(RunDir, LayoutOfDocsRunDir) {
  const RunDir run("/runs/r");
  EXPECT_EQ(run.summary_json(), "/runs/r/summary.json");
  EXPECT_EQ(run.metrics_csv(), "/runs/r/metrics.csv");
  EXPECT_EQ(run.result_file("FaceFormer", "F2_e37", "greedy"), "/runs/r/results/FaceFormer/F2_e37=greedy.json");
  EXPECT_EQ(run.result_file("m@S 1", "s", "S 1"), "/runs/r/results/m~40S~201/s=S~201.json");
  EXPECT_EQ(run.method_map("A+B"), "/runs/r/maps/A~2BB.npy");
  EXPECT_EQ(run.method_map("A_B"), "/runs/r/maps/A_B.npy");
  EXPECT_EQ(run.sequence_map("A", "s1"), "/runs/r/maps/A/s1.npy");
  EXPECT_EQ(run.mouth_json("s1"), "/runs/r/maps/mouth/s1.json");
  EXPECT_EQ(run.gt_variation_of("s1"), "/runs/r/results/_gt/s1.npy");
  EXPECT_EQ(run.render_index(), "/runs/r/renders/index.json");
  // A result file name separates sequence and token unambiguously.
  EXPECT_NE(run.result_file("m", "a__b", "c"), run.result_file("m", "a", "b__c"));
  EXPECT_NE(run.result_file("m", "a=b", "c"), run.result_file("m", "a", "b=c"));
}

}  // namespace
}  // namespace tb
