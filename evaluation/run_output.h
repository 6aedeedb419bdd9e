#pragma once
// The last part of a score run, shared by a single-machine run
// (evaluation/score.cpp) and a merge of shards (evaluation/shard.cpp): from
// every sequence's outcome, in the split's order, to metrics.csv, maps/ and
// summary.json. Both call the same code on the same values, which is what
// makes a merged run's numbers equal a single run's bit for bit.
//
//   RunFacts facts = ...;                       // what does not depend on the sequences
//   RunResults rr = assemble_results(facts, samples, outcomes);
//   json summary = write_run_outputs(facts, rr, samples, extras, result);
//
// Internal to tb_evaluation.

#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "datasets/dataset.h"
#include "evaluation/identity.h"
#include "evaluation/inputs.h"
#include "evaluation/result_cache.h"
#include "evaluation/score_result.h"
#include "evaluation/summary.h"

namespace tb {

// What a run's tables need besides the per-sequence outcomes: the same in
// every shard of one run (evaluation/shard.h compares it).
struct RunFacts {
  nlohmann::json config;                 // provenance.config (the run's options)
  std::string layout;
  std::filesystem::path root;            // the dataset folder
  std::filesystem::path out;             // the run folder
  bool synthetic = false;
  double fps = 0.0;
  std::string dataset_units;
  std::int64_t vertices = 0;
  std::vector<std::string> conditions;   // the split's condition subjects
  std::vector<std::string> metrics;      // in table order
  std::vector<std::string> units;        // unit label per metric
  std::string context_units = "units";   // MetricContext::units
  double scale = 1.0, mm_per_unit = 0.0;
  bool has_landmarks = false;
  std::vector<std::string> notes;        // known before any sequence is scored
  std::string alignments;                // the TextGrid folder
  AlignSource align = AlignSource::kGiven;
  nlohmann::json align_report;           // --align auto's summary, null otherwise
  nlohmann::json dataset_skipped = nlohmann::json::array();  // ds.skipped(), as summary.json lists it
  nlohmann::json dataset_notes = nlohmann::json::array();    // ds.notes()
  std::vector<SkippedItem> loader_skipped;  // the split's items the loader skipped (every method lists them)
  // lips / upper_face / landmarks -> [[path, bytes, xxh3]...]: the files the
  // vertex sets and landmarks were read from (ScoreInputs::input_digests).
  nlohmann::json input_digests = nlohmann::json::object();
  std::vector<PredSpec> preds;
  std::vector<Entry> entries;
  std::vector<std::string> fingerprints;  // per method: its per-sequence results' fingerprint
  std::map<std::string, std::vector<SkippedItem>> adapter_skipped;  // per method label: files its adapter ignored
  Identity identity;
  LengthPolicy length = LengthPolicy::kMin;
  std::optional<Pooling> pooling;        // none: each metric's default
  int bootstrap_resamples = 2000;
  std::uint64_t seed = 0;

  nlohmann::json to_json() const;
  // Throws FormatError naming `what` when a field is missing or mistyped.
  static RunFacts from_json(const nlohmann::json& j, const std::string& what);
};

// What one (sequence, entry) came to: its result (scored, reused or a cached
// skip) and what was skipped, in the order it arose.
struct EntryOutcome {
  std::optional<SeqResult> result;
  std::vector<SkippedItem> skipped;
  bool reused = false;
  bool scored_now = false;
};

// Adds the outcomes' counts (those with a result) to result.reused and result.scored.
void count_outcomes(const std::vector<std::vector<EntryOutcome>>& outcomes, ScoreResult& result);

// outcomes[sample][entry] -> RunResults in the split's order, method by
// method: the loader's skipped items first, then every sequence's, then the
// files the adapter ignored. Adds the reused and scored counts to `result`
// (count_outcomes).
RunResults assemble_results(const RunFacts& facts, const std::vector<SampleInfo>& samples,
                            std::vector<std::vector<EntryOutcome>>& outcomes, ScoreResult& result);

// What the outputs need besides facts and results.
struct RunExtras {
  std::map<std::string, std::string> alignment_errors;  // sequence -> why its TextGrid was not used
  // Writes maps/template.ply; false when there is no mesh to write (a note says so).
  std::function<bool()> write_template;
  std::vector<std::string> command;                     // for provenance
  nlohmann::json run_extra = nlohmann::json::object();  // more keys of summary.json's "run" (a merge's shards)
};

// metrics.csv, maps/ (meta, the means over the common sequences, template,
// mouth series) and summary.json into facts.out; returns summary.json's
// value. Throws DatasetError when no sequence is scored by every entry.
nlohmann::json write_run_outputs(const RunFacts& facts, RunResults& rr, const std::vector<SampleInfo>& samples,
                                 const RunExtras& extras, ScoreResult& result, double elapsed_before_s);

// "skipped" items as summary.json lists them.
nlohmann::json skipped_items_json(const std::vector<SkippedItem>& items);
std::vector<SkippedItem> skipped_items_from_json(const nlohmann::json& j);

}  // namespace tb
