#pragma once
// One training run as `talkbench train` and `ablate` run it: the plugin's
// training on prepared items (runners/training_data.h, model/training.h),
// a progress bar with the loss, then the run folder's reports:
//
//   OUT/checkpoint.safetensors   the trained network (infer, score --pred model:)
//   OUT/state.safetensors        the resume point (the same command continues it)
//   OUT/train.json               options, data, status ("completed" | "budget"),
//                                steps, history (training and validation loss per
//                                step, validation d_ver per pass), times, and
//                                every start of the command ("runs")
//   OUT/loss_curve.png           training and validation loss against the step
//
//   TrainRunSpec s;  s.options.stage = 2;  s.config = ...;  s.out_dir = "runs/s2";
//   TrainRunResult r = run_training(prepare_training_data(o, s.config), s);

#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "model/config.h"
#include "model/training_plan.h"
#include "runners/training_data.h"

namespace tb {

struct TrainRunSpec {
  TrainOptions options;
  ModelConfig config;                // Stage II: vertices and fps of the data
  std::filesystem::path init;        // Stage II: a Stage I checkpoint ("" from scratch)
  std::filesystem::path out_dir;
  int threads = 1;                   // libtorch's threads (results depend on it)
  std::string label = "train";       // the progress bar's name
  std::string title;                 // the loss curve's title ("": the label)
  nlohmann::json provenance = nlohmann::json::object();
};

struct TrainRunResult {
  nlohmann::json summary;            // what train.json holds
  std::filesystem::path checkpoint;  // OUT/checkpoint.safetensors
  bool already_done = false;         // the folder held the finished run: nothing was trained
};

// Throws ConfigError / ModelError / DatasetError with one line, Interrupted
// on Ctrl-C (the resume point stays).
TrainRunResult run_training(const PreparedTraining& data, const TrainRunSpec& spec);

// The loss-curve picture of a train.json summary (training loss per step,
// smoothed over 1% of the steps, and the validation loss per pass).
void write_loss_curve(const nlohmann::json& summary, const std::string& title, const std::filesystem::path& png);

}  // namespace tb
