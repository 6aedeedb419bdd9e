#include "reports/compare_report.h"

#include <cmath>

#include <fmt/format.h>

#include "core/strings.h"
#include "reports/gallery.h"
#include "reports/tables.h"

namespace tb {

using json = nlohmann::json;

namespace {

std::string signed_value(double v) {
  const std::string s = format_value(v);
  return v > 0 ? "+" + s : s;
}

std::string percent_of(double v, double base) {
  if (base == 0.0) return "";
  return fmt::format("{:+.1f}%", 100.0 * v / std::abs(base));
}

// "worse", "better" or "within noise" (the CI holds 0), with its arrow; a
// signed metric (fdd: closer to zero is better) by its distance from zero.
std::string direction_text(const MetricChange& m) {
  if (m.n == 0) return "no value";
  if (m.ci_low <= 0.0 && m.ci_high >= 0.0) return "= within noise";
  const bool worse = m.direction == Direction::kCloserToZeroIsBetter ? std::abs(m.new_mean) > std::abs(m.base_mean)
                                                                     : m.change > 0;
  return worse ? "▲ worse" : "▼ better";
}

// A verdict in the table: a failure in bold, so it stands out in a comment.
std::string verdict_text(Verdict v) { return v == Verdict::kFail ? "**FAIL**" : std::string(verdict_name(v)); }

std::string run_line(const std::string& side, const RunRecord& r) {
  const json prov = r.summary.value("provenance", json::object());
  return fmt::format("{} `{}` (talkbench {}, git {})", side, markdown_line(r.dir.string()),
                     prov.value("talkbench", "?"), prov.value("git", "?"));
}

std::string rules_table(const Comparison& c) {
  if (c.outcomes.empty()) return "No rules were given: the changes only.\n\n";
  std::string md = "| rule | method | verdict | why |\n|---|---|---|---|\n";
  for (const auto& o : c.outcomes) {
    md += fmt::format("| `{}` | {} | {} | {} |\n", markdown_cell(o.rule.text), markdown_cell(o.method), verdict_text(o.verdict),
                      markdown_cell(o.detail));
  }
  return md + "\n";
}

std::string method_section(const MethodComparison& m, const CompareLinks& links) {
  std::string md = m.base_label == m.new_label
                       ? fmt::format("### {}\n\n", markdown_line(m.new_label))
                       : fmt::format("### {} (BASE {})\n\n", markdown_line(m.new_label), markdown_line(m.base_label));
  md += fmt::format("{} sequences paired", m.paired);
  if (!m.only_base.empty()) md += fmt::format("; {} only in BASE", m.only_base.size());
  if (!m.only_new.empty()) md += fmt::format("; {} only in NEW", m.only_new.size());
  md += ".";
  if (const auto it = links.mean.find(m.new_label); it != links.mean.end()) {
    md += fmt::format(" [Per-vertex change, NEW minus BASE]({})", it->second);
  } else if (const auto f = links.maps.find(m.new_label); f != links.maps.end()) {
    md += fmt::format(" Per-vertex change maps in `{}`: `talkbench render` draws them (under xvfb-run -a), or give "
                      "compare --render.",
                      markdown_line(f->second));
  }
  md += "\n\n| metric | unit | BASE | NEW | change | 95% CI | |\n|---|---|---:|---:|---:|---|---|\n";
  for (const auto& x : m.metrics) {
    if (x.n == 0) {
      md += fmt::format("| {} | {} | {} | {} | | | no value |\n", x.metric, markdown_cell(x.unit), kNoValue, kNoValue);
      continue;
    }
    const std::string pct = percent_of(x.change, x.base_mean);
    md += fmt::format("| {} | {} | {} | {} | {}{} | [{}, {}] | {} |\n", x.metric, markdown_cell(x.unit),
                      format_value(x.base_mean), format_value(x.new_mean), signed_value(x.change),
                      pct.empty() ? "" : " (" + pct + ")", signed_value(x.ci_low), signed_value(x.ci_high),
                      direction_text(x));
  }
  if (!m.worst.empty()) {
    md += fmt::format("\nGot worse most ({}):\n", m.focus_metric);
    for (const auto& w : m.worst) {
      const std::string name = w.condition.empty() ? w.sequence : w.sequence + " (" + w.condition + ")";
      md += fmt::format("- {}: {} → {} ({})", markdown_line(name), format_value(w.base), format_value(w.now),
                        signed_value(w.now - w.base));
      if (const auto it = links.rows.find({m.new_label, w.sequence}); it != links.rows.end()) {
        md += fmt::format(" [heatmap]({})", it->second);
      }
      md += "\n";
    }
  }
  auto list = [&](const char* what, const std::vector<std::string>& names) {
    if (names.empty()) return;
    std::vector<std::string> shown(names.begin(), names.begin() + static_cast<long>(std::min<std::size_t>(names.size(), 8)));
    md += fmt::format("\nOnly in {} (not compared): {}{}\n", what, markdown_line(join(shown, ", ")),
                      names.size() > shown.size() ? fmt::format(" and {} more", names.size() - shown.size()) : "");
  };
  list("BASE", m.only_base);
  list("NEW", m.only_new);
  return md + "\n";
}

json metric_change_json(const MetricChange& m) {
  const json none = nullptr;
  const bool v = m.n > 0;
  return {{"metric", m.metric},
          {"unit", m.unit},
          {"direction", std::string(direction_name(m.direction))},
          {"pooling", std::string(pooling_name(m.pooling))},
          {"n", m.n},
          {"base", v ? json(m.base_mean) : none},
          {"new", v ? json(m.new_mean) : none},
          {"change", v ? json(m.change) : none},
          {"change_relative", v && m.base_mean != 0.0 ? json(m.change / std::abs(m.base_mean)) : none},
          {"ci95", v ? json({m.ci_low, m.ci_high}) : json({none, none})},
          {"p_two_sided", v ? json(m.p_two_sided) : none}};
}

}  // namespace

std::string verdict_line(const Comparison& c) {
  const std::int64_t fail = c.count(Verdict::kFail), pass = c.count(Verdict::kPass),
                     unsure = c.count(Verdict::kCannotTell);
  const auto total = static_cast<std::int64_t>(c.outcomes.size());
  if (total == 0) return "PASS: no rules given (the changes only)";
  if (fail > 0) {
    std::vector<std::string> which;
    for (const auto& o : c.outcomes)
      if (o.verdict == Verdict::kFail) which.push_back(fmt::format("{} on {}", o.rule.text, o.method));
    return fmt::format("FAIL: {} of {} rule check{} failed ({})", fail, total, total == 1 ? "" : "s",
                       join(which, "; "));
  }
  if (unsure == 0) return fmt::format("PASS: {} rule check{} passed", pass, pass == 1 ? "" : "s");
  return fmt::format("PASS: {} passed, {} cannot tell (the CI straddles the threshold)", pass, unsure);
}

std::string compare_markdown(const Comparison& c, const RunRecord& base, const RunRecord& now,
                             const CompareLinks& links) {
  std::string md = fmt::format("**talkbench compare: {}**\n\n", markdown_line(verdict_line(c)));
  const json& run = now.summary.at("run");
  const json ds = run.value("dataset", json::object());
  md += fmt::format("{}; {}. Dataset {} ({}), split {} ({}). Change = NEW minus BASE; 95% paired bootstrap CI "
                    "({} resamples, seed {}); rules judged on the {}.\n\n",
                    run_line("BASE", base), run_line("NEW", now), ds.value("layout", "?"),
                    ds.value("synthetic", false) ? "synthetic" : markdown_line(ds.value("dir", "")),
                    markdown_line(run.value("split", "?")), markdown_line(run.value("part", "?")), c.bootstrap_resamples, c.seed,
                    c.on == VerdictOn::kMean ? "mean change" : "whole CI");
  md += rules_table(c);
  for (const auto& m : c.methods) md += method_section(m, links);
  for (const auto& a : c.allowed) md += fmt::format("- Allowed difference: {}\n", markdown_line(a));
  for (const auto& n : c.notes) md += fmt::format("- {}\n", markdown_line(n));
  return md;
}

json compare_json(const Comparison& c, const RunRecord& base, const RunRecord& now, const CompareLinks& links) {
  auto side = [](const RunRecord& r) {
    const json prov = r.summary.value("provenance", json::object());
    return json{{"dir", r.dir.string()}, {"talkbench", prov.value("talkbench", "")}, {"git", prov.value("git", "")}};
  };
  json rules = json::array();
  for (const auto& o : c.outcomes) {
    rules.push_back({{"rule", o.rule.text},
                     {"method", o.method},
                     {"metric", o.rule.metric},
                     {"verdict", std::string(verdict_name(o.verdict))},
                     {"threshold", o.threshold},
                     {"detail", o.detail}});
  }
  json methods = json::array();
  for (const auto& m : c.methods) {
    json metrics = json::array();
    for (const auto& x : m.metrics) metrics.push_back(metric_change_json(x));
    json worst = json::array();
    for (const auto& w : m.worst) {
      json row = {{"sequence", w.sequence}, {"condition", w.condition}, {"base", w.base}, {"new", w.now}};
      if (const auto it = links.rows.find({m.new_label, w.sequence}); it != links.rows.end()) row["heatmap"] = it->second;
      worst.push_back(row);
    }
    json mj = {{"base_label", m.base_label}, {"new_label", m.new_label}, {"paired", m.paired},
               {"only_base", m.only_base},   {"only_new", m.only_new},   {"metrics", metrics},
               {"focus_metric", m.focus_metric}, {"worst", worst}};
    if (const auto it = links.mean.find(m.new_label); it != links.mean.end()) mj["change_map"] = it->second;
    if (const auto it = links.maps.find(m.new_label); it != links.maps.end()) mj["change_maps_dir"] = it->second;
    methods.push_back(mj);
  }
  return {{"verdict", c.failed() ? "fail" : "pass"},
          {"line", verdict_line(c)},
          {"counts",
           {{"pass", c.count(Verdict::kPass)}, {"fail", c.count(Verdict::kFail)},
            {"cannot_tell", c.count(Verdict::kCannotTell)}}},
          {"on", std::string(verdict_on_names().name(c.on))},
          {"bootstrap_resamples", c.bootstrap_resamples},
          {"seed", c.seed},
          {"base", side(base)},
          {"new", side(now)},
          {"rules", rules},
          {"methods", methods},
          {"allowed", c.allowed},
          {"notes", c.notes}};
}

std::string xml_escape(const std::string& text) {
  std::string t = text;
  for (char& c : t) {
    const auto u = static_cast<unsigned char>(c);
    if ((u < 0x20 && c != '\t' && c != '\n' && c != '\r') || u == 0x7F) c = '?';
  }
  return html_escape(t);  // & < > " ' as entities and invalid UTF-8 as \xNN: what XML needs too
}

std::string compare_junit(const Comparison& c) {
  // One case per rule and method, and one that the runs were comparable
  // (it passed, or compare would have stopped before writing).
  const std::int64_t tests = static_cast<std::int64_t>(c.outcomes.size()) + 1;
  const std::int64_t failures = c.count(Verdict::kFail), skipped = c.count(Verdict::kCannotTell);
  std::string x = "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";
  x += fmt::format("<testsuites name=\"talkbench compare\" tests=\"{}\" failures=\"{}\" errors=\"0\" skipped=\"{}\">\n",
                   tests, failures, skipped);
  x += fmt::format("  <testsuite name=\"talkbench compare\" tests=\"{}\" failures=\"{}\" errors=\"0\" skipped=\"{}\">\n",
                   tests, failures, skipped);
  x += "    <testcase classname=\"talkbench.compare\" name=\"the runs are comparable\"/>\n";
  for (const auto& o : c.outcomes) {
    const std::string name = xml_escape(o.rule.text), cls = xml_escape("talkbench.compare." + o.method);
    const std::string detail = xml_escape(o.detail);
    switch (o.verdict) {
      case Verdict::kPass:
        x += fmt::format("    <testcase classname=\"{}\" name=\"{}\"><system-out>{}</system-out></testcase>\n", cls,
                         name, detail);
        break;
      case Verdict::kFail:
        x += fmt::format("    <testcase classname=\"{}\" name=\"{}\">\n      <failure type=\"regression\" "
                         "message=\"{}\">{}</failure>\n    </testcase>\n",
                         cls, name, detail, detail);
        break;
      case Verdict::kCannotTell:
        x += fmt::format("    <testcase classname=\"{}\" name=\"{}\">\n      <skipped message=\"cannot tell: {}\"/>\n"
                         "    </testcase>\n",
                         cls, name, detail);
        break;
    }
  }
  return x + "  </testsuite>\n</testsuites>\n";
}

}  // namespace tb
