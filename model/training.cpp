#include "model/training.h"

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdlib>
#include <cmath>
#include <map>
#include <set>

#include <ATen/CPUGeneratorImpl.h>
#include <fmt/format.h>

#include "core/digest.h"
#include "core/error.h"
#include "datasets/formats/safetensors.h"
#include "model/checkpoint.h"
#include "model/losses.h"

namespace tb {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr const char* kStateFormat = "talkbench-train-state-1";

// The tensors of one batch.
struct Batch {
  torch::Tensor ids, durations;  // [B, P] int64
  torch::Tensor audio, samples;  // [B, S] float, [B] int64
  torch::Tensor target, pad;     // [B, F, dim] float, [B, F] bool (true past an item's frames)
  std::vector<std::int64_t> frames;
  std::int64_t size = 0;
};

Batch make_batch(const TrainData& data, const std::vector<std::int32_t>& index, std::int64_t dim) {
  Batch b;
  b.size = static_cast<std::int64_t>(index.size());
  std::int64_t p = 1, s = 1, f = 1;
  for (const auto i : index) {
    const TrainItem& it = data.items[static_cast<std::size_t>(i)];
    p = std::max<std::int64_t>(p, static_cast<std::int64_t>(it.phone_ids.size()));
    s = std::max<std::int64_t>(s, static_cast<std::int64_t>(it.style_audio.size()));
    f = std::max(f, it.target_frames);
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
    std::copy(it.style_audio.begin(), it.style_audio.end(), b.audio[k].data_ptr<float>());
    b.samples[k] = static_cast<std::int64_t>(it.style_audio.size());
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

// The loss tensors the run needs, built once.
struct LossContext {
  torch::Tensor weights, ones, landmark_matrix, landmark_weights, laplacian;
};

torch::Tensor mel_mae(const torch::Tensor& pred, const torch::Tensor& gt, const torch::Tensor& pad) {
  const auto valid = pad.logical_not().to(pred.dtype()).unsqueeze(-1);  // [B, T, 1]
  return ((pred - gt).abs() * valid).sum() / (valid.sum().clamp_min(1.0) * pred.size(2));
}

LossParts stage_two_loss(nn::Network& net, const torch::Tensor& pred, const Batch& b, const StageTwoLoss& o,
                         const LossContext& c) {
  LossParts out;
  const auto& w = o.vertex_mask ? c.weights : c.ones;
  auto add = [&](const char* name, const torch::Tensor& t) {
    out.terms[name] = t.item<double>();
    out.total = out.total.defined() ? out.total + t : t;
  };
  add("vertex", nn::vertex_mae(pred, b.target, b.pad, w));
  if (o.temporal) add("vertex_temporal", nn::temporal_mae(pred, b.target, b.pad, w));
  if (o.landmarks) {
    const auto kp = nn::landmarks_of(pred, c.landmark_matrix), kg = nn::landmarks_of(b.target, c.landmark_matrix);
    add("landmark", nn::vertex_mae(kp, kg, b.pad, c.landmark_weights));
    if (o.temporal) add("landmark_temporal", nn::temporal_mae(kp, kg, b.pad, c.landmark_weights));
  }
  if (o.regulariser != "none" && o.lambda > 0) {
    const auto& wt = net->vertex_out->weight;
    const auto r = o.regulariser == "lap_mod" ? nn::lap_mod_loss(wt, c.laplacian) : nn::tikhonov_loss(wt);
    out.terms[o.regulariser] = r.item<double>();
    out.total = out.total + o.lambda * r;
  }
  return out;
}

// Mean per-vertex Euclidean distance over the valid frames ([B, F, 3V]).
double mean_vertex_distance(const torch::Tensor& pred, const torch::Tensor& gt, const torch::Tensor& pad) {
  const auto b = pred.size(0), f = pred.size(1), v = pred.size(2) / 3;
  const auto d = (pred - gt).reshape({b, f, v, 3}).pow(2).sum(3).sqrt().mean(2);  // [B, F]
  const auto valid = pad.logical_not().to(d.dtype());
  return ((d * valid).sum() / valid.sum().clamp_min(1.0)).item<double>();
}

bool trained_in(int stage, const std::string& name) {
  const auto starts = [&](const char* p) { return name.rfind(p, 0) == 0; };
  if (stage == 1) return !starts("vertex_head.");
  return !starts("encoder.") && !starts("mel_linear.");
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

torch::Tensor from_array(const NdArray& a) { return tensor_from_array(a); }

// The first key path where two JSON values differ ("options.loss.lambda"), or "".
std::string first_difference(const json& a, const json& b, const std::string& path) {
  if (a.is_object() && b.is_object()) {
    std::set<std::string> keys;
    for (const auto& i : a.items()) keys.insert(i.key());
    for (const auto& i : b.items()) keys.insert(i.key());
    for (const auto& k : keys) {
      const std::string p = path.empty() ? k : path + "." + k;
      if (!a.contains(k) || !b.contains(k)) return p;
      const auto d = first_difference(a[k], b[k], p);
      if (!d.empty()) return d;
    }
    return "";
  }
  return a == b ? "" : (path.empty() ? "(the whole request)" : path);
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
  for (const TrainItem& it : data.items) {
    TB_CHECK(it.phone_ids.size() == it.durations.size() && !it.phone_ids.empty(), ShapeError,
             "training item {}: {} phone ids and {} durations", it.id, it.phone_ids.size(), it.durations.size());
    TB_CHECK(it.target_frames >= 2 && static_cast<std::int64_t>(it.target.size()) == it.target_frames * dim,
             ShapeError, "training item {}: the target holds {} values, not {} frames x {}", it.id, it.target.size(),
             it.target_frames, dim);
    TB_CHECK(!it.style_audio.empty(), ShapeError, "training item {}: no style audio", it.id);
  }
  if (stage == 2) {
    TB_CHECK(data.vertices == request.config.vertices, ConfigError,
             "training: the configuration animates {} vertices; the data has {}", request.config.vertices,
             data.vertices);
    TB_CHECK(static_cast<std::int64_t>(data.vertex_weights.size()) == data.vertices, ShapeError,
             "training: {} mask weights for {} vertices", data.vertex_weights.size(), data.vertices);
  }

  // The network: parameters from the seed, then (Stage II) the Stage I tensors.
  torch::manual_seed(o.seed);
  nn::Network net(request.config);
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
  // (the mean face for Stage II, the mean spectrum for Stage I), so training
  // learns the motion around it: at lr 0.01 a bias moves by at most about
  // lr per step, and VOCAset's faces (x 100) lie about 10 units from 0.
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
  std::vector<std::string> names;
  std::vector<torch::Tensor> params;
  std::int64_t total_params = 0, trained_params = 0;
  for (auto& p : net->named_parameters()) {
    total_params += p.value().numel();
    if (trained_in(stage, p.key())) {
      names.push_back(p.key());
      params.push_back(p.value());
      trained_params += p.value().numel();
    } else {
      p.value().set_requires_grad(false);
    }
  }
  std::vector<torch::Tensor> adam_m, adam_v;
  for (const auto& p : params) {
    adam_m.push_back(torch::zeros_like(p));
    adam_v.push_back(torch::zeros_like(p));
  }

  LossContext lc;
  if (stage == 2) {
    const auto v = data.vertices;
    lc.weights = torch::from_blob(const_cast<float*>(data.vertex_weights.data()), {v}, torch::kFloat32).clone();
    lc.ones = torch::ones({v}, torch::kFloat32);
    if (o.loss.landmarks) {
      const auto l = static_cast<std::int64_t>(data.landmark_vertices.size() / 3);
      TB_CHECK(l == 68 && data.landmark_bary.size() == data.landmark_vertices.size(), ConfigError,
               "training: the landmark loss needs the 68-landmark embedding; the data has {}", l);
      lc.landmark_matrix = torch::zeros({l, v}, torch::kFloat32);
      for (std::int64_t k = 0; k < l; ++k) {
        for (int c = 0; c < 3; ++c) {
          const auto vid = data.landmark_vertices[static_cast<std::size_t>(3 * k + c)];
          TB_CHECK(vid >= 0 && vid < v, ShapeError, "training: landmark {} names vertex {} of {}", k, vid, v);
          lc.landmark_matrix[k][vid] += data.landmark_bary[static_cast<std::size_t>(3 * k + c)];
        }
      }
      lc.landmark_weights = nn::landmark_weights(l, o.loss.inner_mouth_weight);
    }
    if (o.loss.regulariser == "lap_mod") {
      const auto n = static_cast<std::int64_t>(data.lap_values.size());
      TB_CHECK(n > 0 && data.lap_rows.size() == data.lap_values.size() && data.lap_cols.size() == data.lap_values.size(),
               ConfigError, "training: Lap-Mod needs the mesh Laplacian; the data has none");
      auto idx = torch::stack({torch::tensor(std::vector<std::int64_t>(data.lap_rows.begin(), data.lap_rows.end())),
                               torch::tensor(std::vector<std::int64_t>(data.lap_cols.begin(), data.lap_cols.end()))});
      auto val = torch::from_blob(const_cast<float*>(data.lap_values.data()), {n}, torch::kFloat32).clone();
      lc.laplacian = torch::sparse_coo_tensor(idx, val, {v, v}).coalesce();
    }
  }

  // The resume point, when there is one of this request.
  fs::create_directories(request.out_dir);
  const fs::path state_path = request.out_dir / "state.safetensors";
  const fs::path ckpt_path = request.out_dir / "checkpoint.safetensors";
  const json request_json = {{"options", o.to_json()},
                             {"config", request.config.to_json()},
                             {"init", init_info.empty() ? json() : json(digest_file(request.init).hex())},
                             {"data", data.digest},
                             {"target_scale", request.target_scale}};
  const std::string request_text = request_json.dump();
  const std::string request_digest = fmt::format("{:016x}", xxh3_64(request_text.data(), request_text.size()));
  std::int64_t step = 0;
  double elapsed_s = 0;
  json history = {{"train", json::array()}, {"val", json::array()}, {"terms", json::array()}};
  std::int64_t resumed_from = -1;
  json provenance = request.provenance;  // a resumed run keeps its first start's
  auto gen = at::detail::getDefaultCPUGenerator();
  if (fs::exists(state_path)) {
    const SafeTensors st = SafeTensors::read(state_path);
    const auto& meta = st.metadata();
    const auto it = meta.find("talkbench.train_state");
    TB_CHECK(meta.count("format") && meta.at("format") == kStateFormat && it != meta.end(), FormatError,
             "{}: not a talkbench training state", state_path.string());
    json s;
    try {
      s = json::parse(it->second);
    } catch (const json::exception& e) {
      throw FormatError(fmt::format("{}: the training state's metadata is not JSON: {}", state_path.string(), e.what()));
    }
    if (s.value("request_digest", "") != request_digest) {
      const std::string d = first_difference(s.value("request", json()), request_json, "");
      throw ConfigError(fmt::format(
          "{} holds the training state of another run ({} differs); give another --out, or remove the folder to "
          "start again",
          request.out_dir.string(), d.empty() ? "the request" : d));
    }
    torch::NoGradGuard no_grad;
    for (auto& p : net->named_parameters()) p.value().copy_(from_array(st.tensor(p.key())));
    for (std::size_t i = 0; i < params.size(); ++i) {
      adam_m[i].copy_(from_array(st.tensor("adam.m." + names[i])));
      adam_v[i].copy_(from_array(st.tensor("adam.v." + names[i])));
    }
    step = s.at("step").get<std::int64_t>();
    elapsed_s = s.value("elapsed_s", 0.0);
    history = s.at("history");
    provenance = s.value("provenance", provenance);
    std::lock_guard<std::mutex> lock(gen.mutex());
    gen.set_state(bytes_of_hex(s.at("generator").get<std::string>(), state_path.string()));
    resumed_from = step;
  }

  auto save_state = [&]() {
    std::vector<std::pair<std::string, NdArray>> tensors;
    auto put = [&](const std::string& name, const torch::Tensor& t) {
      const auto c = t.detach().contiguous();
      const float* d = c.data_ptr<float>();
      tensors.emplace_back(name, NdArray::from_vector<float>(std::vector<float>(d, d + c.numel()),
                                                             std::vector<std::int64_t>(c.sizes().begin(), c.sizes().end())));
    };
    for (const auto& p : net->named_parameters()) put(p.key(), p.value());
    for (std::size_t i = 0; i < params.size(); ++i) {
      put("adam.m." + names[i], adam_m[i]);
      put("adam.v." + names[i], adam_v[i]);
    }
    std::string generator;
    {
      std::lock_guard<std::mutex> lock(gen.mutex());
      generator = hex_of(gen.get_state());
    }
    const json s = {{"step", step},           {"elapsed_s", elapsed_s}, {"history", history},
                    {"generator", generator}, {"request", request_json}, {"request_digest", request_digest},
                    {"provenance", provenance}};
    write_safetensors(state_path, tensors, {{"format", kStateFormat}, {"talkbench.train_state", s.dump()}});
  };

  const double peak = o.peak_lr(request.config.decoder.hidden);
  const auto per_epoch = static_cast<std::int64_t>(
      (train_index.size() + static_cast<std::size_t>(o.batch_size) - 1) / static_cast<std::size_t>(o.batch_size));
  auto batches_of = [&](std::int64_t epoch) {
    auto local = epoch_batches(train_lengths, o.batch_size, o.seed, epoch);
    for (auto& b : local) {
      for (auto& i : b) i = train_index[static_cast<std::size_t>(i)];
    }
    return local;
  };
  std::int64_t cached_epoch = -1;
  std::vector<std::vector<std::int32_t>> epoch_plan;

  // A validation pass (eval mode, no gradients): the mean loss per item and,
  // for Stage II, the mean vertex distance.
  auto validate = [&](std::int64_t at_step) {
    if (val_index.empty()) return;
    torch::NoGradGuard no_grad;
    net->eval();
    double loss_sum = 0, dver_sum = 0;
    std::int64_t n = 0;
    std::vector<std::int32_t> sorted = val_index;
    for (std::size_t i = 0; i < sorted.size(); i += static_cast<std::size_t>(o.batch_size)) {
      const std::vector<std::int32_t> idx(sorted.begin() + static_cast<std::ptrdiff_t>(i),
                                          sorted.begin() + static_cast<std::ptrdiff_t>(std::min(
                                                               sorted.size(), i + static_cast<std::size_t>(o.batch_size))));
      const Batch b = make_batch(data, idx, dim);
      const auto style = net->style(b.audio, b.samples);
      const auto d = net->decode(b.ids, b.durations, style);
      if (stage == 1) {
        loss_sum += mel_mae(net->mel(d), b.target, b.pad).item<double>() * b.size;
      } else {
        const auto pred = net->vertices(d, b.frames);
        loss_sum += stage_two_loss(net, pred, b, o.loss, lc).total.item<double>() * b.size;
        dver_sum += mean_vertex_distance(pred, b.target, b.pad) * b.size;
      }
      n += b.size;
    }
    json e = {{"step", at_step}, {"epoch", static_cast<double>(at_step) / static_cast<double>(per_epoch)},
              {"val_loss", loss_sum / n}};
    if (stage == 2) e["val_dver"] = dver_sum / n;
    history["val"].push_back(e);
    if (events.on_event) events.on_event(e);
  };

  json phase_s = json::object();  // seconds per phase of the steps run now
  std::string status = "completed";
  std::int64_t saved_at = step;
  const auto budget_s = o.budget_minutes * 60.0;
  while (step < o.steps) {
    if (events.should_stop && events.should_stop()) {
      status = "interrupted";
      break;
    }
    if (budget_s > 0 && elapsed_s >= budget_s) {
      status = "budget";
      break;
    }
    const auto t0 = std::chrono::steady_clock::now();
    const std::int64_t epoch = step / per_epoch;
    if (epoch != cached_epoch) {
      epoch_plan = batches_of(epoch);
      cached_epoch = epoch;
    }
    const Batch b = make_batch(data, epoch_plan[static_cast<std::size_t>(step % per_epoch)], dim);
    const double lr = noam_lr(step + 1, o.warmup, peak);
    net->train();
    if (stage == 2) net->encoder->eval();
    for (auto& p : params) p.mutable_grad() = torch::Tensor();
    auto lap = [&](const char* phase, std::chrono::steady_clock::time_point& since) {
      const auto now = std::chrono::steady_clock::now();
      phase_s[phase] = phase_s.value(phase, 0.0) + std::chrono::duration<double>(now - since).count();
      since = now;
    };
    auto tp = t0;
    lap("batch", tp);
    const auto style = net->style(b.audio, b.samples);
    lap("style_encoder", tp);
    const auto d = net->decode(b.ids, b.durations, style);
    lap("encoder_decoder", tp);
    LossParts loss;
    if (stage == 1) {
      loss.total = mel_mae(net->mel(d), b.target, b.pad);
      loss.terms["mel"] = loss.total.item<double>();
    } else {
      const auto pred = net->vertices(d, b.frames);
      lap("head", tp);
      loss = stage_two_loss(net, pred, b, o.loss, lc);
    }
    lap("loss", tp);
    const double loss_value = loss.total.item<double>();
    TB_CHECK(std::isfinite(loss_value), ModelError,
             "training diverged at step {}: the loss is {} (lower lr or check the data)", step + 1, loss_value);
    loss.total.backward();
    lap("backward", tp);
    {
      torch::NoGradGuard no_grad;
      double norm_sq = 0;
      for (auto& p : params) {
        if (p.grad().defined()) norm_sq += p.grad().pow(2).sum().item<double>();
      }
      const double norm = std::sqrt(norm_sq);
      TB_CHECK(std::isfinite(norm), ModelError,
               "training diverged at step {}: the gradient norm is {} (lower lr or check the data)", step + 1, norm);
      const double scale = o.clip > 0 && norm > o.clip ? o.clip / (norm + 1e-6) : 1.0;
      const double t = static_cast<double>(step + 1);
      const double bc1 = 1.0 - std::pow(o.beta1, t), bc2 = 1.0 - std::pow(o.beta2, t);
      for (std::size_t i = 0; i < params.size(); ++i) {
        if (!params[i].grad().defined()) continue;
        const auto g = params[i].grad() * scale;
        adam_m[i].mul_(o.beta1).add_(g, 1.0 - o.beta1);
        adam_v[i].mul_(o.beta2).addcmul_(g, g, 1.0 - o.beta2);
        const auto denom = (adam_v[i] / bc2).sqrt_().add_(o.eps);
        params[i].addcdiv_(adam_m[i], denom, -lr / bc1);
      }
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
  if (saved_at != step || !fs::exists(state_path)) save_state();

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
  if (status != "interrupted") {
    // What the checkpoint records is what determines it (no times).
    json training = {{"stage", stage},
                     {"status", status},
                     {"step", step},
                     {"options", o.to_json()},
                     {"init", init_info},
                     {"data", data.digest},
                     {"target_scale", request.target_scale},
                     {"final_loss", history["train"].empty() ? json() : history["train"].back()[1]}};
    if (!history["val"].empty()) training["final_val"] = history["val"].back();
    save_checkpoint(ckpt_path, net,
                    {{"talkbench.provenance", provenance.dump()}, {"talkbench.training", training.dump()}});
    summary["checkpoint"] = ckpt_path.string();
  }
  return summary;
}

}  // namespace tb
