#pragma once
// Two score runs of the same split side by side: the regression gate of
// `talkbench compare BASE NEW` (docs/ci.md).
//
//   const RunRecord base = read_run_record("runs/main", "BASE");
//   const RunRecord now = read_run_record("runs/pr", "NEW");
//   const std::vector<GateRule> rules = {parse_gate_rule("d_ver>+2%")};
//   const Comparison c = compare_runs(base, now, rules, options);   // refuses runs that are not comparable
//   c.failed()                                                      // a rule failed: exit 3
//
// What a run is read from: summary.json (methods, metrics, units, settings),
// metrics.csv (the rows the run holds: method, sequence, condition) and
// results/ (each row's values with their pooled sums, and the digests of the
// dataset files it was computed from). A baseline kept as a CI artifact is
// those three; maps/ adds the per-vertex change maps (pipelines/compare_command.h).
//
// Comparable: the runs must agree on every field of run_comparability_facts() (the
// dataset's layout, rate, units and vertex count; split and part; identity,
// length and pooling; scale and mm per unit; the bytes of the vertex sets and
// landmarks; each metric's revision) and, for every row both hold, on the
// bytes of the dataset files it was scored against. The first difference is
// refused, naming the field and both values; CompareOptions::allow lets named
// fields differ (each one allowed and found different is reported).
//
// Per matched method and metric, over the rows both runs scored: the change
// NEW - BASE under the runs' pooling, with the paired bootstrap CI of
// compare_paired (metrics/aggregate.h; B and seed from NEW's run), the same
// CI the tables give for a comparison of two methods.
//
// A rule "d_ver>+2%" fails when the whole CI of the change lies above +2% of
// BASE's mean (VerdictOn::kCi), passes when the whole CI lies at or below it,
// and otherwise cannot tell; VerdictOn::kMean judges the change alone. A
// threshold is relative ("%"), or absolute in the metric's own unit, with or
// without the unit's word: "d_close_3>+0.005", "lip_max_mm>+0.1mm",
// "d_ver>0.002cm". "<" gates a decrease ("d_ver<-5%": fails when it fell by
// more than 5%). Signed metrics (fdd) are refused: gate their absolute value
// (fdd_abs).

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/enum_names.h"
#include "evaluation/result_cache.h"
#include "metrics/metric.h"

namespace tb {

// One run folder (or a stored summary.json, metrics.csv and results/).
struct RunRecord {
  struct Row {
    std::string sequence, condition;  // as metrics.csv names them
    std::string token;                // its result file's token (evaluation/identity.h result_token)
    SeqResult result;
  };
  std::filesystem::path dir;
  std::string side;                   // "BASE" or "NEW", for messages
  nlohmann::json summary;
  std::vector<std::string> methods;   // summary.json's method_order
  std::vector<std::string> metrics;   // its run.metric_order
  std::map<std::string, std::vector<Row>> rows;  // per method, in metrics.csv's order
};

// Reads a run; throws DatasetError when a file is missing (naming it and
// what a baseline must keep), FormatError when one is malformed or a result
// was changed since it was written, IoError when one cannot be read.
RunRecord read_run_record(const std::filesystem::path& dir, const std::string& side);

enum class VerdictOn { kCi, kMean };
const EnumNames<VerdictOn>& verdict_on_names();  // "ci", "mean"

struct GateRule {
  std::string text;            // as given: "d_ver>+2%"
  std::string metric;          // "d_ver"
  bool above = true;           // '>': fails on an increase beyond the threshold; '<': on a decrease
  double threshold = 0.0;      // signed, in the metric's unit or in percent
  bool relative = false;       // '%'
  std::string unit;            // the unit word given ("mm"), "" when none
};
// Parses "METRIC>+X", "METRIC>+X%", "METRIC>+XUNIT" (and '<'); spaces are
// allowed around the parts. Throws ConfigError naming the rule and what is
// wrong ("d_ver>+2 %%" is fine, "d_ver>>2" is not).
GateRule parse_gate_rule(const std::string& text);
// The rules of a file: one per line, '#' starts a comment, blank lines are
// ignored. Throws ConfigError naming the file and line, IoError.
std::vector<GateRule> read_gate_rules(const std::filesystem::path& path);

struct CompareOptions {
  std::vector<std::pair<std::string, std::string>> methods;  // BASE label, NEW label; empty: the labels in both
  std::vector<std::string> allow;  // run_comparability_facts() fields allowed to differ (and "dataset_files")
  VerdictOn on = VerdictOn::kCi;
  int worst = 3;                   // sequences listed per method as those that got worse most, in [0, 100]
  // Throws ConfigError naming the field (an unknown --allow field lists the known ones).
  void check() const;
};

// The facts two runs must share, as flat "field": value pairs.
nlohmann::json run_comparability_facts(const nlohmann::json& summary);
// The field names run_comparability_facts() gives, then "dataset_files".
std::vector<std::string> comparable_fields();

struct MetricChange {
  std::string metric, unit;
  Direction direction = Direction::kLowerIsBetter;
  Pooling pooling = Pooling::kSequences;
  std::int64_t n = 0;                  // rows defined in both
  double base_mean = 0.0, new_mean = 0.0;
  double change = 0.0, ci_low = 0.0, ci_high = 0.0, p_two_sided = 1.0;  // NEW - BASE
};

struct RowChange {
  std::string sequence, condition;
  double base = 0.0, now = 0.0;  // the focus metric's per-sequence values
};

struct MethodComparison {
  std::string base_label, new_label;
  std::vector<MetricChange> metrics;     // in NEW's metric order, those both runs have
  std::int64_t paired = 0;               // rows both runs scored
  std::vector<std::string> paired_sequences;  // their sequence ids, in NEW's order (each once)
  std::vector<std::string> only_base, only_new;  // rows one side has: "sequence=condition"
  std::string focus_metric;              // what `worst` is ranked by
  std::vector<RowChange> worst;          // the rows that got worse most, worst first (change > 0 only)
  const MetricChange* find(const std::string& metric) const;
};

enum class Verdict { kPass, kFail, kCannotTell };
std::string_view verdict_name(Verdict v);  // "pass", "fail", "cannot tell"

struct RuleOutcome {
  GateRule rule;
  std::string method;            // NEW's label
  Verdict verdict = Verdict::kCannotTell;
  double threshold = 0.0;        // absolute, in the metric's unit
  std::string detail;            // one line: the change, its CI, the threshold, why
};

struct Comparison {
  std::vector<MethodComparison> methods;
  std::vector<RuleOutcome> outcomes;   // rule by rule, method by method
  std::vector<std::string> allowed;    // "split: BASE x, NEW y (allowed)"
  std::vector<std::string> notes;      // metrics one side lacks, ...
  VerdictOn on = VerdictOn::kCi;
  double confidence = 0.95;
  int bootstrap_resamples = 0;
  std::uint64_t seed = 0;
  bool failed() const;
  std::int64_t count(Verdict v) const;
};

// Compares; throws ConfigError when the runs are not comparable (naming the
// first difference), when no method can be matched, or when a rule names a
// metric the runs do not both have.
Comparison compare_runs(const RunRecord& base, const RunRecord& now, const std::vector<GateRule>& rules,
                        const CompareOptions& options);

}  // namespace tb
