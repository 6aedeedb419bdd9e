#pragma once
// Shards and merges of a score run (docs/scale_out.md). `score --shard I/N`
// scores part I of N of the split's sequences into its own run folder,
// writing the usual per-sequence results and OUT/shard.json; `merge` joins
// the shards into one run folder whose numbers equal a single-machine run's
// bit for bit, because both end in the same code (evaluation/run_output.h)
// on the same per-sequence results.
//
//   ScoreOptions o = ...;  o.shard = parse_shard_spec("2/4");  o.out = "/shared/run/shards/2";
//   score_run(o);                                   // results/, maps/<m>/<seq>.npy, shard.json
//   MergeOptions m;  m.shards = {".../1", ".../2", ".../3", ".../4"};  m.out = "/shared/run";
//   ScoreResult r = merge_runs(m);                  // summary.json, metrics.csv, maps/
//
// The partition: the split's sequences (in dataset order) are dealt to the N
// shards longest first (frames, then dataset order), each to the shard with
// the fewest frames so far (the lowest index on a tie), so every machine
// computes the same partition and the shards' frame totals differ by at most
// one sequence's length. Each shard keeps its sequences in the split's order.
//
// shard.json (format "talkbench-shard-1"): written with "complete": false
// when the shard starts (its part of the split, so a merge can name what an
// unfinished shard left out) and again, complete, when it ends:
//   {"format", "complete", "talkbench", "shard": {"index", "count"},
//    "split": [{"id", "frames"}...], "assigned": [id...],
//    "facts": RunFacts (evaluation/run_output.h),
//    "outcomes": [{"id", "entries": [{"result": "results/...json" | null,
//                  "skipped": [...], "reused", "scored_now"}]}],
//    "template_index": the split index of the sequence whose template maps/template.ply holds (or null),
//    "alignment_errors": {id: why}, "timing_s": {...}, "resume": {"reused", "scored", "changed"},
//    "content_xxh3": the digest of the rest (evaluation/result_cache.h with_content_digest)}

#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/json_text.h"  // first_json_difference, which merge names differences with
#include "datasets/dataset.h"
#include "evaluation/inputs.h"
#include "evaluation/score_result.h"

namespace tb {

struct RunFacts;
struct EntryOutcome;
class RunDir;

// "I/N" with 1 <= I <= N <= kMaxShards. Throws ConfigError naming the value.
ShardSpec parse_shard_spec(const std::string& value);

// The shard (1 to count) of every sample, by the partition above.
std::vector<int> shard_assignment(const std::vector<SampleInfo>& samples, int count);
// The samples of `shard`, in their order.
std::vector<SampleInfo> shard_samples(const std::vector<SampleInfo>& samples, const ShardSpec& shard);

// OUT/shard.json at the start of a shard: its part, not complete.
void write_shard_start(const RunDir& run, const std::vector<SampleInfo>& split, const std::vector<SampleInfo>& part,
                       const ShardSpec& shard);
// OUT/shard.json at the end: complete; returns its value. `template_index`
// indexes `part` (-1: no template).
nlohmann::json write_shard_manifest(const RunDir& run, const RunFacts& facts, const std::vector<SampleInfo>& split,
                                    const std::vector<SampleInfo>& part,
                                    const std::vector<std::vector<EntryOutcome>>& outcomes, std::size_t template_index,
                                    const std::map<std::string, std::string>& alignment_errors, const ShardSpec& shard,
                                    const ScoreResult& result);

struct MergeOptions {
  // Shard run folders; a folder without shard.json whose shards/ holds
  // folders stands for those (sorted by name).
  std::vector<std::filesystem::path> shards;
  std::filesystem::path out;         // the merged run folder (may be one of the shards' parent)
  std::vector<std::string> command;  // for provenance
  bool quiet = false;                // no stage lines on stderr
  // Throws ConfigError: no shard folder, or no out.
  void check() const;
};

// Checks that `out` is a run folder (check_run_folder), that the shards
// agree (dataset, split, metrics, options, the digests of the vertex sets
// and landmarks: a ConfigError naming the first difference and both files),
// cover the split exactly once (a DatasetError listing the missing
// sequences, with the shard that should have scored them, and the doubled
// ones), that every result and map is what its shard wrote (content and map
// digests: a FormatError naming the file and the shard to rerun) and that
// the shards read the same bytes of every input two results recorded (a
// ConfigError naming the file and both shards); only then copies their
// per-sequence results, maps and model predictions into `out` and writes
// metrics.csv, maps/ and summary.json as a single-machine run would. The
// tables and report.html follow from summary.json (write_run_reports).
// Throws FormatError for a damaged or edited shard.json (or an index or count
// outside --shard I/N's ranges), IoError.
ScoreResult merge_runs(const MergeOptions& options);

}  // namespace tb
