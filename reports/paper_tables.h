#pragma once
// The paper's own numbers as data (reports/paper_tables.json, embedded in the
// library at build time), the checks of those numbers against each other, and
// the sections of the report that show them.
//
// Shape:
//   {"paper": .., "source": .., "transcription": ..,
//    "tables": [{"id",
//                "label"       the paper's \label ("tab:loss"), or null with
//                "location"    where the numbers are instead ("prose after tab:loss"),
//                "number"      (optional) the printed number: "Table 2", "Appx.2",
//                "caption"     the paper's caption (markup and citations stripped),
//                "dataset"     "vocaset" | "biwi",
//                "split", "part"   the harness's split and part a run must have to
//                                  be shown beside it ("unnamed" / "unstated" match none),
//                "split_note", "part_note", "units"   (optional) this file's reading of the paper,
//                "conditions"  (optional) {key: the paper's condition text},
//                "columns": [{"metric"    a registered metric (metrics/registry.h),
//                             "paper_name", "unit",
//                             "decimals"  (optional) the digits the paper prints}],
//                "rows": [{"method"    the paper's row name,
//                          "cite", "condition"   (optional; condition a key of "conditions"),
//                          "values": {metric: number},
//                          "bold"      (optional) [metric]: the cells the paper sets in bold}],
//                "claims": [{"id", "where", "says", "check"}]   (optional, see below)}],
//    "missing": [{"id", "what", "dataset", "reason"}]}
// Only numbers read in the paper are there; what could not be read is listed
// under "missing", never guessed.
//
// A claim's "check" restates what the paper's text says about its numbers, on
// rows named by "method", with relation one of "<", "<=", ">=", ">":
//   {"kind": "row_vs_rows", "row": R, "relation", "against": A, "metrics": [..]}
//       for each metric and each row O of A: value(R) relation value(O), where
//       A is {} (every other row), {"rows": [..]} or {"condition": key}.
//   {"kind": "pairs", "left": key, "relation", "right": key, "metrics", "cites"?: [..]}
//       for each cite with a row of both conditions: value(left) relation value(right).
//   {"kind": "sequence", "rows": [..], "relation", "metrics"}
//       each row relation the row before it.
//   {"kind": "relative_change", "from": {"table"?, "row"}, "to": {"table"?, "row"},
//    "metric", "percent": P, "quoted"?: [a, b]}
//       100 (to - from) / from within 0.5 of P (the percent the paper states,
//       a whole number); a and b, the numbers the text quotes, equal the cells.
// "table" defaults to the claim's own table. Every table is also held to two
// rules: "bold_is_best" (a bold cell is its column's best, by the metric's
// direction) and "closure_window" (d_close_k never exceeds d_close_j for
// k > j in one row: the smallest distance within a wider window is no larger).
//
// A paper table matches a run when its dataset is the run's dataset family
// (vocaset for "vocaset" and "vocaset-original", biwi for "biwi" and
// "biwi-raw"), the run is not on the synthetic corpus, its split and part
// equal the run's, and it has at least one of the run's metrics; only those
// columns are shown, beside the reproduced values, labelled as the paper's.
// On the synthetic corpus every table is shown in a separate section titled
// "Paper's numbers (not comparable: real VOCAset)". Both show the checks that
// fail, with their cells.
//
// Example: dataset_family("vocaset-original") == "vocaset";
// paper_value_text(0.07, {"decimals": 3}) == "0.070".

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace tb {

// The embedded reports/paper_tables.json, parsed and checked once.
const nlohmann::json& paper_tables();
// Throws FormatError naming `what` and the bad field: a missing key, a value
// that is not a number, an unknown metric, row, condition, table or check kind.
void check_paper_tables(const nlohmann::json& paper, const std::string& what);

std::string dataset_family(const std::string& layout);

// A paper cell as printed: with the column's "decimals" when it has them,
// else format_value (reports/tables.h).
std::string paper_value_text(double value, const nlohmann::json& column);

// "Table 2 (tab:baselineloss)", or the location when the table has no label.
std::string paper_table_title(const nlohmann::json& table);

// One check of the paper's numbers against each other.
struct PaperCheck {
  std::string table;                  // the table's id
  std::string where;                  // paper_table_title of that table
  std::string check;                  // the claim's id, "bold_is_best" or "closure_window"
  std::string says;                   // what must hold, in words
  std::vector<std::string> findings;  // one sentence per violation; empty: it holds
  nlohmann::json cells = nlohmann::json::array();  // [{"table", "row", "metric", "value"}] of the violations
};
// Every check of every table (claims in file order, then the two rules).
// Expects a checked file (check_paper_tables).
std::vector<PaperCheck> check_paper_numbers(const nlohmann::json& paper);
// The checks that fail: [{"table", "where", "check", "says", "findings", "cells"}].
nlohmann::json paper_inconsistencies(const nlohmann::json& paper);

// The run's task, from summary["run"]: {"dataset": {"layout", "synthetic"},
// "split", "part"}.
struct RunTask {
  std::string family;   // "vocaset", "biwi", or the layout
  bool synthetic = false;
  std::string split;
  std::string part;
  std::vector<std::string> metrics;
};
RunTask run_task(const nlohmann::json& summary);

// The paper's tables that match the task (columns cut to the run's metrics).
std::vector<nlohmann::json> matching_paper_tables(const nlohmann::json& paper, const RunTask& task);

// The paper section of tables.md and of report.html.
std::string paper_markdown(const nlohmann::json& paper, const nlohmann::json& summary);
std::string paper_html(const nlohmann::json& paper, const nlohmann::json& summary);

}  // namespace tb
