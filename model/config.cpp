#include "model/config.h"

#include <algorithm>
#include <cmath>
#include <set>
#include <type_traits>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "core/error.h"
#include "core/input_file.h"
#include "core/json_text.h"
#include "core/strings.h"

namespace tb {

namespace {

using nlohmann::json;

// " (did you mean 'x'?)" or "".
std::string did_you_mean(const std::string& word, const std::vector<std::string>& candidates) {
  const auto near = closest_names(word, candidates, 1);
  return near.empty() ? std::string() : fmt::format(" (did you mean '{}'?)", near.front());
}

template <typename T>
void read_field(const json& j, const char* key, T* out, const std::string& what, const std::string& prefix) {
  const auto it = j.find(key);
  if (it == j.end()) return;
  try {
    if constexpr (std::is_same_v<T, int>) {
      TB_CHECK(it->is_number_integer(), ConfigError, "{}: {}{} must be an integer, not {}", what, prefix, key,
               it->dump());
      const auto v = it->get<std::int64_t>();
      TB_CHECK(v >= -1000000000 && v <= 1000000000, ConfigError, "{}: {}{}: {} is out of range", what, prefix, key,
               v);
      *out = static_cast<int>(v);
    } else if constexpr (std::is_same_v<T, double>) {
      TB_CHECK(it->is_number(), ConfigError, "{}: {}{} must be a number, not {}", what, prefix, key, it->dump());
      *out = it->get<double>();
    } else if constexpr (std::is_same_v<T, bool>) {
      TB_CHECK(it->is_boolean(), ConfigError, "{}: {}{} must be true or false, not {}", what, prefix, key,
               it->dump());
      *out = it->get<bool>();
    } else if constexpr (std::is_same_v<T, std::string>) {
      TB_CHECK(it->is_string(), ConfigError, "{}: {}{} must be a string, not {}", what, prefix, key, it->dump());
      *out = it->get<std::string>();
    } else {
      TB_CHECK(it->is_array() && it->size() <= 64, ConfigError, "{}: {}{} must be a list of at most 64 integers, not {}",
               what, prefix, key, it->dump().substr(0, 80));
      out->clear();
      for (const auto& e : *it) {
        TB_CHECK(e.is_number_integer() && e.get<std::int64_t>() >= -1000000 && e.get<std::int64_t>() <= 1000000,
                 ConfigError, "{}: {}{} must hold integers, not {}", what, prefix, key, e.dump());
        out->push_back(static_cast<int>(e.get<std::int64_t>()));
      }
    }
  } catch (const json::exception& e) {
    throw ConfigError(fmt::format("{}: {}{}: {}", what, prefix, key, e.what()));
  }
}

// Every key of `j` must be in `keys` (a typo is not silently a default).
void known_keys(const json& j, const std::vector<std::string>& keys, const std::string& what,
                const std::string& prefix) {
  TB_CHECK(j.is_object(), ConfigError, "{}: {} must be a JSON object, not {}", what,
           prefix.empty() ? std::string("the configuration") : prefix.substr(0, prefix.size() - 1),
           j.dump().substr(0, 80));
  for (const auto& [k, v] : j.items()) {
    if (std::find(keys.begin(), keys.end(), k) != keys.end()) continue;
    throw ConfigError(fmt::format("{}: unknown key '{}{}'{}; the keys are {}", what, prefix, k,
                                  did_you_mean(k, keys), fmt::join(keys, ", ")));
  }
}

const json& required(const json& j, const char* key, const std::string& what, const std::string& prefix) {
  const auto it = j.find(key);
  TB_CHECK(it != j.end(), ConfigError, "{}: '{}{}' is missing", what, prefix, key);
  return *it;
}

FftStackConfig stack_from_json(const json& j, const std::string& what, const std::string& prefix) {
  known_keys(j, {"layers", "heads", "hidden", "filter", "kernels", "dropout"}, what, prefix);
  FftStackConfig c;
  for (const char* k : {"layers", "heads", "hidden", "filter", "kernels", "dropout"}) required(j, k, what, prefix);
  read_field(j, "layers", &c.layers, what, prefix);
  read_field(j, "heads", &c.heads, what, prefix);
  read_field(j, "hidden", &c.hidden, what, prefix);
  read_field(j, "filter", &c.filter, what, prefix);
  std::vector<int> kernels;
  read_field(j, "kernels", &kernels, what, prefix);
  TB_CHECK(kernels.size() == 2, ConfigError, "{}: {}kernels must list two kernels (the feed-forward's two convolutions), not {}",
           what, prefix, j["kernels"].dump());
  c.kernels = {kernels[0], kernels[1]};
  read_field(j, "dropout", &c.dropout, what, prefix);
  return c;
}

json stack_to_json(const FftStackConfig& c) {
  return {{"layers", c.layers}, {"heads", c.heads},   {"hidden", c.hidden}, {"filter", c.filter},
          {"kernels", {c.kernels[0], c.kernels[1]}}, {"dropout", c.dropout}};
}

void check_stack(const FftStackConfig& c, const std::string& what, const std::string& p) {
  TB_CHECK(c.layers >= 1 && c.layers <= 64, ConfigError, "{}: {}.layers: {} is not in [1, 64]", what, p, c.layers);
  TB_CHECK(c.hidden >= 1 && c.hidden <= 16384, ConfigError, "{}: {}.hidden: {} is not in [1, 16384]", what, p,
           c.hidden);
  TB_CHECK(c.heads >= 1 && c.hidden % c.heads == 0, ConfigError,
           "{}: {}.heads: {} does not divide {}.hidden {}", what, p, c.heads, p, c.hidden);
  TB_CHECK(c.filter >= 1 && c.filter <= 65536, ConfigError, "{}: {}.filter: {} is not in [1, 65536]", what, p,
           c.filter);
  for (int k : c.kernels) {
    TB_CHECK(k >= 1 && k <= 63 && k % 2 == 1, ConfigError,
             "{}: {}.kernels: {} must be odd and in [1, 63] (the convolutions keep the length)", what, p, k);
  }
  TB_CHECK(std::isfinite(c.dropout) && c.dropout >= 0.0 && c.dropout < 1.0, ConfigError,
           "{}: {}.dropout: {} is not in [0, 1)", what, p, c.dropout);
}

ModelConfig small_preset() {
  ModelConfig c;
  c.name = "small";
  c.encoder = {2, 2, 64, 256, {9, 1}, 0.2};
  c.decoder = {2, 2, 64, 256, {9, 1}, 0.2};
  Wav2Vec2Config w;
  w.conv_dim.assign(7, 32);
  w.hidden_size = 64;
  w.num_hidden_layers = 2;
  w.num_attention_heads = 2;
  w.intermediate_size = 128;
  w.num_conv_pos_embeddings = 16;
  w.num_conv_pos_embedding_groups = 4;
  c.speaker = w;
  c.emotion = w;
  c.style_hidden = 32;
  c.style_dim = 64;
  c.vertex_hidden = 64;
  return c;
}

}  // namespace

Wav2Vec2Config Wav2Vec2Config::from_json(const json& j, const std::string& what) {
  TB_CHECK(j.is_object(), ConfigError, "{}: a Wav2Vec2 configuration must be a JSON object, not {}", what,
           j.dump().substr(0, 80));
  Wav2Vec2Config c;
  const std::string p;
  read_field(j, "conv_dim", &c.conv_dim, what, p);
  read_field(j, "conv_kernel", &c.conv_kernel, what, p);
  read_field(j, "conv_stride", &c.conv_stride, what, p);
  read_field(j, "conv_bias", &c.conv_bias, what, p);
  read_field(j, "feat_extract_norm", &c.feat_extract_norm, what, p);
  read_field(j, "hidden_size", &c.hidden_size, what, p);
  read_field(j, "num_hidden_layers", &c.num_hidden_layers, what, p);
  read_field(j, "num_attention_heads", &c.num_attention_heads, what, p);
  read_field(j, "intermediate_size", &c.intermediate_size, what, p);
  read_field(j, "num_conv_pos_embeddings", &c.num_conv_pos_embeddings, what, p);
  read_field(j, "num_conv_pos_embedding_groups", &c.num_conv_pos_embedding_groups, what, p);
  read_field(j, "layer_norm_eps", &c.layer_norm_eps, what, p);
  read_field(j, "do_stable_layer_norm", &c.do_stable_layer_norm, what, p);
  if (const auto it = j.find("hidden_act"); it != j.end()) {
    TB_CHECK(it->is_string() && it->get<std::string>() == "gelu", ConfigError,
             "{}: hidden_act {} is not supported (only \"gelu\", as Wav2Vec2 base has)", what, it->dump());
  }
  c.check(what);
  return c;
}

json Wav2Vec2Config::to_json() const {
  return {{"conv_dim", conv_dim},
          {"conv_kernel", conv_kernel},
          {"conv_stride", conv_stride},
          {"conv_bias", conv_bias},
          {"feat_extract_norm", feat_extract_norm},
          {"hidden_size", hidden_size},
          {"num_hidden_layers", num_hidden_layers},
          {"num_attention_heads", num_attention_heads},
          {"intermediate_size", intermediate_size},
          {"num_conv_pos_embeddings", num_conv_pos_embeddings},
          {"num_conv_pos_embedding_groups", num_conv_pos_embedding_groups},
          {"layer_norm_eps", layer_norm_eps},
          {"do_stable_layer_norm", do_stable_layer_norm}};
}

void Wav2Vec2Config::check(const std::string& what) const {
  TB_CHECK(!conv_dim.empty() && conv_dim.size() == conv_kernel.size() && conv_dim.size() == conv_stride.size(),
           ConfigError, "{}: conv_dim, conv_kernel and conv_stride must have one (non-zero) length, not {}, {} and {}",
           what, conv_dim.size(), conv_kernel.size(), conv_stride.size());
  for (std::size_t i = 0; i < conv_dim.size(); ++i) {
    TB_CHECK(conv_dim[i] >= 1 && conv_dim[i] <= 8192, ConfigError, "{}: conv_dim[{}]: {} is not in [1, 8192]", what,
             i, conv_dim[i]);
    TB_CHECK(conv_kernel[i] >= 1 && conv_kernel[i] <= 1024, ConfigError, "{}: conv_kernel[{}]: {} is not in [1, 1024]",
             what, i, conv_kernel[i]);
    TB_CHECK(conv_stride[i] >= 1 && conv_stride[i] <= 1024, ConfigError, "{}: conv_stride[{}]: {} is not in [1, 1024]",
             what, i, conv_stride[i]);
  }
  TB_CHECK(feat_extract_norm == "group", ConfigError,
           "{}: feat_extract_norm \"{}\" is not supported (only \"group\", the Wav2Vec2 base models')", what,
           feat_extract_norm);
  TB_CHECK(!do_stable_layer_norm, ConfigError,
           "{}: do_stable_layer_norm true (the large models' pre-norm layers) is not supported; the base models have false",
           what);
  TB_CHECK(hidden_size >= 1 && hidden_size <= 16384, ConfigError, "{}: hidden_size: {} is not in [1, 16384]", what,
           hidden_size);
  TB_CHECK(num_hidden_layers >= 1 && num_hidden_layers <= 128, ConfigError,
           "{}: num_hidden_layers: {} is not in [1, 128]", what, num_hidden_layers);
  TB_CHECK(num_attention_heads >= 1 && hidden_size % num_attention_heads == 0, ConfigError,
           "{}: num_attention_heads: {} does not divide hidden_size {}", what, num_attention_heads, hidden_size);
  TB_CHECK(intermediate_size >= 1 && intermediate_size <= 65536, ConfigError,
           "{}: intermediate_size: {} is not in [1, 65536]", what, intermediate_size);
  TB_CHECK(num_conv_pos_embeddings >= 1 && num_conv_pos_embeddings <= 1024, ConfigError,
           "{}: num_conv_pos_embeddings: {} is not in [1, 1024]", what, num_conv_pos_embeddings);
  TB_CHECK(num_conv_pos_embedding_groups >= 1 && hidden_size % num_conv_pos_embedding_groups == 0, ConfigError,
           "{}: num_conv_pos_embedding_groups: {} does not divide hidden_size {}", what,
           num_conv_pos_embedding_groups, hidden_size);
  TB_CHECK(std::isfinite(layer_norm_eps) && layer_norm_eps > 0.0 && layer_norm_eps <= 0.1, ConfigError,
           "{}: layer_norm_eps: {} is not in (0, 0.1]", what, layer_norm_eps);
}

std::int64_t Wav2Vec2Config::samples_per_frame() const {
  std::int64_t s = 1;
  for (int v : conv_stride) s *= v;
  return s;
}

std::int64_t Wav2Vec2Config::frames(std::int64_t samples) const {
  std::int64_t n = samples;
  for (std::size_t i = 0; i < conv_kernel.size(); ++i) {
    if (n < conv_kernel[i]) return 0;
    n = (n - conv_kernel[i]) / conv_stride[i] + 1;
  }
  return n;
}

std::int64_t Wav2Vec2Config::receptive_field() const {
  std::int64_t r = 1;
  for (std::size_t i = conv_kernel.size(); i-- > 0;) r = (r - 1) * conv_stride[i] + conv_kernel[i];
  return r;
}

const std::vector<std::string>& ModelConfig::preset_names() {
  static const std::vector<std::string> names = {"paper", "small"};
  return names;
}

ModelConfig ModelConfig::preset(const std::string& name) {
  if (name == "paper") return ModelConfig{};
  if (name == "small") return small_preset();
  throw ConfigError(fmt::format("no model configuration named '{}'{}; the presets are {} (or give a JSON file)", name,
                                did_you_mean(name, preset_names()), fmt::join(preset_names(), ", ")));
}

ModelConfig ModelConfig::from_json(const json& j, const std::string& what) {
  known_keys(j, {"name", "encoder", "decoder", "style", "heads", "output"}, what, "");
  ModelConfig c;
  c.name = "custom";
  read_field(j, "name", &c.name, what, "");
  c.encoder = stack_from_json(required(j, "encoder", what, ""), what, "encoder.");
  c.decoder = stack_from_json(required(j, "decoder", what, ""), what, "decoder.");
  const json& style = required(j, "style", what, "");
  known_keys(style, {"speaker", "emotion", "hidden", "dim", "dropout"}, what, "style.");
  for (const char* k : {"speaker", "emotion", "hidden", "dim", "dropout"}) required(style, k, what, "style.");
  c.speaker = Wav2Vec2Config::from_json(style["speaker"], what + ": style.speaker");
  c.emotion = Wav2Vec2Config::from_json(style["emotion"], what + ": style.emotion");
  read_field(style, "hidden", &c.style_hidden, what, "style.");
  read_field(style, "dim", &c.style_dim, what, "style.");
  read_field(style, "dropout", &c.style_dropout, what, "style.");
  const json& heads = required(j, "heads", what, "");
  known_keys(heads, {"mel_bins", "vertex_hidden"}, what, "heads.");
  for (const char* k : {"mel_bins", "vertex_hidden"}) required(heads, k, what, "heads.");
  read_field(heads, "mel_bins", &c.mel_bins, what, "heads.");
  read_field(heads, "vertex_hidden", &c.vertex_hidden, what, "heads.");
  const json& output = required(j, "output", what, "");
  known_keys(output, {"vertices", "fps", "mode"}, what, "output.");
  for (const char* k : {"vertices", "fps"}) required(output, k, what, "output.");
  read_field(output, "vertices", &c.vertices, what, "output.");
  read_field(output, "fps", &c.fps, what, "output.");
  // Written by every talkbench that has the choice; a configuration without
  // it is one of the checkpoints made before, which were absolute.
  c.output_mode = "absolute";
  if (output.contains("mode")) read_field(output, "mode", &c.output_mode, what, "output.");
  c.check(what);
  return c;
}

ModelConfig ModelConfig::from_spec(const std::string& spec) {
  if (std::find(preset_names().begin(), preset_names().end(), spec) != preset_names().end()) return preset(spec);
  if (spec.find('/') == std::string::npos && spec.find('.') == std::string::npos) return preset(spec);
  return from_json(parse_json(read_input_text(spec), spec), spec);
}

json ModelConfig::to_json() const {
  return {{"name", name},
          {"encoder", stack_to_json(encoder)},
          {"decoder", stack_to_json(decoder)},
          {"style",
           {{"speaker", speaker.to_json()},
            {"emotion", emotion.to_json()},
            {"hidden", style_hidden},
            {"dim", style_dim},
            {"dropout", style_dropout}}},
          {"heads", {{"mel_bins", mel_bins}, {"vertex_hidden", vertex_hidden}}},
          {"output", {{"vertices", vertices}, {"fps", fps}, {"mode", output_mode}}}};
}

void ModelConfig::check(const std::string& what) const {
  check_stack(encoder, what, "encoder");
  check_stack(decoder, what, "decoder");
  speaker.check(what + ": style.speaker");
  emotion.check(what + ": style.emotion");
  TB_CHECK(encoder.hidden == decoder.hidden, ConfigError,
           "{}: encoder.hidden {} and decoder.hidden {} must be equal (the length-regulated phones feed the decoder)",
           what, encoder.hidden, decoder.hidden);
  TB_CHECK(style_dim == decoder.hidden, ConfigError,
           "{}: style.dim {} must equal decoder.hidden {} (the style vector is added to every frame)", what, style_dim,
           decoder.hidden);
  TB_CHECK(style_hidden >= 1 && style_hidden <= 16384, ConfigError, "{}: style.hidden: {} is not in [1, 16384]", what,
           style_hidden);
  TB_CHECK(std::isfinite(style_dropout) && style_dropout >= 0.0 && style_dropout < 1.0, ConfigError,
           "{}: style.dropout: {} is not in [0, 1)", what, style_dropout);
  TB_CHECK((speaker.hidden_size + emotion.hidden_size) >= 2, ConfigError,
           "{}: style: the two networks' widths sum to {}, too narrow for MaxPool1d(2, 2)", what,
           speaker.hidden_size + emotion.hidden_size);
  TB_CHECK(mel_bins >= 1 && mel_bins <= 1024, ConfigError, "{}: heads.mel_bins: {} is not in [1, 1024]", what,
           mel_bins);
  TB_CHECK(vertex_hidden >= 1 && vertex_hidden <= 16384, ConfigError, "{}: heads.vertex_hidden: {} is not in [1, 16384]",
           what, vertex_hidden);
  TB_CHECK(vertices >= 1 && vertices <= 10000000, ConfigError, "{}: output.vertices: {} is not in [1, 10000000]",
           what, vertices);
  TB_CHECK(std::isfinite(fps) && fps > 0.0 && fps <= 1000.0, ConfigError, "{}: output.fps: {} is not in (0, 1000]",
           what, fps);
  TB_CHECK(output_mode == "displacement" || output_mode == "absolute", ConfigError,
           "{}: output.mode: '{}' is not displacement or absolute", what, output_mode);
}

std::int64_t wav2vec2_parameter_count(const Wav2Vec2Config& c) {
  std::int64_t n = 0;
  std::int64_t in = 1;
  for (std::size_t i = 0; i < c.conv_dim.size(); ++i) {
    n += static_cast<std::int64_t>(c.conv_dim[i]) * in * c.conv_kernel[i] + (c.conv_bias ? c.conv_dim[i] : 0);
    in = c.conv_dim[i];
  }
  n += 2 * c.conv_dim[0];                          // the group norm
  const std::int64_t h = c.hidden_size;
  n += 2 * in + in * h + h;                        // feature projection
  n += h * (h / c.num_conv_pos_embedding_groups) * c.num_conv_pos_embeddings + c.num_conv_pos_embeddings + h;  // v, g, bias
  n += 2 * h;                                      // encoder layer norm
  const std::int64_t f = c.intermediate_size;
  n += c.num_hidden_layers * (4 * (h * h + h) + 2 * h + (h * f + f) + (f * h + h) + 2 * h);
  return n;
}

}  // namespace tb
