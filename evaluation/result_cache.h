#pragma once
// The per-sequence result cache: one scored (or skipped) sequence of one
// entry, as written to results/<entry>/<sequence>=<token>.json
// (evaluation/run_dir.h), with the fingerprint of everything that changes
// its values. A rerun with the same run folder reuses a result only while
// its fingerprint and its input files match, so an interrupted run resumes
// and ends with the same numbers.
//
//   SeqResult r = ...;                               // scored now
//   write_result(path, r, fingerprint, entry, seq);
//   std::optional<SeqResult> again = read_result(path, fingerprint);  // nullopt: score again

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/atomic_file.h"
#include "datasets/dataset.h"
#include "metrics/metric.h"

namespace tb {

// One scored (or skipped) sequence of one entry.
struct SeqResult {
  bool scored = false;
  std::string reason;  // when skipped
  std::string condition;
  std::int64_t frames = 0, pred_frames = 0, gt_frames = 0, pred_dropped = 0, gt_dropped = 0;
  std::map<std::string, SequenceValue> values;
  std::vector<std::int64_t> events;
  std::string events_source;
  std::vector<double> mouth_pred, mouth_gt;  // dataset units
  nlohmann::json candidates = nlohmann::json::array();
  // Every file the result was computed from and its digest:
  // {"predictions": [...], "dataset": [...]} (result_inputs).
  nlohmann::json inputs = nlohmann::json::object();
  std::int64_t non_finite = 0;                  // candidate predictions with NaN or Inf
  std::vector<SkippedItem> rejected;            // greedy: conditions left out of the choice, and why
  std::vector<int> samples;                     // --samples all: the samples averaged (empty: one)
  std::map<std::string, double> sample_spread;  // per metric: std over the samples
  double sample_diversity = 0.0;                // FaceDiffuser's diversity across the samples, scaled
  std::vector<float> vertex_error_scaled;       // V; not in the JSON: maps/<entry>/<seq>.npy
};

// {"predictions": [[path, bytes, xxh3 hex]...], "dataset": [...]}: what a
// per-sequence result depends on; equal only while every file holds the
// same bytes (core/digest.h).
nlohmann::json result_inputs(const FileDigests& predictions, const FileDigests& dataset);

// A stable 16-hex-digit hash of a JSON value's text (FNV-1a, 64 bits).
std::string fingerprint_of(const nlohmann::json& value);

// Writes `r` atomically. Throws IoError.
void write_result(const std::filesystem::path& path, const SeqResult& r, const std::string& fingerprint,
                  const std::string& entry, const std::string& sequence);
// The result at `path` when it parses and carries `fingerprint`; nullopt
// otherwise (a damaged or stale result is scored again). Throws nothing.
std::optional<SeqResult> read_result(const std::filesystem::path& path, const std::string& fingerprint);

// A per-vertex map (float32, (V,)): read back, or empty when its size is not
// `expected` (> 0) or it is damaged; written atomically.
std::vector<float> read_vertex_map(const std::filesystem::path& p, std::int64_t expected);
void write_vertex_map(const std::filesystem::path& p, const std::vector<float>& v,
                      Durability durability = Durability::kDurable);

}  // namespace tb
