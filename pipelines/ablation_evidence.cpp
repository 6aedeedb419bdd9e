#include "pipelines/ablation_evidence.h"

#include <algorithm>
#include <cmath>
#include <set>

#include <fmt/format.h>

#include "baselines/still.h"
#include "core/error.h"
#include "core/interrupt.h"
#include "datasets/formats/npy.h"
#include "datasets/synth/speech.h"
#include "evaluation/run_dir.h"
#include "pipelines/ablation_report.h"

namespace tb {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// Grid columns: validation sequence id -> its index.
std::map<std::string, std::size_t> column_index(const std::vector<SampleInfo>& val) {
  std::map<std::string, std::size_t> index;
  for (std::size_t i = 0; i < val.size(); ++i) index[val[i].id] = i;
  return index;
}

std::size_t seed_row(const std::vector<std::uint64_t>& seeds, std::uint64_t seed) {
  const auto it = std::find(seeds.begin(), seeds.end(), seed);
  TB_CHECK(it != seeds.end(), InternalError, "ablate: seed {} is not among the config's seeds", seed);
  return static_cast<std::size_t>(it - seeds.begin());
}

SeedGrid empty_grid(std::int64_t seeds, std::size_t sequences) {
  SeedGrid g;
  g.seeds = seeds;
  g.sequences = static_cast<std::int64_t>(sequences);
  g.values.assign(static_cast<std::size_t>(g.seeds * g.sequences), NAN);
  return g;
}

// The score run's values of one method and metric: sequence id -> value.
std::map<std::string, double> values_of(const std::vector<MetricValue>& values, const std::string& method,
                                        const std::string& metric) {
  std::map<std::string, double> out;
  for (const MetricValue& v : values)
    if (v.method == method && v.metric == metric) out[v.sequence] = v.value;
  return out;
}

// A grid's mean and cluster-bootstrap CI, and each seed's mean.
json aggregate_json(const SeedGrid& g, const AggregateOptions& options, const std::vector<std::uint64_t>& seeds) {
  const ClusterAggregate a = cluster_aggregate(g, options);
  const std::size_t n = static_cast<std::size_t>(g.sequences);
  json per_seed = json::object();
  for (std::size_t s = 0; s < static_cast<std::size_t>(g.seeds) && s < seeds.size(); ++s) {
    std::vector<double> row;
    for (std::size_t i = 0; i < n; ++i) {
      const double x = g.values[s * n + i];
      if (std::isfinite(x)) row.push_back(x);
    }
    per_seed[std::to_string(seeds[s])] = row.empty() ? json() : json(mean_of(row));
  }
  return json{{"mean", std::isfinite(a.mean) ? json(a.mean) : json()},
              {"ci_low", std::isfinite(a.ci_low) ? json(a.ci_low) : json()},
              {"ci_high", std::isfinite(a.ci_high) ? json(a.ci_high) : json()},
              {"n", a.n_sequences},
              {"n_seeds", a.n_seeds},
              {"items", a.items},
              {"per_seed", per_seed}};
}

std::vector<float> read_map(const fs::path& p) {
  const NdArray a = read_npy(p);
  return a.to_vector<float>();
}

// One variant's "seeds", curve count and convergence epoch.
void add_run_curves(json& vj, const VariantEvidence& ve, const std::string& variant,
                    const std::vector<AblationRun>& runs, const std::vector<std::uint64_t>& seeds) {
  std::vector<double> epochs;
  int flattened = 0;
  for (const auto& r : runs) {
    if (r.variant != variant) continue;
    const CurveAssessment& c = ve.curves[seed_row(seeds, r.seed)];
    if (c.flattened) {
      ++flattened;
      epochs.push_back(c.converged_at);
    }
    vj["seeds"][std::to_string(r.seed)] = {{"label", r.label},
                                           {"validation_curve", c.to_json()},
                                           {"convergence_epoch", c.flattened ? json(c.converged_at) : json()},
                                           {"train_status", r.train["status"]},
                                           {"train_s", r.train["elapsed_s"]},
                                           {"final_loss", r.train["history"]["train"].back()[1]}};
  }
  vj["curves_flattened"] = flattened;
  vj["convergence_epoch"] = epochs.empty() ? json() : json(mean_of(epochs));
}

}  // namespace

AblationEvidence collect_ablation_evidence(const AblationConfig& config, const std::vector<AblationRun>& runs,
                                           const std::vector<MetricValue>& values, const std::string& still_label,
                                           const std::vector<SampleInfo>& val) {
  const auto columns = column_index(val);
  const auto seeds = static_cast<std::int64_t>(config.seeds.size());
  AblationEvidence evidence;
  evidence.seeds = config.seeds;
  evidence.sequences = static_cast<std::int64_t>(val.size());
  evidence.aggregate.seed = 0;
  for (const auto& v : config.variants) {
    VariantEvidence& ve = evidence.variants[v.name];
    for (const char* q : {"d_ver", "d_lmk", "d_close_3", "lap_energy_ratio", "p999_vertex_error"})
      ve.grids[q] = empty_grid(seeds, val.size());
    ve.curves.resize(config.seeds.size());
  }
  for (const auto& r : runs) {
    VariantEvidence& ve = evidence.variants[r.variant];
    const std::size_t s = seed_row(config.seeds, r.seed);
    for (const auto& m : ablation_metrics()) {
      for (const auto& [sequence, value] : values_of(values, r.label, m)) {
        const auto it = columns.find(sequence);
        if (it != columns.end()) ve.grids[m].values[s * val.size() + it->second] = value;
      }
    }
  }
  const auto still = values_of(values, still_label, "d_ver");
  if (!still.empty()) {
    SeedGrid g = empty_grid(seeds, val.size());
    for (const auto& [sequence, value] : still) {
      const auto it = columns.find(sequence);
      if (it == columns.end()) continue;
      for (std::size_t s = 0; s < config.seeds.size(); ++s) g.values[s * val.size() + it->second] = value;
    }
    evidence.still_dver = g;
  }
  // Validation curves (d_ver against the epoch) and the spacing of their points.
  std::vector<double> intervals;
  for (const auto& r : runs) {
    std::vector<double> x, y;
    for (const auto& e : r.train["history"]["val"]) {
      if (!e.contains("val_dver") || !e["val_dver"].is_number()) continue;
      x.push_back(e["epoch"].get<double>());
      y.push_back(e["val_dver"].get<double>());
    }
    for (std::size_t i = 1; i < x.size(); ++i) intervals.push_back(x[i] - x[i - 1]);
    evidence.variants[r.variant].curves[seed_row(config.seeds, r.seed)] = assess_curve(x, y);
  }
  evidence.eval_interval_epochs = intervals.empty() ? 0.0 : median_of(intervals);
  return evidence;
}

LaplacianEnergyMaps add_laplacian_evidence(AblationEvidence& evidence, const Dataset& ds,
                                           const std::vector<SampleInfo>& val, const std::vector<AblationRun>& runs,
                                           const fs::path& score_out, const std::vector<std::uint64_t>& seeds,
                                           double scale, const fs::path& mesh_path) {
  LaplacianEnergyMaps maps;
  if (!fs::exists(mesh_path)) return maps;
  maps.mesh = read_mesh(mesh_path);
  const Eigen::SparseMatrix<double> lap = maps.mesh->topology.uniform_laplacian();
  for (std::size_t i = 0; i < val.size(); ++i) {
    throw_if_interrupted("ablate: the Laplacian energy");
    const Sample s = ds.load(val[i]);
    const std::int64_t v = s.vertices.vertices();
    const double gt_e = laplacian_energy(lap, s.vertices.data(), s.vertices.frames(), v, s.template_v3, scale,
                                         &maps.ground_truth) /
                        static_cast<double>(std::max<std::int64_t>(1, s.vertices.frames()));
    maps.gt_frames += s.vertices.frames();
    for (const auto& r : runs) {
      const fs::path p = score_out / "predictions" / r.label / fmt::format("{}_condition_{}.npy", val[i].id, val[i].subject);
      if (!fs::exists(p)) continue;
      const std::vector<float> x = read_npy(p).to_vector<float>();
      const std::int64_t frames = static_cast<std::int64_t>(x.size()) / (3 * v);
      const double e = laplacian_energy(lap, x.data(), frames, v, s.template_v3, scale, &maps.variants[r.variant]) /
                       static_cast<double>(std::max<std::int64_t>(1, frames));
      if (gt_e > 0)
        evidence.variants[r.variant].grids["lap_energy_ratio"].values[seed_row(seeds, r.seed) * val.size() + i] =
            e / gt_e;
    }
  }
  return maps;
}

void add_outlier_evidence(AblationEvidence& evidence, const std::vector<SampleInfo>& val,
                          const std::vector<AblationRun>& runs, const fs::path& score_out,
                          const std::vector<std::uint64_t>& seeds) {
  for (const auto& r : runs) {
    for (std::size_t i = 0; i < val.size(); ++i) {
      const fs::path m = RunDir(score_out).sequence_map(r.label, val[i].id);
      if (!fs::exists(m)) continue;
      std::vector<double> err;
      for (float x : read_map(m)) err.push_back(x);
      evidence.variants[r.variant].grids["p999_vertex_error"].values[seed_row(seeds, r.seed) * val.size() + i] =
          quantile_of(err, 0.999);
    }
  }
}

json ablation_variants_json(const AblationConfig& config, const AblationEvidence& evidence,
                            const std::vector<AblationRun>& runs, const json& learned) {
  json variants = json::object();
  for (const auto& v : config.variants) {
    const VariantEvidence& ve = evidence.variants.at(v.name);
    json vj = {{"stage1", v.stage1},
               {"loss", ablation_loss_json(v.loss)},
               {"metrics", json::object()},
               {"seeds", json::object()}};
    for (const auto& m : ablation_metrics()) vj["metrics"][m] = aggregate_json(ve.grids.at(m), evidence.aggregate, config.seeds);
    for (const char* q : {"lap_energy_ratio", "p999_vertex_error"}) {
      const json a = aggregate_json(ve.grids.at(q), evidence.aggregate, config.seeds);
      vj[q] = a["mean"];
      vj[std::string(q) + "_ci"] = {a["ci_low"], a["ci_high"]};
    }
    vj["learned"] = learned.at(v.name);
    add_run_curves(vj, ve, v.name, runs, config.seeds);
    variants[v.name] = vj;
  }
  return variants;
}

json ablation_reference_json(const std::string& still_label, const std::vector<MetricValue>& values,
                             const std::vector<SampleInfo>& val, const AggregateOptions& aggregate) {
  const auto columns = column_index(val);
  json rj = {{"label", still_label}, {"description", kStillDescription}, {"metrics", json::object()}};
  for (const auto& m : ablation_metrics()) {
    SeedGrid g = empty_grid(1, val.size());
    for (const auto& [sequence, value] : values_of(values, still_label, m)) {
      const auto it = columns.find(sequence);
      if (it != columns.end()) g.values[it->second] = value;
    }
    rj["metrics"][m] = aggregate_json(g, aggregate, {0});
    rj["metrics"][m].erase("per_seed");
  }
  json reference = json::object();
  reference[still_label] = rj;
  return reference;
}

json stage1_curve_json(const json& s1) {
  std::vector<double> x, y;
  std::string source;
  if (s1.is_object() && s1.contains("history")) {
    for (const auto& e : s1["history"]["val"]) {
      if (!e.contains("val_loss") || !e["val_loss"].is_number()) continue;
      x.push_back(e["step"].get<double>());
      y.push_back(e["val_loss"].get<double>());
    }
    source = "validation Mel MAE";
    if (x.size() < kMinCurvePoints) {
      x.clear();
      y.clear();
      source = "training Mel MAE, mean per window of steps (the Stage I corpus has no validation part)";
      const json& tr = s1["history"]["train"];
      const std::size_t n = tr.size();
      const std::size_t windows = std::min<std::size_t>(n, static_cast<std::size_t>(kAblationCurvePoints));
      for (std::size_t w = 0; w < windows; ++w) {
        const std::size_t b = w * n / windows, e = (w + 1) * n / windows;
        double sum = 0;
        for (std::size_t k = b; k < e; ++k) sum += tr[k][1].get<double>();
        x.push_back(tr[e - 1][0].get<double>());
        y.push_back(sum / static_cast<double>(e - b));
      }
    }
  }
  const CurveAssessment a = assess_curve(x, y);
  json points = json::array();
  for (std::size_t i = 0; i < x.size(); ++i) points.push_back({x[i], y[i]});
  return {{"source", source}, {"x", "step"}, {"points", points}, {"assessment", a.to_json()}};
}

json ablation_dataset_json(const AblationConfig& config, const std::string& layout, const fs::path& dir,
                           bool synthetic, const std::string& split, const std::vector<SampleInfo>& val,
                           const std::vector<SampleInfo>& train, double scale) {
  json d = {{"layout", layout}, {"dir", dir.string()}, {"synthetic", synthetic}, {"split", split},
            {"part", "val"},    {"sequences", val.size()}, {"train_sequences", train.size()},
            {"scale", scale}};
  std::set<int> train_sentences, val_sentences, shared;
  std::set<std::string> val_subjects;
  for (const auto& i : train) train_sentences.insert(i.sentence_number);
  for (const auto& i : val) {
    val_sentences.insert(i.sentence_number);
    val_subjects.insert(i.subject);
    if (train_sentences.count(i.sentence_number)) shared.insert(i.sentence_number);
  }
  d["val_sentences"] = val_sentences;
  d["val_subjects"] = val_subjects.size();
  d["val_sentences_in_training"] = shared;
  std::vector<std::string> notes;
  if (!shared.empty())
    notes.push_back(fmt::format("{} of the {} validation sentence numbers are also spoken in training (by other "
                                "subjects): the validation part does not hold out whole sentences",
                                shared.size(), val_sentences.size()));
  if (synthetic && config.synth.sentences > static_cast<int>(synth_sentences().size()))
    notes.push_back(fmt::format("the synthetic corpus has {} texts and they repeat beyond them: sentence n and "
                                "n + {} have one text",
                                synth_sentences().size(), synth_sentences().size()));
  if (val.size() < 24)
    notes.push_back(
        fmt::format("only {} validation sequences: the CIs are wide (24 or more is the default)", val.size()));
  d["notes"] = notes;
  return d;
}

}  // namespace tb
