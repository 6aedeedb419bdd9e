#pragma once
// The per-sequence result cache: one scored (or skipped) sequence of one
// entry, as written to results/<entry>/<sequence>=<token>.json
// (evaluation/run_dir.h), with the fingerprint of everything that changes
// its values. A rerun with the same run folder reuses a result only while
// its fingerprint and its input files match, so an interrupted run resumes
// and ends with the same numbers.
//
// Every result carries the digest of its own content ("content_xxh3", see
// with_content_digest) and a scored one the digests of its two maps
// (maps/<entry>/<sequence>.npy and results/_gt/<sequence>.npy), so a result
// or map edited or damaged after it was written is never reused or merged:
// read_result says kChanged, map_matches false.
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
#include "core/digest.h"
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
  // A scored result: the bytes and xxh3 of its error map (maps/<entry>/<seq>.npy)
  // and of its sequence's ground-truth variation map (results/_gt/<seq>.npy)
  // as they were written (paths empty).
  FileDigest error_map, gt_map;
};

// {"predictions": [[path, bytes, xxh3 hex]...], "dataset": [...]}: what a
// per-sequence result depends on; equal only while every file holds the
// same bytes (core/digest.h).
nlohmann::json result_inputs(const FileDigests& predictions, const FileDigests& dataset);

// A stable 16-hex-digit hash of a JSON value's text (FNV-1a, 64 bits).
std::string fingerprint_of(const nlohmann::json& value);

// The digest a JSON file of talkbench's carries of its own content: `j` (an
// object) with "content_xxh3" set to the 16 hex digits of XXH3-64 over the
// compact text (dump_json) of `j` without that key, the text taken from `j`
// read back, so writing and reading agree on every number and string.
// Example: with_content_digest({{"a", 1}}) holds "a" and "content_xxh3".
nlohmann::json with_content_digest(nlohmann::json j);
// Whether `j` is an object whose "content_xxh3" is the digest of the rest
// (false when it has none).
bool content_digest_matches(const nlohmann::json& j);

// Writes `r` atomically, with its content digest. Throws IoError.
void write_result(const std::filesystem::path& path, const SeqResult& r, const std::string& fingerprint,
                  const std::string& entry, const std::string& sequence);
// What read_result found at a path.
enum class ResultState {
  kAbsent,   // no file
  kOther,    // a result of another configuration (its fingerprint differs)
  kChanged,  // not what talkbench wrote: not valid JSON, a field missing, or content_xxh3 differs
  kUsable,
};
// The result at `path` when it is usable and carries `fingerprint`; nullopt
// otherwise (a stale, damaged or edited result is scored again), with why in
// `state`. Throws nothing.
std::optional<SeqResult> read_result(const std::filesystem::path& path, const std::string& fingerprint,
                                     ResultState* state = nullptr);
// The same for a result of any configuration (another run's, as `talkbench
// compare` reads them): nullopt when absent, damaged or edited.
std::optional<SeqResult> read_result_as_written(const std::filesystem::path& path, ResultState* state = nullptr);

// A per-vertex map (float32, (V,)): read back, or empty when its size is not
// `expected` (> 0) or it is damaged; written atomically, returning the
// digest of the bytes written (path empty). Throws IoError.
std::vector<float> read_vertex_map(const std::filesystem::path& p, std::int64_t expected);
FileDigest write_vertex_map(const std::filesystem::path& p, const std::vector<float>& v,
                            Durability durability = Durability::kDurable);
// The mean of the maps of `files` that read back (read_vertex_map; a missing
// or damaged one is left out), in double, stored as float; empty when none
// does. `used`: how many went into it.
std::vector<float> mean_vertex_map(const std::vector<std::filesystem::path>& files, std::int64_t expected,
                                   std::int64_t* used = nullptr);
// Whether the file at `p` holds the bytes `recorded` describes (bytes and
// xxh3; the path is not compared). Throws nothing.
bool map_matches(const std::filesystem::path& p, const FileDigest& recorded);

}  // namespace tb
