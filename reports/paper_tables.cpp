#include "reports/paper_tables.h"

#include <algorithm>
#include <string_view>
#include <utility>
#include <vector>

#include <fmt/format.h>

#include "core/error.h"
#include "datasets/family.h"
#include "reports/gallery.h"
#include "reports/tables.h"

namespace tb {

namespace detail {
const std::vector<std::pair<std::string_view, std::string_view>>& embedded_paper_tables();
}  // namespace detail

namespace {

using nlohmann::json;

std::string str(const json& j, const char* key) {
  auto it = j.find(key);
  return it != j.end() && it->is_string() ? it->get<std::string>() : std::string();
}

// The run's reproduced mean of `metric` for the method, or NaN.
std::string reproduced_cell(const json& summary, const std::string& label, const std::string& metric) {
  const json& m = summary.at("methods").at(label).at("metrics");
  auto it = m.find(metric);
  if (it == m.end() || !it->contains("mean") || !it->at("mean").is_number()) return "-";
  return format_value(it->at("mean").get<double>());
}

}  // namespace

void check_paper_tables(const json& paper, const std::string& what) {
  if (!paper.is_object()) throw format_error(what, "", "expected a JSON object");
  if (!paper.contains("tables") || !paper.at("tables").is_array())
    throw format_error(what, "tables", "expected an array");
  if (!paper.contains("missing") || !paper.at("missing").is_array())
    throw format_error(what, "missing", "expected an array");
  std::size_t i = 0;
  for (const auto& t : paper.at("tables")) {
    const std::string where = fmt::format("tables[{}]", i++);
    for (const char* key : {"id", "caption", "dataset", "split", "part"}) {
      if (str(t, key).empty()) throw format_error(what, where, fmt::format("expected a string \"{}\"", key));
    }
    if (!t.contains("columns") || !t.at("columns").is_array() || !t.contains("rows") || !t.at("rows").is_array())
      throw format_error(what, where, "expected arrays \"columns\" and \"rows\"");
    for (const auto& c : t.at("columns")) {
      if (str(c, "metric").empty()) throw format_error(what, where, "a column without \"metric\"");
    }
    for (const auto& r : t.at("rows")) {
      if (str(r, "method").empty() || !r.contains("values") || !r.at("values").is_object())
        throw format_error(what, where, "a row without \"method\" and \"values\"");
      for (auto v = r.at("values").begin(); v != r.at("values").end(); ++v) {
        if (!v->is_number()) throw format_error(what, where, fmt::format("value of {} is not a number", v.key()));
      }
    }
  }
  for (const auto& m : paper.at("missing")) {
    if (str(m, "id").empty() || str(m, "reason").empty())
      throw format_error(what, "missing", "an entry without \"id\" and \"reason\"");
  }
}

const json& paper_tables() {
  static const json kPaper = [] {
    json j = json::parse(detail::embedded_paper_tables().front().second, nullptr, false);
    if (j.is_discarded()) throw format_error("reports/paper_tables.json", "", "not valid JSON");
    check_paper_tables(j, "reports/paper_tables.json");
    return j;
  }();
  return kPaper;
}

std::string dataset_family(const std::string& layout) {
  const DatasetFamily* f = family_of_layout(layout);
  return f ? f->name : layout;
}

RunTask run_task(const json& summary) {
  RunTask task;
  auto run = summary.find("run");
  if (run != summary.end() && run->is_object()) {
    if (run->contains("dataset") && run->at("dataset").is_object()) {
      const json& d = run->at("dataset");
      task.family = dataset_family(str(d, "layout"));
      task.synthetic = d.contains("synthetic") && d.at("synthetic").is_boolean() && d.at("synthetic").get<bool>();
    }
    task.split = str(*run, "split");
    task.part = str(*run, "part");
  }
  for (const auto& g : table_groups(summary))
    for (const auto& m : g.metrics) task.metrics.push_back(m);
  return task;
}

std::vector<json> matching_paper_tables(const json& paper, const RunTask& task) {
  std::vector<json> out;
  if (task.synthetic) return out;
  for (const auto& t : paper.at("tables")) {
    if (str(t, "dataset") != task.family || str(t, "split") != task.split || str(t, "part") != task.part) continue;
    json cut = t;
    cut["columns"] = json::array();
    for (const auto& c : t.at("columns")) {
      if (std::find(task.metrics.begin(), task.metrics.end(), str(c, "metric")) != task.metrics.end())
        cut["columns"].push_back(c);
    }
    if (!cut["columns"].empty()) out.push_back(cut);
  }
  return out;
}

std::string paper_markdown(const json& paper, const json& summary) {
  const RunTask task = run_task(summary);
  std::string out;
  auto table_md = [&](const json& t, bool beside) {
    std::string s = fmt::format("### {} (the paper's {})\n\n", str(t, "caption"), str(t, "number"));
    s += "| method | source |";
    for (const auto& c : t.at("columns")) s += fmt::format(" {} |", str(c, "metric"));
    s += "\n|---|---|";
    for (std::size_t i = 0; i < t.at("columns").size(); ++i) s += "---:|";
    s += "\n";
    for (const auto& r : t.at("rows")) {
      s += fmt::format("| {} | paper |", str(r, "method"));
      for (const auto& c : t.at("columns")) {
        auto v = r.at("values").find(str(c, "metric"));
        s += fmt::format(" {} |", v != r.at("values").end() ? format_value(v->get<double>()) : "-");
      }
      s += "\n";
    }
    if (beside) {
      for (const auto& label : method_order(summary)) {
        s += fmt::format("| {} | this run |", label);
        for (const auto& c : t.at("columns")) s += fmt::format(" {} |", reproduced_cell(summary, label, str(c, "metric")));
        s += "\n";
      }
    }
    return s + "\n";
  };
  const auto& missing = paper.at("missing");
  auto missing_md = [&]() {
    std::string s;
    if (missing.empty()) return s;
    s += "Not transcribed (listed as missing in reports/paper_tables.json, never guessed):\n\n";
    for (const auto& m : missing) s += fmt::format("- {}: {}\n", str(m, "what"), str(m, "reason"));
    return s + "\n";
  };
  if (task.synthetic) {
    out += "## Paper's numbers (not comparable: real VOCAset)\n\n";
    out += "This run is on the synthetic corpus; the paper's numbers are on real VOCAset and BIWI and are shown for reference only.\n\n";
    for (const auto& t : paper.at("tables")) out += table_md(t, false);
    if (paper.at("tables").empty()) out += "No table of the paper is transcribed yet.\n\n";
    out += missing_md();
    return out;
  }
  const auto matches = matching_paper_tables(paper, task);
  out += "## The paper's numbers\n\n";
  if (matches.empty()) {
    out += fmt::format(
        "No transcribed table of the paper matches this task (dataset {}, split {}, part {}).\n\n",
        task.family.empty() ? "?" : task.family, task.split.empty() ? "?" : task.split,
        task.part.empty() ? "?" : task.part);
  }
  for (const auto& t : matches) out += table_md(t, true);
  out += missing_md();
  return out;
}

std::string paper_html(const json& paper, const json& summary) {
  const RunTask task = run_task(summary);
  std::string out = "<section id=\"paper\">\n";
  auto table_html = [&](const json& t, bool beside) {
    std::string s = fmt::format("<h3>{} <span class=\"tag paper\">the paper's {}</span></h3>\n<table>\n<tr><th>method</th><th>source</th>",
                                html_escape(str(t, "caption")), html_escape(str(t, "number")));
    for (const auto& c : t.at("columns")) s += fmt::format("<th>{}</th>", html_escape(str(c, "metric")));
    s += "</tr>\n";
    for (const auto& r : t.at("rows")) {
      s += fmt::format("<tr class=\"paper\"><td>{}</td><td>paper</td>", html_escape(str(r, "method")));
      for (const auto& c : t.at("columns")) {
        auto v = r.at("values").find(str(c, "metric"));
        s += fmt::format("<td>{}</td>", v != r.at("values").end() ? format_value(v->get<double>()) : "-");
      }
      s += "</tr>\n";
    }
    if (beside) {
      for (const auto& label : method_order(summary)) {
        s += fmt::format("<tr><td>{}</td><td>this run</td>", html_escape(label));
        for (const auto& c : t.at("columns"))
          s += fmt::format("<td>{}</td>", reproduced_cell(summary, label, str(c, "metric")));
        s += "</tr>\n";
      }
    }
    return s + "</table>\n";
  };
  auto missing_html = [&]() {
    std::string s;
    if (paper.at("missing").empty()) return s;
    s += "<p>Not transcribed (listed as missing in <code>reports/paper_tables.json</code>, never guessed):</p>\n<ul>\n";
    for (const auto& m : paper.at("missing"))
      s += fmt::format("<li>{}: <span class=\"muted\">{}</span></li>\n", html_escape(str(m, "what")),
                       html_escape(str(m, "reason")));
    return s + "</ul>\n";
  };
  if (task.synthetic) {
    out += "<h2>Paper's numbers (not comparable: real VOCAset)</h2>\n";
    out += "<p class=\"note\">This run is on the synthetic corpus; the paper's numbers are on real VOCAset and BIWI and are shown for reference only.</p>\n";
    for (const auto& t : paper.at("tables")) out += table_html(t, false);
    if (paper.at("tables").empty()) out += "<p>No table of the paper is transcribed yet.</p>\n";
  } else {
    out += "<h2>The paper's numbers</h2>\n";
    const auto matches = matching_paper_tables(paper, task);
    if (matches.empty())
      out += fmt::format("<p>No transcribed table of the paper matches this task (dataset {}, split {}, part {}).</p>\n",
                         html_escape(task.family), html_escape(task.split), html_escape(task.part));
    for (const auto& t : matches) out += table_html(t, true);
  }
  out += missing_html();
  return out + "</section>\n";
}

}  // namespace tb
