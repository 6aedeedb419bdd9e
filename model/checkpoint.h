#pragma once
// Checkpoints and pretrained weights of the reference network (internal to
// libtb_model.so; includes libtorch).
//
// A checkpoint is a safetensors file (datasets/formats/safetensors.h) holding
// every parameter of the network under its name (model/network.h), float32,
// with this metadata:
//   "format":               "talkbench-checkpoint-1"
//   "talkbench.config":     the ModelConfig JSON (model/config.h)
//   "talkbench.provenance": a JSON object (who wrote it, from what)
// plus any keys the writer adds (training state, issue 15). Written atomically.
//
// Hugging Face Wav2Vec2 weights: a model.safetensors or pytorch_model.bin of
// Wav2Vec2Model or Wav2Vec2For* (the "wav2vec2." prefix is dropped). Both
// spellings of the position convolution's weight norm are read
// (encoder.pos_conv_embed.conv.weight_g / weight_v, and the newer
// ...conv.parametrizations.weight.original0 / original1).

#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "datasets/formats/ndarray.h"
#include "model/network.h"

namespace tb {

inline constexpr const char* kCheckpointFormat = "talkbench-checkpoint-1";

// Writes `net`'s parameters and the metadata. Throws IoError.
void save_checkpoint(const std::filesystem::path& path, nn::Network& net,
                     const std::map<std::string, std::string>& metadata);

struct LoadedCheckpoint {
  nn::Network net{nullptr};
  std::map<std::string, std::string> metadata;
};
// Reads a checkpoint and builds its network. Throws FormatError (not a
// safetensors file; no talkbench.config in its metadata: names what the file
// seems to be), ConfigError (its config is invalid), ModelError when the
// tensors do not match the configuration's network, naming the first
// mismatching tensor (missing, extra, wrong shape or dtype).
LoadedCheckpoint load_checkpoint(const std::filesystem::path& path);

// What loading a Wav2Vec2 weights file did.
struct WeightsReport {
  std::string file;
  std::string digest;                 // xxh3 of the file's bytes (core/digest.h)
  std::int64_t tensors_used = 0;
  std::vector<std::string> unused;    // in the file, not in the network (classifier heads, ...)
  nlohmann::json to_json() const;
};
// Copies the file's tensors into `net` by name. Throws ModelError listing the
// missing tensors (at most 5, then how many more) or naming one whose shape
// differs; FormatError / IoError from the readers.
WeightsReport load_wav2vec2_weights(nn::Wav2Vec2& net, const std::filesystem::path& weights);

// The tensors of a weights file: safetensors (by its header) or torch.save
// zip (datasets/formats/torch_bin.h).
std::vector<std::pair<std::string, NdArray>> read_weights_file(const std::filesystem::path& path);

// A float32 CPU copy of an array of any numeric dtype.
torch::Tensor tensor_from_array(const NdArray& a);
// The inverse: a tensor's values as a float32 array of its shape.
NdArray array_from_tensor(const torch::Tensor& t);

}  // namespace tb
