#include "pipelines/training_data.h"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "core/digest.h"
#include "core/error.h"
#include "core/interrupt.h"
#include "core/json_text.h"
#include "core/landmarks.h"
#include "core/progress.h"
#include "datasets/dataset.h"
#include "datasets/family.h"
#include "datasets/formats/mesh.h"
#include "datasets/formats/safetensors.h"
#include "datasets/split.h"
#include "metrics/weight_masks.h"
#include "model/content.h"
#include "speech/audio.h"
#include "speech/mel.h"

namespace tb {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr double kMelFrameS = 256.0 / 16000.0;

void hash_vector(Xxh3& h, const void* data, std::size_t bytes) {
  const std::uint64_t n = bytes;
  h.update(&n, sizeof n);
  if (bytes > 0) h.update(data, bytes);
}

template <typename T>
void hash_vec(Xxh3& h, const std::vector<T>& v) {
  hash_vector(h, v.data(), v.size() * sizeof(T));
}

}  // namespace

void TrainingDataOptions::check() const {
  TB_CHECK(stage == 1 || stage == 2, ConfigError, "training data: stage must be 1 or 2, not {}", stage);
  TB_CHECK(max_items >= 0, ConfigError, "training data: max_items must be >= 0, not {}", max_items);
  TB_CHECK(!dataset_dir.empty(), ConfigError, "training data: give the dataset folder");
}

ModelConfig checkpoint_config(const fs::path& checkpoint) {
  const SafeTensors st = SafeTensors::read(checkpoint);
  const auto it = st.metadata().find("talkbench.config");
  TB_CHECK(it != st.metadata().end(), FormatError, "{}: not a talkbench checkpoint (no talkbench.config)",
           checkpoint.string());
  const std::string what = checkpoint.string() + ": talkbench.config";
  return ModelConfig::from_json(parse_json(it->second, what), what);
}

std::int64_t dataset_vertex_count(const std::string& layout, const fs::path& dir, double fps) {
  DatasetOptions o;
  o.fps = fps;
  o.load_audio = false;
  const auto ds = open_dataset(layout, dir, o);
  if (ds->vertices_per_frame() > 0) return ds->vertices_per_frame();
  TB_CHECK(!ds->list().empty(), DatasetError, "{}: the {} dataset holds no sequence", dir.string(), layout);
  const Sample s = ds->load(ds->list().front());
  TB_CHECK(s.vertices.vertices() > 0, DatasetError, "{}: the {} sequences have no vertices", dir.string(), layout);
  return s.vertices.vertices();
}

std::string default_training_split(const std::string& layout, const Dataset* dataset) {
  return default_split(layout, dataset);
}

namespace {

// What the items are read into, beside the PreparedTraining: the sums for
// the weighting mask and the training subjects' templates.
struct ItemSums {
  std::vector<std::vector<float>> train_templates;
  std::vector<double> var_sum;  // per vertex, the training sequences' temporal variation summed
  std::int64_t var_n = 0;
};

// Per-vertex temporal variation of a sequence, sqrt(sum_a var_t), times
// `scale`, added to the sums.
void add_variation(ItemSums& sums, const VertexSequence& v, double scale) {
  const std::int64_t nv = v.vertices(), t = v.frames();
  if (sums.var_sum.empty()) sums.var_sum.assign(static_cast<std::size_t>(nv), 0.0);
  for (std::int64_t vi = 0; vi < nv; ++vi) {
    double acc = 0;
    for (int a = 0; a < 3; ++a) {
      double mean = 0, sq = 0;
      for (std::int64_t f = 0; f < t; ++f) mean += v.at(f, vi, a);
      mean /= static_cast<double>(t);
      for (std::int64_t f = 0; f < t; ++f) sq += (v.at(f, vi, a) - mean) * (v.at(f, vi, a) - mean);
      acc += sq / static_cast<double>(t);
    }
    sums.var_sum[static_cast<std::size_t>(vi)] += std::sqrt(acc) * scale;
  }
  ++sums.var_n;
}

// Stage II's target: the vertices (less the subject's template when the
// output is a displacement) in the paper's units, and the template; the
// reason when the sequence cannot be used.
std::string set_vertex_target(TrainItem& it, const Sample& s, const ModelConfig& config, PreparedTraining& out,
                              const TrainingDataOptions& options) {
  const VertexSequence& v = s.vertices;
  if (v.frames() < 2 || !v.all_finite()) return v.frames() < 2 ? "fewer than 2 vertex frames" : "non-finite vertices";
  if (out.data.vertices == 0) out.data.vertices = v.vertices();
  TB_CHECK(v.vertices() == out.data.vertices, ShapeError, "{}: {} vertices; the other sequences have {}", it.id,
           v.vertices(), out.data.vertices);
  TB_CHECK(v.vertices() == config.vertices, ConfigError,
           "{}: the sequences have {} vertices; the model configuration animates {} (a checkpoint is trained for "
           "one topology)",
           options.dataset_dir.string(), v.vertices(), config.vertices);
  const float k = static_cast<float>(out.scale);
  const auto width = static_cast<std::size_t>(3 * v.vertices());
  if (s.template_v3.size() == width) {
    it.template_v3.resize(width);
    for (std::size_t i = 0; i < width; ++i) it.template_v3[i] = s.template_v3[i] * k;
  } else if (config.displacement()) {
    return fmt::format("no neutral template of subject {} (the model's output is the motion added to it: "
                       "output.mode displacement)",
                       it.subject);
  }
  it.target.resize(v.size());
  for (std::size_t i = 0; i < v.size(); ++i) {
    const float base = config.displacement() ? s.template_v3[i % width] : 0.0f;
    it.target[i] = (v.data()[i] - base) * k;
  }
  it.target_frames = v.frames();
  return "";
}

// One item read and made a TrainItem, or the reason it is left out.
std::string make_item(TrainItem& it, const Dataset& ds, const SampleInfo& info, bool is_val,
                      const TrainingDataOptions& options, const ModelConfig& config, const MelSpectrogram& mel,
                      PreparedTraining& out, ItemSums& sums) {
  Sample s;
  try {
    s = ds.load(info);
  } catch (const Error& e) {
    return e.what();
  }
  if (!s.alignment)
    return s.alignment_error.empty() ? "no alignment (alignments/<id>.TextGrid; 'talkbench align' makes them)"
                                     : s.alignment_error;
  if (s.audio.samples.empty()) return "no audio";
  const SpeechAudio audio = normalise_speech_audio(s.audio, info.id);
  const std::int64_t need = std::max(config.speaker.receptive_field(), config.emotion.receptive_field());
  if (static_cast<std::int64_t>(audio.samples.size()) < need)
    return fmt::format("the audio is shorter than the style encoder's {} samples", need);
  const std::int64_t mel_frames = mel.frames(static_cast<std::int64_t>(audio.samples.size()));
  it.id = info.id;
  it.subject = info.subject;
  it.validation = is_val;
  try {
    const PhoneTrack track = phone_track(*s.alignment, mel_frames, kMelFrameS, info.id);
    it.phone_ids = track.ids;
    it.durations = track.frames;
  } catch (const Error& e) {
    return e.what();
  }
  it.style_audio = audio.samples;
  if (options.stage == 1) {
    const MelSpectrum m = mel.compute(audio.samples);
    TB_CHECK(m.frames == mel_frames && m.n_mels == config.mel_bins, InternalError,
             "{}: {} Mel frames of {} bins; expected {} of {}", info.id, m.frames, m.n_mels, mel_frames,
             config.mel_bins);
    it.target = m.values;
    it.target_frames = m.frames;
    return "";
  }
  const std::string why = set_vertex_target(it, s, config, out, options);
  if (!why.empty()) return why;
  if (!is_val) {
    add_variation(sums, s.vertices, out.scale);
    if (!s.template_v3.empty()) sums.train_templates.push_back(s.template_v3);
  }
  return "";
}

// The 68-landmark embedding's vertices and barycentric weights.
void add_landmarks(PreparedTraining& out, const TrainingDataOptions& options) {
  const fs::path lmk = !options.landmarks.empty() ? options.landmarks : options.dataset_dir / "landmarks_68.txt";
  if (!fs::exists(lmk)) {
    TB_CHECK(!options.need_landmarks, DatasetError,
             "{}: the landmark loss needs the 68-landmark embedding: give --landmarks FILE (core/landmarks.h text form)",
             lmk.string());
    return;
  }
  const LandmarkEmbedding e = LandmarkEmbedding::read_text(lmk);
  e.check_within(out.data.vertices);
  for (const auto& l : e.landmarks()) {
    for (int c = 0; c < 3; ++c) {
      out.data.landmark_vertices.push_back(l.vertices[static_cast<std::size_t>(c)]);
      out.data.landmark_bary.push_back(l.weights[static_cast<std::size_t>(c)]);
    }
  }
  out.info["landmarks"] = lmk.string();
}

// Lap-Mod's mesh Laplacian as triplets: uniform, or cotangent at the
// training subjects' mean template (the mesh's own positions when none).
void add_laplacian(PreparedTraining& out, const TrainingDataOptions& options,
                   const std::vector<std::vector<float>>& train_templates) {
  const fs::path mesh_path = !options.mesh.empty() ? options.mesh : options.dataset_dir / "head.ply";
  if (!fs::exists(mesh_path)) {
    TB_CHECK(!options.need_laplacian, DatasetError,
             "{}: Lap-Mod needs the mesh's faces: give --mesh FILE (the topology's .ply or .obj)", mesh_path.string());
    return;
  }
  const Mesh mesh = read_mesh(mesh_path);
  TB_CHECK(mesh.num_vertices() == out.data.vertices, ShapeError, "{}: {} vertices; the sequences have {}",
           mesh_path.string(), mesh.num_vertices(), out.data.vertices);
  Eigen::SparseMatrix<double> l;
  if (options.laplacian == LaplacianKind::kUniform) {
    l = mesh.topology.uniform_laplacian();
  } else {
    std::vector<float> mean = mesh.positions;
    if (!train_templates.empty()) {
      std::fill(mean.begin(), mean.end(), 0.0f);
      for (const auto& t : train_templates) {
        TB_CHECK(t.size() == mean.size(), ShapeError, "a template has {} values, not {}", t.size(), mean.size());
        for (std::size_t i = 0; i < t.size(); ++i) mean[i] += t[i] / static_cast<float>(train_templates.size());
      }
    }
    l = mesh.topology.cotangent_laplacian(mean.data(), out.data.vertices);
  }
  for (int k = 0; k < l.outerSize(); ++k) {
    for (Eigen::SparseMatrix<double>::InnerIterator it(l, k); it; ++it) {
      out.data.lap_rows.push_back(static_cast<std::int32_t>(it.row()));
      out.data.lap_cols.push_back(static_cast<std::int32_t>(it.col()));
      out.data.lap_values.push_back(static_cast<float>(it.value()));
    }
  }
  out.info["mesh"] = mesh_path.string();
  out.info["laplacian"] = laplacian_names().name(options.laplacian);
}

// Stage II's weighting mask from the training sequences' variation, the
// landmarks and the Laplacian.
void add_stage_two_data(PreparedTraining& out, const TrainingDataOptions& options, const ModelConfig& config,
                        const ItemSums& sums) {
  out.data.fps = config.fps;
  std::vector<float> variation(sums.var_sum.size());
  for (std::size_t i = 0; i < sums.var_sum.size(); ++i)
    variation[i] = static_cast<float>(sums.var_sum[i] / sums.var_n);
  WeightMaskOptions mo;
  mo.levels = options.mask_levels.empty() ? family_mask_levels(out.layout, mo.levels) : options.mask_levels;
  const WeightMask mask = derive_weight_mask(variation, mo);
  out.data.vertex_weights = mask.weight;
  out.info["mask"] = {{"levels", mo.levels}, {"thresholds", mask.thresholds}, {"counts", mask.counts}};
  add_landmarks(out, options);
  add_laplacian(out, options, sums.train_templates);
}

// The digest of everything the items and the Stage II data hold.
std::string training_data_digest(const TrainData& data) {
  Xxh3 h;
  for (const TrainItem& it : data.items) {
    hash_vector(h, it.id.data(), it.id.size());
    hash_vec(h, it.phone_ids);
    hash_vec(h, it.durations);
    hash_vec(h, it.style_audio);
    hash_vec(h, it.target);
    hash_vec(h, it.template_v3);
    const std::int64_t flags[2] = {it.target_frames, it.validation ? 1 : 0};
    h.update(flags, sizeof flags);
  }
  hash_vec(h, data.vertex_weights);
  hash_vec(h, data.landmark_vertices);
  hash_vec(h, data.landmark_bary);
  hash_vec(h, data.lap_rows);
  hash_vec(h, data.lap_cols);
  hash_vec(h, data.lap_values);
  return fmt::format("{:016x}", h.value());
}

}  // namespace

PreparedTraining prepare_training_data(const TrainingDataOptions& options, const ModelConfig& config) {
  options.check();
  PreparedTraining out;
  if (!options.layout.empty()) check_layout_name(options.layout);  // a typo is named before the folder is looked at
  out.layout = resolved_layout({options.layout, options.dataset_dir});
  const DatasetFamily* family = family_of_layout(out.layout);
  TB_CHECK(options.stage == 1 || family != nullptr, ConfigError,
           "{}: Stage II trains on vertices; the {} layout has none (use vocaset or biwi; {} is for Stage I: --stage 1)",
           options.dataset_dir.string(), out.layout, out.layout);
  DatasetOptions dopt;
  dopt.alignments_dir = options.alignments_dir;
  if (family != nullptr) dopt.fps = config.fps;
  const std::unique_ptr<Dataset> ds = open_dataset(out.layout, options.dataset_dir, dopt);
  out.split = options.split.empty() ? default_training_split(out.layout, ds.get()) : options.split;
  const Split split = load_split(out.split);
  std::vector<SampleInfo> train = select(*ds, split, SplitPart::kTrain);
  const std::vector<SampleInfo> val = select(*ds, split, SplitPart::kVal);
  TB_CHECK(!train.empty(), DatasetError, "{}: the {} split selects no training item", options.dataset_dir.string(),
           out.split);
  if (options.max_items > 0 && static_cast<int>(train.size()) > options.max_items) train.resize(options.max_items);
  if (options.stage == 2) {
    out.scale = family->scale;
    out.units = ds->units();
    TB_CHECK(std::abs(ds->fps() - config.fps) < 1e-9, ConfigError,
             "{}: the model configuration animates at {:g} fps; the {} sequences are at {:g} fps",
             options.dataset_dir.string(), config.fps, out.layout, ds->fps());
  }

  const MelSpectrogram mel;
  ItemSums sums;
  std::vector<std::pair<const SampleInfo*, bool>> all;
  for (const auto& s : train) all.emplace_back(&s, false);
  for (const auto& s : val) all.emplace_back(&s, true);
  Progress progress("read training data", static_cast<std::int64_t>(all.size()), "item");
  for (const auto& [info, is_val] : all) {
    throw_if_interrupted("reading the training data");
    progress.tick();
    TrainItem it;
    const std::string why = make_item(it, *ds, *info, is_val, options, config, mel, out, sums);
    if (!why.empty()) {
      out.left_out.push_back({info->id, why});
      continue;
    }
    (is_val ? out.val_items : out.train_items) += 1;
    out.data.items.push_back(std::move(it));
  }
  progress.finish();
  TB_CHECK(out.train_items > 0, DatasetError, "{}: no usable training item in the {} split ({} left out{})",
           options.dataset_dir.string(), out.split, out.left_out.size(),
           out.left_out.empty() ? "" : "; first: " + out.left_out.front().item + ": " + out.left_out.front().reason);

  out.info = {{"layout", out.layout},
              {"split", out.split},
              {"train_items", out.train_items},
              {"val_items", out.val_items},
              {"left_out", out.left_out.size()}};
  if (options.stage == 2) add_stage_two_data(out, options, config, sums);
  out.data.digest = training_data_digest(out.data);
  out.info["digest"] = out.data.digest;
  return out;
}

}  // namespace tb
