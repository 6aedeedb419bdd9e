#include "model/model_run.h"

#include <cmath>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "core/error.h"
#include "core/interrupt.h"
#include "core/json_text.h"
#include "core/strings.h"
#include "datasets/formats/mesh.h"
#include "datasets/formats/npy.h"
#include "datasets/loader_common.h"
#include "model/spline.h"
#include "model/model_loader.h"

namespace tb {

namespace {

constexpr double kMelFrameS = 256.0 / 16000.0;
constexpr std::size_t kErrSize = 4096;
constexpr std::size_t kInfoSize = 1 << 20;

const TbModelPlugin& plugin() { return *load_model_plugin().plugin; }

// rc 1: the user's one line; rc 2: an internal error.
void check_rc(int rc, const char* err) {
  if (rc == 0) return;
  if (rc == 1) throw ModelError(err);
  throw InternalError(fmt::format("the model plugin: {}", err));
}

void collect(void* context, const TbArray* a) {
  auto* out = static_cast<std::map<std::string, FloatArray>*>(context);
  FloatArray f;
  f.shape.assign(a->shape, a->shape + a->ndim);
  std::int64_t n = 1;
  for (auto s : f.shape) n *= s;
  f.values.assign(a->data, a->data + n);
  (*out)[a->name] = std::move(f);
}

nlohmann::json parse_info(const std::string& text) {
  try {
    // The plugin's answer holds a checkpoint's configuration and metadata strings: read as outside text.
    return parse_json(text, "the model plugin's answer");
  } catch (const FormatError& e) {
    throw InternalError(e.what());
  }
}

}  // namespace

InferInputs prepare_inputs(const SpeechAudio& driving, const Alignment& alignment, const SpeechAudio& style, double fps,
                           const std::string& name) {
  InferInputs in;
  const auto samples = static_cast<std::int64_t>(driving.samples.size());
  const std::int64_t mel_frames = 1 + samples / 256;
  in.track = phone_track(alignment, mel_frames, kMelFrameS, name);
  in.out_frames = resampled_frames(mel_frames, kMelFrameS, fps);
  in.style_audio = style.samples;
  in.driving_duration_s = driving.duration_s();
  return in;
}

std::vector<float> read_template_spec(const std::string& spec, std::int64_t vertices, const std::string& what) {
  namespace fs = std::filesystem;
  TB_CHECK(!spec.empty(), ConfigError, "{}: give FILE.npy, FILE.ply, FILE.obj or FILE.pkl:SUBJECT", what);
  std::vector<float> t;
  const auto pkl = spec.rfind(".pkl:");
  auto lower_ext = [](const fs::path& p) {
    std::string e = p.extension().string();
    for (auto& c : e) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return e;
  };
  if (pkl != std::string::npos) {
    const fs::path file = spec.substr(0, pkl + 4);
    const std::string subject = spec.substr(pkl + 5);
    TB_CHECK(!subject.empty(), ConfigError, "{} {}: name the subject after the colon (FILE.pkl:SUBJECT)", what, spec);
    std::vector<SkippedItem> skipped;
    const auto templates = read_templates(file, vertices, skipped);
    const auto it = templates.find(subject);
    if (it == templates.end()) {
      std::vector<std::string> names;
      for (const auto& [name, v] : templates) names.push_back(name);
      for (const auto& sk : skipped) {
        if (sk.item == subject) {
          throw ShapeError(fmt::format("{} {}: {}'s template cannot be used: {}", what, spec, subject, sk.reason));
        }
      }
      const auto near = closest_names(subject, names, 1);
      throw ConfigError(fmt::format("{} {}: {} has no template of {}{} ({} subjects)", what, spec, file.string(),
                                    subject, near.empty() ? "" : fmt::format(" (did you mean {}?)", near.front()),
                                    names.size()));
    }
    t = it->second;
  } else if (const std::string ext = lower_ext(spec); ext == ".npy") {
    const NdArray a = read_npy(spec);
    const auto n = a.element_count();
    const bool shaped = (a.shape.size() == 2 && a.shape[1] == 3) || (a.shape.size() == 2 && a.shape[0] == 1) ||
                        a.shape.size() == 1;
    TB_CHECK(shaped, ShapeError, "{} {}: a template is (V, 3), (1, 3V) or (3V,); this array is ({})", what, spec,
             fmt::join(a.shape, ", "));
    t = a.to_vector<float>();
    (void)n;
  } else if (ext == ".ply" || ext == ".obj") {
    t = read_mesh(spec).positions;
  } else {
    throw ConfigError(fmt::format("{} {}: give FILE.npy, FILE.ply, FILE.obj or FILE.pkl:SUBJECT", what, spec));
  }
  TB_CHECK(static_cast<std::int64_t>(t.size()) == 3 * vertices, ShapeError,
           "{} {}: the template has {} vertices; the checkpoint animates {}", what, spec, t.size() / 3, vertices);
  for (const float x : t) {
    TB_CHECK(std::isfinite(x), FormatError, "{} {}: the template holds a non-finite coordinate", what, spec);
  }
  return t;
}

ModelSession ModelSession::open(const std::filesystem::path& checkpoint, int threads) {
  const auto& p = plugin();
  p.set_threads(threads);
  ModelSession s;
  std::string info(kInfoSize, '\0');
  char err[kErrSize] = {0};
  check_rc(p.open_checkpoint(checkpoint.c_str(), &s.handle_, info.data(), info.size(), err, sizeof err), err);
  s.info_ = parse_info(info.c_str());
  s.config_ = ModelConfig::from_json(s.info_.at("config"), checkpoint.string());
  s.path_ = checkpoint;
  const auto& meta = s.info_.at("metadata");
  if (meta.contains("talkbench.training")) {
    s.training_ = parse_json(meta["talkbench.training"].get<std::string>(), checkpoint.string() + ": talkbench.training");
    s.target_scale_ = s.training_.value("target_scale", 1.0);
    TB_CHECK(std::isfinite(s.target_scale_) && s.target_scale_ > 0, FormatError,
             "{}: talkbench.training target_scale {} is not a positive number", checkpoint.string(), s.target_scale_);
  }
  return s;
}

ModelSession::ModelSession(ModelSession&& o) noexcept
    : handle_(o.handle_),
      config_(std::move(o.config_)),
      info_(std::move(o.info_)),
      training_(std::move(o.training_)),
      target_scale_(o.target_scale_),
      path_(std::move(o.path_)) {
  o.handle_ = nullptr;
}

ModelSession& ModelSession::operator=(ModelSession&& o) noexcept {
  std::swap(handle_, o.handle_);
  std::swap(config_, o.config_);
  std::swap(info_, o.info_);
  std::swap(training_, o.training_);
  std::swap(target_scale_, o.target_scale_);
  std::swap(path_, o.path_);
  return *this;
}

ModelSession::~ModelSession() {
  if (handle_ != nullptr) plugin().close_model(handle_);
}

std::map<std::string, FloatArray> ModelSession::infer(const InferInputs& in, bool want_mel) const {
  TbInferRequest r{};
  r.phone_ids = in.track.ids.data();
  r.durations = in.track.frames.data();
  r.n_phones = static_cast<std::int64_t>(in.track.ids.size());
  r.style_audio = in.style_audio.data();
  r.n_style = static_cast<std::int64_t>(in.style_audio.size());
  r.out_frames = in.out_frames;
  std::map<std::string, FloatArray> out;
  char err[kErrSize] = {0};
  check_rc(plugin().infer(handle_, &r, want_mel ? 1 : 0, collect, &out, err, sizeof err), err);
  if (target_scale_ != 1.0 && out.count("vertices") != 0) {
    const auto k = static_cast<float>(1.0 / target_scale_);
    for (auto& x : out["vertices"].values) x *= k;
  }
  if (config_.displacement() && out.count("vertices") != 0) {
    const auto width = static_cast<std::size_t>(3 * static_cast<std::int64_t>(config_.vertices));
    TB_CHECK(!in.template_v3.empty(), ConfigError,
             "{}: the checkpoint outputs the motion around the subject's neutral template (output.mode "
             "displacement); give the template (infer/edit --template, or a dataset with templates)",
             path_.string());
    TB_CHECK(in.template_v3.size() == width, ShapeError, "{}: a template of {} vertices for a checkpoint of {}",
             path_.string(), in.template_v3.size() / 3, config_.vertices);
    auto& v = out["vertices"].values;
    for (std::size_t i = 0; i < v.size(); ++i) v[i] += in.template_v3[i % width];
  }
  return out;
}

std::vector<float> ModelSession::style_vector(const std::vector<float>& audio) const {
  std::map<std::string, FloatArray> out;
  char err[kErrSize] = {0};
  check_rc(plugin().style_vector(handle_, audio.data(), static_cast<std::int64_t>(audio.size()), collect, &out, err,
                                 sizeof err),
           err);
  TB_CHECK(out.count("style") == 1, InternalError, "{}: the plugin returned no style vector", path_.string());
  return std::move(out["style"].values);
}

TorchScriptSession TorchScriptSession::open(const std::filesystem::path& file, int threads) {
  const auto& p = plugin();
  p.set_threads(threads);
  TorchScriptSession s;
  std::string info(kInfoSize, '\0');
  char err[kErrSize] = {0};
  check_rc(p.open_torchscript(file.c_str(), &s.handle_, info.data(), info.size(), err, sizeof err), err);
  s.schema_ = parse_info(info.c_str()).value("schema", "");
  s.path_ = file;
  return s;
}

TorchScriptSession::TorchScriptSession(TorchScriptSession&& o) noexcept
    : handle_(o.handle_), schema_(std::move(o.schema_)), path_(std::move(o.path_)) {
  o.handle_ = nullptr;
}

TorchScriptSession& TorchScriptSession::operator=(TorchScriptSession&& o) noexcept {
  std::swap(handle_, o.handle_);
  std::swap(schema_, o.schema_);
  std::swap(path_, o.path_);
  return *this;
}

TorchScriptSession::~TorchScriptSession() {
  if (handle_ != nullptr) plugin().close_torchscript(handle_);
}

FloatArray TorchScriptSession::run(const std::vector<float>& audio, const PhoneTrack* track) const {
  std::map<std::string, FloatArray> out;
  char err[kErrSize] = {0};
  const std::int64_t* ids = track ? track->ids.data() : nullptr;
  const std::int64_t* durs = track ? track->frames.data() : nullptr;
  const std::int64_t n = track ? static_cast<std::int64_t>(track->ids.size()) : 0;
  check_rc(plugin().run_torchscript(handle_, audio.data(), static_cast<std::int64_t>(audio.size()), ids, durs, n,
                                    collect, &out, err, sizeof err),
           err);
  TB_CHECK(out.count("vertices") == 1, InternalError, "{}: the plugin returned no vertices", path_.string());
  return std::move(out["vertices"]);
}

nlohmann::json create_checkpoint(const ModelConfig& config, std::uint64_t seed,
                                 const std::filesystem::path& speaker_weights,
                                 const std::filesystem::path& emotion_weights, const std::filesystem::path& out,
                                 const nlohmann::json& provenance) {
  std::string report(kInfoSize, '\0');
  char err[kErrSize] = {0};
  const std::string cfg = config.to_json().dump();
  const std::string prov = provenance.dump();
  check_rc(plugin().create_checkpoint(cfg.c_str(), seed, speaker_weights.c_str(), emotion_weights.c_str(), out.c_str(),
                                      prov.c_str(), report.data(), report.size(), err, sizeof err),
           err);
  return parse_info(report.c_str());
}

std::map<std::string, FloatArray> run_wav2vec2(const std::filesystem::path& weights, const std::string& config_json,
                                               const std::vector<float>& audio, nlohmann::json* report) {
  std::string rep(kInfoSize, '\0');
  char err[kErrSize] = {0};
  std::map<std::string, FloatArray> out;
  check_rc(plugin().run_wav2vec2(weights.c_str(), config_json.c_str(), audio.data(),
                                 static_cast<std::int64_t>(audio.size()), collect, &out, rep.data(), rep.size(), err,
                                 sizeof err),
           err);
  if (report != nullptr) *report = parse_info(rep.c_str());
  return out;
}

namespace {

struct TrainContext {
  const std::function<void(const nlohmann::json&)>* on_event;
  std::string summary;
  std::string callback_error;
};

void on_train_event(void* context, const char* text) {
  auto* c = static_cast<TrainContext*>(context);
  if (c->on_event == nullptr || !*c->on_event) return;
  try {
    (*c->on_event)(parse_json(text, "a training event"));
  } catch (const std::exception& e) {
    if (c->callback_error.empty()) c->callback_error = e.what();
  }
}

int train_should_stop(void* context) {
  auto* c = static_cast<TrainContext*>(context);
  return interrupted() || !c->callback_error.empty() ? 1 : 0;
}

void on_train_summary(void* context, const char* text) { static_cast<TrainContext*>(context)->summary = text; }

}  // namespace

void set_model_threads(int threads) { plugin().set_threads(threads); }

nlohmann::json train_model(const nlohmann::json& request, const TrainData& data,
                           const std::function<void(const nlohmann::json&)>& on_event) {
  std::vector<TbTrainItem> items;
  items.reserve(data.items.size());
  for (const TrainItem& it : data.items) {
    TbTrainItem t{};
    t.id = it.id.c_str();
    t.subject = it.subject.c_str();
    t.phone_ids = it.phone_ids.data();
    t.durations = it.durations.data();
    t.n_phones = static_cast<std::int64_t>(it.phone_ids.size());
    t.style_audio = it.style_audio.data();
    t.n_style = static_cast<std::int64_t>(it.style_audio.size());
    t.target = it.target.data();
    t.target_frames = it.target_frames;
    t.validation = it.validation ? 1 : 0;
    t.template_v3 = it.template_v3.empty() ? nullptr : it.template_v3.data();
    t.n_template = static_cast<std::int64_t>(it.template_v3.size());
    items.push_back(t);
  }
  TbTrainData d{};
  d.items = items.data();
  d.n_items = static_cast<std::int64_t>(items.size());
  d.fps = data.fps;
  d.vertices = data.vertices;
  d.vertex_weights = data.vertex_weights.empty() ? nullptr : data.vertex_weights.data();
  d.landmark_vertices = data.landmark_vertices.data();
  d.landmark_bary = data.landmark_bary.data();
  d.n_landmarks = static_cast<std::int64_t>(data.landmark_vertices.size() / 3);
  d.lap_rows = data.lap_rows.data();
  d.lap_cols = data.lap_cols.data();
  d.lap_values = data.lap_values.data();
  d.lap_nnz = static_cast<std::int64_t>(data.lap_values.size());
  d.digest = data.digest.c_str();
  TrainContext c{&on_event, {}, {}};
  TbTrainEvents ev{&c, on_train_event, train_should_stop};
  const std::string text = request.dump();
  char err[kErrSize] = {0};
  check_rc(plugin().train(text.c_str(), &d, &ev, on_train_summary, &c, err, sizeof err), err);
  TB_CHECK(c.callback_error.empty(), InternalError, "training progress: {}", c.callback_error);
  nlohmann::json summary = parse_info(c.summary);
  if (summary.value("status", "") == "interrupted") {
    throw Interrupted(fmt::format("training: interrupted at step {}; the resume point is in {}; the same command "
                                  "continues it",
                                  summary.value("step", 0), request.value("out_dir", "")));
  }
  return summary;
}

}  // namespace tb
