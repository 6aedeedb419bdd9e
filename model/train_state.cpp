#include "model/train_state.h"

#include <utility>

#include "core/error.h"
#include "core/json_text.h"
#include "model/checkpoint.h"

namespace tb {

namespace fs = std::filesystem;
using nlohmann::json;

void write_train_state(const fs::path& path, nn::Network& net, const std::vector<std::string>& names, Adam& adam,
                       const json& state) {
  std::vector<std::pair<std::string, NdArray>> tensors;
  for (const auto& p : net->named_parameters()) tensors.emplace_back(p.key(), array_from_tensor(p.value()));
  for (std::size_t i = 0; i < names.size(); ++i) {
    tensors.emplace_back("adam.m." + names[i], array_from_tensor(adam.first_moments()[i]));
    tensors.emplace_back("adam.v." + names[i], array_from_tensor(adam.second_moments()[i]));
  }
  write_safetensors(path, tensors, {{"format", kTrainStateFormat}, {"talkbench.train_state", state.dump()}});
}

TrainStateFile read_train_state(const fs::path& path) {
  SafeTensors st = SafeTensors::read(path);
  const auto& meta = st.metadata();
  const auto it = meta.find("talkbench.train_state");
  TB_CHECK(meta.count("format") && meta.at("format") == kTrainStateFormat && it != meta.end(), FormatError,
           "{}: not a talkbench training state", path.string());
  json state = parse_json(it->second, path.string() + ": the training state's metadata");
  return {std::move(st), std::move(state)};
}

void restore_train_state(const TrainStateFile& file, nn::Network& net, const std::vector<std::string>& names,
                         Adam& adam) {
  torch::NoGradGuard no_grad;
  for (auto& p : net->named_parameters()) p.value().copy_(tensor_from_array(file.tensors.tensor(p.key())));
  for (std::size_t i = 0; i < names.size(); ++i) {
    adam.first_moments()[i].copy_(tensor_from_array(file.tensors.tensor("adam.m." + names[i])));
    adam.second_moments()[i].copy_(tensor_from_array(file.tensors.tensor("adam.v." + names[i])));
  }
}

}  // namespace tb
