#pragma once
// A training run's resume point (model/training.h): the network's
// parameters, Adam's moments ("adam.m.<name>", "adam.v.<name>" for each
// trained parameter) and the state's JSON (step, history, the dropout
// generator, the request and its digest, provenance, the best validation
// pass) in one safetensors file, written atomically.
//
//   write_train_state(path, net, names, adam, state);
//   const TrainStateFile f = read_train_state(path);          // checks, nothing changed yet
//   restore_train_state(f, net, names, adam);                 // the tensors back
//   f.state["step"] == state["step"]

#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "datasets/formats/safetensors.h"
#include "model/adam.h"
#include "model/network.h"

namespace tb {

inline constexpr const char* kTrainStateFormat = "talkbench-train-state-1";

struct TrainStateFile {
  SafeTensors tensors;
  nlohmann::json state;  // what write_train_state was given
};

// `names[i]` is the name of adam.params()[i] among the network's parameters.
void write_train_state(const std::filesystem::path& path, nn::Network& net, const std::vector<std::string>& names,
                       Adam& adam, const nlohmann::json& state);
// Throws IoError, and FormatError naming the file when it is no training state.
TrainStateFile read_train_state(const std::filesystem::path& path);
// Copies the file's tensors into the network and Adam's moments; FormatError
// naming a missing tensor.
void restore_train_state(const TrainStateFile& file, nn::Network& net, const std::vector<std::string>& names,
                         Adam& adam);

}  // namespace tb
