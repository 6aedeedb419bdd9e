#include "reports/tables.h"

#include <sstream>

#include <gtest/gtest.h>

#include "core/atomic_file.h"
#include "core/error.h"
#include "reports/paper_tables.h"
#include "reports/report_html.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

using nlohmann::json;

json metric(double mean, double lo, double hi, const char* unit, const char* direction = nullptr) {
  json j = {{"mean", mean}, {"std", 0.1}, {"median", mean}, {"ci95", {lo, hi}}, {"n", 4}, {"unit", unit}};
  if (direction) j["direction"] = direction;
  return j;
}

// Two methods: B best on d_ver (lower), A best on fdd (closer to zero: -0.05
// beats 0.2 although it is smaller than neither in absolute order... it is
// closer to zero), lip_max_mm tied when printed.
json hand_made_summary() {
  json s;
  s["methods"]["A"]["metrics"]["d_ver"] = metric(1.5, 1.4, 1.6, "cm (m x 100)");
  s["methods"]["A"]["metrics"]["fdd"] = metric(-0.05, -0.1, 0.0, "m^2");
  s["methods"]["A"]["metrics"]["lip_max_mm"] = metric(3.00001, 2.9, 3.1, "mm");
  s["methods"]["A"]["n_sequences"] = 4;
  s["methods"]["A"]["skipped"] = json::array();
  s["methods"]["B"]["metrics"]["d_ver"] = metric(1.2, 1.1, 1.3, "cm (m x 100)");
  s["methods"]["B"]["metrics"]["fdd"] = metric(0.2, 0.1, 0.3, "m^2");
  s["methods"]["B"]["metrics"]["lip_max_mm"] = metric(3.0, 2.9, 3.1, "mm");
  s["methods"]["B"]["n_sequences"] = 4;
  s["methods"]["B"]["skipped"] = json::array({{{"item", "S_sentence02"}, {"reason", "no prediction"}}});
  s["method_order"] = {"A", "B"};
  s["comparisons"] = json::array({
      {{"a", "A"}, {"b", "B"}, {"metric", "d_ver"}, {"diff_mean", 0.3}, {"ci95", {0.2, 0.4}}},
      {{"a", "A"}, {"b", "B"}, {"metric", "lip_max_mm"}, {"diff_mean", 0.0}, {"ci95", {-0.1, 0.1}}},
  });
  s["provenance"] = {{"talkbench", "0.1.0"}};
  return s;
}

TEST(Tables, FormatValueFourSignificantDigits) {
  EXPECT_EQ(format_value(1.23456), "1.235");
  EXPECT_EQ(format_value(12.3456), "12.35");
  EXPECT_EQ(format_value(0.0123456), "0.01235");
  EXPECT_EQ(format_value(0.5), "0.5000");
  EXPECT_EQ(format_value(1234.5), "1234");  // round-half-even of the binary value
  EXPECT_EQ(format_value(2.5e-5), "2.500e-05");
  EXPECT_EQ(format_value(0.0), "0");
  EXPECT_EQ(format_value(std::nan("")), "no value");
  EXPECT_EQ(format_value(0.09999999), "0.1000");  // the carry does not add a fifth digit
  EXPECT_EQ(format_value(9.99996), "10.00");
  EXPECT_EQ(format_value(-0.0999996), "-0.1000");  // an aggregate over nothing, never "0"
}

TEST(Tables, BestRespectsDirections) {
  const json s = hand_made_summary();
  EXPECT_EQ(best_methods(s, "d_ver"), std::vector<std::string>{"B"});
  // fdd has no "direction" field: the registry says closer_to_zero, so -0.05 beats 0.2.
  EXPECT_EQ(metric_direction(s, "fdd"), "closer_to_zero");
  EXPECT_EQ(best_methods(s, "fdd"), std::vector<std::string>{"A"});
  // 3.00001 and 3.0 both print as 3.000: a tie, both bold.
  EXPECT_EQ(best_methods(s, "lip_max_mm"), (std::vector<std::string>{"A", "B"}));
  EXPECT_TRUE(best_methods(s, "d_close_0").empty());
}

TEST(Tables, ExplicitDirectionWins) {
  json s = hand_made_summary();
  s["methods"]["A"]["metrics"]["d_ver"]["direction"] = "closer_to_zero";
  s["methods"]["A"]["metrics"]["d_ver"]["mean"] = -1.1;
  EXPECT_EQ(best_methods(s, "d_ver"), std::vector<std::string>{"A"});
}

TEST(Tables, GroupsSplitPaperAndPeerMetrics) {
  const auto groups = table_groups(hand_made_summary());
  ASSERT_EQ(groups.size(), 2u);
  EXPECT_EQ(groups[0].title, "Paper metrics");
  EXPECT_EQ(groups[0].metrics, (std::vector<std::string>{"d_ver", "lip_max_mm"}));
  EXPECT_EQ(groups[1].metrics, std::vector<std::string>{"fdd"});
}

TEST(Tables, MarkdownBoldsBestPerColumn) {
  const std::string md = markdown_tables(hand_made_summary());
  EXPECT_NE(md.find("| B | **1.200** [1.100, 1.300] | **3.000** [2.900, 3.100] |"), std::string::npos) << md;
  EXPECT_NE(md.find("| A | 1.500 [1.400, 1.600] | **3.000** [2.900, 3.100] |"), std::string::npos) << md;
  EXPECT_NE(md.find("| A | **-0.05000** [-0.1000, 0] |"), std::string::npos) << md;
  EXPECT_NE(md.find("| method | d_ver ↓ | lip_max_mm ↓ |"), std::string::npos) << md;
  EXPECT_NE(md.find("| method | fdd →0 |"), std::string::npos);
  EXPECT_NE(md.find("Units: d_ver in cm (m x 100); lip_max_mm in mm."), std::string::npos);
  EXPECT_NE(md.find("Units: fdd in m^2."), std::string::npos);
}

TEST(Tables, LatexIsBooktabsWithBold) {
  const std::string tex = latex_tables(hand_made_summary());
  EXPECT_NE(tex.find("\\toprule"), std::string::npos);
  EXPECT_NE(tex.find("\\midrule"), std::string::npos);
  EXPECT_NE(tex.find("\\bottomrule"), std::string::npos);
  EXPECT_NE(tex.find("B & \\textbf{1.200} & \\textbf{3.000} \\\\"), std::string::npos) << tex;
  EXPECT_NE(tex.find("A & 1.500 & \\textbf{3.000} \\\\"), std::string::npos) << tex;
  EXPECT_NE(tex.find("$d_{\\mathrm{ver}}$ $\\downarrow$"), std::string::npos);
  EXPECT_NE(tex.find("FDD $\\rightarrow 0$"), std::string::npos);
  EXPECT_EQ(latex_escape("a_b & 5%"), "a\\_b \\& 5\\%");
  EXPECT_NE(tex.find("\\small cm (m $\\times$ 100)"), std::string::npos) << tex;
  EXPECT_NE(tex.find("\\small m$^{2}$"), std::string::npos);
  json s = hand_made_summary();
  s["methods"]["A"]["metrics"]["fdd"]["mean"] = 2.5e-5;
  EXPECT_NE(latex_tables(s).find("$2.500 \\times 10^{-5}$"), std::string::npos);
}

TEST(Tables, CsvShape) {
  const std::string csv = csv_table(hand_made_summary());
  std::istringstream in(csv);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "table,method,metric,unit,direction,mean,std,median,ci_low,ci_high,n,best");
  std::vector<std::string> rows;
  while (std::getline(in, line)) rows.push_back(line);
  ASSERT_EQ(rows.size(), 6u);  // 2 methods x 3 metrics
  EXPECT_EQ(rows[0], "Paper metrics,A,d_ver,cm (m x 100),lower,1.5,0.1,1.5,1.4,1.6,4,0");
  EXPECT_EQ(rows[1], "Paper metrics,B,d_ver,cm (m x 100),lower,1.2,0.1,1.2,1.1,1.3,4,1");
  EXPECT_EQ(rows[4], "Peer-convention metrics,A,fdd,m^2,closer_to_zero,-0.05,0.1,-0.05,-0.1,0,4,1");
}

TEST(Tables, ComparisonsMarkNoise) {
  const std::string md = comparisons_markdown(hand_made_summary());
  EXPECT_NE(md.find("| A - B | 0.3000 [0.2000, 0.4000] | 0 [-0.1000, 0.1000] (noise) |"), std::string::npos) << md;
  EXPECT_TRUE(within_noise(json{{"ci95", {-0.1, 0.1}}}));
  EXPECT_FALSE(within_noise(json{{"ci95", {0.1, 0.2}}}));
  EXPECT_TRUE(within_noise(json{{"ci95", {0.0, 0.2}}}));  // touching 0 is noise
}

TEST(Tables, MalformedSummaryNamesTheField) {
  json s = hand_made_summary();
  s["methods"]["A"]["metrics"]["d_ver"].erase("mean");
  try {
    markdown_tables(s);
    FAIL() << "expected FormatError";
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("methods.A.metrics.d_ver"), std::string::npos) << e.what();
  }
  EXPECT_THROW(markdown_tables(json::array()), FormatError);
  json t = hand_made_summary();
  t["methods"]["B"]["metrics"]["d_ver"]["ci95"] = {1.0};
  EXPECT_THROW(csv_table(t), FormatError);
}

TEST(PaperTables, EmbeddedFileIsWellFormed) {
  const json& p = paper_tables();
  EXPECT_TRUE(p.at("tables").is_array());
  EXPECT_TRUE(p.at("missing").is_array());
  // Every table the issue names is either transcribed or listed as missing.
  for (const char* id : {"baseline_comparison", "imitator_comparison", "ablation_losses_vocaset",
                         "ablation_losses_biwi", "ablation_stage2_from_scratch"}) {
    bool found = false;
    for (const auto& t : p.at("tables")) found |= t.at("id") == id;
    for (const auto& m : p.at("missing")) found |= m.at("id") == id;
    EXPECT_TRUE(found) << id;
  }
}

json paper_with_one_table() {
  json p = {{"tables", json::array()}, {"missing", json::array()}};
  p["tables"].push_back({{"id", "t1"},
                         {"label", "tab:t1"},
                         {"number", "Table 9"},
                         {"caption", "test table"},
                         {"dataset", "vocaset"},
                         {"split", "vocaset-faceformer"},
                         {"part", "test"},
                         {"columns", {{{"metric", "d_ver"}}, {{"metric", "d_close_0"}}}},
                         {"rows", {{{"method", "Paper method"}, {"values", {{"d_ver", 0.5}, {"d_close_0", 0.25}}}}}}});
  return p;
}

TEST(PaperTables, MatchNeedsSameDatasetSplitPartAndMetric) {
  const json p = paper_with_one_table();
  check_paper_tables(p, "test");
  RunTask task{"vocaset", false, "vocaset-faceformer", "test", {"d_ver"}};
  auto m = matching_paper_tables(p, task);
  ASSERT_EQ(m.size(), 1u);
  EXPECT_EQ(m[0].at("columns").size(), 1u);  // d_close_0 is not in the run
  task.part = "val";
  EXPECT_TRUE(matching_paper_tables(p, task).empty());
  task.part = "test";
  task.synthetic = true;
  EXPECT_TRUE(matching_paper_tables(p, task).empty());
  task.synthetic = false;
  task.family = "biwi";
  EXPECT_TRUE(matching_paper_tables(p, task).empty());
  EXPECT_EQ(dataset_family("vocaset-original"), "vocaset");
  EXPECT_EQ(dataset_family("biwi-raw"), "biwi");
}

TEST(PaperTables, ShownBesideReproducedOrApartOnSynthetic) {
  const json p = paper_with_one_table();
  json s = hand_made_summary();
  s["run"] = {{"dataset", {{"layout", "vocaset"}, {"synthetic", false}}}, {"split", "vocaset-faceformer"}, {"part", "test"}};
  const std::string md = paper_markdown(p, s);
  EXPECT_NE(md.find("| Paper method | paper | 0.5000 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| B | this run | 1.200 |"), std::string::npos) << md;
  s["run"]["dataset"]["synthetic"] = true;
  const std::string syn = paper_markdown(p, s);
  EXPECT_NE(syn.find("Paper's numbers (not comparable: real VOCAset)"), std::string::npos);
  EXPECT_EQ(syn.find("this run"), std::string::npos);
}

TEST(PaperTables, MalformedIsRefused) {
  json p = paper_with_one_table();
  p["tables"][0]["rows"][0]["values"]["d_ver"] = "0.5";
  EXPECT_THROW(check_paper_tables(p, "p.json"), FormatError);
  json q = paper_with_one_table();
  q["tables"][0].erase("split");
  EXPECT_THROW(check_paper_tables(q, "p.json"), FormatError);
}

TEST(Report, WritesEveryFileFromSummary) {
  testing::TempDir dir;
  json s = hand_made_summary();
  s["methods"]["B"]["simulation"] = "sim: lag 2 frames";
  s["run"] = {{"dataset", {{"layout", "vocaset"}, {"dir", "/c"}, {"synthetic", true}}},
              {"split", "all"},
              {"part", "all"},
              {"notes", {"closures from geometry <b>"}}};
  write_file_atomic(dir / "summary.json", s.dump());
  write_run_reports(dir.path());
  for (const char* f : {"tables.md", "tables.tex", "tables.csv", "report.html"})
    EXPECT_TRUE(std::filesystem::exists(dir / f)) << f;
  const std::string html = read_file(dir / "report.html");
  EXPECT_NE(html.find("<td class=\"best\">1.200"), std::string::npos);
  EXPECT_NE(html.find("closures from geometry &lt;b&gt;"), std::string::npos);  // escaped
  EXPECT_NE(html.find("simulation</span>"), std::string::npos);
  EXPECT_NE(html.find("Paper's numbers (not comparable: real VOCAset)"), std::string::npos);
  EXPECT_NE(html.find("class=\"noise\""), std::string::npos);
  EXPECT_NE(html.find("no prediction"), std::string::npos);  // the skipped item
  const std::string md = read_file(dir / "tables.md");
  EXPECT_NE(md.find("- **B**: sim: lag 2 frames"), std::string::npos) << md;
}

TEST(Report, MissingSummaryIsAnIoError) {
  testing::TempDir dir;
  EXPECT_THROW(write_run_reports(dir.path()), IoError);
  write_file_atomic(dir / "summary.json", "{not json");
  EXPECT_THROW(write_run_reports(dir.path()), FormatError);
}

}  // namespace
}  // namespace tb
