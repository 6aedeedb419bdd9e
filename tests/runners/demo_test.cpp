#include "pipelines/demo_run.h"

#include <cmath>
#include <filesystem>

#include <gtest/gtest.h>

#include "core/atomic_file.h"
#include "metrics/registry.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

double mean(const json& s, const std::string& label, const std::string& metric) {
  return s.at("methods").at(label).at("metrics").at(metric).at("mean").get<double>();
}

// The smallest demo (2 subjects x 2 sentences): the ranking the planted
// degradations imply.
TEST(Demo, RankingFollowsThePlantedDegradations) {
  testing::TempDir dir;
  DemoOptions o;
  o.out = dir.path() / "demo";
  o.subjects = 2;
  o.sentences = 2;
  o.bootstrap_resamples = 200;
  o.model_steps = 24;
  o.quiet = true;
  const DemoResult r = demo_run(o);
  const json& s = r.score.summary;
  ASSERT_EQ(r.score.sequences, 4);
  for (const auto& [label, desc] : demo_simulations()) {
    ASSERT_TRUE(s.at("methods").contains(label)) << label;
    EXPECT_EQ(s.at("methods").at(label).at("simulation"), desc);
    EXPECT_EQ(s.at("methods").at(label).at("metrics").size(), all_metrics().size());
  }
  // A 2-frame lag: the lips close 2 frames late, so the closure is missed at
  // the event (k = 0) but found within 2 frames.
  EXPECT_GT(mean(s, "sim-lag2", "d_close_0"), 4.0 * mean(s, "sim-lag2", "d_close_2"));
  EXPECT_LT(mean(s, "sim-lag2", "d_close_2"), 0.2 * mean(s, "sim-lag2", "d_close_0"));
  // Damping the mouth by 30% keeps the lips apart at closures at every k, and
  // raises the lip error above the lag's.
  EXPECT_GT(mean(s, "sim-damped", "d_close_2"), 2.0 * mean(s, "sim-lag2", "d_close_2"));
  EXPECT_GT(mean(s, "sim-damped", "d_close_3"), mean(s, "sim-lag2", "d_close_3"));
  EXPECT_GT(mean(s, "sim-damped", "lip_max_mm"), 0.5);
  // mtm finds the planted timing: the 2-frame lag is 2 frames out of sync,
  // the damped mouth (same timing, smaller motion) 0; the still template's
  // mouth never moves, so it has no extremum and no value.
  EXPECT_EQ(mean(s, "sim-lag2", "mtm"), 2.0);
  EXPECT_EQ(mean(s, "sim-damped", "mtm"), 0.0);
  EXPECT_TRUE(s.at("methods").at("still-template").at("metrics").at("mtm").at("mean").is_null());
  // Over-smoothing removes temporal variation: d_sigma moves the most there.
  EXPECT_GT(mean(s, "sim-smooth", "d_sigma"), 2.0 * mean(s, "sim-lag2", "d_sigma"));
  // Outputs and labels.
  for (const char* f : {"report.html", "tables.md", "tables.tex", "summary.json", "maps/meta.json", "corpus/synth.json"})
    EXPECT_TRUE(fs::exists(o.out / f)) << f;
  const std::string md = read_file(o.out / "tables.md");
  EXPECT_NE(md.find("sim: lag 2 frames"), std::string::npos);
  EXPECT_NE(md.find("Paper's numbers (not comparable: real VOCAset)"), std::string::npos);
  EXPECT_TRUE(s.at("run").at("dataset").at("synthetic").get<bool>());
  // Doing nothing beside them, marked as a reference.
  ASSERT_TRUE(s.at("methods").contains("still-template"));
  EXPECT_FALSE(s.at("methods").at("still-template").value("reference", "").empty());
  EXPECT_NE(md.find("still-template (reference)"), std::string::npos);
#ifdef TB_WITH_MODEL
  // The reference model's row: trained in the demo, labelled so.
  ASSERT_TRUE(s.at("methods").contains("reference-model")) << r.model_note;
  const json& m = s.at("methods").at("reference-model");
  EXPECT_FALSE(m.contains("simulation"));
  EXPECT_NE(m.at("description").get<std::string>().find("trained in this demo"), std::string::npos);
  EXPECT_TRUE(std::isfinite(mean(s, "reference-model", "d_ver")));
  const json train = json::parse(read_file(o.out / "model" / "train.json"));
  EXPECT_EQ(train.at("status"), "completed");
  EXPECT_EQ(train.at("step"), o.model_steps);
  EXPECT_NE(md.find("trained in this demo"), std::string::npos);
#endif
}

#ifdef TB_WITH_MODEL
// The demo as scripts/run.sh runs it (its defaults): the reference model it
// trains beats doing nothing (each subject's template held still) on the
// vertices and at the lip closures.
TEST(Demo, TheReferenceModelBeatsTheStillTemplate) {
  testing::TempDir dir;
  DemoOptions o;
  o.out = dir.path() / "demo";
  o.bootstrap_resamples = 200;
  o.quiet = true;
  const DemoResult r = demo_run(o);
  const json& s = r.score.summary;
  ASSERT_TRUE(s.at("methods").contains("reference-model")) << r.model_note;
  EXPECT_LT(mean(s, "reference-model", "d_ver"), 0.5 * mean(s, "still-template", "d_ver"));
  EXPECT_LT(mean(s, "reference-model", "d_close_3"), 0.7 * mean(s, "still-template", "d_close_3"));
  EXPECT_LT(mean(s, "reference-model", "lip_max_mm"), 0.7 * mean(s, "still-template", "lip_max_mm"));
}
#endif

}  // namespace
}  // namespace tb
