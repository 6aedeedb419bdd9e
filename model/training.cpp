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

// One training run: the state its phases share, each phase a method.
// Data-parallel runs (group_ set) call every method on every rank in the
// same order; only rank 0 (writer_) reads and writes out_dir.
class Trainer {
 public:
  Trainer(const TrainRequest& request, const TrainData& data, const TrainEvents& events)
      : request_(request), data_(data), events_(events), o_(request.options), stage_(o_.stage) {}

  json run() {
    o_.check();
    split_items();
    dim_ = stage_ == 1 ? request_.config.mel_bins : 3 * data_.vertices;
    check_training_data(request_, data_, dim_);
    // Data-parallel training: join the other ranks (a ModelError naming the
    // rendezvous and the rank when they do not come).
    if (request_.distributed.enabled()) group_ = ProcessGroup::join(request_.distributed);
    rank_ = group_ ? group_->rank() : 0;
    world_ = group_ ? group_->world_size() : 1;
    writer_ = rank_ == 0;
    build_network();
    lc_ = loss_context(o_, data_);
    record_request();
    resume();
    if (group_) share_rank_zero();
    plan_epochs();
    train_steps();
    return finish();
  }

 private:
  // Training and validation items, in the data's order.
  void split_items() {
    for (std::size_t i = 0; i < data_.items.size(); ++i) {
      const TrainItem& it = data_.items[i];
      (it.validation ? val_index_ : train_index_).push_back(static_cast<std::int32_t>(i));
      if (!it.validation) train_lengths_.push_back(it.target_frames);
    }
    TB_CHECK(!train_index_.empty(), ConfigError, "training: the split has no training item");
  }

  // The network: parameters from the seed, then (Stage II) the Stage I
  // tensors; the trained ones and their optimiser.
  void build_network() {
    torch::manual_seed(o_.seed);
    net_ = nn::Network(request_.config);
    init_info_ = initialise_network(net_, request_, data_, train_index_, dim_);
    for (auto& p : net_->named_parameters()) {
      total_params_ += p.value().numel();
      if (trained_in(stage_, request_.init.empty(), p.key())) {
        names_.push_back(p.key());
        params_.push_back(p.value());
        trained_params_ += p.value().numel();
      } else {
        p.value().set_requires_grad(false);
      }
    }
    adam_ = std::make_unique<Adam>(params_, o_.beta1, o_.beta2, o_.eps);
  }

  // What determines the run (its digest names the resume point's run), and
  // the dropout generator of this rank.
  void record_request() {
    if (writer_) fs::create_directories(request_.out_dir);
    request_json_ = {{"options", o_.to_json()},
                     {"config", request_.config.to_json()},
                     {"init", init_info_.empty() ? json() : json(digest_file(request_.init).hex())},
                     {"data", data_.digest},
                     {"target_scale", request_.target_scale}};
    if (group_) request_json_["distributed"] = {{"world_size", world_}};
    const std::string text = request_json_.dump();
    request_digest_ = fmt::format("{:016x}", xxh3_64(text.data(), text.size()));
    provenance_ = request_.provenance;  // a resumed run keeps its first start's
    if (rank_ > 0) {
      // Rank r's dropout masks are its own (rank 0's are one process's).
      std::lock_guard<std::mutex> lock(gen_.mutex());
      gen_.set_current_seed(o_.seed ^ (0x9E3779B97F4A7C15ULL * static_cast<std::uint64_t>(rank_)));
    }
  }

  fs::path state_path() const { return request_.out_dir / "state.safetensors"; }

  // The counters and records a resume point carries (rank 0's, for every rank).
  void adopt_state(const json& s) {
    step_ = s.at("step").get<std::int64_t>();
    elapsed_s_ = s.value("elapsed_s", 0.0);
    history_ = s.at("history");
    provenance_ = s.value("provenance", provenance_);
    best_ = s.value("best", json());
    resumed_from_ = step_;
  }

  // Rank 0: the resume point, when there is one of this request. A rank 0
  // that cannot resume a data-parallel run tells the others first.
  void resume() {
    if (!writer_ || !fs::exists(state_path())) return;
    try {
      const TrainStateFile file = read_train_state(state_path());
      const json& s = file.state;
      check_resumable(s);
      restore_train_state(file, net_, names_, *adam_);
      adopt_state(s);
      std::lock_guard<std::mutex> lock(gen_.mutex());
      gen_.set_state(bytes_of_hex(s.at("generator").get<std::string>(), state_path().string()));
      resumed_state_ = s;
    } catch (const Error& e) {
      if (!group_) throw;
      // The other ranks learn of it in share_rank_zero and stop with it.
      resumed_state_ = {{"error", e.what()}};
      resume_error_ = std::current_exception();
    }
  }

  // A resume point of another request, or one trained with another thread
  // count (libtorch's CPU kernels split their sums by it, so a run continued
  // with another one would match no uninterrupted run), is refused.
  void check_resumable(const json& s) const {
    if (s.value("request_digest", "") != request_digest_) {
      const std::string d = json_difference(s.value("request", json()), request_json_).path;
      throw ConfigError(fmt::format(
          "{} holds the training state of another run ({} differs); give another --out, or remove the folder to "
          "start again",
          request_.out_dir.string(), d.empty() ? "the request" : d));
    }
    const std::int64_t at_step = s.value("step", std::int64_t{0});
    const bool steps_left =
        at_step < o_.steps && !(o_.budget_minutes > 0 && s.value("elapsed_s", 0.0) >= o_.budget_minutes * 60.0);
    if (steps_left && request_.threads > 0 && s.contains("threads") && s["threads"] != request_.threads) {
      throw ConfigError(fmt::format(
          "{}: the run was trained to step {} with --threads {}; continued with --threads {} it would match no "
          "uninterrupted run (libtorch's sums depend on the thread count); give --threads {}, or another --out",
          request_.out_dir.string(), at_step, s["threads"].dump(), request_.threads, s["threads"].dump()));
    }
  }

  // Data-parallel: rank 0's request, state and tensors to every rank.
  void share_rank_zero() {
    json message = {{"request_digest", request_digest_}, {"state", resumed_state_}};
    message = parse_json(group_->broadcast_text(writer_ ? message.dump() : ""), "rank 0's training state",
                         2 * kMaxJsonDepth);
    check_same_request(message);
    const json& st = message["state"];
    if (resume_error_) std::rethrow_exception(resume_error_);
    if (st.contains("error")) {
      throw ConfigError(
          fmt::format("rank {} of {}: rank 0 cannot resume: {}", rank_, world_, st["error"].get<std::string>()));
    }
    if (!writer_ && st.contains("step")) {
      adopt_state(st);
      const json& g = st.at("generators");
      TB_CHECK(g.is_array() && static_cast<int>(g.size()) == world_, FormatError,
               "{}: the training state holds no dropout generator for rank {}", state_path().string(), rank_);
      std::lock_guard<std::mutex> lock(gen_.mutex());
      gen_.set_state(bytes_of_hex(g[static_cast<std::size_t>(rank_)].get<std::string>(), state_path().string()));
    }
    broadcast_tensors();
  }

  // Every rank's request digest against rank 0's: the ranks that differ named.
  void check_same_request(const json& message) {
    auto differs = torch::zeros({world_}, torch::kInt64);
    differs[rank_] = message.value("request_digest", "") == request_digest_ ? 0 : 1;
    group_->allreduce_sum(differs);
    std::vector<std::string> odd;
    for (int r = 0; r < world_; ++r) {
      if (differs[r].item<std::int64_t>() != 0) odd.push_back(std::to_string(r));
    }
    TB_CHECK(odd.empty(), ConfigError,
             "rank {} of {}: the ranks do not run the same training ({} {} from rank 0 in options, model, initial "
             "checkpoint or data); start every rank with the same command",
             rank_, world_, fmt::format("{} {}", odd.size() == 1 ? "rank" : "ranks", fmt::join(odd, ", ")),
             odd.size() == 1 ? "differs" : "differ");
  }

  // Every tensor of rank 0 (the seed's, the Stage I checkpoint's or the state's).
  void broadcast_tensors() {
    torch::NoGradGuard no_grad;
    std::vector<torch::Tensor> all;
    for (const auto& p : net_->parameters()) all.push_back(p);
    all.insert(all.end(), adam_->first_moments().begin(), adam_->first_moments().end());
    all.insert(all.end(), adam_->second_moments().begin(), adam_->second_moments().end());
    std::vector<torch::Tensor> flat_parts;
    for (const auto& t : all) flat_parts.push_back(t.detach().reshape({-1}));
    auto flat = torch::cat(flat_parts).contiguous();
    group_->broadcast(flat);
    std::int64_t at = 0;
    for (auto& t : all) {
      t.copy_(flat.slice(0, at, at + t.numel()).view(t.sizes()));
      at += t.numel();
    }
  }

  // A resume point. Data-parallel: every rank calls it at the same steps; the
  // ranks' dropout generators go to rank 0, their parameters are checked to
  // agree, and rank 0 writes.
  void save_state() {
    const json generators = group_ ? rank_generators(*group_, gen_, params_, step_) : json();
    if (!writer_) return;
    std::string generator;
    {
      std::lock_guard<std::mutex> lock(gen_.mutex());
      generator = hex_of(gen_.get_state());
    }
    json s = {{"step", step_},           {"elapsed_s", elapsed_s_},  {"history", history_},
              {"generator", generator},  {"request", request_json_}, {"request_digest", request_digest_},
              {"provenance", provenance_}, {"best", best_}};
    if (request_.threads > 0) s["threads"] = request_.threads;
    if (group_) s["generators"] = generators;
    write_train_state(state_path(), net_, names_, *adam_, s);
  }

  // Batches per epoch, and each subject's training items (for the style
  // references).
  void plan_epochs() {
    per_epoch_ = static_cast<std::int64_t>((train_index_.size() + static_cast<std::size_t>(o_.batch_size) - 1) /
                                           static_cast<std::size_t>(o_.batch_size));
    for (const auto i : train_index_) by_subject_[data_.items[static_cast<std::size_t>(i)].subject].push_back(i);
    term_order_ = term_names(stage_, o_.loss);
  }

  // The batch of global step step_, as item indices: the epoch's plan is drawn once.
  const std::vector<std::int32_t>& batch_of_step() {
    const std::int64_t epoch = step_ / per_epoch_;
    if (epoch != cached_epoch_) {
      epoch_plan_ = epoch_batches(train_lengths_, o_.batch_size, o_.seed, epoch);
      for (auto& b : epoch_plan_) {
        for (auto& i : b) i = train_index_[static_cast<std::size_t>(i)];
      }
      cached_epoch_ = epoch;
    }
    return epoch_plan_[static_cast<std::size_t>(step_ % per_epoch_)];
  }

  double epochs_at(std::int64_t at_step) const {
    return static_cast<double>(at_step) / static_cast<double>(per_epoch_);
  }

  // A validation pass (eval mode, no gradients), recorded; the best weights
  // so far by validation d_ver (Stage I: the loss) kept as best.safetensors.
  void validate(std::int64_t at_step) {
    if (val_index_.empty()) return;
    const ValidationSums v =
        validation_sums(net_, request_, data_, val_index_, dim_, lc_, group_.get(), rank_, world_);
    const auto n = static_cast<double>(v.n);
    json e = {{"step", at_step}, {"epoch", epochs_at(at_step)}, {"val_loss", v.loss / n}};
    if (stage_ == 2) {
      e["val_dver"] = v.dver / n;
      if (v.still_known) e["val_dver_still"] = v.still / n;
    }
    history_["val"].push_back(e);
    if (events_.on_event) events_.on_event(e);
    const double score = stage_ == 2 ? v.dver / n : v.loss / n;
    if (std::isfinite(score) && (best_.is_null() || score < best_["score"].get<double>())) {
      best_ = {{"step", at_step}, {"score", score}, {"by", stage_ == 2 ? "val_dver" : "val_loss"}};
      if (writer_) save_checkpoint(request_.out_dir / "best.safetensors", net_, {{"talkbench.best", best_.dump()}});
    }
  }

  // Whether to stop before the next step (status_ says why). Data-parallel:
  // every rank stops at the same step, when any rank is asked to or rank 0's
  // budget is spent.
  bool stopping() {
    bool stop = events_.should_stop && events_.should_stop();
    const double budget_s = o_.budget_minutes * 60.0;
    bool out_of_budget = budget_s > 0 && elapsed_s_ >= budget_s;
    if (group_) {
      auto c = torch::tensor({stop ? 1.0 : 0.0, writer_ && out_of_budget ? 1.0 : 0.0}, torch::kFloat64);
      group_->allreduce_sum(c);
      stop = c[0].item<double>() > 0;
      out_of_budget = c[1].item<double>() > 0;
    }
    if (stop) status_ = "interrupted";
    else if (out_of_budget) status_ = "budget";
    return stop || out_of_budget;
  }

  // Adds the time since `since` to a phase's seconds.
  void lap(const char* phase, std::chrono::steady_clock::time_point& since) {
    const auto now = std::chrono::steady_clock::now();
    phase_s_[phase] = phase_s_.value(phase, 0.0) + std::chrono::duration<double>(now - since).count();
    since = now;
  }

  // This rank's part of the step's batch, with the style references drawn
  // for the whole batch (so every rank's part hears what one process would).
  Batch this_rank_batch(const std::vector<std::int32_t>& whole, const std::vector<std::int32_t>& part) const {
    std::vector<std::int32_t> style_of;
    if (o_.style_reference == StyleReference::kOther && !part.empty()) {
      const auto all = style_references(data_, whole, by_subject_, o_.seed, step_);
      const std::size_t at =
          static_cast<std::size_t>(std::find(whole.begin(), whole.end(), part.front()) - whole.begin());
      style_of.assign(all.begin() + static_cast<std::ptrdiff_t>(at),
                      all.begin() + static_cast<std::ptrdiff_t>(at + part.size()));
    }
    return part.empty() ? Batch{} : make_batch(data_, part, dim_, style_of);
  }

  // The forward pass and the loss of one batch, each phase timed.
  LossParts forward(const Batch& b, const Share* sh, std::chrono::steady_clock::time_point& tp) {
    LossParts loss;
    const auto style = net_->style(b.audio, b.samples);
    lap("style_encoder", tp);
    const auto d = net_->decode(b.ids, b.durations, style);
    lap("encoder_decoder", tp);
    if (stage_ == 1) {
      loss.total = mel_mae(net_->mel(d), b.target, b.pad);
      if (sh != nullptr) loss.total = loss.total * sh->frames;
      loss.terms["mel"] = loss.total.item<double>();
    } else {
      const auto x = net_->resampled(d, b.frames);
      lap("head", tp);
      loss = stage_two_loss(net_, x, b, o_.loss, lc_, sh);
    }
    lap("loss", tp);
    return loss;
  }

  // One optimiser step on the batch of step_ + 1: the loss, the gradients
  // (summed over the ranks), the clipped Adam step; returns the loss and its terms.
  std::pair<double, json> optimiser_step(double lr) {
    const auto t0 = std::chrono::steady_clock::now();
    const std::vector<std::int32_t>& whole = batch_of_step();
    const std::vector<std::int32_t> part = group_ ? part_of(whole, rank_, world_) : whole;
    const Share share = group_ ? share_of(data_, part, whole, writer_) : Share{};
    const Batch b = this_rank_batch(whole, part);
    net_->train();
    if (stage_ == 2 && !request_.init.empty()) net_->encoder->eval();
    for (auto& p : params_) p.mutable_grad() = torch::Tensor();
    auto tp = t0;
    lap("batch", tp);
    LossParts loss = b.size > 0 ? forward(b, group_ ? &share : nullptr, tp) : LossParts{};
    double loss_value = b.size > 0 ? loss.total.item<double>() : 0.0;
    auto check_loss = [&] {
      TB_CHECK(std::isfinite(loss_value), ModelError,
               "training diverged at step {}: the loss is {} (lower lr or check the data)", step_ + 1, loss_value);
    };
    if (!group_) check_loss();
    if (b.size > 0) loss.total.backward();
    lap("backward", tp);
    if (group_) {
      loss_value = allreduce_step(*group_, params_, term_order_, b.size > 0, loss_value, loss.terms);
      lap("allreduce", tp);
      check_loss();
    }
    const double norm = adam_->grad_norm();
    TB_CHECK(std::isfinite(norm), ModelError,
             "training diverged at step {}: the gradient norm is {} (lower lr or check the data)", step_ + 1, norm);
    adam_->step(lr, step_ + 1, o_.clip > 0 && norm > o_.clip ? o_.clip / (norm + 1e-6) : 1.0);
    lap("optimiser", tp);
    elapsed_s_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return {loss_value, loss.terms};
  }

  // The steps from step_ to the options' count, or until stopped: each
  // recorded, validated and saved at the options' intervals.
  void train_steps() {
    std::int64_t saved_at = step_;
    while (step_ < o_.steps && !stopping()) {
      const double lr = scheduled_lr(o_, step_ + 1, request_.config.decoder.hidden);
      auto [loss_value, terms] = optimiser_step(lr);
      ++step_;
      history_["train"].push_back(json::array({step_, loss_value}));
      terms["step"] = step_;
      history_["terms"].push_back(terms);
      if (events_.on_event) {
        events_.on_event(
            {{"step", step_}, {"steps", o_.steps}, {"loss", loss_value}, {"lr", lr}, {"epoch", epochs_at(step_)}});
      }
      const bool epoch_end = step_ % per_epoch_ == 0;
      if ((o_.eval_every > 0 && step_ % o_.eval_every == 0) || (o_.eval_every == 0 && epoch_end) ||
          step_ == o_.steps) {
        const auto tv = std::chrono::steady_clock::now();
        validate(step_);
        elapsed_s_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - tv).count();
      }
      if (step_ % o_.checkpoint_every == 0 || step_ == o_.steps) {
        save_state();
        saved_at = step_;
      }
      if (const char* kill = std::getenv("TB_TRAIN_KILL_AFTER"); kill != nullptr && std::atoll(kill) == step_) {
        std::raise(SIGKILL);
      }
    }
    bool save_now = saved_at != step_ || (writer_ && !fs::exists(state_path()));
    if (group_) {
      auto f = torch::tensor({save_now ? 1.0 : 0.0}, torch::kFloat64);
      group_->broadcast(f);
      save_now = f[0].item<double>() > 0;
    }
    if (save_now) save_state();
  }

  // The run's summary; a run not interrupted writes its checkpoints.
  json finish() {
    json summary = {{"status", status_},
                    {"step", step_},
                    {"steps", o_.steps},
                    {"resumed_from", resumed_from_},
                    {"history", history_},
                    {"elapsed_s", elapsed_s_},
                    {"parameters", total_params_},
                    {"trained_parameters", trained_params_},
                    {"epochs", epochs_at(step_)},
                    {"batches_per_epoch", per_epoch_},
                    {"train_items", train_index_.size()},
                    {"val_items", val_index_.size()},
                    {"init", init_info_},
                    {"request_digest", request_digest_},
                    {"phase_s", phase_s_}};
    if (group_) summary["distributed"] = {{"rank", rank_}, {"world_size", world_}};
    if (status_ != "interrupted" && writer_) {
      const FinalRun fr{request_, data_, status_, step_, resumed_from_, init_info_, history_, provenance_, best_,
                        group_ ? world_ : 0};
      write_checkpoints(fr, net_, request_.out_dir);
      summary["checkpoint"] = (request_.out_dir / "checkpoint.safetensors").string();
      summary["best"] = best_;
    }
    // No rank returns before rank 0's files are complete.
    if (group_) group_->barrier();
    return summary;
  }

  const TrainRequest& request_;
  const TrainData& data_;
  const TrainEvents& events_;
  const TrainOptions& o_;
  const int stage_;
  std::int64_t dim_ = 0;
  std::vector<std::int32_t> train_index_, val_index_;
  std::vector<std::int64_t> train_lengths_;
  std::unique_ptr<ProcessGroup> group_;
  int rank_ = 0, world_ = 1;
  bool writer_ = true;
  nn::Network net_{nullptr};
  json init_info_;
  std::vector<std::string> names_;
  std::vector<torch::Tensor> params_;
  std::int64_t total_params_ = 0, trained_params_ = 0;
  std::unique_ptr<Adam> adam_;
  LossContext lc_;
  json request_json_;
  std::string request_digest_;
  at::Generator gen_ = at::detail::getDefaultCPUGenerator();
  // The run's counters and records (a resume point's, or fresh).
  std::int64_t step_ = 0, resumed_from_ = -1;
  double elapsed_s_ = 0;
  json history_ = {{"train", json::array()}, {"val", json::array()}, {"terms", json::array()}};
  json best_;  // {"step", "score", "by"} of the weights checkpoint.safetensors holds; null before any validation
  json provenance_;
  json resumed_state_;              // the state's metadata (rank 0 hands it to the others)
  std::exception_ptr resume_error_;  // data-parallel: rank 0's, thrown once the others know
  // The epochs.
  std::int64_t per_epoch_ = 1, cached_epoch_ = -1;
  std::map<std::string, std::vector<std::int32_t>> by_subject_;  // training items per subject
  std::vector<std::vector<std::int32_t>> epoch_plan_;
  std::vector<std::string> term_order_;
  json phase_s_ = json::object();  // seconds per phase of the steps run now
  std::string status_ = "completed";
};

}  // namespace

json train_network(const TrainRequest& request, const TrainData& data, const TrainEvents& events) {
  return Trainer(request, data, events).run();
}

}  // namespace tb
