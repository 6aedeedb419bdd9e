#pragma once
// What a score run (evaluation/score.h) or a merge of shards
// (evaluation/shard.h) hands back besides its run folder: summary.json, the
// per-sequence values of metrics.csv, counts and timings.

#include <cstdint>
#include <vector>

#include <nlohmann/json.hpp>

#include "evaluation/summary.h"

namespace tb {

struct ScoreResult {
  nlohmann::json summary;      // what summary.json holds
  // metrics.csv's defined, finite values in its row order, as the file holds
  // them: what a pipeline computes from them is what a reader of the file gets.
  std::vector<MetricValue> values;
  std::int64_t sequences = 0;  // scored by every entry
  std::int64_t reused = 0;     // per-sequence results reused from OUT
  std::int64_t scored = 0;     // per-sequence results computed now
  std::int64_t changed = 0;    // results or maps edited or damaged since they were written: scored again
  double read_s = 0.0;         // reading predictions and ground truth
  double score_s = 0.0;        // evaluating metrics
  double write_s = 0.0;        // per-sequence results, maps and summary
  double total_s = 0.0;
};

}  // namespace tb
