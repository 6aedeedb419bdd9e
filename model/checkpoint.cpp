#include "model/checkpoint.h"

#include <cstring>
#include <set>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "core/digest.h"
#include "core/error.h"
#include "core/input_file.h"
#include "core/json_text.h"
#include "core/strings.h"
#include "datasets/formats/safetensors.h"
#include "datasets/formats/torch_bin.h"

namespace tb {

namespace fs = std::filesystem;

namespace {

std::string shape_text(c10::IntArrayRef s) { return fmt::format("[{}]", fmt::join(s, ", ")); }
std::string shape_text(const std::vector<std::int64_t>& s) { return fmt::format("[{}]", fmt::join(s, ", ")); }

bool starts_with(const std::string& s, const std::string& p) { return s.rfind(p, 0) == 0; }

// Hugging Face's newer weight-norm names, as the older ones.
std::string hf_canonical(std::string name) {
  static const std::pair<const char*, const char*> kRenames[] = {
      {"encoder.pos_conv_embed.conv.parametrizations.weight.original0", "encoder.pos_conv_embed.conv.weight_g"},
      {"encoder.pos_conv_embed.conv.parametrizations.weight.original1", "encoder.pos_conv_embed.conv.weight_v"},
  };
  if (starts_with(name, "wav2vec2.")) name = name.substr(9);
  for (const auto& [from, to] : kRenames) {
    if (name == from) return to;
  }
  return name;
}

}  // namespace

torch::Tensor tensor_from_array(const NdArray& a) {
  const std::vector<std::int64_t> shape = a.shape;
  if (a.dtype == "<f4" && !a.fortran_order && a.data != nullptr) {
    return torch::from_blob(const_cast<std::byte*>(a.data), shape, torch::kFloat32).clone();
  }
  std::vector<float> v = a.to_vector<float>();
  return torch::from_blob(v.data(), shape, torch::kFloat32).clone();
}

NdArray array_from_tensor(const torch::Tensor& tensor) {
  const auto t = tensor.detach().to(torch::kCPU).to(torch::kFloat32).contiguous();
  const float* d = t.data_ptr<float>();
  return NdArray::from_vector<float>(std::vector<float>(d, d + t.numel()),
                                     std::vector<std::int64_t>(t.sizes().begin(), t.sizes().end()));
}

void save_checkpoint(const fs::path& path, nn::Network& net, const std::map<std::string, std::string>& metadata) {
  std::vector<std::pair<std::string, NdArray>> tensors;
  for (const auto& p : net->named_parameters()) tensors.emplace_back(p.key(), array_from_tensor(p.value()));
  std::map<std::string, std::string> meta = metadata;
  meta["format"] = kCheckpointFormat;
  meta["talkbench.config"] = net->config.to_json().dump();
  if (meta.find("talkbench.provenance") == meta.end()) meta["talkbench.provenance"] = "{}";
  write_safetensors(path, tensors, meta);
}

LoadedCheckpoint load_checkpoint(const fs::path& path) {
  const SafeTensors st = SafeTensors::read(path);
  const auto& meta = st.metadata();
  const auto cfg = meta.find("talkbench.config");
  if (cfg == meta.end()) {
    const bool w2v2 = st.contains("encoder.pos_conv_embed.conv.weight_g") ||
                      st.contains("wav2vec2.encoder.pos_conv_embed.conv.weight_g") ||
                      st.contains("encoder.pos_conv_embed.conv.parametrizations.weight.original0") ||
                      st.contains("wav2vec2.encoder.pos_conv_embed.conv.parametrizations.weight.original0");
    throw FormatError(fmt::format(
        "{}: not a talkbench checkpoint (its metadata has no talkbench.config){}", path.string(),
        w2v2 ? "; it holds Hugging Face Wav2Vec2 weights: give it to 'talkbench checkpoint --speaker-weights/"
               "--emotion-weights' or 'talkbench w2v2 --weights'"
             : ""));
  }
  const std::string what = path.string() + ": talkbench.config";
  const ModelConfig config = ModelConfig::from_json(parse_json(cfg->second, what), what);
  LoadedCheckpoint out;
  out.net = nn::Network(config);
  out.metadata = meta;
  torch::NoGradGuard no_grad;
  std::set<std::string> expected;
  for (auto& p : out.net->named_parameters()) {
    expected.insert(p.key());
    const std::string& name = p.key();
    TB_CHECK(st.contains(name), ModelError,
             "{}: does not match its configuration ('{}'): the first mismatching tensor is '{}', which the network "
             "has ({}) and the file lacks",
             path.string(), config.name, name, shape_text(p.value().sizes()));
    const NdArray a = st.tensor(name);
    TB_CHECK(a.shape == std::vector<std::int64_t>(p.value().sizes().begin(), p.value().sizes().end()), ModelError,
             "{}: does not match its configuration ('{}'): the first mismatching tensor is '{}', {} in the file and "
             "{} in the network",
             path.string(), config.name, name, shape_text(a.shape), shape_text(p.value().sizes()));
    TB_CHECK(a.dtype == "<f4", ModelError, "{}: tensor '{}' is {}, not float32", path.string(), name, a.dtype);
    p.value().copy_(tensor_from_array(a));
  }
  for (const auto& info : st.tensors()) {
    TB_CHECK(expected.count(info.name) != 0, ModelError,
             "{}: does not match its configuration ('{}'): the first mismatching tensor is '{}' ({}), which the file "
             "has and the network lacks",
             path.string(), config.name, info.name, shape_text(info.shape));
  }
  out.net->eval();
  return out;
}

nlohmann::json WeightsReport::to_json() const {
  return {{"file", file}, {"xxh3", digest}, {"tensors_used", tensors_used}, {"unused", unused}};
}

std::vector<std::pair<std::string, NdArray>> read_weights_file(const fs::path& path) {
  char head[4] = {0, 0, 0, 0};
  {
    const InputFile f = open_input_file(path);  // a FIFO or a device is refused here, before a read
    read_at(f.fd(), head, 4, 0, path.string());
  }
  if (std::memcmp(head, "PK\x03\x04", 4) == 0 || (static_cast<unsigned char>(head[0]) == 0x80)) {
    return read_torch_state_dict(path);
  }
  const SafeTensors st = SafeTensors::read(path);
  std::vector<std::pair<std::string, NdArray>> out;
  for (const auto& info : st.tensors()) out.emplace_back(info.name, st.tensor(info.name));
  return out;
}

WeightsReport load_wav2vec2_weights(nn::Wav2Vec2& net, const fs::path& weights) {
  WeightsReport report;
  report.file = weights.string();
  report.digest = digest_file(weights).hex();
  const auto tensors = read_weights_file(weights);
  std::map<std::string, const NdArray*> by_name;
  for (const auto& [name, a] : tensors) {
    const std::string c = hf_canonical(name);
    TB_CHECK(by_name.emplace(c, &a).second, FormatError, "{}: tensor '{}' appears twice (as '{}')", weights.string(),
             c, name);
  }
  torch::NoGradGuard no_grad;
  std::vector<std::string> missing;
  std::set<std::string> used;
  for (auto& p : net->named_parameters()) {
    const auto it = by_name.find(p.key());
    if (it == by_name.end()) {
      missing.push_back(p.key());
      continue;
    }
    const NdArray& a = *it->second;
    TB_CHECK(a.shape == std::vector<std::int64_t>(p.value().sizes().begin(), p.value().sizes().end()), ModelError,
             "{}: tensor '{}' is {} in the file and {} in the network (does --config match the checkpoint's "
             "config.json?)",
             weights.string(), p.key(), shape_text(a.shape), shape_text(p.value().sizes()));
    p.value().copy_(tensor_from_array(a));
    used.insert(p.key());
  }
  if (!missing.empty()) {
    std::vector<std::string> first(missing.begin(), missing.begin() + std::min<std::size_t>(5, missing.size()));
    throw ModelError(fmt::format("{}: {} of the network's {} tensors are missing: {}{} (is it a Wav2Vec2 checkpoint of "
                                 "this architecture?)",
                                 weights.string(), missing.size(), net->named_parameters().size(),
                                 fmt::join(first, ", "),
                                 missing.size() > 5 ? fmt::format(" and {} more", missing.size() - 5) : ""));
  }
  report.tensors_used = static_cast<std::int64_t>(used.size());
  for (const auto& [name, a] : tensors) {
    if (used.count(hf_canonical(name)) == 0) report.unused.push_back(name);
  }
  net->eval();
  return report;
}

}  // namespace tb
