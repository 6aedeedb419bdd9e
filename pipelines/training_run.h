#pragma once
// One training run as `talkbench train` and `ablate` run it: the plugin's
// training on prepared items (pipelines/training_data.h, model/training.h),
// a progress bar with the loss, then the run folder's reports:
//
//   OUT/checkpoint.safetensors   the trained network (infer, score --pred model:)
//   OUT/state.safetensors        the resume point (the same command continues it)
//   OUT/train.json               options, data, status ("completed" | "budget"),
//                                steps, history (training and validation loss per
//                                step, validation d_ver per pass), times, the
//                                thread count, and every start of the command
//                                that trained ("runs")
//
// A rerun of a finished run trains nothing and writes nothing (a full disk or
// a read-only folder is no matter): the checkpoint, the resume point and
// train.json stay as they were; a missing one is written again. A resume
// with another thread count is refused (model/training.h).
//   OUT/loss_curve.png           training and validation loss against the step
//
//   TrainRunSpec s;  s.options.stage = 2;  s.config = ...;  s.out_dir = "runs/s2";
//   TrainRunResult r = run_training(prepare_training_data(o, s.config), s);

#include <filesystem>
#include <functional>
#include <string>

#include <nlohmann/json.hpp>

#include "model/config.h"
#include "model/training_plan.h"
#include "pipelines/training_data.h"

namespace tb {

// Data-parallel training (docs/model.md "Data-parallel training"): this
// process's place in a c10d Gloo group, resolved from the command line and
// the environment (resolve_distribution) and passed to the plugin's train
// request as "distributed" (model/distributed.h).
struct TrainDistribution {
  int rank = 0;
  int world_size = 1;                // 1: one process, the single-process path
  std::string rendezvous;            // "file://PATH" | "tcp://HOST:PORT"
  std::string agent_store_prefix;    // torchrun's agent store ("" none)
  double timeout_s = 300;            // rendezvous and collectives
  std::string source;                // where rank and world came from ("RANK, WORLD_SIZE", ...)
  bool enabled() const { return world_size > 1; }
  // The request's "distributed" object.
  nlohmann::json to_json() const;
};

// The environment as resolve_distribution reads it (std::getenv, or a table in tests).
using EnvLookup = std::function<const char*(const char* name)>;

// Rank, world size and rendezvous, first found wins:
//   rank, world size: RANK and WORLD_SIZE (torchrun), else SLURM_PROCID and
//                     SLURM_NTASKS inside an srun step (SLURM_STEP_ID set; the
//                     batch script itself is one process); none: one process
//   rendezvous:       `rendezvous` (--rendezvous file://PATH | tcp://HOST:PORT),
//                     else tcp://MASTER_ADDR:MASTER_PORT, else, with the Slurm
//                     variables only, file://OUT/.rendezvous-JOB.STEP
//                     (SLURM_JOB_ID, SLURM_STEP_ID: a file on the shared run
//                     folder, unique to the job step)
// With TORCHELASTIC_USE_AGENT_STORE=True (torchrun) every rank is a client of
// the agent's store at MASTER_ADDR:MASTER_PORT, keys under
// "/worker/attempt_<TORCHELASTIC_RESTART_COUNT>".
// World size 1 is one process whatever the rest says. Throws ConfigError,
// one line naming the variables and their values: a value that is not a
// whole number, a world size < 1, a rank outside [0, world size), RANK
// without WORLD_SIZE (or the reverse), MASTER_ADDR without MASTER_PORT, more
// than one rank with no rendezvous, --rendezvous with no world size > 1, a
// rendezvous of another scheme, timeout_s <= 0.
// Example: RANK=1 WORLD_SIZE=2 MASTER_ADDR=node0 MASTER_PORT=29500 ->
//   {rank 1, world_size 2, rendezvous "tcp://node0:29500"}.
TrainDistribution resolve_distribution(const std::string& rendezvous, double timeout_s,
                                       const std::filesystem::path& out_dir, const EnvLookup& env);

struct TrainRunSpec {
  TrainOptions options;
  ModelConfig config;                // Stage II: vertices and fps of the data
  std::filesystem::path init;        // Stage II: a Stage I checkpoint ("" from scratch)
  std::filesystem::path out_dir;
  int threads = 1;                   // libtorch's threads (results depend on it)
  std::string label = "train";       // the progress bar's name
  std::string title;                 // the loss curve's title ("": the label)
  nlohmann::json provenance = nlohmann::json::object();
  // One rank of a data-parallel run: only rank 0 writes OUT (the plugin's
  // files, train.json, loss_curve.png); the others write nothing there and
  // show no progress bar.
  TrainDistribution distributed;
};

struct TrainRunResult {
  nlohmann::json summary;            // what train.json holds
  std::filesystem::path checkpoint;  // OUT/checkpoint.safetensors
  bool already_done = false;         // the folder held the finished run: nothing was trained or written
};

// Throws ConfigError / ModelError / DatasetError with one line, Interrupted
// on Ctrl-C (the resume point stays). Data-parallel: a rank that cannot reach
// the others is a ModelError naming the rendezvous and the rank.
TrainRunResult run_training(const PreparedTraining& data, const TrainRunSpec& spec);

// The loss-curve picture of a train.json summary (training loss per step,
// smoothed over 1% of the steps, and the validation loss per pass).
void write_loss_curve(const nlohmann::json& summary, const std::string& title, const std::filesystem::path& png);

}  // namespace tb
