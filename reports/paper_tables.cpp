#include "reports/paper_tables.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <optional>
#include <set>
#include <string_view>
#include <utility>
#include <vector>

#include "core/error.h"
#include "datasets/family.h"
#include "metrics/registry.h"
#include "reports/gallery.h"
#include "reports/tables.h"

namespace tb {

namespace detail {
const std::vector<std::pair<std::string_view, std::string_view>>& embedded_paper_tables();
}  // namespace detail

namespace {

using nlohmann::json;

// A stated percent is a whole number: a computed change within this many
// percentage points of it agrees.
constexpr double kPercentTolerance = 0.5;

std::string str(const json& j, const char* key) {
  auto it = j.find(key);
  return it != j.end() && it->is_string() ? it->get<std::string>() : std::string();
}

const json& arr(const json& j, const char* key) {
  static const json kEmpty = json::array();
  auto it = j.find(key);
  return it != j.end() && it->is_array() ? *it : kEmpty;
}

const json& obj(const json& j, const char* key) {
  static const json kEmpty = json::object();
  auto it = j.find(key);
  return it != j.end() && it->is_object() ? *it : kEmpty;
}

bool contains_string(const json& list, const std::string& s) {
  return std::any_of(list.begin(), list.end(),
                     [&](const json& x) { return x.is_string() && x.get<std::string>() == s; });
}

const json* find_table(const json& paper, const std::string& id) {
  for (const auto& t : arr(paper, "tables"))
    if (str(t, "id") == id) return &t;
  return nullptr;
}

const json* find_row(const json& table, const std::string& method) {
  for (const auto& r : arr(table, "rows"))
    if (str(r, "method") == method) return &r;
  return nullptr;
}

const json* find_column(const json& table, const std::string& metric) {
  for (const auto& c : arr(table, "columns"))
    if (str(c, "metric") == metric) return &c;
  return nullptr;
}

std::optional<double> value_of(const json& row, const std::string& metric) {
  const json& v = obj(row, "values");
  auto it = v.find(metric);
  if (it == v.end() || !it->is_number()) return std::nullopt;
  return it->get<double>();
}

bool is_bold(const json& row, const std::string& metric) { return contains_string(arr(row, "bold"), metric); }

const std::vector<std::string>& relations() {
  static const std::vector<std::string> kRelations = {"<", "<=", ">=", ">"};
  return kRelations;
}

bool holds(double a, const std::string& relation, double b) {
  if (relation == "<") return a < b;
  if (relation == "<=") return a <= b;
  if (relation == ">=") return a >= b;
  return a > b;
}

// "0.070 is not below 0.051": the words for a relation that fails.
const char* relation_words(const std::string& relation) {
  if (relation == "<") return "below";
  if (relation == "<=") return "at or below";
  if (relation == ">=") return "at or above";
  return "above";
}

// The run's reproduced mean of `metric` for the method, or "-".
std::string reproduced_cell(const json& summary, const std::string& label, const std::string& metric) {
  const json& m = summary.at("methods").at(label).at("metrics");
  auto it = m.find(metric);
  if (it == m.end() || !it->contains("mean") || !it->at("mean").is_number()) return "-";
  return format_value(it->at("mean").get<double>());
}

// ---- checking the file ----

class FileChecker {
 public:
  FileChecker(const json& paper, std::string what) : paper_(paper), what_(std::move(what)) {}

  void run() {
    if (!paper_.is_object()) fail("", "expected a JSON object");
    if (!paper_.contains("tables") || !paper_.at("tables").is_array()) fail("tables", "expected an array");
    if (!paper_.contains("missing") || !paper_.at("missing").is_array()) fail("missing", "expected an array");
    std::set<std::string> ids;
    std::size_t i = 0;
    for (const auto& t : paper_.at("tables")) {
      const std::string where = fmt::format("tables[{}]", i++);
      check_table(t, where);
      if (!ids.insert(str(t, "id")).second) fail(where, fmt::format("a second table with id \"{}\"", str(t, "id")));
    }
    i = 0;
    for (const auto& t : paper_.at("tables")) {
      const std::string where = fmt::format("tables[{}] ({})", i++, str(t, "id"));
      std::set<std::string> claim_ids;
      for (const auto& c : arr(t, "claims")) {
        const std::string cw = fmt::format("{}.claims.{}", where, str(c, "id"));
        if (str(c, "id").empty() || str(c, "says").empty()) fail(where, "a claim without strings \"id\" and \"says\"");
        if (!claim_ids.insert(str(c, "id")).second) fail(cw, "a second claim with this id");
        if (!c.contains("check") || !c.at("check").is_object()) fail(cw, "expected an object \"check\"");
        check_claim(t, c.at("check"), cw);
      }
    }
    for (const auto& m : paper_.at("missing")) {
      if (str(m, "id").empty() || str(m, "reason").empty()) fail("missing", "an entry without \"id\" and \"reason\"");
    }
  }

 private:
  [[noreturn]] void fail(const std::string& where, const std::string& message) const {
    throw format_error(what_, where, message);
  }

  void optional_string(const json& j, const char* key, const std::string& where) const {
    if (j.contains(key) && !j.at(key).is_string()) fail(where, fmt::format("\"{}\" is not a string", key));
  }

  void check_table(const json& t, const std::string& where) const {
    if (!t.is_object()) fail(where, "expected an object");
    for (const char* key : {"id", "caption", "dataset", "split", "part"}) {
      if (str(t, key).empty()) fail(where, fmt::format("expected a string \"{}\"", key));
    }
    for (const char* key : {"number", "split_note", "part_note", "units", "location"}) optional_string(t, key, where);
    const bool labelled = t.contains("label") && t.at("label").is_string() && !str(t, "label").empty();
    const bool unlabelled = (!t.contains("label") || t.at("label").is_null()) && !str(t, "location").empty();
    if (!labelled && !unlabelled) fail(where, "expected a string \"label\", or null and a string \"location\"");
    if (t.contains("conditions")) {
      if (!t.at("conditions").is_object()) fail(where, "\"conditions\" is not an object");
      for (auto c = t.at("conditions").begin(); c != t.at("conditions").end(); ++c)
        if (!c->is_string()) fail(where, fmt::format("condition {} is not a string", c.key()));
    }
    if (!t.contains("columns") || !t.at("columns").is_array() || !t.contains("rows") || !t.at("rows").is_array())
      fail(where, "expected arrays \"columns\" and \"rows\"");
    std::set<std::string> metrics;
    for (const auto& c : t.at("columns")) {
      const std::string metric = str(c, "metric");
      if (metric.empty()) fail(where, "a column without \"metric\"");
      try {
        find_metric(metric);
      } catch (const Error& e) {
        fail(where, fmt::format("column \"{}\": {}", metric, e.what()));
      }
      if (!metrics.insert(metric).second) fail(where, fmt::format("a second column \"{}\"", metric));
      optional_string(c, "paper_name", where);
      optional_string(c, "unit", where);
      if (c.contains("decimals") &&
          (!c.at("decimals").is_number_integer() || c.at("decimals").get<int>() < 0 || c.at("decimals").get<int>() > 9))
        fail(where, fmt::format("column \"{}\": \"decimals\" is not an integer in [0, 9]", metric));
    }
    std::set<std::string> methods;
    for (const auto& r : t.at("rows")) {
      if (str(r, "method").empty() || !r.contains("values") || !r.at("values").is_object())
        fail(where, "a row without \"method\" and \"values\"");
      const std::string rw = fmt::format("{} row \"{}\"", where, str(r, "method"));
      if (!methods.insert(str(r, "method")).second) fail(rw, "a second row of this name");
      for (auto v = r.at("values").begin(); v != r.at("values").end(); ++v) {
        if (!v->is_number()) fail(where, fmt::format("value of {} is not a number", v.key()));
        if (!metrics.count(v.key())) fail(rw, fmt::format("a value of {}, which is no column", v.key()));
      }
      optional_string(r, "cite", rw);
      if (r.contains("condition") && !obj(t, "conditions").contains(str(r, "condition")))
        fail(rw, fmt::format("condition \"{}\" is not a key of the table's \"conditions\"", str(r, "condition")));
      if (r.contains("bold")) {
        if (!r.at("bold").is_array()) fail(rw, "\"bold\" is not an array");
        for (const auto& b : r.at("bold"))
          if (!b.is_string() || !value_of(r, b.get<std::string>())) fail(rw, "a bold cell that has no value");
      }
    }
  }

  void check_relation(const json& check, const std::string& where) const {
    const std::string rel = str(check, "relation");
    if (std::find(relations().begin(), relations().end(), rel) == relations().end())
      fail(where, fmt::format("relation \"{}\" is not one of <, <=, >=, >", rel));
  }

  void check_metrics(const json& t, const json& check, const std::string& where) const {
    if (arr(check, "metrics").empty()) fail(where, "expected a non-empty array \"metrics\"");
    for (const auto& m : arr(check, "metrics"))
      if (!m.is_string() || !find_column(t, m.get<std::string>())) fail(where, fmt::format("no column {}", m.dump()));
  }

  void check_row(const json& t, const std::string& method, const std::string& where) const {
    if (!find_row(t, method)) fail(where, fmt::format("no row \"{}\" in table {}", method, str(t, "id")));
  }

  void check_condition(const json& t, const std::string& key, const std::string& where) const {
    if (!obj(t, "conditions").contains(key)) fail(where, fmt::format("no condition \"{}\"", key));
  }

  // {"table"?, "row"} of a relative change: the table (own by default) and its row.
  const json& check_ref(const json& own, const json& ref, const std::string& where) const {
    if (!ref.is_object()) fail(where, "expected objects \"from\" and \"to\"");
    const json* t = ref.contains("table") ? find_table(paper_, str(ref, "table")) : &own;
    if (!t) fail(where, fmt::format("no table \"{}\"", str(ref, "table")));
    check_row(*t, str(ref, "row"), where);
    return *t;
  }

  void check_claim(const json& t, const json& check, const std::string& where) const {
    const std::string kind = str(check, "kind");
    if (kind == "row_vs_rows") {
      check_row(t, str(check, "row"), where);
      check_relation(check, where);
      check_metrics(t, check, where);
      if (!check.contains("against") || !check.at("against").is_object()) fail(where, "expected an object \"against\"");
      const json& against = check.at("against");
      for (const auto& r : arr(against, "rows")) check_row(t, r.is_string() ? r.get<std::string>() : r.dump(), where);
      if (against.contains("condition")) check_condition(t, str(against, "condition"), where);
      const bool any = std::any_of(t.at("rows").begin(), t.at("rows").end(), [&](const json& r) {
        return str(r, "method") != str(check, "row") &&
               (!against.contains("rows") || contains_string(against.at("rows"), str(r, "method"))) &&
               (!against.contains("condition") || str(r, "condition") == str(against, "condition"));
      });
      if (!any) fail(where, "\"against\" selects no row: the check would hold by default");
    } else if (kind == "pairs") {
      check_condition(t, str(check, "left"), where);
      check_condition(t, str(check, "right"), where);
      check_relation(check, where);
      check_metrics(t, check, where);
      std::size_t pairs = 0;
      for (const auto& l : t.at("rows"))
        for (const auto& r : t.at("rows"))
          pairs += str(l, "condition") == str(check, "left") && str(r, "condition") == str(check, "right") &&
                   !str(l, "cite").empty() && str(l, "cite") == str(r, "cite") &&
                   (!check.contains("cites") || contains_string(check.at("cites"), str(l, "cite")));
      if (pairs == 0) fail(where, "no pair of rows with one cite and both conditions: the check would hold by default");
    } else if (kind == "sequence") {
      if (arr(check, "rows").size() < 2) fail(where, "expected at least two \"rows\"");
      for (const auto& r : arr(check, "rows")) check_row(t, r.is_string() ? r.get<std::string>() : r.dump(), where);
      check_relation(check, where);
      check_metrics(t, check, where);
    } else if (kind == "relative_change") {
      const json& from = check_ref(t, check.value("from", json()), where);
      const json& to = check_ref(t, check.value("to", json()), where);
      const std::string metric = str(check, "metric");
      if (!find_column(from, metric) || !find_column(to, metric))
        fail(where, fmt::format("no column \"{}\" in both tables", metric));
      if (!check.contains("percent") || !check.at("percent").is_number()) fail(where, "expected a number \"percent\"");
      if (check.contains("quoted") && (!check.at("quoted").is_array() || check.at("quoted").size() != 2 ||
                                       !check.at("quoted")[0].is_number() || !check.at("quoted")[1].is_number()))
        fail(where, "\"quoted\" is not two numbers");
    } else {
      fail(where,
           fmt::format("unknown check kind \"{}\" (known: row_vs_rows, pairs, sequence, relative_change)", kind));
    }
  }

  const json& paper_;
  std::string what_;
};

}  // namespace

void check_paper_tables(const json& paper, const std::string& what) { FileChecker(paper, what).run(); }

std::string paper_value_text(double value, const json& column) {
  auto it = column.find("decimals");
  if (it != column.end() && it->is_number_integer()) return fmt::format("{:.{}f}", value, it->get<int>());
  return format_value(value);
}

std::string paper_table_title(const json& table) {
  if (str(table, "label").empty()) return str(table, "location");
  if (str(table, "number").empty()) return str(table, "label");
  return fmt::format("{} ({})", str(table, "number"), str(table, "label"));
}

namespace {

// Runs the checks of one table, collecting findings and their cells.
class NumberChecker {
 public:
  NumberChecker(const json& paper, const json& table) : paper_(paper), table_(table) {}

  PaperCheck claim(const json& c) {
    PaperCheck pc = start(str(c, "id"), str(c, "says"));
    const json& check = c.at("check");
    const std::string kind = str(check, "kind");
    const std::string rel = str(check, "relation");
    if (kind == "row_vs_rows") {
      const json& row = *find_row(table_, str(check, "row"));
      const json& against = check.at("against");
      std::vector<const json*> others;
      for (const auto& r : table_.at("rows")) {
        if (&r == &row) continue;
        if (against.contains("rows") && !contains_string(against.at("rows"), str(r, "method"))) continue;
        if (against.contains("condition") && str(r, "condition") != str(against, "condition")) continue;
        others.push_back(&r);
      }
      for (const auto& m : check.at("metrics"))
        for (const json* o : others) compare(pc, table_, row, rel, table_, *o, m.get<std::string>());
    } else if (kind == "pairs") {
      for (const auto& left : table_.at("rows")) {
        if (str(left, "condition") != str(check, "left") || str(left, "cite").empty()) continue;
        if (check.contains("cites") && !contains_string(check.at("cites"), str(left, "cite"))) continue;
        for (const auto& right : table_.at("rows")) {
          if (str(right, "condition") != str(check, "right") || str(right, "cite") != str(left, "cite")) continue;
          for (const auto& m : check.at("metrics")) compare(pc, table_, left, rel, table_, right, m.get<std::string>());
        }
      }
    } else if (kind == "sequence") {
      const json& names = check.at("rows");
      for (std::size_t i = 1; i < names.size(); ++i) {
        const json& prev = *find_row(table_, names[i - 1].get<std::string>());
        const json& row = *find_row(table_, names[i].get<std::string>());
        for (const auto& m : check.at("metrics")) compare(pc, table_, row, rel, table_, prev, m.get<std::string>());
      }
    } else if (kind == "relative_change") {
      relative_change(pc, check);
    }
    return pc;
  }

  // A bold cell is its column's best (lowest, or closest to zero).
  std::optional<PaperCheck> bold_rule() {
    bool any = false;
    for (const auto& r : table_.at("rows")) any |= !arr(r, "bold").empty();
    if (!any) return std::nullopt;
    PaperCheck pc = start("bold_is_best", "Every cell the paper sets in bold is the best of its column.");
    for (const auto& c : table_.at("columns")) {
      const std::string metric = str(c, "metric");
      const bool to_zero = find_metric(metric).direction == Direction::kCloserToZeroIsBetter;
      auto key = [&](double v) { return to_zero ? std::abs(v) : v; };
      const json* best = nullptr;
      for (const auto& r : table_.at("rows")) {
        auto v = value_of(r, metric);
        if (v && (!best || key(*v) < key(*value_of(*best, metric)))) best = &r;
      }
      for (const auto& r : table_.at("rows")) {
        if (!is_bold(r, metric) || key(*value_of(r, metric)) <= key(*value_of(*best, metric))) continue;
        pc.findings.push_back(fmt::format("{}: {} is bold, but {} is {}", metric, cell(table_, r, metric),
                                          cell(table_, *best, metric), to_zero ? "closer to zero" : "lower"));
        add_cell(pc, table_, r, metric);
        add_cell(pc, table_, *best, metric);
      }
    }
    return pc;
  }

  // Within a row, d_close_k does not rise with k.
  std::optional<PaperCheck> closure_rule() {
    std::vector<std::pair<int, std::string>> ks;
    for (const auto& c : table_.at("columns")) {
      const std::string metric = str(c, "metric");
      if (metric.rfind("d_close_", 0) == 0) ks.emplace_back(std::stoi(metric.substr(8)), metric);
    }
    if (ks.size() < 2) return std::nullopt;
    std::sort(ks.begin(), ks.end());
    PaperCheck pc = start("closure_window",
                          "Within a row d_close_k is not above d_close_j for k > j (a wider window cannot raise "
                          "the smallest distance).");
    for (const auto& r : table_.at("rows")) {
      for (std::size_t i = 1; i < ks.size(); ++i) {
        auto narrow = value_of(r, ks[i - 1].second);
        auto wide = value_of(r, ks[i].second);
        if (!narrow || !wide || *wide <= *narrow) continue;
        pc.findings.push_back(fmt::format("{}: {} {} is above {} {}", str(r, "method"), ks[i].second,
                                          paper_value_text(*wide, *find_column(table_, ks[i].second)), ks[i - 1].second,
                                          paper_value_text(*narrow, *find_column(table_, ks[i - 1].second))));
        add_cell(pc, table_, r, ks[i].second);
        add_cell(pc, table_, r, ks[i - 1].second);
      }
    }
    return pc;
  }

 private:
  PaperCheck start(std::string check, std::string says) const {
    PaperCheck pc;
    pc.table = str(table_, "id");
    pc.where = paper_table_title(table_);
    pc.check = std::move(check);
    pc.says = std::move(says);
    return pc;
  }

  // "CodeTalker 0.051", with the other table's title when it is not this one.
  std::string cell(const json& table, const json& row, const std::string& metric) const {
    const std::string text =
        fmt::format("{} {}", str(row, "method"), paper_value_text(*value_of(row, metric), *find_column(table, metric)));
    return &table == &table_ ? text : fmt::format("{} ({})", text, paper_table_title(table));
  }

  static void add_cell(PaperCheck& pc, const json& table, const json& row, const std::string& metric) {
    pc.cells.push_back({{"table", str(table, "id")},
                        {"row", str(row, "method")},
                        {"metric", metric},
                        {"value", *value_of(row, metric)}});
  }

  void compare(PaperCheck& pc, const json& ta, const json& a, const std::string& rel, const json& tb, const json& b,
               const std::string& metric) const {
    auto va = value_of(a, metric);
    auto vb = value_of(b, metric);
    if (!va || !vb || holds(*va, rel, *vb)) return;
    pc.findings.push_back(
        fmt::format("{}: {} is not {} {}", metric, cell(ta, a, metric), relation_words(rel), cell(tb, b, metric)));
    add_cell(pc, ta, a, metric);
    add_cell(pc, tb, b, metric);
  }

  const json& ref_table(const json& ref) const {
    return ref.contains("table") ? *find_table(paper_, str(ref, "table")) : table_;
  }

  void relative_change(PaperCheck& pc, const json& check) const {
    const json& tf = ref_table(check.at("from"));
    const json& tt = ref_table(check.at("to"));
    const json& from = *find_row(tf, str(check.at("from"), "row"));
    const json& to = *find_row(tt, str(check.at("to"), "row"));
    const std::string metric = str(check, "metric");
    auto a = value_of(from, metric);
    auto b = value_of(to, metric);
    if (!a || !b) return;
    const double stated = check.at("percent").get<double>();
    const double percent = 100.0 * (*b - *a) / *a;
    if (!(std::abs(percent - stated) <= kPercentTolerance)) {
      pc.findings.push_back(fmt::format("{}: {} to {} is {:+.1f}%, not about {:+g}%", metric, cell(tf, from, metric),
                                        cell(tt, to, metric), percent, stated));
      add_cell(pc, tf, from, metric);
      add_cell(pc, tt, to, metric);
    }
    if (check.contains("quoted")) {
      const std::pair<const json*, const json*> refs[] = {{&tf, &from}, {&tt, &to}};
      for (std::size_t i = 0; i < 2; ++i) {
        const double quoted = check.at("quoted")[i].get<double>();
        const json& t = *refs[i].first;
        const json& r = *refs[i].second;
        if (quoted == *value_of(r, metric)) continue;
        pc.findings.push_back(fmt::format("{}: the text quotes {} where the table prints {}", metric,
                                          paper_value_text(quoted, *find_column(t, metric)), cell(t, r, metric)));
        add_cell(pc, t, r, metric);
      }
    }
  }

  const json& paper_;
  const json& table_;
};

}  // namespace

std::vector<PaperCheck> check_paper_numbers(const json& paper) {
  std::vector<PaperCheck> out;
  for (const auto& t : arr(paper, "tables")) {
    NumberChecker checker(paper, t);
    for (const auto& c : arr(t, "claims")) out.push_back(checker.claim(c));
    if (auto pc = checker.bold_rule()) out.push_back(std::move(*pc));
    if (auto pc = checker.closure_rule()) out.push_back(std::move(*pc));
  }
  return out;
}

json paper_inconsistencies(const json& paper) {
  json out = json::array();
  for (const auto& pc : check_paper_numbers(paper)) {
    if (pc.findings.empty()) continue;
    out.push_back({{"table", pc.table},
                   {"where", pc.where},
                   {"check", pc.check},
                   {"says", pc.says},
                   {"findings", pc.findings},
                   {"cells", pc.cells}});
  }
  return out;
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

namespace {

struct ShownCell {
  std::string text;
  bool bold = false;  // the paper sets it in bold
};

struct ShownRow {
  std::string method;
  std::string condition;  // the paper's condition text; "" for none
  std::string source;     // "paper" or "this run"
  std::vector<ShownCell> cells;
};

bool has_conditions(const json& t) { return !obj(t, "conditions").empty(); }

// The paper's rows of `t`, then (with a summary) the run's methods, on t's columns.
std::vector<ShownRow> shown_rows(const json& t, const json* summary) {
  std::vector<ShownRow> out;
  for (const auto& r : t.at("rows")) {
    ShownRow row{str(r, "method"), "", "paper", {}};
    if (r.contains("condition")) row.condition = str(obj(t, "conditions"), str(r, "condition").c_str());
    for (const auto& c : t.at("columns")) {
      const std::string metric = str(c, "metric");
      auto v = value_of(r, metric);
      row.cells.push_back({v ? paper_value_text(*v, c) : "-", v && is_bold(r, metric)});
    }
    out.push_back(std::move(row));
  }
  if (summary) {
    for (const auto& label : method_order(*summary)) {
      ShownRow row{label, "", "this run", {}};
      for (const auto& c : t.at("columns")) row.cells.push_back({reproduced_cell(*summary, label, str(c, "metric"))});
      out.push_back(std::move(row));
    }
  }
  return out;
}

std::string task_text(const json& t) {
  return fmt::format("dataset {}, split {}, part {}", str(t, "dataset"), str(t, "split"), str(t, "part"));
}

// "Columns (this harness's name = the paper's): d_ver = d_ver, lip_max_mm = lip (mm). Units: mm for
// lip_max_mm; not stated (...) for d_ver." The units grouped, in column order.
std::string columns_text(const json& t) {
  std::vector<std::string> names;
  std::vector<std::pair<std::string, std::vector<std::string>>> units;
  for (const auto& c : t.at("columns")) {
    const std::string metric = str(c, "metric");
    names.push_back(fmt::format("{} = {}", metric, str(c, "paper_name").empty() ? metric : str(c, "paper_name")));
    if (str(c, "unit").empty()) continue;
    auto it = std::find_if(units.begin(), units.end(), [&](const auto& u) { return u.first == str(c, "unit"); });
    if (it == units.end())
      units.push_back({str(c, "unit"), {metric}});
    else
      it->second.push_back(metric);
  }
  std::string s = fmt::format("Columns (this harness's name = the paper's): {}.", fmt::join(names, ", "));
  std::vector<std::string> parts;
  for (const auto& [unit, metrics] : units) parts.push_back(fmt::format("{} for {}", unit, fmt::join(metrics, ", ")));
  if (!parts.empty()) s += fmt::format(" Column units: {}.", fmt::join(parts, "; "));
  return s;
}

std::string notes_text(const json& t) {
  std::string s = fmt::format("Dataset {}, split {}, part {}.", str(t, "dataset"), str(t, "split"), str(t, "part"));
  for (const char* key : {"split_note", "part_note"})
    if (!str(t, key).empty()) s += " " + str(t, key);
  return s;
}

bool any_bold(const json& t) {
  return std::any_of(t.at("rows").begin(), t.at("rows").end(), [](const json& r) { return !arr(r, "bold").empty(); });
}

const char* kChecksIntro =
    "Each check restates what the paper's text says about its numbers (the claims in reports/paper_tables.json) "
    "or holds a table to a rule (a bold cell is its column's best; d_close_k does not rise with k); the cells are "
    "compared as printed.";

// "Table 2 (tab:baselineloss): a, b; Table 3 ...": the checks that hold, per table.
std::string holding_text(const std::vector<PaperCheck>& checks) {
  std::vector<std::string> parts;
  std::string where;
  for (const auto& pc : checks) {
    if (!pc.findings.empty()) continue;
    if (pc.where != where) {
      parts.push_back(pc.where + ": " + pc.check);
      where = pc.where;
    } else {
      parts.back() += ", " + pc.check;
    }
  }
  return fmt::format("{}", fmt::join(parts, "; "));
}

std::size_t n_failing(const std::vector<PaperCheck>& checks) {
  return static_cast<std::size_t>(
      std::count_if(checks.begin(), checks.end(), [](const PaperCheck& pc) { return !pc.findings.empty(); }));
}

std::string checks_markdown(const json& paper) {
  const auto checks = check_paper_numbers(paper);
  if (checks.empty()) return "";
  std::string s = "### The paper's numbers checked against each other\n\n";
  s += fmt::format("{} of {} checks fail. {}\n\n", n_failing(checks), checks.size(), kChecksIntro);
  for (const auto& pc : checks) {
    if (pc.findings.empty()) continue;
    s += fmt::format("- **{}, {}**: {}\n", pc.where, pc.check, pc.says);
    for (const auto& f : pc.findings) s += fmt::format("  - {}\n", f);
  }
  const std::string holding = holding_text(checks);
  if (!holding.empty()) s += fmt::format("\nChecks that hold: {}.\n", holding);
  return s + "\n";
}

std::string checks_html(const json& paper) {
  const auto checks = check_paper_numbers(paper);
  if (checks.empty()) return "";
  std::string s = "<h3>The paper's numbers checked against each other</h3>\n";
  s += fmt::format("<p>{} of {} checks fail. {}</p>\n", n_failing(checks), checks.size(), html_escape(kChecksIntro));
  if (n_failing(checks) > 0) {
    s += "<ul class=\"inconsistencies\">\n";
    for (const auto& pc : checks) {
      if (pc.findings.empty()) continue;
      s += fmt::format("<li><b>{}, {}</b>: {}<ul>\n", html_escape(pc.where), html_escape(pc.check),
                       html_escape(pc.says));
      for (const auto& f : pc.findings) s += fmt::format("<li>{}</li>\n", html_escape(f));
      s += "</ul></li>\n";
    }
    s += "</ul>\n";
  }
  const std::string holding = holding_text(checks);
  if (!holding.empty()) s += fmt::format("<p class=\"muted\">Checks that hold: {}.</p>\n", html_escape(holding));
  return s;
}

}  // namespace

std::string paper_markdown(const json& paper, const json& summary) {
  const RunTask task = run_task(summary);
  std::string out;
  auto table_md = [&](const json& t, bool beside) {
    std::string s = fmt::format("### The paper's {}: {}\n\n", paper_table_title(t), str(t, "caption"));
    s += notes_text(t) + "\n\n";
    const bool conds = has_conditions(t);
    s += conds ? "| method | condition | source |" : "| method | source |";
    for (const auto& c : t.at("columns")) s += fmt::format(" {} |", str(c, "metric"));
    s += conds ? "\n|---|---|---|" : "\n|---|---|";
    for (std::size_t i = 0; i < t.at("columns").size(); ++i) s += "---:|";
    s += "\n";
    for (const auto& row : shown_rows(t, beside ? &summary : nullptr)) {
      s += conds ? fmt::format("| {} | {} | {} |", row.method, row.condition, row.source)
                 : fmt::format("| {} | {} |", row.method, row.source);
      for (const auto& c : row.cells) s += c.bold ? fmt::format(" **{}** |", c.text) : fmt::format(" {} |", c.text);
      s += "\n";
    }
    s += "\n";
    if (any_bold(t)) s += "Bold: as the paper prints it. ";
    s += columns_text(t) + "\n";
    if (!str(t, "units").empty()) s += fmt::format("Units: {}\n", str(t, "units"));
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
    out +=
        "This run is on the synthetic corpus; the paper's numbers are on real VOCAset and BIWI and are shown for "
        "reference only.\n\n";
    for (const auto& t : paper.at("tables")) out += table_md(t, false);
    if (paper.at("tables").empty()) out += "No table of the paper is transcribed yet.\n\n";
    out += missing_md();
    out += checks_markdown(paper);
    return out;
  }
  const auto matches = matching_paper_tables(paper, task);
  out += "## The paper's numbers\n\n";
  if (matches.empty()) {
    out += fmt::format("No transcribed table of the paper matches this task (dataset {}, split {}, part {}).\n\n",
                       task.family.empty() ? "?" : task.family, task.split.empty() ? "?" : task.split,
                       task.part.empty() ? "?" : task.part);
  }
  for (const auto& t : matches) out += table_md(t, true);
  std::vector<std::string> others;
  for (const auto& t : paper.at("tables")) {
    const bool shown =
        std::any_of(matches.begin(), matches.end(), [&](const json& m) { return m.at("id") == t.at("id"); });
    if (!shown) others.push_back(fmt::format("{} ({})", paper_table_title(t), task_text(t)));
  }
  if (!others.empty()) out += fmt::format("Not beside this run (another task): {}.\n\n", fmt::join(others, "; "));
  out += missing_md();
  out += checks_markdown(paper);
  return out;
}

std::string paper_html(const json& paper, const json& summary) {
  const RunTask task = run_task(summary);
  std::string out = "<section id=\"paper\">\n";
  auto table_html = [&](const json& t, bool beside) {
    std::string s = fmt::format("<h3>{} <span class=\"tag paper\">the paper's {}</span></h3>\n",
                                html_escape(str(t, "caption")), html_escape(paper_table_title(t)));
    s += fmt::format("<p class=\"muted\">{}</p>\n<table>\n<tr><th>method</th>", html_escape(notes_text(t)));
    const bool conds = has_conditions(t);
    if (conds) s += "<th>condition</th>";
    s += "<th>source</th>";
    for (const auto& c : t.at("columns")) {
      s += fmt::format("<th>{}", html_escape(str(c, "metric")));
      if (!str(c, "paper_name").empty() && str(c, "paper_name") != str(c, "metric"))
        s += fmt::format("<span class=\"unit\">the paper's {}</span>", html_escape(str(c, "paper_name")));
      s += "</th>";
    }
    s += "</tr>\n";
    for (const auto& row : shown_rows(t, beside ? &summary : nullptr)) {
      s += row.source == "paper" ? "<tr class=\"paper\">" : "<tr>";
      s += fmt::format("<td>{}</td>", html_escape(row.method));
      if (conds) s += fmt::format("<td>{}</td>", html_escape(row.condition));
      s += fmt::format("<td>{}</td>", row.source);
      for (const auto& c : row.cells)
        s += c.bold ? fmt::format("<td><b>{}</b></td>", html_escape(c.text))
                    : fmt::format("<td>{}</td>", html_escape(c.text));
      s += "</tr>\n";
    }
    s += "</table>\n";
    s += fmt::format("<p class=\"muted\">{}{}", any_bold(t) ? "Bold: as the paper prints it. " : "",
                     html_escape(columns_text(t)));
    if (!str(t, "units").empty()) s += fmt::format(" Units: {}", html_escape(str(t, "units")));
    return s + "</p>\n";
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
    out +=
        "<p class=\"note\">This run is on the synthetic corpus; the paper's numbers are on real VOCAset and BIWI and "
        "are shown for reference only.</p>\n";
    for (const auto& t : paper.at("tables")) out += table_html(t, false);
    if (paper.at("tables").empty()) out += "<p>No table of the paper is transcribed yet.</p>\n";
  } else {
    out += "<h2>The paper's numbers</h2>\n";
    const auto matches = matching_paper_tables(paper, task);
    if (matches.empty())
      out +=
          fmt::format("<p>No transcribed table of the paper matches this task (dataset {}, split {}, part {}).</p>\n",
                      html_escape(task.family), html_escape(task.split), html_escape(task.part));
    for (const auto& t : matches) out += table_html(t, true);
    std::vector<std::string> others;
    for (const auto& t : paper.at("tables")) {
      const bool shown =
          std::any_of(matches.begin(), matches.end(), [&](const json& m) { return m.at("id") == t.at("id"); });
      if (!shown) others.push_back(fmt::format("{} ({})", paper_table_title(t), task_text(t)));
    }
    if (!others.empty())
      out += fmt::format("<p class=\"muted\">Not beside this run (another task): {}.</p>\n",
                         html_escape(fmt::format("{}", fmt::join(others, "; "))));
  }
  out += missing_html();
  out += checks_html(paper);
  return out + "</section>\n";
}

}  // namespace tb
