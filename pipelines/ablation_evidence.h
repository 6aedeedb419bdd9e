#pragma once
// The steps of an ablation's report between scoring and the claims
// (pipelines/ablation.h): the per (seed, sequence) grids of every variant from
// the score run's values, the still template's row, the validation curves,
// the Laplacian energy and outlier grids from the predictions, and the JSON
// that ablation.json holds for the variants, the reference, Stage I and the
// validation part. The verdicts on these numbers are
// pipelines/ablation_analysis.h.
//
//   const ScoreResult scored = score_run(so);
//   AblationEvidence e = collect_ablation_evidence(config, runs, scored.values, still, val);
//   const LaplacianEnergyMaps maps = add_laplacian_evidence(e, *ds, val, runs, so.out, config.seeds, scale, mesh);
//   add_outlier_evidence(e, val, runs, so.out, config.seeds);

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "datasets/dataset.h"
#include "datasets/formats/mesh.h"
#include "evaluation/summary.h"
#include "pipelines/ablation_analysis.h"
#include "pipelines/ablation_config.h"

namespace tb {

// One finished Stage II run of the sweep: (variant, seed), its folder,
// checkpoint and train.json.
struct AblationRun {
  std::string variant, label;
  std::uint64_t seed = 0;
  std::filesystem::path dir, checkpoint;
  nlohmann::json train;
};

// The variants' d_ver, d_lmk and d_close_3 grids (seeds x validation
// sequences, NaN where undefined) from the score run's values, the still
// template's d_ver in every seed's row, every run's validation curve (d_ver
// against the epoch) and the median spacing of their points. The Laplacian
// energy and outlier grids are left NaN for the two functions below.
AblationEvidence collect_ablation_evidence(const AblationConfig& config, const std::vector<AblationRun>& runs,
                                           const std::vector<MetricValue>& values, const std::string& still_label,
                                           const std::vector<SampleInfo>& val);

// Per vertex, the Laplacian energy of the displacements summed over frames
// (and, for a variant, over its seeds), with the ground truth's frame count.
struct LaplacianEnergyMaps {
  std::optional<Mesh> mesh;  // none: the corpus has no head.ply, and the maps are empty
  std::map<std::string, std::vector<double>> variants;
  std::vector<double> ground_truth;
  std::int64_t gt_frames = 0;
};

// Fills the "lap_energy_ratio" grids: each prediction's Laplacian energy per
// frame over its ground truth's (uniform Laplacian of mesh_path's topology,
// displacements from the subject's template, times `scale`); the predictions
// are score_out/predictions/<label>/<id>_condition_<subject>.npy.
LaplacianEnergyMaps add_laplacian_evidence(AblationEvidence& evidence, const Dataset& ds,
                                           const std::vector<SampleInfo>& val, const std::vector<AblationRun>& runs,
                                           const std::filesystem::path& score_out,
                                           const std::vector<std::uint64_t>& seeds, double scale,
                                           const std::filesystem::path& mesh_path);

// Fills the "p999_vertex_error" grids: the 99.9th percentile over vertices of
// each sequence's per-vertex mean error (the score run's maps).
void add_outlier_evidence(AblationEvidence& evidence, const std::vector<SampleInfo>& val,
                          const std::vector<AblationRun>& runs, const std::filesystem::path& score_out,
                          const std::vector<std::uint64_t>& seeds);

// ablation.json's "variants": per variant its loss, each quantity's mean and
// cluster-bootstrap CI with the per-seed means, whether it learned, its
// curves and convergence epoch, per seed its run.
nlohmann::json ablation_variants_json(const AblationConfig& config, const AblationEvidence& evidence,
                                      const std::vector<AblationRun>& runs, const nlohmann::json& learned);

// ablation.json's "reference": the still template's means and CIs.
nlohmann::json ablation_reference_json(const std::string& still_label, const std::vector<MetricValue>& values,
                                       const std::vector<SampleInfo>& val, const AggregateOptions& aggregate);

// Stage I's Mel loss curve from its train.json (validation when its corpus
// has a validation part, else the training loss in 12 windows) and whether
// it flattened; null when `stage1_train` is not a training record.
nlohmann::json stage1_curve_json(const nlohmann::json& stage1_train);

// ablation.json's "dataset": the validation part, its size, the sentence
// numbers it shares with training, and notes on what limits it.
nlohmann::json ablation_dataset_json(const AblationConfig& config, const std::string& layout,
                                     const std::filesystem::path& dir, bool synthetic, const std::string& split,
                                     const std::vector<SampleInfo>& val, const std::vector<SampleInfo>& train,
                                     double scale);

}  // namespace tb
