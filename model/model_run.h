#pragma once
// The runners' side of the model plugin (model/plugin.h): C++ wrappers that
// turn its return codes into exceptions, and the preparation of one item's
// inputs (driving audio, its alignment, the style's reference audio) shared by
// `infer`, `edit` and `score --pred model:` / `torchscript:`.
//
//   ModelSession m = ModelSession::open("ck.safetensors", 2);
//   InferInputs in = prepare_inputs(audio, alignment, style, m.config().fps);
//   InferOutputs out = m.infer(in);   // out.vertices: [frames, 3 N_v]

#include <cstdint>
#include <functional>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/alignment.h"
#include "model/config.h"
#include "model/content.h"
#include "model/training_plan.h"
#include "speech/audio.h"

namespace tb {

// An array handed out by the plugin, copied.
struct FloatArray {
  std::vector<float> values;
  std::vector<std::int64_t> shape;
};

// One item, ready for the network.
struct InferInputs {
  PhoneTrack track;                  // ids and 16 ms durations (sum: the Mel frames of the driving audio)
  std::vector<float> style_audio;    // 16 kHz mono, peak 1
  std::int64_t out_frames = 0;       // frames at the model's fps
  double driving_duration_s = 0.0;
  // The animated subject's neutral template [3 N_v] in the dataset's units:
  // a displacement checkpoint's output is added to it (model/config.h
  // output.mode); an absolute one's ignores it.
  std::vector<float> template_v3;
};

// A template named on the command line (infer/edit --template): FILE.npy
// ((V, 3), (1, 3V) or (3V,)), FILE.ply / FILE.obj (the mesh's positions), or
// FILE.pkl:SUBJECT (a templates.pkl's entry, as VOCAset's and BIWI's). `what`
// names the option in messages. Throws ConfigError (a bad form, a subject the
// pickle lacks: the closest named), ShapeError (not `vertices` vertices),
// FormatError / IoError from the readers.
std::vector<float> read_template_spec(const std::string& spec, std::int64_t vertices, const std::string& what);

// The phone track of `alignment` over `driving`'s Mel frames, the output
// frame count at `fps` (model/spline.h), and the style audio. `name` names the
// alignment's source in errors.
InferInputs prepare_inputs(const SpeechAudio& driving, const Alignment& alignment, const SpeechAudio& style, double fps,
                           const std::string& name);

class ModelSession {
 public:
  // Opens the plugin and the checkpoint; threads for libtorch (1 to 64).
  // Throws ModelError / FormatError / ConfigError with the plugin's one line.
  static ModelSession open(const std::filesystem::path& checkpoint, int threads);
  ModelSession(ModelSession&&) noexcept;
  ModelSession& operator=(ModelSession&&) noexcept;
  ~ModelSession();

  const ModelConfig& config() const { return config_; }
  // {"config": ..., "metadata": {...}, "parameters": N} from the plugin.
  const nlohmann::json& info() const { return info_; }
  const std::filesystem::path& path() const { return path_; }

  // "vertices" [out_frames, 3 N_v], "style" [style_dim], and "mel" when asked.
  // "vertices" are in the dataset's units: a trained checkpoint's outputs are
  // divided by the scale its targets had (metadata talkbench.training
  // target_scale; VOCAset 100), and a displacement checkpoint's are added to
  // in.template_v3 (ConfigError when it is empty or of another size).
  std::map<std::string, FloatArray> infer(const InferInputs& in, bool want_mel = false) const;
  // The style vector [style_dim] of 16 kHz audio (plugin style_vector).
  std::vector<float> style_vector(const std::vector<float>& audio) const;
  // 1 for an untrained checkpoint; else the training's target_scale.
  double target_scale() const { return target_scale_; }
  // The checkpoint's training summary (metadata talkbench.training), or {}.
  const nlohmann::json& training() const { return training_; }

 private:
  ModelSession() = default;
  void* handle_ = nullptr;
  ModelConfig config_;
  nlohmann::json info_;
  nlohmann::json training_ = nlohmann::json::object();
  double target_scale_ = 1.0;
  std::filesystem::path path_;
};

class TorchScriptSession {
 public:
  static TorchScriptSession open(const std::filesystem::path& file, int threads);
  TorchScriptSession(TorchScriptSession&&) noexcept;
  TorchScriptSession& operator=(TorchScriptSession&&) noexcept;
  ~TorchScriptSession();
  const std::string& schema() const { return schema_; }
  // The vertices [T, 3 N_v]; the phones are passed when `track` is non-null.
  FloatArray run(const std::vector<float>& audio, const PhoneTrack* track) const;

 private:
  TorchScriptSession() = default;
  void* handle_ = nullptr;
  std::string schema_;
  std::filesystem::path path_;
};

// Writes an untrained checkpoint (plugin create_checkpoint); returns its report.
nlohmann::json create_checkpoint(const ModelConfig& config, std::uint64_t seed,
                                 const std::filesystem::path& speaker_weights,
                                 const std::filesystem::path& emotion_weights, const std::filesystem::path& out,
                                 const nlohmann::json& provenance);

// Runs a Hugging Face Wav2Vec2 weights file (plugin run_wav2vec2): the arrays
// by name ("extract_features", "hidden_state_00", ...) and the report.
std::map<std::string, FloatArray> run_wav2vec2(const std::filesystem::path& weights, const std::string& config_json,
                                               const std::vector<float>& audio, nlohmann::json* report);

// Sets libtorch's threads in the plugin (1 to 64).
void set_model_threads(int threads);
// Trains through the plugin (model/training.h): `request` is the plugin's
// request JSON; `on_event` sees every step and validation event; Ctrl-C stops
// the run at the next step (a resume point is written) and throws Interrupted.
// Returns the summary. Throws ModelError / ConfigError with the plugin's line.
nlohmann::json train_model(const nlohmann::json& request, const TrainData& data,
                           const std::function<void(const nlohmann::json&)>& on_event);
}  // namespace tb
