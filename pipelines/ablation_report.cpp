// The reports of an ablation (pipelines/ablation.h): tables.md, tables.tex and
// report.html, generated from ablation.json's numbers.

#include "pipelines/ablation_report.h"

#include <cmath>

#include <fmt/format.h>

#include "core/atomic_file.h"
#include "core/input_file.h"
#include "core/json_text.h"
#include "core/strings.h"
#include "datasets/family.h"
#include "reports/gallery.h"
#include "reports/paper_tables.h"

namespace tb {

const std::vector<std::string>& ablation_metrics() {
  static const std::vector<std::string> metrics = {"d_ver", "d_lmk", "d_close_3"};
  return metrics;
}

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

const std::vector<std::string>& kMetrics = ablation_metrics();

std::string report_row_variant(const std::string& row) { return row.substr(0, row.find('=')); }
std::string row_label(const std::string& row) {
  const auto eq = row.find('=');
  return eq == std::string::npos ? row : row.substr(eq + 1);
}

std::string num(const json& v, int digits = 4) {
  if (!v.is_number()) return "-";
  const double x = v.get<double>();
  if (!std::isfinite(x)) return "-";
  return fmt::format("{:.{}g}", x, digits);
}

const json* paper_table(const std::string& id) {
  if (id.empty()) return nullptr;
  for (const auto& t : paper_tables()["tables"]) {
    if (t.value("id", "") == id) return &t;
  }
  return nullptr;
}

json paper_value(const json* table, const std::string& row, const std::string& metric) {
  if (table == nullptr) return nullptr;
  for (const auto& r : (*table)["rows"]) {
    if (r.value("method", "") == row && r["values"].contains(metric)) return r["values"][metric];
  }
  return nullptr;
}

}  // namespace

namespace {

std::string pct(const json& v) {
  if (!v.is_number() || !std::isfinite(v.get<double>())) return "-";
  return fmt::format("{:+.1f}%", 100.0 * v.get<double>());
}

std::string cell(const json& mj) {
  return fmt::format("{} [{}, {}]", num(mj["mean"]), num(mj["ci_low"]), num(mj["ci_high"]));
}

// "lower: -8.1% [-12.0%, -4.2%]" of one test.
std::string measured(const json& t) {
  return fmt::format("{}: {} [{}, {}]", t.value("direction", ""), pct(t["relative"]), pct(t["relative_low"]),
                     pct(t["relative_high"]));
}

std::string md_cell(std::string s) {
  for (char& c : s)
    if (c == '|' || c == '\n') c = ' ';
  return s;
}

// The title, the corpus and model line, the dataset's notes.
std::string intro_markdown(const json& a) {
  const bool synthetic = a["dataset"].value("synthetic", false);
  const json& ds = a["dataset"];
  const json& stats = a.value("statistics", json::object());
  std::string md =
      fmt::format("# Ablation '{}'\n\n{}\n\n", a["config"].value("name", ""), a["config"].value("description", ""));
  std::vector<std::string> val_sentences;
  for (const auto& n : ds.value("val_sentences", json::array())) val_sentences.push_back(n.dump());
  md += fmt::format(
      "Corpus: {} ({}), split {} part {}: {} validation sequences ({} subjects; sentences {}, {}) against {} in "
      "training, x {} seeds; model {}. Values are mean [95% CI] in the paper's units (scale {}); {}.\n\n",
      ds.value("layout", ""), synthetic ? "synthetic" : ds.value("dir", ""), ds.value("split", ""),
      ds.value("part", ""), ds.value("sequences", 0), ds.value("val_subjects", 0), join(val_sentences, ", "),
      ds.value("val_sentences_in_training", json::array()).empty() ? "none of them spoken by anyone in training"
                                                                   : "some of them spoken in training",
      ds.value("train_sequences", 0), a["config"]["seeds"].size(), a["model"].value("name", ""), num(ds["scale"]),
      stats.value("ci", std::string("bootstrap CIs")));
  for (const auto& n : ds.value("notes", json::array())) md += fmt::format("Note: {}.\n\n", n.get<std::string>());
  return md;
}

// Did each variant learn? Each against the still template.
std::string learned_markdown(const json& a) {
  const json& variants = a["variants"];
  std::string md =
      "## Did the model learn? Each variant against the still template\n\n"
      "The still template (the reference that does nothing: each subject's template held still) sets the bar: a "
      "variant whose d_ver CI is not below it has not learned, and its claims are not testable here.\n\n"
      "| variant | d_ver | still template d_ver | difference [95% CI] | learned |\n|---|---|---|---|---|\n";
  for (const auto& cv : a["config"]["variants"]) {
    const std::string name = cv.value("name", "");
    if (!variants.contains(name)) continue;
    const json& l = variants[name].value("learned", json::object());
    const json& flag = l.value("learned", json());
    md += fmt::format("| {} | {} | {} | {} [{}, {}] | {} |\n", name, num(l.value("d_ver", json())),
                      num(l.value("still_d_ver", json())), num(l.value("difference", json())),
                      num(l.value("ci_low", json())), num(l.value("ci_high", json())),
                      flag.is_boolean() ? (flag.get<bool>() ? "yes" : "**no**") : "not compared");
  }
  md += "\n";
  return md;
}

// The best (least) mean per metric over a table's rows, for LaTeX's bold.
std::map<std::string, double> best_means(const json& variants, const json& rows) {
  std::map<std::string, double> best;
  for (const auto& r : rows) {
    const std::string v = report_row_variant(r.get<std::string>());
    for (const auto& m : kMetrics) {
      const json& x = variants[v]["metrics"][m]["mean"];
      if (!x.is_number()) continue;
      if (!best.count(m) || x.get<double>() < best[m]) best[m] = x.get<double>();
    }
  }
  return best;
}

// One variant row `row` of table `t`: its Markdown row (with the paper's
// values when `pt`) and its LaTeX row (the best means in bold).
void variant_row(const json& variants, const std::string& row, const json* pt,
                 const std::map<std::string, double>& best, std::string& md, std::string& tex) {
  const std::string v = report_row_variant(row), label = row_label(row);
  const json& vj = variants[v];
  std::string cells;
  std::string texrow = label;
  for (const auto& m : kMetrics) {
    const json& mj = vj["metrics"][m];
    cells += " " + cell(mj) + " |";
    if (!mj["mean"].is_number()) {
      texrow += " & --";
      continue;
    }
    const std::string val = fmt::format("{:.4f}", mj["mean"].get<double>());
    const auto b = best.find(m);
    texrow += " & " + (b != best.end() && mj["mean"].get<double>() == b->second ? "\\textbf{" + val + "}" : val);
  }
  for (char& c : texrow) {
    if (c == '_') c = ' ';
  }
  tex += texrow + " \\\\\n";
  md += fmt::format("| {} |{} {} | {} | {} of {} | {} |", label, cells, num(vj["lap_energy_ratio"]),
                    num(vj["p999_vertex_error"]), vj.value("curves_flattened", 0), vj["seeds"].size(),
                    num(vj["convergence_epoch"], 3));
  if (pt) {
    md += fmt::format(" {} / {} / {} |", num(paper_value(pt, label, "d_ver")), num(paper_value(pt, label, "d_lmk")),
                      num(paper_value(pt, label, "d_close_3")));
  }
  md += "\n";
}

// One table of the config: its Markdown (the references first, then the
// variants, the paper's values beside them when it names a paper table) and
// its LaTeX (booktabs, the best mean of the variants per column in bold, the
// references below a rule).
void ablation_table(const json& a, const json& t, const std::string& paper_note, std::string& md, std::string& tex) {
  const json& variants = a["variants"];
  const json reference = a.value("reference", json::object());
  const json* pt = paper_table(t.value("paper_table", ""));
  md += fmt::format(
      "## {}\n\n| variant | d_ver | d_lmk | d_close_3 | Laplacian energy / GT | p99.9 vertex error | "
      "validation curves flattened | converged (epoch) |{}\n|---|---|---|---|---|---|---|---|{}\n",
      t.value("title", ""), pt ? " " + paper_note + " d_ver / d_lmk / d_close_3 |" : "", pt ? "---|" : "");
  const std::map<std::string, double> best = best_means(variants, t["rows"]);
  tex += fmt::format(
      "% {}\n\\begin{{tabular}}{{lccc}}\n\\toprule\n & $d\\_{{ver}}$ & $d\\_{{lmk}}$ & $d\\_{{close}}_3$ "
      "\\\\\n\\midrule\n",
      t.value("title", ""));
  for (const auto& [label, rj] : reference.items()) {
    std::string cells;
    for (const auto& m : kMetrics) cells += " " + cell(rj["metrics"][m]) + " |";
    md += fmt::format("| {} (reference) |{} - | - | - | - |{}\n", label, cells, pt ? " - |" : "");
  }
  for (const auto& r : t["rows"]) variant_row(variants, r.get<std::string>(), pt, best, md, tex);
  tex += "\\midrule\n";
  for (const auto& [label, rj] : reference.items()) {
    std::string texrow = "\\textit{" + label + " (reference)}";
    for (const auto& m : kMetrics) {
      const json& x = rj["metrics"][m]["mean"];
      texrow += x.is_number() ? fmt::format(" & {:.4f}", x.get<double>()) : " & --";
    }
    tex += texrow + " \\\\\n";
  }
  tex += "\\bottomrule\n\\end{tabular}\n\n";
  if (pt) md += fmt::format("\nThe paper's numbers: {}.\n", paper_table_title(*pt));
  md += "\n";
}

// The validation curves of every run, then Stage I's Mel loss when it ran.
std::string curves_markdown(const json& a) {
  const json& variants = a["variants"];
  const json& stats = a.value("statistics", json::object());
  std::string md = fmt::format(
      "## Validation curves\n\nValidation d_ver against the epoch, a point every {} epochs; a curve has "
      "flattened when the line fitted through its last third changes by at most {:.0f}% across it.\n\n"
      "| run | points | the curve |\n|---|---|---|\n",
      num(stats.value("eval_interval_epochs", json()), 3), 100 * stats.value("flat_tolerance", 0.02));
  for (const auto& cv : a["config"]["variants"]) {
    const std::string name = cv.value("name", "");
    if (!variants.contains(name)) continue;
    for (const auto& [seed, sj] : variants[name]["seeds"].items()) {
      const json& c = sj.value("validation_curve", json::object());
      md += fmt::format("| {}@s{} | {} | {} |\n", name, seed, c.value("points", 0), md_cell(c.value("text", "")));
    }
  }
  md += "\n";
  const json& s1 = a.value("stage1_curve", json());
  if (s1.is_object()) {
    std::vector<std::string> pts;
    for (const auto& p : s1["points"]) pts.push_back(fmt::format("{}: {}", num(p[0], 6), num(p[1])));
    const json& as = s1["assessment"];
    const std::string converged = as.value("flattened", false)                             ? "yes"
                                  : (as.value("moved", true) && as.value("enough", false)) ? "no"
                                                                                           : "cannot tell";
    md += fmt::format("## Stage I\n\nMel loss ({}), by step: {}.\n\nConverged: {}; {}.\n\n", s1.value("source", ""),
                      pts.empty() ? "no point" : join(pts, ", "), converged, as.value("text", ""));
  }
  return md;
}

// The paper's claims: a row per claim with its verdict, a row per test.
std::string claims_markdown(const json& a) {
  const json& stats = a.value("statistics", json::object());
  const double margin = stats.value("equivalence_margin", 0.02);
  std::string md = fmt::format(
      "## Claims of the paper\n\nEach test compares A with B on the same validation sequences and seeds: the "
      "measured direction of A / B - 1 with its 95% CI, the paper's size beside it (not judged). Equivalence margin "
      "(\"unchanged\"): +-{:.0f}% of B's mean; a CI that holds 0 but reaches past it is \"cannot tell\". Verdicts: "
      "supported, contradicted, cannot tell, or not testable here (the model did not learn) when A or B does not "
      "beat the still template.\n\n| claim | test (A against B) | measured | the paper | verdict "
      "|\n|---|---|---|---|---|\n",
      100 * margin);
  for (const auto& c : a["claims"]) {
    md += fmt::format("| **{}**: {} | | | | **{}** |\n", c.value("id", ""), md_cell(c.value("says", "")),
                      c.value("verdict", ""));
    for (const auto& t : c.value("tests", json::array())) {
      const std::string paper = t.value("paper", "") +
                                (t["paper_relative"].is_number() ? fmt::format(" ({})", pct(t["paper_relative"])) : "");
      const std::string note = t.value("note", "");
      md += fmt::format("| | {} against {}, {} (claimed {}) | {} | {} | {}{} |\n", t.value("a", ""), t.value("b", ""),
                        t.value("quantity", ""), t.value("claimed", ""), measured(t), md_cell(paper),
                        t.value("verdict", ""), note.empty() ? "" : " (" + md_cell(note) + ")");
    }
  }
  md += "\nThe numbers of every test (means, differences, CIs, p-values, counts) are in ablation.json.\n";
  return md;
}

// report.html: the tables (as preformatted Markdown `md`), the verdicts, the
// loss curves and the renders.
std::string ablation_html(const fs::path& out, const json& a, const std::string& md) {
  std::string html =
      "<!doctype html><html><head><meta charset=\"utf-8\"><title>talkbench ablation</title>"
      "<style>body{font-family:sans-serif;max-width:1200px;margin:auto}pre{white-space:pre-wrap}"
      "img{max-width:420px;margin:4px}td,th{padding:3px 8px;border-bottom:1px solid #ddd}</style></head><body>";
  html += fmt::format("<h1>Ablation {}</h1><pre>{}</pre>", html_escape(a["config"].value("name", "")), html_escape(md));
  html += "<h2>Loss curves</h2>";
  for (const auto& [name, v] : a["variants"].items()) {
    for (const auto& [seed, s] : v["seeds"].items()) {
      const std::string img = fmt::format("runs/{}/seed{}/loss_curve.png", name, seed);
      if (fs::exists(out / img))
        html += fmt::format("<img src=\"{}\" alt=\"{} seed {}\">", img, html_escape(name), seed);
    }
  }
  if (fs::exists(out / "stage1" / "loss_curve.png")) html += "<img src=\"stage1/loss_curve.png\" alt=\"Stage I\">";
  for (const auto& r : a["renders"]) {
    html += fmt::format("<h2>{}</h2>", html_escape(r.value("what", "")));
    const fs::path index = r.value("index", "");
    if (!fs::exists(index)) continue;
    const json j = parse_json(read_input_text(index), index.string());
    const fs::path dir = fs::relative(index.parent_path(), out);
    for (const auto& im : j.value("images", json::array())) {
      html += fmt::format("<img src=\"{}/{}\" alt=\"{}\" title=\"{}\">", dir.string(), im.value("file", ""),
                          html_escape(im.value("caption", "")), html_escape(im.value("caption", "")));
    }
  }
  html += "</body></html>\n";
  return html;
}

}  // namespace

void write_ablation_reports(const fs::path& out, const json& a) {
  const bool synthetic = a["dataset"].value("synthetic", false);
  const DatasetFamily* of = family_of_layout(a["dataset"].value("layout", ""));
  const std::string family = of != nullptr ? of->paper_name : find_family("vocaset").paper_name;
  const std::string paper_note =
      synthetic ? fmt::format("paper (not comparable: real {}, the synthetic corpus here)", family) : "paper";
  std::string md = intro_markdown(a) + learned_markdown(a);
  std::string tex;
  for (const auto& t : a["config"]["tables"]) ablation_table(a, t, paper_note, md, tex);
  md += curves_markdown(a);
  md += claims_markdown(a);
  md += "\n## Time\n\n";
  for (const auto& [k, v] : a["timing_s"].items()) md += fmt::format("- {}: {:.1f} s\n", k, v.get<double>());
  if (!a.value("render_note", "").empty()) md += fmt::format("\n{}\n", a.value("render_note", ""));
  write_file_atomic(out / "tables.md", md);
  write_file_atomic(out / "tables.tex", tex);
  write_file_atomic(out / "report.html", ablation_html(out, a, md));
}

}  // namespace tb
