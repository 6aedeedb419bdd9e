#include "pipelines/model_predictions.h"

#include <cmath>
#include <cstdio>
#include <map>

#include <fmt/format.h>

#include "core/atomic_file.h"
#include "core/digest.h"
#include "core/error.h"
#include "core/interrupt.h"
#include "core/json_text.h"
#include "core/progress.h"
#include "core/strings.h"
#include "datasets/dataset.h"
#include "datasets/formats/npy.h"
#include "datasets/split.h"
#include "evaluation/shard.h"
#include "model/model_run.h"
#include "speech/audio.h"

namespace tb {

namespace fs = std::filesystem;

namespace {

constexpr const char* kManifestFormat = "talkbench-model-predictions-1";

std::string hex64(std::uint64_t v) { return fmt::format("{:016x}", v); }

// The digest of what a prediction depends on besides the model: the driving
// samples, the phones and their frames, the style samples.
std::string inputs_digest(const std::vector<float>& audio, const PhoneTrack* track, const std::vector<float>& style,
                          const std::vector<float>& template_v3) {
  Xxh3 h;
  h.update(template_v3.data(), template_v3.size() * sizeof(float));
  h.update(audio.data(), audio.size() * sizeof(float));
  if (track != nullptr) {
    h.update(track->ids.data(), track->ids.size() * sizeof(std::int64_t));
    h.update(track->frames.data(), track->frames.size() * sizeof(std::int64_t));
  }
  h.update(style.data(), style.size() * sizeof(float));
  return hex64(h.value());
}

nlohmann::json read_manifest(const fs::path& path) {
  if (!fs::is_regular_file(path)) return nlohmann::json::object();
  try {
    nlohmann::json j = parse_json(read_file(path), path.string());
    return j.is_object() ? j : nlohmann::json::object();
  } catch (const FormatError&) {
    return nlohmann::json::object();  // unreadable: everything is computed again
  }
}

}  // namespace

std::optional<ModelPredSpec> parse_model_pred(const std::string& value) {
  ModelPredSpec s;
  std::string rest;
  if (value.rfind("model:", 0) == 0) {
    s.kind = "model";
    rest = value.substr(6);
  } else if (value.rfind("torchscript:", 0) == 0) {
    s.kind = "torchscript";
    rest = value.substr(12);
  } else {
    return std::nullopt;
  }
  const auto eq = rest.rfind('=');
  s.file = rest.substr(0, eq);
  s.label = eq == std::string::npos ? (s.kind == "model" ? std::string("model") : s.file.stem().string())
                                    : rest.substr(eq + 1);
  TB_CHECK(!s.file.empty(), ConfigError, "--pred {}: give the {} file ({}:FILE[=LABEL])", value, s.kind, s.kind);
  TB_CHECK(fs::is_regular_file(s.file), ConfigError, "--pred {}: {} is not a file", value, s.file.string());
  TB_CHECK(is_valid_label(s.label), ConfigError, "--pred {}:{}=...: the label {}", s.kind, s.file.string(),
           label_problem(s.label));
  return s;
}

PredSpec write_model_predictions(const ScoreOptions& options, const ModelPredSpec& spec, const std::string& style,
                                 int threads) {
  const std::string layout = resolved_layout({options.layout, options.dataset_dir});
  DatasetOptions dopt;
  dopt.alignments_dir = options.alignments_dir;
  const std::unique_ptr<Dataset> ds = open_dataset(layout, options.dataset_dir, dopt);
  const Split split = load_split(options.split);
  const SplitPart part = options.split == "all" ? SplitPart::kTest : options.part;
  const std::vector<SampleInfo> whole = select(*ds, split, part);
  TB_CHECK(!whole.empty(), DatasetError, "{}: the {} split selects no sequence to run {} on",
           options.dataset_dir.string(), options.split, spec.file.string());
  // A shard runs the model on its own part of the split (evaluation/shard.h).
  const std::vector<SampleInfo> samples = options.shard.active() ? shard_samples(whole, options.shard) : whole;

  // The model.
  std::optional<ModelSession> model;
  std::optional<TorchScriptSession> script;
  if (spec.kind == "model") {
    model.emplace(ModelSession::open(spec.file, threads));
    const ModelConfig& c = model->config();
    TB_CHECK(std::abs(c.fps - ds->fps()) < 1e-9, ConfigError,
             "{}: the checkpoint animates at {:g} fps; the {} sequences are at {:g} fps (a checkpoint is trained "
             "for one dataset)",
             spec.file.string(), c.fps, layout, ds->fps());
  } else {
    script.emplace(TorchScriptSession::open(spec.file, threads));
  }
  const std::string model_digest = digest_file(spec.file).hex();

  // The style source.
  std::optional<SpeechAudio> fixed_style;
  std::string fixed_subject;
  if (style != "self") {
    const auto colon = style.find(':');
    TB_CHECK(colon != std::string::npos && colon > 0 && colon + 1 < style.size(), ConfigError,
             "--style-audio {}: expected self or SUBJECT:SENTENCE (e.g. FaceTalk_170725_00137_TA:sentence01)", style);
    const std::string subject = style.substr(0, colon), sentence = style.substr(colon + 1);
    const SampleInfo* found = nullptr;
    std::vector<std::string> ids;
    for (const auto& info : ds->list()) {
      ids.push_back(info.subject + ":" + info.sentence);
      if (info.subject == subject && info.sentence == sentence) found = &info;
    }
    if (found == nullptr) {
      const auto near = closest_names(style, ids, 3);
      throw ConfigError(fmt::format("--style-audio {}: the dataset has no such sequence{}", style,
                                    near.empty() ? "" : fmt::format(" (closest: {})", join(near, ", "))));
    }
    const Sample s = ds->load(*found);
    fixed_style = normalise_speech_audio(s.audio, found->id);
    fixed_subject = subject;
  }

  const fs::path dir = options.out / "predictions" / spec.label;
  fs::create_directories(dir);
  const fs::path manifest_path = options.out / "predictions" / (spec.label + ".json");  // beside, not in, the folder the adapter reads
  nlohmann::json old = read_manifest(manifest_path);
  const nlohmann::json model_json = {{"kind", spec.kind}, {"file", spec.file.string()}, {"xxh3", model_digest}};
  const bool same_model = old.value("format", "") == kManifestFormat && old.contains("model") &&
                          old["model"].value("xxh3", "") == model_digest && old.value("style", "") == style;
  nlohmann::json manifest = {{"format", kManifestFormat},
                             {"model", model_json},
                             {"style", style},
                             {"sequences", nlohmann::json::object()},
                             {"left_out", nlohmann::json::object()}};
  if (same_model && old["sequences"].is_object()) manifest["sequences"] = old["sequences"];
  // A different model or style: the old files go.
  if (!same_model) {
    for (const auto& e : fs::directory_iterator(dir)) {
      if (e.path().extension() == ".npy") fs::remove(e.path());
    }
  }

  std::int64_t reused = 0, computed = 0;
  Progress progress(fmt::format("run {}", spec.label), static_cast<std::int64_t>(samples.size()), "seq");
  for (const SampleInfo& info : samples) {
    throw_if_interrupted(fmt::format("running {}", spec.label));
    Sample s;
    try {
      s = ds->load(info);
    } catch (const Error& e) {
      manifest["left_out"][info.id] = e.what();
      progress.tick();
      continue;
    }
    if (s.audio.samples.empty()) {
      manifest["left_out"][info.id] = "the sequence has no audio";
      progress.tick();
      continue;
    }
    TB_CHECK(!model || s.vertices.vertices() == model->config().vertices, ConfigError,
             "{}: the checkpoint animates {} vertices; {}'s sequences have {} (a checkpoint is trained for one topology)",
             spec.file.string(), model->config().vertices, options.dataset_dir.string(), s.vertices.vertices());
    const SpeechAudio driving = normalise_speech_audio(s.audio, info.id);
    const SpeechAudio& style_audio = fixed_style ? *fixed_style : driving;
    const std::string condition = fixed_style ? fixed_subject : info.subject;
    std::optional<InferInputs> in;
    std::string why;
    if (s.alignment) {
      try {
        in = prepare_inputs(driving, *s.alignment, style_audio, model ? model->config().fps : ds->fps(), info.id);
        in->template_v3 = s.template_v3;  // the subject's, from the dataset
      } catch (const Error& e) {
        why = e.what();
      }
    } else {
      why = s.alignment_error.empty() ? "no alignment (alignments/<id>.TextGrid; 'talkbench align' makes them)"
                                      : s.alignment_error;
    }
    if (model && in && model->config().displacement() && s.template_v3.empty()) {
      in.reset();
      why = fmt::format("no neutral template of subject {} (the checkpoint outputs the motion around it)", info.subject);
    }
    if (model && !in) {
      manifest["left_out"][info.id] = why;
      progress.tick();
      continue;
    }
    const std::string key = inputs_digest(driving.samples, in ? &in->track : nullptr, style_audio.samples,
                                          model && model->config().displacement() ? s.template_v3 : std::vector<float>{});
    const std::string file = fmt::format("{}_condition_{}.npy", info.id, condition);
    const auto& prev = manifest["sequences"];
    if (prev.contains(info.id) && prev[info.id].value("inputs", "") == key && prev[info.id].value("file", "") == file &&
        fs::exists(dir / file)) {
      ++reused;
      progress.tick();
      continue;
    }
    FloatArray v;
    if (model) {
      v = model->infer(*in).at("vertices");
    } else {
      v = script->run(driving.samples, in ? &in->track : nullptr);
    }
    write_npy(dir / file, v.values.data(), v.shape);
    manifest["sequences"][info.id] = {{"file", file}, {"inputs", key}, {"frames", v.shape[0]}, {"phones", in.has_value()}};
    write_file_atomic(manifest_path, dump_json(manifest, 2) + "\n");
    ++computed;
    progress.tick();
  }
  progress.finish();
  write_file_atomic(manifest_path, dump_json(manifest, 2) + "\n");
  if (!options.quiet) {
    std::fprintf(stderr, "%s: %lld sequences run, %lld reused, %zu left out%s\n", spec.label.c_str(),
                 static_cast<long long>(computed), static_cast<long long>(reused), manifest["left_out"].size(),
                 manifest["left_out"].empty() ? "" : fmt::format(" (see {})", manifest_path.string()).c_str());
  }
  PredSpec p;
  p.adapter = "faceformer";
  p.dir = dir;
  p.label = spec.label;
  return p;
}

}  // namespace tb
