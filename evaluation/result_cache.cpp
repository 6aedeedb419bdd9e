#include "evaluation/result_cache.h"

#include <fmt/format.h>

#include "core/atomic_file.h"
#include "core/error.h"
#include "core/json_text.h"
#include "datasets/formats/npy.h"

namespace tb {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

std::uint64_t fnv1a(const std::string& s) {
  std::uint64_t h = 1469598103934665603ull;
  for (unsigned char c : s) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

json sequence_value_json(const SequenceValue& v) {
  return {{"defined", v.defined}, {"value", v.value}, {"sum", v.sum}, {"sum_sq", v.sum_sq}, {"count", v.count}};
}
SequenceValue sequence_value_from(const json& j) {
  SequenceValue v;
  v.defined = j.at("defined").get<bool>();
  v.value = j.at("value").get<double>();
  v.sum = j.at("sum").get<double>();
  v.sum_sq = j.at("sum_sq").get<double>();
  v.count = j.at("count").get<std::int64_t>();
  return v;
}

json seq_result_json(const SeqResult& r, const std::string& fingerprint, const std::string& entry,
                     const std::string& sequence) {
  json j = {{"fingerprint", fingerprint}, {"entry", entry},    {"sequence", sequence}, {"scored", r.scored},
            {"non_finite", r.non_finite}, {"inputs", r.inputs}};
  json rejected = json::array();
  for (const auto& x : r.rejected) rejected.push_back({{"item", x.item}, {"reason", x.reason}});
  j["rejected"] = rejected;
  if (!r.scored) {
    j["reason"] = r.reason;
    return j;
  }
  j["condition"] = r.condition;
  j["frames"] = r.frames;
  j["pred_frames"] = r.pred_frames;
  j["gt_frames"] = r.gt_frames;
  j["pred_dropped"] = r.pred_dropped;
  j["gt_dropped"] = r.gt_dropped;
  json values = json::object();
  for (const auto& [k, v] : r.values) values[k] = sequence_value_json(v);
  j["values"] = values;
  j["events"] = r.events;
  j["events_source"] = r.events_source;
  j["mouth_pred"] = r.mouth_pred;
  j["mouth_gt"] = r.mouth_gt;
  j["candidates"] = r.candidates;
  if (!r.samples.empty()) {
    j["samples"] = r.samples;
    j["sample_spread"] = r.sample_spread;
    j["sample_diversity"] = r.sample_diversity;
  }
  return j;
}

std::optional<SeqResult> seq_result_from(const json& j, const std::string& fingerprint) {
  try {
    if (!j.is_object() || j.value("fingerprint", std::string()) != fingerprint) return std::nullopt;
    SeqResult r;
    r.scored = j.at("scored").get<bool>();
    r.non_finite = j.at("non_finite").get<std::int64_t>();
    r.inputs = j.at("inputs");
    for (const auto& x : j.at("rejected"))
      r.rejected.push_back({x.at("item").get<std::string>(), x.at("reason").get<std::string>()});
    if (!r.scored) {
      r.reason = j.at("reason").get<std::string>();
      return r;
    }
    r.condition = j.at("condition").get<std::string>();
    r.frames = j.at("frames").get<std::int64_t>();
    r.pred_frames = j.at("pred_frames").get<std::int64_t>();
    r.gt_frames = j.at("gt_frames").get<std::int64_t>();
    r.pred_dropped = j.at("pred_dropped").get<std::int64_t>();
    r.gt_dropped = j.at("gt_dropped").get<std::int64_t>();
    for (auto it = j.at("values").begin(); it != j.at("values").end(); ++it)
      r.values[it.key()] = sequence_value_from(it.value());
    r.events = j.at("events").get<std::vector<std::int64_t>>();
    r.events_source = j.at("events_source").get<std::string>();
    r.mouth_pred = j.at("mouth_pred").get<std::vector<double>>();
    r.mouth_gt = j.at("mouth_gt").get<std::vector<double>>();
    r.candidates = j.at("candidates");
    if (j.contains("samples")) {
      r.samples = j.at("samples").get<std::vector<int>>();
      r.sample_spread = j.at("sample_spread").get<std::map<std::string, double>>();
      r.sample_diversity = j.at("sample_diversity").get<double>();
    }
    return r;
  } catch (const json::exception&) {
    return std::nullopt;  // a damaged result is scored again
  }
}

}  // namespace

json result_inputs(const FileDigests& predictions, const FileDigests& dataset) {
  auto list = [](const FileDigests& ds) {
    json out = json::array();
    for (const auto& d : ds) out.push_back({d.path, d.bytes, d.hex()});
    return out;
  };
  return {{"predictions", list(predictions)}, {"dataset", list(dataset)}};
}

std::string fingerprint_of(const json& value) { return fmt::format("{:016x}", fnv1a(dump_json(value))); }

void write_result(const fs::path& path, const SeqResult& r, const std::string& fingerprint, const std::string& entry,
                  const std::string& sequence) {
  write_file_atomic(path, dump_json(seq_result_json(r, fingerprint, entry, sequence)) + "\n",
                    Durability::kResumePoint);
}

std::optional<SeqResult> read_result(const fs::path& path, const std::string& fingerprint) {
  std::error_code ec;
  if (!fs::exists(path, ec)) return std::nullopt;
  try {
    const json j = json::parse(read_file(path), nullptr, false);
    return seq_result_from(j, fingerprint);
  } catch (const Error&) {
    return std::nullopt;
  }
}

std::vector<float> read_vertex_map(const fs::path& p, std::int64_t expected) {
  try {
    std::vector<float> v = read_npy(p).to_vector<float>();
    if (expected > 0 && static_cast<std::int64_t>(v.size()) != expected) return {};
    return v;
  } catch (const Error&) {
    return {};
  }
}

void write_vertex_map(const fs::path& p, const std::vector<float>& v, Durability durability) {
  write_npy(p, v.data(), {static_cast<std::int64_t>(v.size())}, durability);
}

}  // namespace tb
