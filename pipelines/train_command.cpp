#include "pipelines/train_command.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>

#include <fmt/format.h>

#include "core/error.h"
#include "core/input_file.h"
#include "core/json_text.h"
#include "core/provenance.h"
#include "datasets/dataset.h"
#include "datasets/family.h"

namespace tb {

const EnumNames<LossPreset>& loss_preset_names() {
  static const EnumNames<LossPreset> names = {{"ver_only", LossPreset::kVerOnly},
                                              {"wei_ver", LossPreset::kWeiVer},
                                              {"wei_ver_lmk", LossPreset::kWeiVerLmk},
                                              {"lap_mod", LossPreset::kLapMod}};
  return names;
}

StageTwoLoss loss_preset(LossPreset preset) {
  StageTwoLoss l;
  switch (preset) {
    case LossPreset::kVerOnly:
      l.vertex_mask = false;
      l.landmarks = false;
      l.regulariser = Regulariser::kNone;
      break;
    case LossPreset::kWeiVer:
      l.landmarks = false;
      l.regulariser = Regulariser::kNone;
      break;
    case LossPreset::kWeiVerLmk:
      l.regulariser = Regulariser::kNone;
      break;
    case LossPreset::kLapMod:
      l.regulariser = Regulariser::kLapMod;
      l.lambda = 1.0;
      break;
  }
  return l;
}

const EnumNames<SchedulePreset>& schedule_preset_names() {
  static const EnumNames<SchedulePreset> names = {
      {"cosine", SchedulePreset::kCosine}, {"noam", SchedulePreset::kNoam}, {"paper", SchedulePreset::kPaper}};
  return names;
}

TrainOptions train_base_options(const TrainCommand& c) {
  const std::string file = c.options_file.string();
  TrainOptions o;
  if (!file.empty()) o = TrainOptions::from_json(parse_json(read_input_text(file), file), file);
  o.stage = c.options.stage;
  if (o.stage == 1 && file.empty()) {
    o.schedule = LrSchedule::kNoam;
    o.lr = 0;  // the Noam peak for the decoder's width
    o.warmup = 4000;
  }
  if (c.schedule == SchedulePreset::kPaper) {
    o.schedule = LrSchedule::kNoam;
    o.lr = 0.01;
    o.warmup = 1600;
  } else if (c.schedule) {
    o.schedule = *c.schedule == SchedulePreset::kNoam ? LrSchedule::kNoam : LrSchedule::kCosine;
  }
  if (o.stage == 2 && (file.empty() || c.loss)) {
    const StageTwoLoss preset = loss_preset(c.loss.value_or(LossPreset::kLapMod));
    o.loss.vertex_mask = preset.vertex_mask;
    o.loss.landmarks = preset.landmarks;
    o.loss.regulariser = preset.regulariser;
    o.loss.lambda = preset.lambda;
  }
  if (o.stage == 2 && c.regulariser) o.loss.regulariser = *c.regulariser;
  return o;
}

TrainCommandResult run_train_command(const TrainCommand& c) {
  TrainOptions o = c.options;
  if (o.stage == 1) {
    TB_CHECK(c.init.empty(), ConfigError, "train: --init is for Stage II (it names the Stage I checkpoint)");
    o.loss = train_base_options(c).loss;  // Stage I trains no vertices: the loss flags do not apply
  }
  o.check();
  TrainCommandResult result;
  // This process's rank (one line on a bad variable, before any data is read).
  const TrainDistribution dist = result.distributed = resolve_distribution(
      c.rendezvous, c.rendezvous_timeout_s, c.out, [](const char* name) { return std::getenv(name); });

  const DatasetSpec dataset = parse_dataset_spec(c.dataset);
  const std::string dir = dataset.dir.string();
  TrainRunSpec spec;
  spec.options = o;
  spec.config = ModelConfig::from_spec(c.config);
  spec.init = c.init;
  spec.out_dir = c.out;
  spec.threads = c.threads;
  spec.label = fmt::format("train stage {}", o.stage);
  spec.distributed = dist;
  // Stage II: the head of the data (its topology and rate).
  const std::string resolved = result.resolved_layout = resolved_layout(dataset);
  const DatasetFamily* family = family_of_layout(resolved);
  if (o.stage == 2 && family != nullptr) {
    // From a Stage I checkpoint: its configuration, with this data's head.
    if (!c.init.empty()) spec.config = checkpoint_config(c.init);
    spec.config.fps = family->fps;
    // The vertex count from the data itself (a layout without vertices is
    // refused by prepare_training_data, naming the stage it is for).
    spec.config.vertices = static_cast<int>(dataset_vertex_count(resolved, dir, spec.config.fps));
  }
  spec.config.check("train: the model configuration");
  spec.provenance = Provenance::capture(c.command, o.seed).to_json();

  TrainingDataOptions d = c.data;
  d.stage = o.stage;
  d.layout = resolved;
  d.dataset_dir = dir;
  d.laplacian = o.loss.laplacian;
  d.need_landmarks = o.stage == 2 && o.loss.landmarks;
  d.need_laplacian = o.stage == 2 && o.loss.regulariser == Regulariser::kLapMod;
  const PreparedTraining data = prepare_training_data(d, spec.config);
  const std::string who =
      dist.enabled() ? fmt::format("train (rank {} of {}, {})", dist.rank, dist.world_size, dist.rendezvous) : "train";
  std::fprintf(stderr, "%s: %lld training and %lld validation items of %s (%s split), %zu left out\n", who.c_str(),
               static_cast<long long>(data.train_items), static_cast<long long>(data.val_items), resolved.c_str(),
               data.split.c_str(), data.left_out.size());
  result.run = run_training(data, spec);
  return result;
}

std::string train_result_line(const TrainCommandResult& result, const TrainCommand& c) {
  const auto& s = result.run.summary;
  const auto& dist = result.distributed;
  const std::string out = c.out.string();
  const std::string status = s.value("status", "");
  if (dist.rank != 0) {
    return fmt::format("rank {} of {}: trained to step {}/{} ({}); rank 0 writes {}", dist.rank, dist.world_size,
                       s.value("step", 0), s.value("steps", 0), status, out);
  }
  const auto& train = s["history"]["train"];
  std::string line = fmt::format("{}: {} step {}/{} ({}), final loss {:.5g}", result.run.checkpoint.string(),
                                 status == "budget" ? "stopped by the budget at" : "trained to", s.value("step", 0),
                                 s.value("steps", 0), status, train.empty() ? NAN : train.back()[1].get<double>());
  if (!s["history"]["val"].empty()) {
    const auto& v = s["history"]["val"].back();
    line += fmt::format(", validation loss {:.5g}", v.value("val_loss", NAN));
    if (v.contains("val_dver")) line += fmt::format(", validation d_ver {:.5g}", v["val_dver"].get<double>());
    if (v.contains("val_dver_still")) {
      line += fmt::format(" (the still template's {:.5g})", v["val_dver_still"].get<double>());
    }
  }
  if (s.contains("best") && s["best"].is_object()) {
    const auto& b = s["best"];
    line += fmt::format(
        "; the checkpoint holds the best validation pass, step {} ({} {:.5g}), {}/last.safetensors "
        "the last",
        b.value("step", 0), b.value("by", ""), b.value("score", NAN), out);
  }
  line += fmt::format("; {}/train.json, {}/loss_curve.png", out, out);
  return line;
}

}  // namespace tb
