// talkbench compare's numbers and rules (evaluation/compare.h) on runs built
// in memory: hand values for the change, the verdicts, the refusals.
#include "evaluation/compare.h"

#include <functional>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "core/error.h"
#include "reports/compare_report.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

using nlohmann::json;

// A run of one method "m" with d_ver (and lip_max_mm, fdd) on sequences s0..;
// values[i] is sequence i's d_ver.
RunRecord record(const std::string& side, const std::vector<double>& values, const std::string& label = "m") {
  RunRecord r;
  r.dir = "/runs/" + side;
  r.side = side;
  r.methods = {label};
  r.metrics = {"d_ver", "lip_max_mm", "fdd"};
  json metrics = {{"d_ver", {{"unit", "cm (m x 100)"}, {"pooling", "sequences"}}},
                  {"lip_max_mm", {{"unit", "mm"}, {"pooling", "sequences"}}},
                  {"fdd", {{"unit", "m^2"}, {"pooling", "sequences"}}}};
  r.summary = {{"method_order", r.methods},
               {"methods", {{label, {{"metrics", metrics}}}}},
               {"run",
                {{"metric_order", r.metrics},
                 {"identity", "greedy"},
                 {"dataset", {{"layout", "vocaset"}, {"fps", 30.0}, {"units", "m"}, {"vertices", 5023}}},
                 {"split", "all"},
                 {"part", "all"},
                 {"length", "min"},
                 {"pooling", "default per metric"},
                 {"metric_revisions", {{"d_ver", 1}, {"lip_max_mm", 1}, {"fdd", 1}}}}},
               {"provenance",
                {{"talkbench", "test"},
                 {"config", {{"scale", 100.0}, {"mm_per_unit", 1000.0}, {"bootstrap_resamples", 500}, {"seed", 1},
                             {"inputs", {{"lips", json::array({json::array({"/a/lips.pkl", 10, "00ff"})})}}}}}}}};
  for (std::size_t i = 0; i < values.size(); ++i) {
    RunRecord::Row row;
    row.sequence = fmt::format("s{}", i);
    row.condition = "c";
    row.token = "greedy";
    row.result.scored = true;
    row.result.values["d_ver"] = SequenceValue{true, values[i], 0, 0, 0};
    row.result.values["lip_max_mm"] = SequenceValue{true, 10 * values[i], 0, 0, 0};
    row.result.values["fdd"] = SequenceValue{true, values[i] - 1, 0, 0, 0};
    row.result.inputs = {{"dataset", json::array({json::array({fmt::format("/d/{}.npy", i), 100, "abcd"})})}};
    r.rows[label].push_back(row);
  }
  return r;
}

std::vector<double> ramp(double start, double step, int n) {
  std::vector<double> v;
  for (int i = 0; i < n; ++i) v.push_back(start + step * (i % 5));
  return v;
}

std::vector<GateRule> rules(std::initializer_list<const char*> texts) {
  std::vector<GateRule> r;
  for (const char* t : texts) r.push_back(parse_gate_rule(t));
  return r;
}

TEST(GateRule, FormsAndMistakes) {
  const GateRule a = parse_gate_rule("d_ver>+2%");
  EXPECT_EQ(a.metric, "d_ver");
  EXPECT_TRUE(a.above);
  EXPECT_TRUE(a.relative);
  EXPECT_DOUBLE_EQ(a.threshold, 2.0);
  const GateRule b = parse_gate_rule(" lip_max_mm > +0.1 mm ");
  EXPECT_EQ(b.metric, "lip_max_mm");
  EXPECT_FALSE(b.relative);
  EXPECT_EQ(b.unit, "mm");
  EXPECT_DOUBLE_EQ(b.threshold, 0.1);
  const GateRule c = parse_gate_rule("d_close_3>0.005");
  EXPECT_DOUBLE_EQ(c.threshold, 0.005);
  EXPECT_TRUE(c.unit.empty());
  const GateRule d = parse_gate_rule("d_ver<-5%");
  EXPECT_FALSE(d.above);
  EXPECT_DOUBLE_EQ(d.threshold, -5.0);
  for (const char* bad : {"d_ver", ">2%", "d_ver>", "d_ver>>2", "d_ver>nan", "d_ver>inf", "d_ver>0x10", "d_ver>-2%",
                          "d_ver<+2%", "d_ver>2 m/s", "d_ver>1e999"}) {
    EXPECT_THROW(parse_gate_rule(bad), ConfigError) << bad;
  }
  try {
    parse_gate_rule("d_ver>>2");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("rule 'd_ver>>2'"), std::string::npos) << e.what();
  }
}

TEST(GateRule, RulesFileNamesTheLine) {
  testing::TempDir dir;
  const auto f = dir.path() / "rules.txt";
  testing::write_bytes(f, "# the gate\nd_ver>+2%   # relative\n\nlip_max_mm>+0.1mm\r\n");
  const auto r = read_gate_rules(f);
  ASSERT_EQ(r.size(), 2u);
  EXPECT_EQ(r[1].text, "lip_max_mm>+0.1mm");
  testing::write_bytes(f, "d_ver>+2%\nd_ver>>3\n");
  try {
    read_gate_rules(f);
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("rules.txt:2: rule 'd_ver>>3'"), std::string::npos) << e.what();
  }
  testing::write_bytes(f, "# nothing\n");
  EXPECT_THROW(read_gate_rules(f), ConfigError);
}

TEST(Compare, ChangeIsNewMinusBaseWithThePairedCi) {
  const RunRecord base = record("BASE", {1, 2, 3, 4});
  const RunRecord now = record("NEW", {1.5, 2.5, 3.5, 4.5});
  const Comparison c = compare_runs(base, now, {}, CompareOptions{});
  ASSERT_EQ(c.methods.size(), 1u);
  const MetricChange* d = c.methods[0].find("d_ver");
  ASSERT_NE(d, nullptr);
  EXPECT_EQ(d->n, 4);
  EXPECT_DOUBLE_EQ(d->base_mean, 2.5);
  EXPECT_DOUBLE_EQ(d->new_mean, 3.0);
  EXPECT_DOUBLE_EQ(d->change, 0.5);
  // Every sequence changed by exactly 0.5: every resample's difference is 0.5.
  EXPECT_DOUBLE_EQ(d->ci_low, 0.5);
  EXPECT_DOUBLE_EQ(d->ci_high, 0.5);
  EXPECT_EQ(c.methods[0].paired, 4);
  EXPECT_EQ(c.methods[0].focus_metric, "d_ver");
  ASSERT_EQ(c.methods[0].worst.size(), 3u);  // options.worst
  EXPECT_FALSE(c.failed());
  EXPECT_EQ(c.outcomes.size(), 0u);
}

TEST(Compare, VerdictsFollowTheWholeCi) {
  const RunRecord base = record("BASE", ramp(1.0, 0.1, 20));
  // +10% with little spread: fails a 2% rule, passes a 20% one.
  std::vector<double> worse = ramp(1.1, 0.11, 20);
  const RunRecord now = record("NEW", worse);
  const Comparison c = compare_runs(base, now, rules({"d_ver>+2%", "d_ver>+20%", "lip_max_mm>+0.1mm"}), {});
  ASSERT_EQ(c.outcomes.size(), 3u);
  EXPECT_EQ(c.outcomes[0].verdict, Verdict::kFail) << c.outcomes[0].detail;
  EXPECT_EQ(c.outcomes[1].verdict, Verdict::kPass) << c.outcomes[1].detail;
  // lip_max_mm = 10 d_ver: its change is +1.2 mm, beyond 0.1 mm.
  EXPECT_EQ(c.outcomes[2].verdict, Verdict::kFail);
  EXPECT_NEAR(c.outcomes[0].threshold, 0.02 * 1.2, 1e-12);
  EXPECT_TRUE(c.failed());
  EXPECT_EQ(c.count(Verdict::kFail), 2);
}

TEST(Compare, AStraddlingCiCannotTellAndTheMeanAloneDecidesWithOnMean) {
  // Half the sequences better, half worse: the mean change is +0.01, the CI holds 0.
  std::vector<double> b, n;
  for (int i = 0; i < 30; ++i) {
    b.push_back(1.0);
    n.push_back(i % 2 == 0 ? 1.52 : 0.5);
  }
  const RunRecord base = record("BASE", b), now = record("NEW", n);
  const auto r = rules({"d_ver>+0.005"});
  const Comparison c = compare_runs(base, now, r, {});
  ASSERT_EQ(c.outcomes.size(), 1u);
  EXPECT_NEAR(c.methods[0].find("d_ver")->change, 0.01, 1e-12);
  EXPECT_EQ(c.outcomes[0].verdict, Verdict::kCannotTell) << c.outcomes[0].detail;
  EXPECT_FALSE(c.failed());
  CompareOptions on_mean;
  on_mean.on = VerdictOn::kMean;
  EXPECT_EQ(compare_runs(base, now, r, on_mean).outcomes[0].verdict, Verdict::kFail);
}

TEST(Compare, ADecreaseRuleFailsOnlyOnADecrease) {
  const RunRecord base = record("BASE", ramp(1.0, 0.1, 10));
  const RunRecord better = record("NEW", ramp(0.5, 0.05, 10));
  const Comparison c = compare_runs(base, better, rules({"d_ver<-5%", "d_ver>+2%"}), {});
  EXPECT_EQ(c.outcomes[0].verdict, Verdict::kFail);
  EXPECT_EQ(c.outcomes[1].verdict, Verdict::kPass);
}

TEST(Compare, RulesNamingAMissingSignedOrMisUnitedMetricAreRefused) {
  const RunRecord base = record("BASE", {1, 2}), now = record("NEW", {1, 2});
  EXPECT_THROW(compare_runs(base, now, rules({"d_lmk>+2%"}), {}), ConfigError);
  try {
    compare_runs(base, now, rules({"fdd>+2%"}), {});
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("fdd_abs"), std::string::npos) << e.what();
  }
  try {
    compare_runs(base, now, rules({"lip_max_mm>+0.1cm"}), {});
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("lip_max_mm is in mm in these runs, not cm"), std::string::npos) << e.what();
  }
  EXPECT_NO_THROW(compare_runs(base, now, rules({"d_ver>+0.001cm"}), {}));
}

TEST(Compare, RunsThatAreNotComparableAreRefusedNamingTheFieldUnlessAllowed) {
  const RunRecord base = record("BASE", {1, 2, 3});
  struct Case {
    std::string field;
    std::function<void(json&)> change;
  };
  const std::vector<Case> cases = {
      {"split", [](json& s) { s["run"]["split"] = "vocaset-faceformer"; }},
      {"identity", [](json& s) { s["run"]["identity"] = "all"; }},
      {"scale", [](json& s) { s["provenance"]["config"]["scale"] = 1.0; }},
      {"vertex_sets", [](json& s) { s["provenance"]["config"]["inputs"]["lips"][0][2] = "ff00"; }},
      {"metric_revisions", [](json& s) { s["run"]["metric_revisions"]["d_ver"] = 2; }},
      {"vertices", [](json& s) { s["run"]["dataset"]["vertices"] = 23370; }},
  };
  for (const auto& k : cases) {
    RunRecord now = record("NEW", {1, 2, 3});
    k.change(now.summary);
    try {
      compare_runs(base, now, {}, {});
      ADD_FAILURE() << k.field;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("not comparable: " + k.field + ":"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("--allow " + k.field), std::string::npos) << e.what();
    }
    CompareOptions o;
    o.allow = {k.field};
    const Comparison c = compare_runs(base, now, {}, o);
    ASSERT_EQ(c.allowed.size(), 1u) << k.field;
    EXPECT_EQ(c.allowed[0].rfind(k.field + ":", 0), 0u) << c.allowed[0];
  }
  // The lips read from another path with the same bytes are the same lips.
  RunRecord moved = record("NEW", {1, 2, 3});
  moved.summary["provenance"]["config"]["inputs"]["lips"][0][0] = "/elsewhere/lips.pkl";
  EXPECT_NO_THROW(compare_runs(base, moved, {}, {}));
  CompareOptions typo;
  typo.allow = {"splitt"};
  EXPECT_THROW(compare_runs(base, moved, {}, typo), ConfigError);
}

TEST(Compare, ASequenceScoredAgainstOtherDatasetBytesIsRefused) {
  const RunRecord base = record("BASE", {1, 2, 3});
  RunRecord now = record("NEW", {1, 2, 3});
  now.rows["m"][1].result.inputs["dataset"][0][2] = "dcba";
  try {
    compare_runs(base, now, {}, {});
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("dataset_files: s1=c was scored against other dataset files"),
              std::string::npos)
        << e.what();
  }
  CompareOptions o;
  o.allow = {"dataset_files"};
  EXPECT_EQ(compare_runs(base, now, {}, o).allowed.size(), 1u);
  // The same bytes at another path: the same ground truth.
  RunRecord moved = record("NEW", {1, 2, 3});
  moved.rows["m"][1].result.inputs["dataset"][0][0] = "/mnt/d/1.npy";
  EXPECT_NO_THROW(compare_runs(base, moved, {}, {}));
}

TEST(Compare, MethodsPairByLabelOrAsToldAndUnpairedSequencesAreNamed) {
  const RunRecord base = record("BASE", {1, 2, 3, 4}, "old");
  RunRecord now = record("NEW", {1, 2, 3}, "new");
  try {
    compare_runs(base, now, {}, {});
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("--methods BASE_LABEL=NEW_LABEL"), std::string::npos) << e.what();
  }
  CompareOptions o;
  o.methods = {{"old", "new"}};
  const Comparison c = compare_runs(base, now, {}, o);
  ASSERT_EQ(c.methods.size(), 1u);
  EXPECT_EQ(c.methods[0].paired, 3);
  EXPECT_EQ(c.methods[0].only_base, (std::vector<std::string>{"s3=c"}));
  EXPECT_TRUE(c.methods[0].only_new.empty());
  o.methods = {{"old", "newer"}};
  EXPECT_THROW(compare_runs(base, now, {}, o), ConfigError);
}

TEST(Compare, WorstSequencesAreThoseThatGotWorseMost) {
  const RunRecord base = record("BASE", {1, 1, 1, 1, 1});
  const RunRecord now = record("NEW", {1.1, 0.5, 1.9, 1.0, 1.4});
  CompareOptions o;
  o.worst = 5;
  const Comparison c = compare_runs(base, now, {}, o);
  const auto& w = c.methods[0].worst;
  ASSERT_EQ(w.size(), 3u);  // only those that got worse
  EXPECT_EQ(w[0].sequence, "s2");
  EXPECT_EQ(w[1].sequence, "s4");
  EXPECT_EQ(w[2].sequence, "s0");
}

TEST(Compare, AMetricNoPairedSequenceDefinesCannotTell) {
  RunRecord base = record("BASE", {1, 2}), now = record("NEW", {1, 2});
  for (auto& row : now.rows["m"]) row.result.values["lip_max_mm"].defined = false;
  const Comparison c = compare_runs(base, now, rules({"lip_max_mm>+0.1mm"}), {});
  EXPECT_EQ(c.outcomes[0].verdict, Verdict::kCannotTell);
  EXPECT_EQ(c.methods[0].find("lip_max_mm")->n, 0);
}

TEST(CompareReport, JunitIsValidXmlWhateverTheNamesHold) {
  EXPECT_EQ(xml_escape("a<b\x01&\"'"), "a&lt;b?&amp;&quot;&#39;");
  EXPECT_EQ(xml_escape("\xFF"), "\\xFF");
  const RunRecord base = record("BASE", ramp(1.0, 0.1, 10), "m<&>");
  const RunRecord now = record("NEW", ramp(2.0, 0.1, 10), "m<&>");
  const Comparison c = compare_runs(base, now, rules({"d_ver>+2%", "d_ver>+500%"}), {});
  const std::string x = compare_junit(c);
  EXPECT_NE(x.find("tests=\"3\" failures=\"1\" errors=\"0\" skipped=\"0\""), std::string::npos) << x;
  EXPECT_NE(x.find("classname=\"talkbench.compare.m&lt;&amp;&gt;\" name=\"d_ver&gt;+2%\""), std::string::npos) << x;
  EXPECT_EQ(x.find("m<&>"), std::string::npos) << x;
  EXPECT_EQ(verdict_line(c), "FAIL: 1 of 2 rule checks failed (d_ver>+2% on m<&>)");
}

}  // namespace
}  // namespace tb
