#include "model/plugin.h"

#include <cstdio>
#include <cstring>
#include <exception>
#include <memory>

#include <ATen/Parallel.h>
#include <fmt/format.h>
#include <torch/version.h>

#include "core/error.h"
#include "core/json_text.h"
#include "model/checkpoint.h"
#include "model/config.h"
#include "model/network.h"
#include "model/phones.h"
#include "model/torchscript.h"
#include "model/training.h"

namespace {

using tb::ModelError;

void put(char* buf, std::size_t size, const std::string& text) {
  if (buf == nullptr || size == 0) return;
  const std::size_t n = std::min(size - 1, text.size());
  std::memcpy(buf, text.data(), n);
  buf[n] = '\0';
}

// Runs f, mapping exceptions to the ABI's return codes: 1 for tb::Error (a
// user's file or option), 2 for anything else (with "internal:" in front).
template <typename F>
int guarded(char* err, std::size_t err_size, F&& f) {
  try {
    f();
    return 0;
  } catch (const tb::InternalError& e) {
    put(err, err_size, std::string("internal: ") + e.what());
    return 2;
  } catch (const tb::Error& e) {
    put(err, err_size, e.what());
    return 1;
  } catch (const c10::Error& e) {
    put(err, err_size, std::string("internal: libtorch: ") + e.what_without_backtrace());
    return 2;
  } catch (const std::exception& e) {
    put(err, err_size, std::string("internal: ") + e.what());
    return 2;
  }
}

// Copies JSON into a caller's buffer; too long is an internal error.
void put_json(char* buf, std::size_t size, const nlohmann::json& j) {
  const std::string text = j.dump();
  if (buf == nullptr) return;
  TB_CHECK(text.size() < size, tb::InternalError, "a {}-byte report does not fit the caller's {} bytes", text.size(),
           size);
  put(buf, size, text);
}

void emit(TbArraySink sink, void* context, const char* name, const torch::Tensor& t) {
  const auto c = t.detach().to(torch::kCPU).to(torch::kFloat32).contiguous();
  const std::vector<std::int64_t> shape(c.sizes().begin(), c.sizes().end());
  const TbArray a{name, c.data_ptr<float>(), shape.data(), static_cast<int>(shape.size())};
  sink(context, &a);
}

int self_test(char* buf, std::size_t size) {
  try {
    // (A B) with A = B = ones(64, 64) is 64 everywhere.
    const at::Tensor a = at::ones({64, 64}, at::kFloat);
    const at::Tensor c = at::matmul(a, a);
    const double sum = c.sum().item<double>();
    std::snprintf(buf, size, "libtorch %s: matmul ok (sum %.0f, expected %d), %d threads", TORCH_VERSION, sum,
                  64 * 64 * 64, at::get_num_threads());
    return sum == 64.0 * 64 * 64 ? 0 : 1;
  } catch (const std::exception& e) {
    std::snprintf(buf, size, "libtorch self-test failed: %s", e.what());
    return 1;
  }
}

void set_threads(int threads) { tb::nn::tune_cpu_runtime(std::clamp(threads, 1, 64)); }

tb::ModelConfig parse_config(const char* config_json, const std::string& what) {
  return tb::ModelConfig::from_json(tb::parse_json(config_json, what), what);
}

int create_checkpoint(const char* config_json, std::uint64_t seed, const char* speaker_weights,
                      const char* emotion_weights, const char* out_path, const char* provenance_json, char* report,
                      std::size_t report_size, char* err, std::size_t err_size) {
  return guarded(err, err_size, [&] {
    const tb::ModelConfig config = parse_config(config_json, "the model configuration");
    torch::manual_seed(seed);
    tb::nn::Network net(config);
    nlohmann::json rep = {{"parameters", 0}};
    std::int64_t n = 0;
    for (const auto& p : net->parameters()) n += p.numel();
    rep["parameters"] = n;
    if (speaker_weights != nullptr && speaker_weights[0] != '\0') {
      rep["speaker"] = tb::load_wav2vec2_weights(net->style->speaker, speaker_weights).to_json();
    }
    if (emotion_weights != nullptr && emotion_weights[0] != '\0') {
      rep["emotion"] = tb::load_wav2vec2_weights(net->style->emotion, emotion_weights).to_json();
    }
    nlohmann::json prov =
        tb::parse_json(provenance_json != nullptr && provenance_json[0] ? provenance_json : "{}", "the provenance");
    prov["seed"] = std::to_string(seed);
    prov["stage"] = "untrained";
    if (rep.contains("speaker")) prov["speaker_weights"] = rep["speaker"];
    if (rep.contains("emotion")) prov["emotion_weights"] = rep["emotion"];
    tb::save_checkpoint(out_path, net, {{"talkbench.provenance", prov.dump()}});
    put_json(report, report_size, rep);
  });
}

struct OpenModel {
  tb::LoadedCheckpoint ck;
  std::string path;
};

int open_checkpoint(const char* path, void** model, char* info, std::size_t info_size, char* err,
                    std::size_t err_size) {
  *model = nullptr;
  return guarded(err, err_size, [&] {
    auto m = std::make_unique<OpenModel>();
    m->ck = tb::load_checkpoint(path);
    m->path = path;
    std::int64_t n = 0;
    for (const auto& p : m->ck.net->parameters()) n += p.numel();
    nlohmann::json meta = nlohmann::json::object();
    for (const auto& [k, v] : m->ck.metadata) {
      if (k != "talkbench.config") meta[k] = v;
    }
    put_json(info, info_size, {{"config", m->ck.net->config.to_json()}, {"metadata", meta}, {"parameters", n}});
    *model = m.release();
  });
}

int infer(void* handle, const TbInferRequest* r, int want_mel, TbArraySink sink, void* context, char* err,
          std::size_t err_size) {
  return guarded(err, err_size, [&] {
    auto* m = static_cast<OpenModel*>(handle);
    auto& net = m->ck.net;
    const auto& c = net->config;
    TB_CHECK(r->n_phones >= 1, tb::ShapeError, "{}: no phones to animate", m->path);
    std::int64_t frames = 0;
    for (std::int64_t i = 0; i < r->n_phones; ++i) {
      TB_CHECK(r->phone_ids[i] >= 1 && r->phone_ids[i] < tb::phone_vocabulary_size(), tb::ShapeError,
               "{}: phone id {} (at {}) is not in [1, {})", m->path, r->phone_ids[i], i, tb::phone_vocabulary_size());
      TB_CHECK(r->durations[i] >= 0 && r->durations[i] <= 1000000, tb::ShapeError,
               "{}: duration {} (at {}) is not in [0, 1000000] frames", m->path, r->durations[i], i);
      frames += r->durations[i];
    }
    TB_CHECK(frames >= 1, tb::ShapeError, "{}: the phones' durations sum to 0 frames", m->path);
    const std::int64_t need = std::max(c.speaker.receptive_field(), c.emotion.receptive_field());
    TB_CHECK(r->n_style >= need, tb::ShapeError,
             "{}: the style audio has {} samples; its Wav2Vec2 networks need at least {} ({} ms at 16 kHz)", m->path,
             r->n_style, need, need / 16);
    TB_CHECK(r->out_frames >= 1 && r->out_frames <= 10000000, tb::ShapeError, "{}: {} output frames asked for", m->path,
             r->out_frames);
    torch::NoGradGuard no_grad;
    net->eval();
    const auto ids = torch::from_blob(const_cast<std::int64_t*>(r->phone_ids), {1, r->n_phones}, torch::kInt64).clone();
    const auto durs = torch::from_blob(const_cast<std::int64_t*>(r->durations), {1, r->n_phones}, torch::kInt64).clone();
    const auto audio = torch::from_blob(const_cast<float*>(r->style_audio), {1, r->n_style}, torch::kFloat32).clone();
    const auto style = net->style(audio, torch::tensor({r->n_style}, torch::kInt64));
    const auto d = net->decode(ids, durs, style);
    const auto v = net->vertices(d, {r->out_frames});
    emit(sink, context, "vertices", v[0]);
    emit(sink, context, "style", style[0]);
    if (want_mel != 0) emit(sink, context, "mel", net->mel(d)[0]);
  });
}

void close_model(void* handle) { delete static_cast<OpenModel*>(handle); }

int run_wav2vec2(const char* weights, const char* config_json, const float* audio, std::int64_t n_audio,
                 TbArraySink sink, void* context, char* report, std::size_t report_size, char* err,
                 std::size_t err_size) {
  return guarded(err, err_size, [&] {
    tb::Wav2Vec2Config cfg;
    if (config_json != nullptr && config_json[0] != '\0') {
      cfg = tb::Wav2Vec2Config::from_json(tb::parse_json(config_json, "the Wav2Vec2 config.json"), "config.json");
    }
    tb::nn::Wav2Vec2 net(cfg);
    const tb::WeightsReport rep = tb::load_wav2vec2_weights(net, weights);
    TB_CHECK(n_audio >= cfg.receptive_field(), tb::ShapeError,
             "the audio has {} samples; Wav2Vec2 needs at least {} ({} ms at 16 kHz) for one frame", n_audio,
             cfg.receptive_field(), cfg.receptive_field() / 16);
    torch::NoGradGuard no_grad;
    const auto a = torch::from_blob(const_cast<float*>(audio), {1, n_audio}, torch::kFloat32).clone();
    const auto out = net(a, true);
    emit(sink, context, "extract_features", out.extract_features[0]);
    for (std::size_t i = 0; i < out.hidden_states.size(); ++i) {
      emit(sink, context, fmt::format("hidden_state_{:02d}", i).c_str(), out.hidden_states[i][0]);
    }
    nlohmann::json j = rep.to_json();
    j["config"] = cfg.to_json();
    put_json(report, report_size, j);
  });
}

int open_torchscript(const char* path, void** module, char* info, std::size_t info_size, char* err,
                     std::size_t err_size) {
  *module = nullptr;
  return guarded(err, err_size, [&] {
    auto m = tb::TorchScriptModel::open(path);
    put_json(info, info_size, {{"schema", m->schema()}});
    *module = m.release();
  });
}

int run_torchscript(void* module, const float* audio, std::int64_t n_audio, const std::int64_t* phone_ids,
                    const std::int64_t* durations, std::int64_t n_phones, TbArraySink sink, void* context, char* err,
                    std::size_t err_size) {
  return guarded(err, err_size, [&] {
    const std::vector<float> a(audio, audio + n_audio);
    std::vector<std::int64_t> ids, durs;
    if (phone_ids != nullptr) {
      ids.assign(phone_ids, phone_ids + n_phones);
      durs.assign(durations, durations + n_phones);
    }
    const auto v = static_cast<tb::TorchScriptModel*>(module)->run(a, phone_ids ? &ids : nullptr,
                                                                   phone_ids ? &durs : nullptr);
    emit(sink, context, "vertices", v);
  });
}

void close_torchscript(void* module) { delete static_cast<tb::TorchScriptModel*>(module); }

int train(const char* request_json, const TbTrainData* d, const TbTrainEvents* events, TbTextSink summary,
          void* summary_context, char* err, std::size_t err_size) {
  return guarded(err, err_size, [&] {
    // The runner's request wraps JSON it read through parse_json (so at most
    // kMaxJsonDepth deep) in a few levels of its own.
    nlohmann::json j;
    try {
      j = tb::parse_json(request_json, "the training request", 2 * tb::kMaxJsonDepth);
    } catch (const tb::FormatError& e) {
      throw tb::InternalError(e.what());
    }
    tb::TrainRequest r;
    r.options = tb::TrainOptions::from_json(j.at("options"), "the training options");
    r.config = tb::ModelConfig::from_json(j.at("config"), "the model configuration");
    r.init = j.value("init", "");
    r.out_dir = j.at("out_dir").get<std::string>();
    r.provenance = j.value("provenance", nlohmann::json::object());
    r.target_scale = j.value("target_scale", 1.0);
    r.threads = j.value("threads", 0);
    if (j.contains("distributed")) {
      r.distributed = tb::DistributedOptions::from_json(j["distributed"], "the training request's \"distributed\"");
    }
    tb::TrainData data;
    data.fps = d->fps;
    data.vertices = d->vertices;
    data.digest = d->digest != nullptr ? d->digest : "";
    if (d->vertices > 0 && d->vertex_weights != nullptr) data.vertex_weights.assign(d->vertex_weights, d->vertex_weights + d->vertices);
    if (d->n_landmarks > 0) {
      data.landmark_vertices.assign(d->landmark_vertices, d->landmark_vertices + 3 * d->n_landmarks);
      data.landmark_bary.assign(d->landmark_bary, d->landmark_bary + 3 * d->n_landmarks);
    }
    if (d->lap_nnz > 0) {
      data.lap_rows.assign(d->lap_rows, d->lap_rows + d->lap_nnz);
      data.lap_cols.assign(d->lap_cols, d->lap_cols + d->lap_nnz);
      data.lap_values.assign(d->lap_values, d->lap_values + d->lap_nnz);
    }
    const std::int64_t dim = r.options.stage == 1 ? r.config.mel_bins : 3 * d->vertices;
    for (std::int64_t i = 0; i < d->n_items; ++i) {
      const TbTrainItem& s = d->items[i];
      tb::TrainItem it;
      it.id = s.id;
      it.subject = s.subject;
      it.phone_ids.assign(s.phone_ids, s.phone_ids + s.n_phones);
      it.durations.assign(s.durations, s.durations + s.n_phones);
      it.style_audio.assign(s.style_audio, s.style_audio + s.n_style);
      it.target.assign(s.target, s.target + s.target_frames * dim);
      it.target_frames = s.target_frames;
      if (s.template_v3 != nullptr && s.n_template > 0) it.template_v3.assign(s.template_v3, s.template_v3 + s.n_template);
      it.validation = s.validation != 0;
      data.items.push_back(std::move(it));
    }
    tb::TrainEvents ev;
    if (events != nullptr && events->on_event != nullptr) {
      ev.on_event = [events](const nlohmann::json& e) { events->on_event(events->context, e.dump().c_str()); };
    }
    if (events != nullptr && events->should_stop != nullptr) {
      ev.should_stop = [events] { return events->should_stop(events->context) != 0; };
    }
    const nlohmann::json out = tb::train_network(r, data, ev);
    if (summary != nullptr) summary(summary_context, out.dump().c_str());
  });
}

int style_vector(void* handle, const float* audio, std::int64_t n_audio, TbArraySink sink, void* context, char* err,
                 std::size_t err_size) {
  return guarded(err, err_size, [&] {
    auto* m = static_cast<OpenModel*>(handle);
    auto& net = m->ck.net;
    const std::int64_t need = std::max(net->config.speaker.receptive_field(), net->config.emotion.receptive_field());
    TB_CHECK(n_audio >= need, tb::ShapeError, "{}: the audio has {} samples; the style encoder needs at least {}",
             m->path, n_audio, need);
    torch::NoGradGuard no_grad;
    net->eval();
    const auto a = torch::from_blob(const_cast<float*>(audio), {1, n_audio}, torch::kFloat32).clone();
    emit(sink, context, "style", net->style(a, torch::tensor({n_audio}, torch::kInt64))[0]);
  });
}

const TbModelPlugin kPlugin = {TB_MODEL_ABI_VERSION, TORCH_VERSION,    self_test,       set_threads,
                               create_checkpoint,    open_checkpoint,  infer,           close_model,
                               run_wav2vec2,         open_torchscript, run_torchscript, close_torchscript,
                               train,                style_vector};

}  // namespace

extern "C" const TbModelPlugin* tb_model_plugin() { return &kPlugin; }
