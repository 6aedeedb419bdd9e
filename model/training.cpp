#include "model/training.h"

#include <algorithm>
#include <chrono>
#include <csignal>
#include <exception>
#include <cstdlib>
#include <cmath>
#include <map>
#include <set>

#include <ATen/CPUGeneratorImpl.h>
#include <fmt/format.h>
#include <fmt/ranges.h>

#include "core/digest.h"
#include "core/error.h"
#include "core/json_text.h"
#include "datasets/formats/safetensors.h"
#include "model/adam.h"
#include "model/checkpoint.h"
#include "model/distributed.h"
#include "model/losses.h"
#include "model/train_state.h"
#include "metrics/aggregate.h"

namespace tb {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// The tensors of one batch.
struct Batch {
  torch::Tensor ids, durations;  // [B, P] int64
  torch::Tensor audio, samples;  // [B, S] float, [B] int64
  torch::Tensor target, pad;     // [B, F, dim] float, [B, F] bool (true past an item's frames)
  std::vector<std::int64_t> frames;
  std::int64_t size = 0;
};

// style_of[k]: the item whose audio item k's style encoder hears (empty: its own).
Batch make_batch(const TrainData& data, const std::vector<std::int32_t>& index, std::int64_t dim,
                 const std::vector<std::int32_t>& style_of = {}) {
  auto style_item = [&](std::size_t k) -> const TrainItem& {
    return data.items[static_cast<std::size_t>(style_of.empty() ? index[k] : style_of[k])];
  };
  Batch b;
  b.size = static_cast<std::int64_t>(index.size());
  std::int64_t p = 1, s = 1, f = 1;
  for (const auto i : index) {
    const TrainItem& it = data.items[static_cast<std::size_t>(i)];
    p = std::max<std::int64_t>(p, static_cast<std::int64_t>(it.phone_ids.size()));
    f = std::max(f, it.target_frames);
  }
  for (std::size_t k = 0; k < index.size(); ++k) {
    s = std::max<std::int64_t>(s, static_cast<std::int64_t>(style_item(k).style_audio.size()));
  }
  b.ids = torch::zeros({b.size, p}, torch::kInt64);
  b.durations = torch::zeros({b.size, p}, torch::kInt64);
  b.audio = torch::zeros({b.size, s}, torch::kFloat32);
  b.samples = torch::zeros({b.size}, torch::kInt64);
  b.target = torch::zeros({b.size, f, dim}, torch::kFloat32);
  b.pad = torch::ones({b.size, f}, torch::kBool);
  for (std::int64_t k = 0; k < b.size; ++k) {
    const TrainItem& it = data.items[static_cast<std::size_t>(index[static_cast<std::size_t>(k)])];
    const auto np = static_cast<std::int64_t>(it.phone_ids.size());
    std::copy(it.phone_ids.begin(), it.phone_ids.end(), b.ids[k].data_ptr<std::int64_t>());
    std::copy(it.durations.begin(), it.durations.end(), b.durations[k].data_ptr<std::int64_t>());
    (void)np;
    const auto& style = style_item(static_cast<std::size_t>(k)).style_audio;
    std::copy(style.begin(), style.end(), b.audio[k].data_ptr<float>());
    b.samples[k] = static_cast<std::int64_t>(style.size());
    std::copy(it.target.begin(), it.target.end(), b.target[k].data_ptr<float>());
    b.pad[k].slice(0, 0, it.target_frames).fill_(false);
    b.frames.push_back(it.target_frames);
  }
  return b;
}

struct LossParts {
  torch::Tensor total;
  std::map<std::string, double> terms;
};

// A rank's part of a global batch (data-parallel training): each term of the
// part is scaled by its count over the whole batch's, so the ranks' terms sum
// to the whole batch's; the parameter-only terms are rank 0's alone.
struct Share {
  double frames = 1;             // local / global valid frames
  double pairs = 1;              // local / global valid first differences (frame pairs)
  bool parameter_terms = true;   // add the regulariser (rank 0)
};

// Share of `part` in `whole` (item indices into data.items).
Share share_of(const TrainData& data, const std::vector<std::int32_t>& part, const std::vector<std::int32_t>& whole,
               bool parameter_terms) {
  auto counts = [&](const std::vector<std::int32_t>& index) {
    std::int64_t frames = 0, pairs = 0;
    for (const auto i : index) {
      frames += data.items[static_cast<std::size_t>(i)].target_frames;
      pairs += data.items[static_cast<std::size_t>(i)].target_frames - 1;
    }
    return std::pair<double, double>(static_cast<double>(frames), static_cast<double>(pairs));
  };
  const auto [lf, lp] = counts(part);
  const auto [gf, gp] = counts(whole);
  return {lf / gf, lp / gp, parameter_terms};
}

// Rank `rank`'s contiguous part of a global batch: items [r c, (r + 1) c), c = ceil(B / world).
std::vector<std::int32_t> part_of(const std::vector<std::int32_t>& batch, int rank, int world) {
  const std::size_t chunk = (batch.size() + static_cast<std::size_t>(world) - 1) / static_cast<std::size_t>(world);
  const std::size_t begin = std::min(batch.size(), static_cast<std::size_t>(rank) * chunk);
  const std::size_t end = std::min(batch.size(), begin + chunk);
  return {batch.begin() + static_cast<std::ptrdiff_t>(begin), batch.begin() + static_cast<std::ptrdiff_t>(end)};
}

// The loss terms' names of a run, in the order the ranks sum them.
std::vector<std::string> term_names(int stage, const StageTwoLoss& o) {
  if (stage == 1) return {"mel"};
  std::vector<std::string> n = {"vertex"};
  if (o.temporal) n.push_back("vertex_temporal");
  if (o.landmarks) {
    n.push_back("landmark");
    if (o.temporal) n.push_back("landmark_temporal");
  }
  if (o.regulariser != Regulariser::kNone && o.lambda > 0) n.push_back(regulariser_names().name(o.regulariser));
  return n;
}

// The loss tensors the run needs, built once.
using LossContext = nn::StageTwoLossContext;

torch::Tensor mel_mae(const torch::Tensor& pred, const torch::Tensor& gt, const torch::Tensor& pad) {
  const auto valid = pad.logical_not().to(pred.dtype()).unsqueeze(-1);  // [B, T, 1]
  return ((pred - gt).abs() * valid).sum() / (valid.sum().clamp_min(1.0) * pred.size(2));
}

// share: nullptr for the whole batch (one process), else this rank's part.
// resampled: F_s2 before its last layer (NetworkImpl::resampled).
LossParts stage_two_loss(nn::Network& net, const torch::Tensor& resampled, const Batch& b, const StageTwoLoss& o,
                         const LossContext& c, const Share* share = nullptr) {
  nn::StageTwoScales scales;
  if (share != nullptr) scales = {share->frames, share->pairs, share->parameter_terms};
  nn::StageTwoTerms t = nn::stage_two_loss(o, c, resampled, b.target, b.pad, net->vertex_out->weight,
                                           net->vertex_out->bias, scales);
  return {t.total, std::move(t.terms)};
}

// Mean per-vertex Euclidean distance over the valid frames ([B, F, 3V]).
double mean_vertex_distance(const torch::Tensor& pred, const torch::Tensor& gt, const torch::Tensor& pad) {
  const auto b = pred.size(0), f = pred.size(1), v = pred.size(2) / 3;
  const auto d = (pred - gt).reshape({b, f, v, 3}).pow(2).sum(3).sqrt().mean(2);  // [B, F]
  const auto valid = pad.logical_not().to(d.dtype());
  return ((d * valid).sum() / valid.sum().clamp_min(1.0)).item<double>();
}

// Stage I trains all but F_s2; Stage II freezes F_s1 and the style
// networks' convolutional feature encoders, from a Stage I checkpoint its
// phoneme encoder too (from scratch the encoder is trained: frozen at its
// random weights it would be noise).
bool trained_in(int stage, bool from_scratch, const std::string& name) {
  const auto starts = [&](const char* p) { return name.rfind(p, 0) == 0; };
  if (stage == 1) return !starts("vertex_head.");
  if (starts("mel_linear.")) return false;
  // The Wav2Vec2 convolutional feature encoders (Hugging Face's
  // freeze_feature_encoder): their features are computed once per clip.
  if (nn::frozen_in_stage_two(name)) return false;
  return from_scratch || !starts("encoder.");
}

// The items whose audio the style encoder hears for a training batch
// (TrainOptions::style_reference kOther): per item, another training item of
// its subject drawn by (seed, step, position); its own when it has none.
std::vector<std::int32_t> style_references(const TrainData& data, const std::vector<std::int32_t>& batch,
                                           const std::map<std::string, std::vector<std::int32_t>>& by_subject,
                                           std::uint64_t seed, std::int64_t step) {
  std::vector<std::int32_t> out;
  for (std::size_t k = 0; k < batch.size(); ++k) {
    const TrainItem& it = data.items[static_cast<std::size_t>(batch[k])];
    const auto found = by_subject.find(it.subject);
    if (found == by_subject.end() || found->second.size() < 2) {
      out.push_back(batch[k]);
      continue;
    }
    const auto& pool = found->second;
    SplitMix64 rng(seed ^ (0xD1B54A32D192ED03ull * static_cast<std::uint64_t>(step + 1)) ^
                   (0x8CB92BA72F3D8DD7ull * static_cast<std::uint64_t>(k + 1)));
    // One of the others: a draw among pool.size() - 1, skipping the item itself.
    const auto self = static_cast<std::size_t>(std::find(pool.begin(), pool.end(), batch[k]) - pool.begin());
    std::size_t j = static_cast<std::size_t>(rng.below(pool.size() - 1));
    if (j >= self) ++j;
    out.push_back(pool[j]);
  }
  return out;
}

// Whether the checkpoint at `path` reads and carries `meta` and `config`
// (what save_checkpoint writes besides the tensors). Throws nothing.
bool checkpoint_holds(const fs::path& path, const std::map<std::string, std::string>& meta, const ModelConfig& config) {
  try {
    if (!fs::is_regular_file(path)) return false;
    const SafeTensors st = SafeTensors::read(path);
    const auto& m = st.metadata();
    const auto cfg = m.find("talkbench.config");
    if (cfg == m.end() || cfg->second != config.to_json().dump()) return false;
    for (const auto& [key, value] : meta) {
      const auto it = m.find(key);
      if (it == m.end() || it->second != value) return false;
    }
    return true;
  } catch (const std::exception&) {
    return false;
  }
}

std::string hex_of(const torch::Tensor& bytes) {
  const auto t = bytes.contiguous();
  const auto* p = t.data_ptr<std::uint8_t>();
  static const char* digits = "0123456789abcdef";
  std::string s;
  s.reserve(static_cast<std::size_t>(t.numel()) * 2);
  for (std::int64_t i = 0; i < t.numel(); ++i) {
    s.push_back(digits[p[i] >> 4]);
    s.push_back(digits[p[i] & 15]);
  }
  return s;
}

torch::Tensor bytes_of_hex(const std::string& s, const std::string& what) {
  TB_CHECK(s.size() % 2 == 0, FormatError, "{}: the generator state is not hex", what);
  auto t = torch::empty({static_cast<std::int64_t>(s.size() / 2)}, torch::kUInt8);
  auto* p = t.data_ptr<std::uint8_t>();
  auto nibble = [&](char c) -> int {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    throw FormatError(fmt::format("{}: the generator state is not hex", what));
  };
  for (std::size_t i = 0; i < s.size() / 2; ++i) p[i] = static_cast<std::uint8_t>(nibble(s[2 * i]) * 16 + nibble(s[2 * i + 1]));
  return t;
}

// Every item's shapes against the configuration; ShapeError or ConfigError
// naming the item.
void check_training_data(const TrainRequest& request, const TrainData& data, std::int64_t dim) {
  for (const TrainItem& it : data.items) {
    TB_CHECK(it.phone_ids.size() == it.durations.size() && !it.phone_ids.empty(), ShapeError,
             "training item {}: {} phone ids and {} durations", it.id, it.phone_ids.size(), it.durations.size());
    TB_CHECK(it.target_frames >= 2 && static_cast<std::int64_t>(it.target.size()) == it.target_frames * dim,
             ShapeError, "training item {}: the target holds {} values, not {} frames x {}", it.id, it.target.size(),
             it.target_frames, dim);
    TB_CHECK(!it.style_audio.empty(), ShapeError, "training item {}: no style audio", it.id);
  }
  if (request.options.stage == 2) {
    TB_CHECK(data.vertices == request.config.vertices, ConfigError,
             "training: the configuration animates {} vertices; the data has {}", request.config.vertices,
             data.vertices);
    TB_CHECK(static_cast<std::int64_t>(data.vertex_weights.size()) == data.vertices, ShapeError,
             "training: {} mask weights for {} vertices", data.vertex_weights.size(), data.vertices);
  }
}

// Stage II from a Stage I checkpoint: its tensors but F_s2's; Stage II's
// output weights at zero; the output bias at the training items' mean target
// frame. Returns train.json's "init" ({} from scratch).
json initialise_network(nn::Network& net, const TrainRequest& request, const TrainData& data,
                        const std::vector<std::int32_t>& train_index, std::int64_t dim) {
  const int stage = request.options.stage;
  json init_info = json::object();
  if (!request.init.empty()) {
    TB_CHECK(stage == 2, ConfigError, "training: an initial checkpoint is for Stage II only");
    LoadedCheckpoint init = load_checkpoint(request.init);
    const auto from = init.net->named_parameters();
    torch::NoGradGuard no_grad;
    std::int64_t copied = 0;
    for (auto& p : net->named_parameters()) {
      if (p.key().rfind("vertex_head.", 0) == 0) continue;
      const auto* q = from.find(p.key());
      TB_CHECK(q != nullptr && q->sizes() == p.value().sizes(), ModelError,
               "{}: the Stage I checkpoint does not fit the Stage II configuration: tensor '{}' is {}",
               request.init.string(), p.key(), q == nullptr ? "missing" : "of another shape");
      p.value().copy_(*q);
      ++copied;
    }
    init_info = {{"checkpoint", request.init.string()}, {"tensors_copied", copied}};
  }
  // The output layer's bias starts at the training items' mean target frame
  // (the mean displacement, or the mean face, for Stage II; the mean spectrum
  // for Stage I), so training learns the motion around it: a bias moves by
  // at most about lr per step, and VOCAset's faces (x 100) lie about 10 units
  // from 0. Stage II's output weights start at zero (as FaceFormer's do): a
  // Kaiming-initialised 3 N_v x D layer would add about 0.5 cm of noise to
  // every vertex before the first step, more than the motion.
  if (stage == 2) {
    torch::NoGradGuard no_grad;
    net->vertex_out->weight.zero_();
  }
  {
    std::vector<double> mean(static_cast<std::size_t>(dim), 0.0);
    std::int64_t frames = 0;
    for (const auto i : train_index) {
      const TrainItem& it = data.items[static_cast<std::size_t>(i)];
      for (std::int64_t f = 0; f < it.target_frames; ++f) {
        const float* row = it.target.data() + f * dim;
        for (std::int64_t k = 0; k < dim; ++k) mean[static_cast<std::size_t>(k)] += row[k];
      }
      frames += it.target_frames;
    }
    std::vector<float> m(mean.size());
    for (std::size_t k = 0; k < mean.size(); ++k) m[k] = static_cast<float>(mean[k] / static_cast<double>(frames));
    torch::NoGradGuard no_grad;
    auto& bias = stage == 1 ? net->mel_linear->bias : net->vertex_out->bias;
    bias.copy_(torch::from_blob(m.data(), {dim}, torch::kFloat32));
  }
  return init_info;
}

// Stage II's loss inputs: the mask weights, the landmarks, Lap-Mod's Laplacian.
LossContext loss_context(const TrainOptions& o, const TrainData& data) {
  LossContext lc;
  if (o.stage == 2) {
    const auto v = data.vertices;
    lc.weights = torch::from_blob(const_cast<float*>(data.vertex_weights.data()), {v}, torch::kFloat32).clone();
    lc.ones = torch::ones({v}, torch::kFloat32);
    if (o.loss.landmarks) {
      const auto l = static_cast<std::int64_t>(data.landmark_vertices.size() / 3);
      TB_CHECK(l == 68 && data.landmark_bary.size() == data.landmark_vertices.size(), ConfigError,
               "training: the landmark loss needs the 68-landmark embedding; the data has {}", l);
      lc.set_landmarks(data.landmark_vertices, data.landmark_bary, v);
      lc.landmark_weights = nn::landmark_weights(l, o.loss.inner_mouth_weight);
    }
    if (o.loss.regulariser == Regulariser::kLapMod) {
      const auto n = static_cast<std::int64_t>(data.lap_values.size());
      TB_CHECK(n > 0 && data.lap_rows.size() == data.lap_values.size() && data.lap_cols.size() == data.lap_values.size(),
               ConfigError, "training: Lap-Mod needs the mesh Laplacian; the data has none");
      auto idx = torch::stack({torch::tensor(std::vector<std::int64_t>(data.lap_rows.begin(), data.lap_rows.end())),
                               torch::tensor(std::vector<std::int64_t>(data.lap_cols.begin(), data.lap_cols.end()))});
      auto val = torch::from_blob(const_cast<float*>(data.lap_values.data()), {n}, torch::kFloat32).clone();
      lc.laplacian = torch::sparse_coo_tensor(idx, val, {v, v}).coalesce();
    }
  }
  return lc;
}

// A validation pass's sums over the validation items (eval mode, no
// gradients): the loss, and for Stage II the mean vertex distance and the
// still template's. Data-parallel: each rank runs its part of every
// validation batch and the sums are all-reduced.
struct ValidationSums {
  double loss = 0, dver = 0, still = 0;
  bool still_known = true;  // every item has its template (absolute output)
  std::int64_t n = 0;       // items
};

ValidationSums validation_sums(nn::Network& net, const TrainRequest& request, const TrainData& data,
                               const std::vector<std::int32_t>& val_index, std::int64_t dim, const LossContext& lc,
                               ProcessGroup* group, int rank, int world) {
  const TrainOptions& o = request.options;
  const int stage = o.stage;
  const bool writer = rank == 0;
  torch::NoGradGuard no_grad;
  net->eval();
  double loss_sum = 0, dver_sum = 0, still_sum = 0;
  bool still_known = true;
  std::int64_t n = 0;
  std::vector<std::int32_t> sorted = val_index;
  for (std::size_t i = 0; i < sorted.size(); i += static_cast<std::size_t>(o.batch_size)) {
    const std::size_t end = std::min(sorted.size(), i + static_cast<std::size_t>(o.batch_size));
    const std::vector<std::int32_t> whole(sorted.begin() + static_cast<std::ptrdiff_t>(i),
                                          sorted.begin() + static_cast<std::ptrdiff_t>(end));
    const auto size = static_cast<std::int64_t>(whole.size());
    n += size;
    const std::vector<std::int32_t> idx = group ? part_of(whole, rank, world) : whole;
    if (idx.empty()) continue;
    const Share share = group ? share_of(data, idx, whole, writer) : Share{};
    const Share* sh = group ? &share : nullptr;
    const Batch b = make_batch(data, idx, dim);
    const auto style = net->style(b.audio, b.samples);
    const auto d = net->decode(b.ids, b.durations, style);
    if (stage == 1) {
      const auto l = mel_mae(net->mel(d), b.target, b.pad);
      loss_sum += (sh != nullptr ? l * sh->frames : l).item<double>() * size;
    } else {
      const auto x = net->resampled(d, b.frames);
      const auto pred = net->vertex_out(x);  // past an item's frames the bias: mean_vertex_distance leaves them out
      loss_sum += stage_two_loss(net, x, b, o.loss, lc, sh).total.item<double>() * size;
      const double dver = mean_vertex_distance(pred, b.target, b.pad);
      dver_sum += (sh != nullptr ? dver * sh->frames : dver) * size;
      // Doing nothing: the displacement 0, or the subject's template held still.
      torch::Tensor still = torch::zeros_like(pred);
      if (!request.config.displacement()) {
        for (std::size_t k = 0; k < idx.size(); ++k) {
          const TrainItem& it = data.items[static_cast<std::size_t>(idx[k])];
          if (static_cast<std::int64_t>(it.template_v3.size()) != dim) {
            still_known = false;
            continue;
          }
          still[static_cast<std::int64_t>(k)].copy_(
              torch::from_blob(const_cast<float*>(it.template_v3.data()), {1, dim}, torch::kFloat32)
                  .expand({pred.size(1), dim}));
        }
      }
      const double sd = mean_vertex_distance(still, b.target, b.pad);
      still_sum += (sh != nullptr ? sd * sh->frames : sd) * size;
    }
  }
  if (group) {
    auto sums = torch::tensor({loss_sum, dver_sum, still_sum, still_known ? 0.0 : 1.0}, torch::kFloat64);
    group->allreduce_sum(sums);
    loss_sum = sums[0].item<double>();
    dver_sum = sums[1].item<double>();
    still_sum = sums[2].item<double>();
    still_known = sums[3].item<double>() == 0;
  }
  return {loss_sum, dver_sum, still_sum, still_known, n};
}

// What the checkpoints of a finished run record besides the weights: what
// determines them (no times).
struct FinalRun {
  const TrainRequest& request;
  const TrainData& data;
  const std::string& status;
  std::int64_t step, resumed_from;
  const json& init_info;
  const json& history;
  const json& provenance;
  const json& best;  // null: no validation pass
  int world_size;    // 0: one process
};

// checkpoint.safetensors (the best validation pass's weights, or the last
// ones without validation) and last.safetensors; best.safetensors, which
// each improvement wrote, is removed once the checkpoint holds it. A rerun
// that trained no step rewrites nothing that already holds the same.
void write_checkpoints(const FinalRun& f, nn::Network& net, const fs::path& out_dir) {
  const TrainOptions& o = f.request.options;
  const fs::path ckpt_path = out_dir / "checkpoint.safetensors";
  const fs::path last_path = out_dir / "last.safetensors";
  const fs::path best_path = out_dir / "best.safetensors";
  const json& history = f.history;
  const json& best = f.best;
  const std::int64_t step = f.step;
  // What the checkpoint records is what determines it (no times).
  json training = {{"stage", o.stage},
                   {"status", f.status},
                   {"step", step},
                   {"options", o.to_json()},
                   {"init", f.init_info},
                   {"data", f.data.digest},
                   {"target_scale", f.request.target_scale},
                   {"final_loss", history["train"].empty() ? json() : history["train"].back()[1]}};
  if (!history["val"].empty()) training["final_val"] = history["val"].back();
  if (f.world_size > 0) training["world_size"] = f.world_size;
  // A rerun that trained no step has the state's network, which the
  // checkpoints of the same metadata hold already: nothing to write (a
  // finished run on a full disk, or a read-only folder, reruns fine).
  const bool trained_now = f.resumed_from != step;
  auto meta_of = [&](json t) {
    return std::map<std::string, std::string>{{"talkbench.provenance", f.provenance.dump()},
                                              {"talkbench.training", t.dump()}};
  };
  if (best.is_null()) {
    // No validation item: the last weights are the checkpoint.
    training["weights"] = "last";
    const auto meta = meta_of(training);
    if (trained_now || !checkpoint_holds(ckpt_path, meta, net->config)) save_checkpoint(ckpt_path, net, meta);
  } else {
    json last = training;
    last["weights"] = "last";
    const auto last_meta = meta_of(last);
    if (trained_now || !checkpoint_holds(last_path, last_meta, net->config)) save_checkpoint(last_path, net, last_meta);
    training["weights"] = "best";
    training["best"] = best;
    const auto meta = meta_of(training);
    if (trained_now || !checkpoint_holds(ckpt_path, meta, net->config)) {
      // The best weights: the network itself when the last step was the
      // best, else the file each improvement wrote.
      if (best["step"].get<std::int64_t>() != step) {
        const std::map<std::string, std::string> best_meta = {{"talkbench.best", best.dump()}};
        TB_CHECK(checkpoint_holds(best_path, best_meta, net->config), ModelError,
                 "{}: does not hold the best weights of step {} (removed or changed during the run); "
                 "{} holds the last weights",
                 best_path.string(), best["step"].get<std::int64_t>(), last_path.string());
        const SafeTensors st = SafeTensors::read(best_path);
        torch::NoGradGuard no_grad;
        for (auto& p : net->named_parameters()) p.value().copy_(tensor_from_array(st.tensor(p.key())));
      }
      save_checkpoint(ckpt_path, net, meta);
    }
    std::error_code ec;
    fs::remove(best_path, ec);  // the checkpoint holds them now
  }
}

// Data-parallel: every rank's dropout generator state (hex, in rank order),
// after checking that the ranks' parameters agree (InternalError naming the
// rank that differs).
json rank_generators(ProcessGroup& group, at::Generator& gen, const std::vector<torch::Tensor>& params,
                     std::int64_t step) {
  const int rank = group.rank(), world = group.world_size();
  json generators;
  torch::Tensor mine;
  {
    std::lock_guard<std::mutex> lock(gen.mutex());
    mine = gen.get_state();
  }
  auto all = torch::zeros({world, mine.numel()}, torch::kInt64);
  all[rank].copy_(mine.to(torch::kInt64));
  auto sums = torch::zeros({world}, torch::kFloat64);
  {
    torch::NoGradGuard no_grad;
    double sum = 0;
    for (const auto& p : params) sum += p.detach().to(torch::kFloat64).abs().sum().item<double>();
    sums[rank] = sum;
  }
  group.allreduce_sum(all);
  group.allreduce_sum(sums);
  for (int r = 0; r < world; ++r) {
    generators.push_back(hex_of(all[r].to(torch::kUInt8)));
    TB_CHECK(sums[r].item<double>() == sums[0].item<double>(), InternalError,
             "data-parallel training: after step {} rank {}'s parameters differ from rank 0's (sum |p| {} vs {})",
             step, r, sums[r].item<double>(), sums[0].item<double>());
  }
  return generators;
}

// Data-parallel: the ranks' gradients summed (one float32 buffer) and their
// loss values (float64, with a flag per parameter: which ranks' graphs
// reached it); returns the summed loss, `terms` the summed terms.
double allreduce_step(ProcessGroup& group, std::vector<torch::Tensor>& params,
                      const std::vector<std::string>& term_order, bool has_items, double loss_value,
                      std::map<std::string, double>& terms) {
  torch::NoGradGuard no_grad;
  const auto np = static_cast<std::int64_t>(params.size()), nt = static_cast<std::int64_t>(term_order.size());
  std::int64_t numel = 0;
  for (const auto& p : params) numel += p.numel();
  auto flat = torch::zeros({numel}, torch::kFloat32);
  auto scalars = torch::zeros({np + 1 + nt}, torch::kFloat64);
  auto* sc = scalars.data_ptr<double>();
  std::int64_t at = 0;
  for (std::int64_t i = 0; i < np; ++i) {
    const auto& p = params[static_cast<std::size_t>(i)];
    if (p.grad().defined()) {
      flat.slice(0, at, at + p.numel()).copy_(p.grad().reshape({-1}));
      sc[i] = 1;
    }
    at += p.numel();
  }
  sc[np] = loss_value;
  for (std::int64_t k = 0; k < nt && has_items; ++k) {
    sc[np + 1 + k] = terms.at(term_order[static_cast<std::size_t>(k)]);
  }
  group.allreduce_sum(flat);
  group.allreduce_sum(scalars);
  at = 0;
  for (std::int64_t i = 0; i < np; ++i) {
    auto& p = params[static_cast<std::size_t>(i)];
    p.mutable_grad() = sc[i] > 0 ? flat.slice(0, at, at + p.numel()).view(p.sizes()) : torch::Tensor();
    at += p.numel();
  }
  loss_value = sc[np];
  terms.clear();
  for (std::int64_t k = 0; k < nt; ++k) terms[term_order[static_cast<std::size_t>(k)]] = sc[np + 1 + k];
  return loss_value;
}

}  // namespace

json train_network(const TrainRequest& request, const TrainData& data, const TrainEvents& events) {
  const TrainOptions& o = request.options;
  o.check();
  const int stage = o.stage;
  std::vector<std::int32_t> train_index, val_index;
  std::vector<std::int64_t> train_lengths;
  for (std::size_t i = 0; i < data.items.size(); ++i) {
    const TrainItem& it = data.items[i];
    (it.validation ? val_index : train_index).push_back(static_cast<std::int32_t>(i));
    if (!it.validation) train_lengths.push_back(it.target_frames);
  }
  TB_CHECK(!train_index.empty(), ConfigError, "training: the split has no training item");
  const std::int64_t dim = stage == 1 ? request.config.mel_bins : 3 * data.vertices;
  check_training_data(request, data, dim);

  // Data-parallel training: join the other ranks (a ModelError naming the
  // rendezvous and the rank when they do not come).
  std::unique_ptr<ProcessGroup> group;
  if (request.distributed.enabled()) group = ProcessGroup::join(request.distributed);
  const int rank = group ? group->rank() : 0, world = group ? group->world_size() : 1;
  const bool writer = rank == 0;  // only rank 0 reads and writes out_dir

  // The network: parameters from the seed, then (Stage II) the Stage I tensors.
  torch::manual_seed(o.seed);
  nn::Network net(request.config);
  const json init_info = initialise_network(net, request, data, train_index, dim);
  std::vector<std::string> names;
  std::vector<torch::Tensor> params;
  std::int64_t total_params = 0, trained_params = 0;
  for (auto& p : net->named_parameters()) {
    total_params += p.value().numel();
    if (trained_in(stage, request.init.empty(), p.key())) {
      names.push_back(p.key());
      params.push_back(p.value());
      trained_params += p.value().numel();
    } else {
      p.value().set_requires_grad(false);
    }
  }
  Adam adam(params, o.beta1, o.beta2, o.eps);
  std::vector<torch::Tensor>& adam_m = adam.first_moments();
  std::vector<torch::Tensor>& adam_v = adam.second_moments();

  const LossContext lc = loss_context(o, data);

  // The resume point, when there is one of this request.
  if (writer) fs::create_directories(request.out_dir);
  const fs::path state_path = request.out_dir / "state.safetensors";
  const fs::path ckpt_path = request.out_dir / "checkpoint.safetensors";
  const fs::path last_path = request.out_dir / "last.safetensors";
  const fs::path best_path = request.out_dir / "best.safetensors";  // during the run: the best weights so far
  json request_json = {{"options", o.to_json()},
                       {"config", request.config.to_json()},
                       {"init", init_info.empty() ? json() : json(digest_file(request.init).hex())},
                       {"data", data.digest},
                       {"target_scale", request.target_scale}};
  if (group) request_json["distributed"] = {{"world_size", world}};
  const std::string request_text = request_json.dump();
  const std::string request_digest = fmt::format("{:016x}", xxh3_64(request_text.data(), request_text.size()));
  std::int64_t step = 0;
  double elapsed_s = 0;
  json history = {{"train", json::array()}, {"val", json::array()}, {"terms", json::array()}};
  std::int64_t resumed_from = -1;
  json best;  // {"step", "score", "by"} of the weights checkpoint.safetensors holds; null before any validation
  json provenance = request.provenance;  // a resumed run keeps its first start's
  auto gen = at::detail::getDefaultCPUGenerator();
  if (rank > 0) {
    // Rank r's dropout masks are its own (rank 0's are one process's).
    std::lock_guard<std::mutex> lock(gen.mutex());
    gen.set_current_seed(o.seed ^ (0x9E3779B97F4A7C15ULL * static_cast<std::uint64_t>(rank)));
  }
  json resumed_state;              // the state's metadata (rank 0 hands it to the others)
  std::exception_ptr resume_error;  // data-parallel: rank 0's, thrown once the others know
  if (writer && fs::exists(state_path)) {
    try {
      const TrainStateFile file = read_train_state(state_path);
      const json& s = file.state;
      if (s.value("request_digest", "") != request_digest) {
        const std::string d = json_difference(s.value("request", json()), request_json).path;
        throw ConfigError(fmt::format(
            "{} holds the training state of another run ({} differs); give another --out, or remove the folder to "
            "start again",
            request.out_dir.string(), d.empty() ? "the request" : d));
      }
      // The thread count: libtorch's CPU kernels split their sums by it, so a
      // run continued with another one would match no uninterrupted run.
      const std::int64_t at_step = s.value("step", std::int64_t{0});
      const bool steps_left =
          at_step < o.steps && !(o.budget_minutes > 0 && s.value("elapsed_s", 0.0) >= o.budget_minutes * 60.0);
      if (steps_left && request.threads > 0 && s.contains("threads") && s["threads"] != request.threads) {
        throw ConfigError(fmt::format(
            "{}: the run was trained to step {} with --threads {}; continued with --threads {} it would match no "
            "uninterrupted run (libtorch's sums depend on the thread count); give --threads {}, or another --out",
            request.out_dir.string(), at_step, s["threads"].dump(), request.threads, s["threads"].dump()));
      }
      restore_train_state(file, net, names, adam);
      step = s.at("step").get<std::int64_t>();
      elapsed_s = s.value("elapsed_s", 0.0);
      history = s.at("history");
      provenance = s.value("provenance", provenance);
      best = s.value("best", json());
      std::lock_guard<std::mutex> lock(gen.mutex());
      gen.set_state(bytes_of_hex(s.at("generator").get<std::string>(), state_path.string()));
      resumed_from = step;
      resumed_state = s;
    } catch (const Error& e) {
      if (!group) throw;
      // The other ranks learn of it below and stop with it.
      resumed_state = {{"error", e.what()}};
      resume_error = std::current_exception();
    }
  }
  if (group) {
    // Rank 0's request, state and tensors to every rank.
    json message = {{"request_digest", request_digest}, {"state", resumed_state}};
    message = parse_json(group->broadcast_text(writer ? message.dump() : ""), "rank 0's training state",
                         2 * kMaxJsonDepth);
    auto differs = torch::zeros({world}, torch::kInt64);
    differs[rank] = message.value("request_digest", "") == request_digest ? 0 : 1;
    group->allreduce_sum(differs);
    std::vector<std::string> odd;
    for (int r = 0; r < world; ++r) {
      if (differs[r].item<std::int64_t>() != 0) odd.push_back(std::to_string(r));
    }
    TB_CHECK(odd.empty(), ConfigError,
             "rank {} of {}: the ranks do not run the same training ({} {} from rank 0 in options, model, initial "
             "checkpoint or data); start every rank with the same command",
             rank, world, fmt::format("{} {}", odd.size() == 1 ? "rank" : "ranks", fmt::join(odd, ", ")),
             odd.size() == 1 ? "differs" : "differ");
    const json& st = message["state"];
    if (resume_error) std::rethrow_exception(resume_error);
    if (st.contains("error")) {
      throw ConfigError(
          fmt::format("rank {} of {}: rank 0 cannot resume: {}", rank, world, st["error"].get<std::string>()));
    }
    if (!writer && st.contains("step")) {
      step = st.at("step").get<std::int64_t>();
      elapsed_s = st.value("elapsed_s", 0.0);
      history = st.at("history");
      provenance = st.value("provenance", provenance);
      best = st.value("best", json());
      const json& g = st.at("generators");
      TB_CHECK(g.is_array() && static_cast<int>(g.size()) == world, FormatError,
               "{}: the training state holds no dropout generator for rank {}", state_path.string(), rank);
      std::lock_guard<std::mutex> lock(gen.mutex());
      gen.set_state(bytes_of_hex(g[static_cast<std::size_t>(rank)].get<std::string>(), state_path.string()));
      resumed_from = step;
    }
    // Every tensor of rank 0 (the seed's, the Stage I checkpoint's or the state's).
    torch::NoGradGuard no_grad;
    std::vector<torch::Tensor> all;
    for (const auto& p : net->parameters()) all.push_back(p);
    all.insert(all.end(), adam_m.begin(), adam_m.end());
    all.insert(all.end(), adam_v.begin(), adam_v.end());
    std::vector<torch::Tensor> flat_parts;
    for (const auto& t : all) flat_parts.push_back(t.detach().reshape({-1}));
    auto flat = torch::cat(flat_parts).contiguous();
    group->broadcast(flat);
    std::int64_t at = 0;
    for (auto& t : all) {
      t.copy_(flat.slice(0, at, at + t.numel()).view(t.sizes()));
      at += t.numel();
    }
  }

  // A resume point. Data-parallel: every rank calls it at the same steps; the
  // ranks' dropout generators go to rank 0, their parameters are checked to
  // agree, and rank 0 writes.
  auto save_state = [&]() {
    const json generators = group ? rank_generators(*group, gen, params, step) : json();
    if (!writer) return;
    std::string generator;
    {
      std::lock_guard<std::mutex> lock(gen.mutex());
      generator = hex_of(gen.get_state());
    }
    json s = {{"step", step},           {"elapsed_s", elapsed_s}, {"history", history},
              {"generator", generator}, {"request", request_json}, {"request_digest", request_digest},
              {"provenance", provenance}, {"best", best}};
    if (request.threads > 0) s["threads"] = request.threads;
    if (group) s["generators"] = generators;
    write_train_state(state_path, net, names, adam, s);
  };

  const auto per_epoch = static_cast<std::int64_t>(
      (train_index.size() + static_cast<std::size_t>(o.batch_size) - 1) / static_cast<std::size_t>(o.batch_size));
  auto batches_of = [&](std::int64_t epoch) {
    auto local = epoch_batches(train_lengths, o.batch_size, o.seed, epoch);
    for (auto& b : local) {
      for (auto& i : b) i = train_index[static_cast<std::size_t>(i)];
    }
    return local;
  };
  std::map<std::string, std::vector<std::int32_t>> by_subject;  // training items per subject
  for (const auto i : train_index) by_subject[data.items[static_cast<std::size_t>(i)].subject].push_back(i);
  const bool other_style = o.style_reference == StyleReference::kOther;
  std::int64_t cached_epoch = -1;
  std::vector<std::vector<std::int32_t>> epoch_plan;

  // A validation pass (eval mode, no gradients): the mean loss per item and,
  // for Stage II, the mean vertex distance. Data-parallel: each rank runs its
  // part of every validation batch and the sums are all-reduced.
  auto validate = [&](std::int64_t at_step) {
    if (val_index.empty()) return;
    const ValidationSums v = validation_sums(net, request, data, val_index, dim, lc, group.get(), rank, world);
    const double loss_sum = v.loss, dver_sum = v.dver, still_sum = v.still;
    const bool still_known = v.still_known;
    const std::int64_t n = v.n;
    json e = {{"step", at_step}, {"epoch", static_cast<double>(at_step) / static_cast<double>(per_epoch)},
              {"val_loss", loss_sum / n}};
    if (stage == 2) {
      e["val_dver"] = dver_sum / n;
      if (still_known) e["val_dver_still"] = still_sum / n;
    }
    history["val"].push_back(e);
    if (events.on_event) events.on_event(e);
    // The best weights so far by validation d_ver (Stage I: the loss), kept as
    // the checkpoint; the last weights go to last.safetensors at the end.
    const double score = stage == 2 ? dver_sum / n : loss_sum / n;
    if (std::isfinite(score) && (best.is_null() || score < best["score"].get<double>())) {
      best = {{"step", at_step}, {"score", score}, {"by", stage == 2 ? "val_dver" : "val_loss"}};
      if (writer) save_checkpoint(best_path, net, {{"talkbench.best", best.dump()}});
    }
  };

  json phase_s = json::object();  // seconds per phase of the steps run now
  std::string status = "completed";
  std::int64_t saved_at = step;
  const auto budget_s = o.budget_minutes * 60.0;
  const std::vector<std::string> term_order = term_names(stage, o.loss);
  while (step < o.steps) {
    bool stop = events.should_stop && events.should_stop();
    bool out_of_budget = budget_s > 0 && elapsed_s >= budget_s;
    if (group) {
      // Every rank stops at the same step: when any rank is asked to, or rank 0's budget is spent.
      auto c = torch::tensor({stop ? 1.0 : 0.0, writer && out_of_budget ? 1.0 : 0.0}, torch::kFloat64);
      group->allreduce_sum(c);
      stop = c[0].item<double>() > 0;
      out_of_budget = c[1].item<double>() > 0;
    }
    if (stop) {
      status = "interrupted";
      break;
    }
    if (out_of_budget) {
      status = "budget";
      break;
    }
    const auto t0 = std::chrono::steady_clock::now();
    const std::int64_t epoch = step / per_epoch;
    if (epoch != cached_epoch) {
      epoch_plan = batches_of(epoch);
      cached_epoch = epoch;
    }
    const std::vector<std::int32_t>& whole = epoch_plan[static_cast<std::size_t>(step % per_epoch)];
    const std::vector<std::int32_t> part = group ? part_of(whole, rank, world) : whole;
    const Share share = group ? share_of(data, part, whole, writer) : Share{};
    const Share* sh = group ? &share : nullptr;
    std::vector<std::int32_t> style_of;
    if (other_style && !part.empty()) {
      // Drawn for the whole batch, so every rank's part hears what one process would.
      const auto all = style_references(data, whole, by_subject, o.seed, step);
      const std::size_t at = static_cast<std::size_t>(std::find(whole.begin(), whole.end(), part.front()) - whole.begin());
      style_of.assign(all.begin() + static_cast<std::ptrdiff_t>(at),
                      all.begin() + static_cast<std::ptrdiff_t>(at + part.size()));
    }
    const Batch b = part.empty() ? Batch{} : make_batch(data, part, dim, style_of);
    const double lr = scheduled_lr(o, step + 1, request.config.decoder.hidden);
    net->train();
    if (stage == 2 && !request.init.empty()) net->encoder->eval();
    for (auto& p : params) p.mutable_grad() = torch::Tensor();
    auto lap = [&](const char* phase, std::chrono::steady_clock::time_point& since) {
      const auto now = std::chrono::steady_clock::now();
      phase_s[phase] = phase_s.value(phase, 0.0) + std::chrono::duration<double>(now - since).count();
      since = now;
    };
    auto tp = t0;
    lap("batch", tp);
    LossParts loss;
    if (b.size > 0) {
      const auto style = net->style(b.audio, b.samples);
      lap("style_encoder", tp);
      const auto d = net->decode(b.ids, b.durations, style);
      lap("encoder_decoder", tp);
      if (stage == 1) {
        loss.total = mel_mae(net->mel(d), b.target, b.pad);
        if (sh != nullptr) loss.total = loss.total * sh->frames;
        loss.terms["mel"] = loss.total.item<double>();
      } else {
        const auto x = net->resampled(d, b.frames);
        lap("head", tp);
        loss = stage_two_loss(net, x, b, o.loss, lc, sh);
      }
      lap("loss", tp);
    }
    double loss_value = b.size > 0 ? loss.total.item<double>() : 0.0;
    if (!group) {
      TB_CHECK(std::isfinite(loss_value), ModelError,
               "training diverged at step {}: the loss is {} (lower lr or check the data)", step + 1, loss_value);
    }
    if (b.size > 0) loss.total.backward();
    lap("backward", tp);
    if (group) {
      loss_value = allreduce_step(*group, params, term_order, b.size > 0, loss_value, loss.terms);
      lap("allreduce", tp);
      TB_CHECK(std::isfinite(loss_value), ModelError,
               "training diverged at step {}: the loss is {} (lower lr or check the data)", step + 1, loss_value);
    }
    {
      const double norm = adam.grad_norm();
      TB_CHECK(std::isfinite(norm), ModelError,
               "training diverged at step {}: the gradient norm is {} (lower lr or check the data)", step + 1, norm);
      adam.step(lr, step + 1, o.clip > 0 && norm > o.clip ? o.clip / (norm + 1e-6) : 1.0);
    }
    lap("optimiser", tp);
    ++step;
    elapsed_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    history["train"].push_back(json::array({step, loss_value}));
    json terms = loss.terms;
    terms["step"] = step;
    history["terms"].push_back(terms);
    if (events.on_event) {
      events.on_event({{"step", step}, {"steps", o.steps}, {"loss", loss_value}, {"lr", lr},
                       {"epoch", static_cast<double>(step) / static_cast<double>(per_epoch)}});
    }
    const bool epoch_end = step % per_epoch == 0;
    if ((o.eval_every > 0 && step % o.eval_every == 0) || (o.eval_every == 0 && epoch_end) || step == o.steps) {
      const auto tv = std::chrono::steady_clock::now();
      validate(step);
      elapsed_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - tv).count();
    }
    if (step % o.checkpoint_every == 0 || step == o.steps) {
      save_state();
      saved_at = step;
    }
    if (const char* kill = std::getenv("TB_TRAIN_KILL_AFTER"); kill != nullptr && std::atoll(kill) == step) {
      std::raise(SIGKILL);
    }
  }
  bool save_now = saved_at != step || (writer && !fs::exists(state_path));
  if (group) {
    auto f = torch::tensor({save_now ? 1.0 : 0.0}, torch::kFloat64);
    group->broadcast(f);
    save_now = f[0].item<double>() > 0;
  }
  if (save_now) save_state();

  json summary = {{"status", status},
                  {"step", step},
                  {"steps", o.steps},
                  {"resumed_from", resumed_from},
                  {"history", history},
                  {"elapsed_s", elapsed_s},
                  {"parameters", total_params},
                  {"trained_parameters", trained_params},
                  {"epochs", static_cast<double>(step) / static_cast<double>(per_epoch)},
                  {"batches_per_epoch", per_epoch},
                  {"train_items", train_index.size()},
                  {"val_items", val_index.size()},
                  {"init", init_info},
                  {"request_digest", request_digest},
                  {"phase_s", phase_s}};
  if (group) summary["distributed"] = {{"rank", rank}, {"world_size", world}};
  if (status != "interrupted" && writer) {
    const FinalRun fr{request, data, status, step, resumed_from, init_info, history, provenance, best,
                      group ? world : 0};
    write_checkpoints(fr, net, request.out_dir);
    summary["checkpoint"] = ckpt_path.string();
    summary["best"] = best;
  }
  // No rank returns before rank 0's files are complete.
  if (group) group->barrier();
  return summary;
}

}  // namespace tb
