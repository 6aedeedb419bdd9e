#pragma once
// `talkbench train` as one call: the training options from the flags, an
// options file, the stage's defaults and the presets; the data-parallel rank
// (resolve_distribution); the model configuration for the data (the Stage I
// checkpoint's, the family's fps, the corpus's vertex count); the items
// (pipelines/training_data.h); the run (pipelines/training_run.h).
//
//   TrainCommand c;  c.dataset = "vocaset:voca";  c.out = "s2";  c.options.steps = 400;
//   c.options = train_base_options(c);   // then the flags again over it (ArgParser::reapply)
//   const TrainCommandResult r = run_train_command(c);
//   puts(train_result_line(r, c).c_str());

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "core/enum_names.h"
#include "model/training_plan.h"
#include "pipelines/training_data.h"
#include "pipelines/training_run.h"

namespace tb {

// The Stage II loss presets of the paper's ablation (tab:loss and the
// regularisation figure): ver_only (unweighted vertices), wei_ver (weighted),
// wei_ver_lmk (+ landmarks), lap_mod (+ Lap-Mod, lambda 1: the paper's).
enum class LossPreset { kVerOnly, kWeiVer, kWeiVerLmk, kLapMod };
const EnumNames<LossPreset>& loss_preset_names();
StageTwoLoss loss_preset(LossPreset preset);

// train --schedule: the two schedules, or paper (the paper's Stage II: noam,
// lr 0.01, warm-up 1600).
enum class SchedulePreset { kCosine, kNoam, kPaper };
const EnumNames<SchedulePreset>& schedule_preset_names();

struct TrainCommand {
  TrainOptions options;                    // the flags' values
  std::optional<SchedulePreset> schedule;  // none: the stage's (Stage II cosine, Stage I noam)
  std::optional<LossPreset> loss;          // none: lap_mod, unless an options file is given
  std::optional<Regulariser> regulariser;  // Stage II: instead of the preset's
  std::filesystem::path options_file;      // training options as JSON ("": none)
  std::string dataset;                     // [LAYOUT:]DIR
  std::filesystem::path out;               // the run folder
  std::string config = "small";            // small | paper | FILE.json
  std::filesystem::path init;              // Stage II: the Stage I checkpoint ("": from scratch)
  TrainingDataOptions data;                // split, alignments, landmarks, mesh, max_items (the rest is set here)
  int threads = 1;                         // libtorch threads
  std::string rendezvous;                  // data-parallel: "" from the environment
  double rendezvous_timeout_s = 300;
  std::vector<std::string> command;  // the command line, for provenance
};

// What the flags are applied over: the options file's options (else the
// defaults, with Stage I's schedule, noam at the decoder's peak with warm-up
// 4000, for stage 1), at the command's stage (never the file's), with the
// schedule preset and, for Stage II, the loss preset (lap_mod when neither
// the flag nor an options file gives one) with its regulariser overridden.
// Throws ConfigError from the file.
TrainOptions train_base_options(const TrainCommand& command);

struct TrainCommandResult {
  TrainRunResult run;
  TrainDistribution distributed;
  std::string resolved_layout;
};

// Checks the options (a Stage I with --init is a ConfigError), resolves the
// rank and the configuration, prepares the items (a line on stderr: how many
// training and validation items, how many left out) and trains.
TrainCommandResult run_train_command(const TrainCommand& command);

// The line train prints: "OUT/checkpoint.safetensors: trained to step 400/400
// (completed), final loss 0.012, validation loss ..., the checkpoint holds
// the best validation pass ...; OUT/train.json, OUT/loss_curve.png"; a rank
// other than 0 says what it trained and that rank 0 writes OUT.
std::string train_result_line(const TrainCommandResult& result, const TrainCommand& command);

}  // namespace tb
