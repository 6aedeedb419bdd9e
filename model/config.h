#pragma once
// The reference model's configuration (DESIGN.md section 7; the paper's
// appendix table tab:moduleparams): one JSON schema for every size, with two
// named presets.
//
//   {"name": "paper",
//    "encoder": {"layers": 4, "heads": 2, "hidden": 256, "filter": 1024, "kernels": [9, 1], "dropout": 0.2},
//    "decoder": {"layers": 6, "heads": 2, "hidden": 256, "filter": 1024, "kernels": [9, 1], "dropout": 0.2},
//    "style": {"speaker": W2V2, "emotion": W2V2, "hidden": 64, "dim": 256, "dropout": 0.2},
//    "heads": {"mel_bins": 80, "vertex_hidden": 100},
//    "output": {"vertices": 5023, "fps": 30, "mode": "displacement"}}
//
// W2V2 is a Wav2Vec2 network's architecture with Hugging Face's config.json
// key names, so a checkpoint's config.json parses through the same code
// (other keys are ignored): conv_dim, conv_kernel, conv_stride (lists of one
// length), conv_bias, feat_extract_norm ("group" only: the base models),
// hidden_size, num_hidden_layers, num_attention_heads, intermediate_size,
// num_conv_pos_embeddings, num_conv_pos_embedding_groups, layer_norm_eps,
// do_stable_layer_norm (false only). "paper" uses Wav2Vec2 base (7 conv
// layers of 512 channels, kernels 10,3,3,3,3,2,2, strides 5,2,2,2,2,2,2;
// 768 wide, 12 layers of 12 heads, 3072 inner, position convolution of kernel
// 128 in 16 groups) for both networks.
//
// output.mode: "displacement" (the presets): the network's output is the
// motion, added to the animated subject's neutral template (VOCA, FaceFormer
// and CodeTalker do this; docs/model.md says why it is the reading of the
// paper), so inference needs the template; "absolute": the network outputs
// whole meshes and must tell the speaker's head shape from the style vector
// (a variant the ablation can run). A configuration without "mode" is
// "absolute": the checkpoints written before the choice existed.
//
// "small" has the same structure with fewer and narrower layers, sized so
// that training and inference fit a 2-core CPU (see model_config_preset).
//
// The phone vocabulary is fixed (model/phones.h); the frame step of the
// decoder is the Mel hop, 256 samples at 16 kHz (16 ms).
//
// Example: ModelConfig::preset("paper").decoder.layers == 6;
//          ModelConfig::from_json(ModelConfig::preset("small").to_json()) == ModelConfig::preset("small").

#include <array>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace tb {

// A stack of FastSpeech2 FFT blocks (multi-head self-attention, then a
// two-convolution feed-forward; residual + layer norm after each).
struct FftStackConfig {
  int layers = 4;                 // FFT blocks, >= 1
  int heads = 2;                  // attention heads; hidden % heads == 0
  int hidden = 256;               // model width
  int filter = 1024;              // the feed-forward's inner width
  std::array<int, 2> kernels{9, 1};  // the two convolutions' kernels, odd, >= 1
  double dropout = 0.2;           // in [0, 1)
  bool operator==(const FftStackConfig&) const = default;
};

// A Wav2Vec2 network (Hugging Face's names; see the file comment).
struct Wav2Vec2Config {
  std::vector<int> conv_dim{512, 512, 512, 512, 512, 512, 512};
  std::vector<int> conv_kernel{10, 3, 3, 3, 3, 2, 2};
  std::vector<int> conv_stride{5, 2, 2, 2, 2, 2, 2};
  bool conv_bias = false;
  std::string feat_extract_norm = "group";
  int hidden_size = 768;
  int num_hidden_layers = 12;
  int num_attention_heads = 12;
  int intermediate_size = 3072;
  int num_conv_pos_embeddings = 128;
  int num_conv_pos_embedding_groups = 16;
  double layer_norm_eps = 1e-5;
  bool do_stable_layer_norm = false;
  bool operator==(const Wav2Vec2Config&) const = default;

  // Reads the keys above from a Hugging Face config.json (or our "style"
  // entries); a missing key keeps its default, so {} is Wav2Vec2 base.
  // `what` names the source in messages. Throws ConfigError on a key of the
  // wrong type, and check()'s errors.
  static Wav2Vec2Config from_json(const nlohmann::json& j, const std::string& what);
  nlohmann::json to_json() const;
  // Throws ConfigError naming `what`, the field and its value: lists of
  // different or zero length, a kernel or stride < 1, widths < 1, hidden_size
  // not divisible by the heads or the position groups, feat_extract_norm other
  // than "group", do_stable_layer_norm true, layer_norm_eps not in (0, 0.1].
  void check(const std::string& what) const;
  // Audio samples per output frame (the product of the strides: 320 for base)
  // and the number of frames for n samples (each conv: (n - k) / s + 1; 0 when
  // the audio is shorter than the receptive field).
  std::int64_t samples_per_frame() const;
  std::int64_t frames(std::int64_t samples) const;
  // The fewest samples that give one frame (400 for base: 25 ms).
  std::int64_t receptive_field() const;
};

struct ModelConfig {
  std::string name = "paper";
  FftStackConfig encoder;
  FftStackConfig decoder{6, 2, 256, 1024, {9, 1}, 0.2};
  Wav2Vec2Config speaker, emotion;
  int style_hidden = 64;        // Linear(style_hidden) + ReLU + Dropout
  int style_dim = 256;          // Linear(style_dim) + Tanh; equals decoder.hidden (added to every frame)
  double style_dropout = 0.2;
  int mel_bins = 80;            // F_s1 = Linear(mel_bins)
  int vertex_hidden = 100;      // F_s2 = Linear(vertex_hidden) + Tanh + Linear(3 vertices)
  int vertices = 5023;          // N_v of the head topology (5023 FLAME/VOCAset, 23370 BIWI)
  double fps = 30.0;            // the dataset's frame rate (30 VOCAset, 25 BIWI)
  std::string output_mode = "displacement";  // "displacement" (+ the subject's template) | "absolute"
  bool displacement() const { return output_mode == "displacement"; }
  bool operator==(const ModelConfig&) const = default;

  // "paper" (tab:moduleparams exactly) or "small"; ConfigError naming the
  // closest preset otherwise.
  static ModelConfig preset(const std::string& name);
  static const std::vector<std::string>& preset_names();
  // The schema of the file comment; every key is required except that "name"
  // defaults to "custom", and every unknown key is a ConfigError naming it
  // (so a typo is not silently a default). Calls check().
  static ModelConfig from_json(const nlohmann::json& j, const std::string& what);
  // A preset name, or a path to a JSON file with the schema (IoError,
  // FormatError for bad JSON).
  static ModelConfig from_spec(const std::string& spec);
  nlohmann::json to_json() const;
  // Throws ConfigError naming `what`, the field ("decoder.heads") and its
  // value: everything listed above, encoder.hidden != decoder.hidden,
  // style_dim != decoder.hidden, vertices < 1, fps not in (0, 1000],
  // output_mode not displacement or absolute.
  void check(const std::string& what) const;
};

// Parameter counts, for messages and reports (the network's own count is
// checked against these in the model tests).
std::int64_t wav2vec2_parameter_count(const Wav2Vec2Config& c);

}  // namespace tb
