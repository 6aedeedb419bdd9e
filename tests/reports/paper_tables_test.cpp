#include "reports/paper_tables.h"

#include <gtest/gtest.h>

#include <fstream>
#include <functional>
#include <map>
#include <regex>
#include <sstream>

#include "core/error.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

using nlohmann::json;

// ---- a small reader of the paper's LaTeX tables, independent of the code under test ----

// The paper's LaTeX source: ../shared/paper next to ../shared/assets; empty when absent.
std::filesystem::path paper_source() {
  const std::filesystem::path assets = testing::shared_assets_dir();
  const std::filesystem::path shared =
      assets.empty() ? testing::source_dir().parent_path() / "shared" : assets.parent_path();
  const std::filesystem::path file = shared / "paper" / "000_e9630611bce3a99e.txt";
  return std::filesystem::exists(file) ? file : std::filesystem::path();
}

std::string read_text(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// Each line cut at its first unescaped '%'.
std::string strip_comments(const std::string& tex) {
  std::istringstream in(tex);
  std::string line, out;
  while (std::getline(in, line)) {
    for (std::size_t i = 0; i < line.size(); ++i) {
      if (line[i] == '%' && (i == 0 || line[i - 1] != '\\')) {
        line.resize(i);
        break;
      }
    }
    out += line + "\n";
  }
  return out;
}

std::string trim(std::string s) {
  const auto b = s.find_first_not_of(" \t\n");
  if (b == std::string::npos) return "";
  return s.substr(b, s.find_last_not_of(" \t\n") - b + 1);
}

// The text of the brace group that opens at tex[open] == '{'.
std::string brace_group(const std::string& tex, std::size_t open) {
  int depth = 0;
  for (std::size_t i = open; i < tex.size(); ++i) {
    if (tex[i] == '{') ++depth;
    if (tex[i] == '}' && --depth == 0) return tex.substr(open + 1, i - open - 1);
  }
  return "";
}

struct Cell {
  std::string text;  // markup removed: "Cudeiro* et al.", "d_close_2", "0.048"
  bool bold = false;
  std::string cite;      // the \cite key, if any
  std::string multirow;  // the text of a \multirow, if any
  int multirow_rows = 0;
};

Cell read_cell(std::string s) {
  Cell c;
  c.bold = s.find("\\textbf{") != std::string::npos;
  std::smatch m;
  if (std::regex_search(s, m, std::regex(R"(\\cite\{([^}]*)\})"))) c.cite = m[1];
  s = std::regex_replace(s, std::regex(R"(~?\\cite\{[^}]*\})"), "");
  if (std::regex_search(s, m, std::regex(R"(\\multirow\{(\d+)\}\{[^}]*\}\{([^}]*)\})"))) {
    c.multirow_rows = std::stoi(m[1]);
    c.multirow = m[2];
    s = std::regex_replace(s, std::regex(R"(\\multirow\{\d+\}\{[^}]*\}\{[^}]*\})"), "");
  }
  s = std::regex_replace(s, std::regex(R"(\\multicolumn\{[^}]*\}\{[^}]*\}\{([^}]*)\})"), "$1");
  s = std::regex_replace(s, std::regex(R"(\$\^\*\$)"), "*");
  s = std::regex_replace(s, std::regex(R"(\\etal)"), "et al.");
  s = std::regex_replace(s, std::regex(R"(\\sigma)"), "sigma");
  s = std::regex_replace(s, std::regex(R"(\\_)"), "_");
  s = std::regex_replace(s, std::regex(R"(\\text(bf|tt|it)\{)"), "");
  s = std::regex_replace(s, std::regex(R"([{}$])"), "");
  s = std::regex_replace(s, std::regex("~"), " ");
  s = std::regex_replace(s, std::regex(R"(\s+)"), " ");
  c.text = trim(s);
  return c;
}

struct LatexTable {
  std::string caption;
  std::string number;               // "Table 2", "Appx.2"
  std::vector<std::string> header;  // the column names after the row-name column
  struct Row {
    Cell name;
    std::string condition;  // the \multirow text that covers the row
    std::vector<Cell> cells;
  };
  std::vector<Row> rows;
};

// The printed number of every labelled table: table and wraptable environments
// counted in order, the counter reset (and "Appx." prefixed) by the appendix.
std::map<std::string, std::string> table_numbers(const std::string& tex) {
  std::map<std::string, std::string> out;
  std::istringstream in(strip_comments(tex));
  std::string line, prefix = "Table ";
  int n = 0;
  while (std::getline(in, line)) {
    if (line.find("\\begin{table}") != std::string::npos || line.find("\\begin{wraptable}") != std::string::npos) ++n;
    if (line.find("\\setcounter{table}{0}") != std::string::npos) n = 0;
    if (line.find("\\renewcommand{\\thetable}{Appx.") != std::string::npos) prefix = "Appx.";
    std::smatch m;
    if (std::regex_search(line, m, std::regex(R"(\\label\{(tab:[^}]*)\})"))) out[m[1]] = prefix + std::to_string(n);
  }
  return out;
}

LatexTable read_table(const std::string& raw, const std::string& label) {
  const std::string tex = strip_comments(raw);
  LatexTable t;
  const std::size_t at = tex.find("\\label{" + label + "}");
  if (at == std::string::npos) return t;
  const std::size_t cap = tex.rfind("\\caption{", at);
  t.caption = read_cell(brace_group(tex, cap + 8)).text;
  t.number = table_numbers(raw)[label];
  const std::size_t begin = tex.rfind("\\begin{tabular}", at);
  const std::size_t body = tex.find('\n', begin) + 1;
  const std::string rows = tex.substr(body, tex.find("\\end{tabular}", body) - body);
  std::vector<std::string> lines;
  for (std::size_t from = 0;;) {
    const std::size_t to = rows.find("\\\\", from);
    lines.push_back(rows.substr(from, to == std::string::npos ? std::string::npos : to - from));
    if (to == std::string::npos) break;
    from = to + 2;
  }
  std::string condition;
  int condition_left = 0;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    std::string line = std::regex_replace(lines[i], std::regex(R"(\\hline|\\cline\{[^}]*\})"), "");
    if (trim(line).empty()) continue;
    std::vector<Cell> cells;
    std::size_t from = 0;
    for (std::size_t amp; (amp = line.find('&', from)) != std::string::npos; from = amp + 1)
      cells.push_back(read_cell(line.substr(from, amp - from)));
    cells.push_back(read_cell(line.substr(from)));
    if (t.header.empty()) {
      for (std::size_t k = 1; k < cells.size(); ++k) t.header.push_back(cells[k].text);
      continue;
    }
    LatexTable::Row row{cells[0], "", {}};
    for (std::size_t k = 1; k < cells.size(); ++k) {
      if (!cells[k].multirow.empty()) {
        condition = cells[k].multirow;
        condition_left = cells[k].multirow_rows;
      } else if (k < t.header.size() + 1 && !cells[k].text.empty()) {
        row.cells.push_back(cells[k]);
      }
    }
    if (condition_left > 0) {
      row.condition = condition;
      --condition_left;
    }
    t.rows.push_back(row);
  }
  return t;
}

// Every difference between a table of paper_tables.json and the LaTeX table.
std::vector<std::string> differences(const json& t, const LatexTable& tex) {
  std::vector<std::string> out;
  auto differ = [&](const std::string& what, const std::string& json_text, const std::string& tex_text) {
    if (json_text != tex_text) out.push_back(what + ": json \"" + json_text + "\", source \"" + tex_text + "\"");
  };
  differ("caption", t.value("caption", ""), tex.caption);
  differ("number", t.value("number", ""), tex.number);
  const json& cols = t.at("columns");
  // A trailing "Condition" header is the \multirow column, not a metric.
  std::vector<std::string> header = tex.header;
  if (!header.empty() && header.back() == "Condition") header.pop_back();
  differ("column count", std::to_string(cols.size()), std::to_string(header.size()));
  for (std::size_t k = 0; k < cols.size() && k < header.size(); ++k)
    differ("column " + std::to_string(k), cols[k].value("paper_name", ""), header[k]);
  differ("row count", std::to_string(t.at("rows").size()), std::to_string(tex.rows.size()));
  for (std::size_t i = 0; i < t.at("rows").size() && i < tex.rows.size(); ++i) {
    const json& r = t.at("rows")[i];
    const auto& s = tex.rows[i];
    const std::string where = "row " + std::to_string(i);
    differ(where + " method", r.value("method", ""), s.name.text);
    differ(where + " cite", r.value("cite", ""), s.name.cite);
    const std::string cond = r.contains("condition") ? t.at("conditions").value(r.value("condition", ""), "?") : "";
    differ(where + " condition", cond, s.condition);
    differ(where + " cell count", std::to_string(cols.size()), std::to_string(s.cells.size()));
    for (std::size_t k = 0; k < cols.size() && k < s.cells.size(); ++k) {
      const std::string metric = cols[k].at("metric");
      const auto v = r.at("values").find(metric);
      differ(where + " " + metric, v == r.at("values").end() ? "-" : paper_value_text(v->get<double>(), cols[k]),
             s.cells[k].text);
      bool bold = false;
      for (const auto& b : r.value("bold", json::array())) bold |= b == metric;
      differ(where + " " + metric + " bold", bold ? "bold" : "plain", s.cells[k].bold ? "bold" : "plain");
    }
  }
  return out;
}

const json& table_by_id(const json& paper, const std::string& id) {
  for (const auto& t : paper.at("tables"))
    if (t.at("id") == id) return t;
  throw std::runtime_error("no table " + id);
}

#define TB_PAPER_OR_SKIP(var)                                                               \
  const std::filesystem::path var##_path = paper_source();                                  \
  if (var##_path.empty()) GTEST_SKIP() << "the paper's source (../shared/paper) is absent"; \
  const std::string var = read_text(var##_path)

// ---- the reader itself, on a snippet (no shared files needed) ----

TEST(PaperSourceReader, ReadsCellsNamesBoldAndConditions) {
  const std::string tex = R"(
\begin{table}[H]
\caption{\textbf{A caption with~\cite{key}.}}
\begin{tabular}{rccl}
%\hline
\multicolumn{1}{c}{Method} & $d\_{ver}$ & $lip $~(mm) & Condition \\ \hline
Cudeiro$^*$~\etal~\cite{cudeiro2019capture} & 0.081 & \textbf{4.30} & \multirow{2}{*}{Fixed identity} \\ %\hline
\textit{wei}\texttt{$\_$ver} & 0.061 & 4.50 \\\hline
Ours & 0.062 & 3.17 \\ \hline
\end{tabular}
\label{tab:x}
\end{table}
)";
  const LatexTable t = read_table(tex, "tab:x");
  EXPECT_EQ(t.caption, "A caption with.");
  EXPECT_EQ(t.number, "Table 1");
  EXPECT_EQ(t.header, (std::vector<std::string>{"d_ver", "lip (mm)", "Condition"}));
  ASSERT_EQ(t.rows.size(), 3u);
  EXPECT_EQ(t.rows[0].name.text, "Cudeiro* et al.");
  EXPECT_EQ(t.rows[0].name.cite, "cudeiro2019capture");
  EXPECT_EQ(t.rows[0].condition, "Fixed identity");
  ASSERT_EQ(t.rows[0].cells.size(), 2u);
  EXPECT_EQ(t.rows[0].cells[1].text, "4.30");
  EXPECT_TRUE(t.rows[0].cells[1].bold);
  EXPECT_FALSE(t.rows[0].cells[0].bold);
  EXPECT_EQ(t.rows[1].name.text, "wei_ver");
  EXPECT_EQ(t.rows[1].condition, "Fixed identity");
  EXPECT_EQ(t.rows[2].condition, "");  // the \multirow covers two rows
}

// ---- the transcription against the paper's source ----

TEST(PaperSource, EveryLabelledTableMatchesTheLatexCellByCell) {
  TB_PAPER_OR_SKIP(tex);
  const json& paper = paper_tables();
  for (const char* id :
       {"baseline_comparison", "imitator_comparison", "ablation_losses_vocaset", "ablation_losses_biwi"}) {
    const json& t = table_by_id(paper, id);
    const LatexTable s = read_table(tex, t.at("label").get<std::string>());
    ASSERT_FALSE(s.rows.empty()) << id;
    EXPECT_EQ(differences(t, s), std::vector<std::string>{}) << id;
  }
}

TEST(PaperSource, ATypoInTheJsonIsCaught) {
  TB_PAPER_OR_SKIP(tex);
  json t = table_by_id(paper_tables(), "baseline_comparison");
  const LatexTable s = read_table(tex, "tab:baselineloss");
  t["rows"][5]["values"]["d_close_2"] = 0.049;    // CodeTalker*: the paper prints 0.048
  t["rows"][6]["bold"] = json::array({"d_ver"});  // Ours: bold on five cells, not one
  t["rows"][0]["condition"] = "optimal";          // Cudeiro et al. is a fixed-identity row
  const auto d = differences(t, s);
  ASSERT_EQ(d.size(), 6u) << ::testing::PrintToString(d);
  EXPECT_EQ(d[0], "row 0 condition: json \"Optimal identity via greedy search\", source \"Fixed identity\"");
  EXPECT_EQ(d[1], "row 5 d_close_2: json \"0.049\", source \"0.048\"");
  EXPECT_EQ(d[2], "row 6 d_lmk bold: json \"plain\", source \"bold\"");
}

TEST(PaperSource, StageTwoFromScratchMatchesTheProse) {
  TB_PAPER_OR_SKIP(tex);
  const std::string heading = "Ablation of Stage II Training From Scratch";
  const std::size_t at = tex.find(heading);
  ASSERT_NE(at, std::string::npos);
  const std::string para = tex.substr(at, tex.find("\n\n", at) - at);
  std::smatch ver, lmk, close, percent;
  ASSERT_TRUE(std::regex_search(para, ver, std::regex(R"(vertex \((\d\.\d+)\))")));
  ASSERT_TRUE(std::regex_search(para, lmk, std::regex(R"(landmark \((\d\.\d+)\))")));
  ASSERT_TRUE(std::regex_search(para, close, std::regex(R"(\((\d\.\d+)\$\\rightarrow\$(\d\.\d+)\))")));
  ASSERT_TRUE(std::regex_search(para, percent, std::regex(R"((\d+)\$\\%\$ error increase)")));
  EXPECT_NE(para.find("last row in Table \\ref{tab:loss}"), std::string::npos);

  const json& paper = paper_tables();
  const json& t = table_by_id(paper, "ablation_stage2_from_scratch");
  EXPECT_EQ(t.at("caption"), heading);
  EXPECT_TRUE(t.at("label").is_null());
  EXPECT_EQ(t.at("location"), "prose after tab:loss");
  ASSERT_EQ(t.at("rows").size(), 1u);
  const json& row = t.at("rows")[0];
  const json& cols = t.at("columns");
  EXPECT_EQ(paper_value_text(row.at("values").at("d_ver").get<double>(), cols[0]), ver[1].str());
  EXPECT_EQ(paper_value_text(row.at("values").at("d_lmk").get<double>(), cols[1]), lmk[1].str());
  EXPECT_EQ(paper_value_text(row.at("values").at("d_close_3").get<double>(), cols[2]), close[2].str());
  // The claim quotes both ends of the change and the stated percent.
  const json& check = t.at("claims")[0].at("check");
  EXPECT_EQ(paper_value_text(check.at("quoted")[0].get<double>(), cols[2]), close[1].str());
  EXPECT_EQ(paper_value_text(check.at("quoted")[1].get<double>(), cols[2]), close[2].str());
  EXPECT_EQ(check.at("percent").get<int>(), std::stoi(percent[1]));
  // "the last row in Table tab:loss" is the row the change starts from.
  const json& loss = table_by_id(paper, "ablation_losses_vocaset");
  EXPECT_EQ(check.at("from").at("row"), loss.at("rows").back().at("method"));
}

TEST(PaperSource, TheLossAblationsPercentMatchesTheProse) {
  TB_PAPER_OR_SKIP(tex);
  std::smatch m;
  ASSERT_TRUE(std::regex_search(tex, m, std::regex(R"(approximate \$(\d+)\\%\$ reduction on the mouth closure)")));
  const json& check = table_by_id(paper_tables(), "ablation_losses_vocaset").at("claims")[1].at("check");
  EXPECT_EQ(check.at("percent").get<int>(), -std::stoi(m[1]));
  // The VOCAset ablation is on validation data; the baseline comparison on a test set.
  EXPECT_NE(tex.find("Results are averaged on the VOCA validation data."), std::string::npos);
  EXPECT_EQ(table_by_id(paper_tables(), "ablation_losses_vocaset").at("part"), "val");
}

// ---- the embedded file without the source ----

TEST(PaperTablesFile, HoldsTheFiveTablesAndNothingMissing) {
  const json& p = paper_tables();
  EXPECT_TRUE(p.at("missing").empty());
  ASSERT_EQ(p.at("tables").size(), 5u);
  const std::map<std::string, std::pair<std::size_t, std::size_t>> shape = {{"baseline_comparison", {7, 7}},
                                                                            {"imitator_comparison", {2, 7}},
                                                                            {"ablation_losses_vocaset", {4, 3}},
                                                                            {"ablation_losses_biwi", {3, 3}},
                                                                            {"ablation_stage2_from_scratch", {1, 3}}};
  for (const auto& [id, rc] : shape) {
    const json& t = table_by_id(p, id);
    EXPECT_EQ(t.at("rows").size(), rc.first) << id;
    EXPECT_EQ(t.at("columns").size(), rc.second) << id;
    EXPECT_FALSE(t.value("units", "").empty()) << id;
  }
  // A few cells, typed from the paper's printed tables.
  const json& base = table_by_id(p, "baseline_comparison");
  EXPECT_EQ(base.at("label"), "tab:baselineloss");
  EXPECT_EQ(base.at("rows")[5].at("method"), "CodeTalker*");
  EXPECT_EQ(base.at("rows")[5].at("condition"), "optimal");
  EXPECT_EQ(base.at("rows")[5].at("values").at("d_close_2"), 0.048);
  EXPECT_EQ(base.at("rows")[0].at("values").at("lip_max_mm"), 4.84);
  EXPECT_EQ(base.at("columns")[2].at("paper_name"), "lip (mm)");
  EXPECT_EQ(base.at("columns")[2].at("unit"), "mm");
  EXPECT_EQ(table_by_id(p, "imitator_comparison").at("rows")[1].at("values").at("lip_max_mm"), 2.58);
  EXPECT_EQ(table_by_id(p, "ablation_losses_vocaset").at("rows")[3].at("values").at("d_lmk"), 0.185);
  EXPECT_EQ(table_by_id(p, "ablation_losses_biwi").at("rows")[1].at("values").at("d_ver"), 0.15);
  EXPECT_EQ(table_by_id(p, "ablation_losses_biwi").at("part"), "unstated");
  EXPECT_EQ(table_by_id(p, "ablation_stage2_from_scratch").at("rows")[0].at("values").at("d_close_3"), 0.060);
  // As printed: trailing zeros kept.
  EXPECT_EQ(paper_value_text(4.5, base.at("columns")[2]), "4.50");
  EXPECT_EQ(paper_value_text(0.07, base.at("columns")[4]), "0.070");
}

TEST(PaperTablesFile, InconsistenciesAreTheThreeFoundInThePaper) {
  const json inc = paper_inconsistencies(paper_tables());
  ASSERT_EQ(inc.size(), 3u) << inc.dump(1);
  // Against the fixed-identity baselines the text claims improvements on mouth closures too.
  EXPECT_EQ(inc[0].at("table"), "baseline_comparison");
  EXPECT_EQ(inc[0].at("check"), "ours_beats_fixed_baselines");
  EXPECT_EQ(inc[0].at("findings"), json({"d_close_2: Ours 0.070 is not below CodeTalker 0.051",
                                         "d_close_1: Ours 0.075 is not below CodeTalker 0.074"}));
  EXPECT_EQ(inc[0].at("cells")[1],
            json({{"table", "baseline_comparison"}, {"row", "CodeTalker"}, {"metric", "d_close_2"}, {"value", 0.051}}));
  // A bold cell that is not its column's best.
  EXPECT_EQ(inc[1].at("table"), "ablation_losses_vocaset");
  EXPECT_EQ(inc[1].at("check"), "bold_is_best");
  EXPECT_EQ(inc[1].at("findings"), json({"d_lmk: Lap-Mod 0.185 is bold, but wei_ver_lmk 0.183 is lower"}));
  // "Consistent improvements" on BIWI, but the weighting mask raises d_ver.
  EXPECT_EQ(inc[2].at("table"), "ablation_losses_biwi");
  EXPECT_EQ(inc[2].at("check"), "each_term_improves");
  EXPECT_EQ(inc[2].at("findings"), json({"d_ver: wei_ver 0.15 is not at or below ver_only 0.14"}));
  // The starred rows are never worse on d_ver than their fixed-identity rows: that check holds.
  for (const auto& pc : check_paper_numbers(paper_tables())) {
    if (pc.check == "search_minimises_d_ver" || pc.check == "closure_window" ||
        pc.check == "closure_doubles_without_stage1" || pc.check == "landmark_loss_cuts_closure_35") {
      EXPECT_TRUE(pc.findings.empty()) << pc.check;
    }
  }
}

// ---- the checks on made-up tables ----

json made_up_paper() {
  json t = {
      {"id", "t"},
      {"label", "tab:t"},
      {"number", "Table 9"},
      {"caption", "made up"},
      {"dataset", "vocaset"},
      {"split", "vocaset-faceformer"},
      {"part", "test"},
      {"conditions", {{"fixed", "Fixed"}, {"optimal", "Searched"}}},
      {"columns",
       {{{"metric", "d_ver"}, {"decimals", 3}},
        {{"metric", "d_close_0"}, {"decimals", 3}},
        {{"metric", "d_close_1"}, {"decimals", 3}},
        {{"metric", "fdd"}, {"decimals", 2}}}},
      {"rows",
       {{{"method", "A"},
         {"cite", "a"},
         {"condition", "fixed"},
         {"values", {{"d_ver", 0.080}, {"d_close_0", 0.20}, {"d_close_1", 0.25}, {"fdd", -0.10}}}},
        {{"method", "A*"},
         {"cite", "a"},
         {"condition", "optimal"},
         {"values", {{"d_ver", 0.082}, {"d_close_0", 0.20}, {"d_close_1", 0.10}, {"fdd", 0.30}}},
         {"bold", {"fdd"}}},
        {{"method", "Ours"},
         {"values", {{"d_ver", 0.060}, {"d_close_0", 0.15}, {"d_close_1", 0.12}}},
         {"bold", {"d_ver", "d_close_0"}}}}},
      {"claims",
       {{{"id", "search"},
         {"where", "x"},
         {"says", "searched is not worse on d_ver"},
         {"check",
          {{"kind", "pairs"}, {"left", "optimal"}, {"relation", "<="}, {"right", "fixed"}, {"metrics", {"d_ver"}}}}},
        {{"id", "best"},
         {"where", "x"},
         {"says", "Ours is best"},
         {"check",
          {{"kind", "row_vs_rows"},
           {"row", "Ours"},
           {"relation", "<"},
           {"against", json::object()},
           {"metrics", {"d_ver", "d_close_1"}}}}},
        {{"id", "steps"},
         {"where", "x"},
         {"says", "each row improves"},
         {"check",
          {{"kind", "sequence"}, {"rows", {"A", "A*", "Ours"}}, {"relation", "<="}, {"metrics", {"d_close_0"}}}}},
        {{"id", "half"},
         {"where", "x"},
         {"says", "Ours halves A's d_close_1 (0.25 to 0.12)"},
         {"check",
          {{"kind", "relative_change"},
           {"from", {{"row", "A"}}},
           {"to", {{"row", "Ours"}}},
           {"metric", "d_close_1"},
           {"percent", -50},
           {"quoted", {0.25, 0.13}}}}}}}};
  return {{"tables", json::array({t})}, {"missing", json::array()}};
}

TEST(PaperChecks, EachKindFindsItsViolations) {
  const json p = made_up_paper();
  check_paper_tables(p, "test");
  const auto checks = check_paper_numbers(p);
  ASSERT_EQ(checks.size(), 6u);  // four claims, then bold_is_best and closure_window
  EXPECT_EQ(checks[0].check, "search");
  EXPECT_EQ(checks[0].where, "Table 9 (tab:t)");
  EXPECT_EQ(checks[0].findings, std::vector<std::string>{"d_ver: A* 0.082 is not at or below A 0.080"});
  EXPECT_EQ(checks[1].findings, std::vector<std::string>{"d_close_1: Ours 0.120 is not below A* 0.100"});
  EXPECT_TRUE(checks[2].findings.empty());  // 0.20, 0.20, 0.15: ties are allowed by <=
  // -52% is not about -50%, and 0.13 is not the printed 0.12.
  EXPECT_EQ(checks[3].findings,
            (std::vector<std::string>{"d_close_1: A 0.250 to Ours 0.120 is -52.0%, not about -50%",
                                      "d_close_1: the text quotes 0.130 where the table prints Ours 0.120"}));
  // fdd is best closer to zero: A's -0.10 beats A*'s bold 0.30.
  EXPECT_EQ(checks[4].check, "bold_is_best");
  EXPECT_EQ(checks[4].findings, std::vector<std::string>{"fdd: A* 0.30 is bold, but A -0.10 is closer to zero"});
  EXPECT_EQ(checks[5].check, "closure_window");
  EXPECT_EQ(checks[5].findings, std::vector<std::string>{"A: d_close_1 0.250 is above d_close_0 0.200"});
  EXPECT_EQ(paper_inconsistencies(p).size(), 5u);
}

TEST(PaperChecks, MalformedClaimsAndTablesAreRefused) {
  auto refused = [](const std::function<void(json&)>& edit) {
    json p = made_up_paper();
    edit(p);
    try {
      check_paper_tables(p, "p.json");
    } catch (const FormatError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(refused([](json& p) { p["tables"][0]["claims"][0]["check"]["kind"] = "ratio"; }).find("unknown check kind"),
            std::string::npos);
  EXPECT_NE(refused([](json& p) { p["tables"][0]["claims"][1]["check"]["row"] = "Our"; }).find("no row \"Our\""),
            std::string::npos);
  EXPECT_NE(refused([](json& p) { p["tables"][0]["claims"][0]["check"]["left"] = "best"; }).find("no condition"),
            std::string::npos);
  EXPECT_NE(refused([](json& p) { p["tables"][0]["claims"][0]["check"]["relation"] = "=="; }).find("relation"),
            std::string::npos);
  EXPECT_NE(refused([](json& p) { p["tables"][0]["claims"][0]["check"]["cites"] = {"b"}; }).find("no pair"),
            std::string::npos);
  EXPECT_NE(refused([](json& p) {
              p["tables"][0]["claims"][1]["check"]["against"] = {{"condition", "optimal"}, {"rows", {"A"}}};
            }).find("selects no row"),
            std::string::npos);
  EXPECT_NE(refused([](json& p) { p["tables"][0]["columns"][0]["metric"] = "d_vr"; }).find("unknown metric"),
            std::string::npos);
  EXPECT_NE(refused([](json& p) { p["tables"][0]["rows"][2]["bold"] = {"fdd"}; }).find("bold cell"), std::string::npos);
  EXPECT_NE(refused([](json& p) { p["tables"][0]["rows"][0]["condition"] = "greedy"; }).find("condition"),
            std::string::npos);
  EXPECT_NE(refused([](json& p) { p["tables"][0].erase("label"); }).find("label"), std::string::npos);
  EXPECT_NE(refused([](json& p) { p["tables"][0]["columns"][0]["decimals"] = 2.5; }).find("decimals"),
            std::string::npos);
  EXPECT_EQ(refused([](json& p) {
              p["tables"][0]["label"] = nullptr;
              p["tables"][0]["location"] = "prose after tab:t";
            }),
            "");
}

// ---- the report's paper section ----

json summary_on(const std::string& layout, bool synthetic, const std::string& split, const std::string& part) {
  json s;
  for (const char* m : {"ours", "faceformer"}) {
    s["methods"][m]["metrics"]["d_ver"] = {{"mean", 0.5},        {"std", 0.1}, {"median", 0.5},
                                           {"ci95", {0.4, 0.6}}, {"n", 4},     {"unit", "cm (m x 100)"}};
    s["methods"][m]["n_sequences"] = 4;
    s["methods"][m]["skipped"] = json::array();
  }
  s["method_order"] = {"ours", "faceformer"};
  s["run"] = {{"dataset", {{"layout", layout}, {"synthetic", synthetic}}}, {"split", split}, {"part", part}};
  return s;
}

TEST(PaperSection, SyntheticShowsAllFiveTablesApartWithTheInconsistencies) {
  const json& p = paper_tables();
  const std::string md = paper_markdown(p, summary_on("vocaset", true, "all", "all"));
  EXPECT_NE(md.find("## Paper's numbers (not comparable: real VOCAset)"), std::string::npos);
  EXPECT_EQ(md.find("this run"), std::string::npos);
  for (const char* title : {"### The paper's Table 2 (tab:baselineloss): Quantitative evaluations with the baselines.",
                            "### The paper's Table 3 (tab:baselineloss2): Quantitative evaluations with Imitator.",
                            "### The paper's Table 1 (tab:loss): Ablations over various loss terms.",
                            "### The paper's Appx.2 (tab:lossbiwi): Ablations over various loss terms on BIWI.",
                            "### The paper's prose after tab:loss: Ablation of Stage II Training From Scratch"})
    EXPECT_NE(md.find(title), std::string::npos) << title;
  EXPECT_NE(md.find("| CodeTalker* | Optimal identity via greedy search | paper | 0.079 | 0.271 | 4.29 | 0.034 | "
                    "**0.048** | **0.067** | 0.147 |"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("| Lap-Mod | paper | 0.061 | **0.185** | **0.030** |"), std::string::npos);
  EXPECT_NE(md.find("| Stage II from scratch | paper | 0.058 | 0.183 | 0.060 |"), std::string::npos);
  EXPECT_NE(md.find("Columns (this harness's name = the paper's): d_ver = d_ver, d_lmk = d_lmk, lip_max_mm = lip (mm), "
                    "d_sigma = d_sigma, d_close_2 = d_close_2, d_close_1 = d_close_1, d_close_0 = d_close_0. Column "
                    "units: not stated (VOCAset scaled by 100) for d_ver, d_lmk, d_sigma, d_close_2, d_close_1, "
                    "d_close_0; mm for lip_max_mm.\n"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("Units: The paper names no unit for these columns and does not say BIWI was scaled"),
            std::string::npos);
  EXPECT_NE(md.find("3 of 17 checks fail."), std::string::npos) << md;
  EXPECT_NE(md.find("  - d_ver: wei_ver 0.15 is not at or below ver_only 0.14"), std::string::npos);
  EXPECT_EQ(md.find("Not transcribed"), std::string::npos);
  const std::string html = paper_html(p, summary_on("vocaset", true, "all", "all"));
  EXPECT_NE(html.find("<td><b>0.048</b></td>"), std::string::npos);
  EXPECT_NE(html.find("the paper's Table 2 (tab:baselineloss)"), std::string::npos);
  EXPECT_NE(html.find("<li>d_lmk: Lap-Mod 0.185 is bold, but wei_ver_lmk 0.183 is lower</li>"), std::string::npos);
}

TEST(PaperSection, MatchingRunIsShownBesideTheRightTables) {
  const json& p = paper_tables();
  const std::string val = paper_markdown(p, summary_on("vocaset", false, "vocaset-paper-80-10-10", "val"));
  // tab:loss and the Stage II numbers, cut to the run's one metric.
  EXPECT_NE(val.find("| wei_ver_lmk | paper | 0.061 |\n"), std::string::npos) << val;
  EXPECT_NE(val.find("| Stage II from scratch | paper | 0.058 |\n| ours | this run | 0.5000 |"), std::string::npos);
  EXPECT_EQ(val.find("### The paper's Table 2"), std::string::npos);
  EXPECT_NE(val.find("Not beside this run (another task): Table 2 (tab:baselineloss)"), std::string::npos);
  EXPECT_NE(val.find("3 of 17 checks fail."), std::string::npos);
  const std::string test = paper_markdown(p, summary_on("vocaset-original", false, "vocaset-faceformer", "test"));
  EXPECT_NE(test.find("| CodeTalker* | Optimal identity via greedy search | paper | 0.079 |\n"), std::string::npos);
  EXPECT_NE(test.find("| faceformer |  | this run | 0.5000 |"), std::string::npos) << test;
  // BIWI's part is not stated: no BIWI run matches it.
  const std::string biwi = paper_markdown(p, summary_on("biwi", false, "ratio:80-10-10", "val"));
  EXPECT_NE(biwi.find("No transcribed table of the paper matches this task"), std::string::npos);
}

}  // namespace
}  // namespace tb
