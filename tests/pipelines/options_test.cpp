// The options structs: check() refuses each bad field with a ConfigError
// naming it, and passes the defaults with the required fields; those with
// nothing to refuse pass every value.

#include <cmath>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/vertex_set.h"
#include "datasets/synth/motion.h"
#include "metrics/lip.h"
#include "metrics/registry.h"
#include "metrics/vertex_pass.h"
#include "pipelines/ablation.h"
#include "pipelines/demo_run.h"
#include "pipelines/styles.h"
#include "pipelines/train_command.h"
#include "pipelines/training_data.h"
#include "reports/render/plugin.h"

namespace tb {
namespace {

// The check's message, or "" when it passes.
template <class Options>
std::string refusal(const Options& o) {
  try {
    o.check();
    return "";
  } catch (const ConfigError& e) {
    return e.what();
  }
}

TEST(PipelineOptions, AblateRefusesEachBadField) {
  AblateOptions o;
  EXPECT_EQ(refusal(o), "ablate: give --out");
  o.out = "abl";
  EXPECT_EQ(refusal(o), "");
  o.layout = "esd";
  EXPECT_EQ(refusal(o), "ablate: layout esd: vocaset or biwi");
  o.layout = "biwi";
  o.seeds = 101;
  EXPECT_EQ(refusal(o), "ablate: seeds 101 is outside [0, 100] (0: the config's)");
  o.seeds = 3;
  o.threads = 0;
  EXPECT_EQ(refusal(o), "ablate: threads 0 is outside [1, 64]");
  o.threads = 64;
  EXPECT_EQ(refusal(o), "");
}

TEST(PipelineOptions, StylesRefusesEachBadField) {
  StylesOptions o;
  EXPECT_EQ(refusal(o), "styles: give a checkpoint (once, or twice to compare two)");
  o.checkpoints = {"a.safetensors", "b.safetensors", "c.safetensors"};
  EXPECT_EQ(refusal(o), "styles: 3 checkpoints given; styles compares at most 2 (e.g. Stage I, then Stage II)");
  o.checkpoints.pop_back();
  EXPECT_EQ(refusal(o), "styles: no output folder");
  o.out = "styles";
  EXPECT_EQ(refusal(o), "");
  o.max_points = 1;
  EXPECT_EQ(refusal(o), "styles: max_points 1 is outside [2, 5000]");
  o.max_points = 5000;
  o.threads = 65;
  EXPECT_EQ(refusal(o), "styles: threads 65 is outside [1, 64]");
  o.threads = 1;
  o.tsne.perplexity = -1;
  EXPECT_NE(refusal(o), "");  // the t-SNE options' own check
}

TEST(PipelineOptions, DemoRefusesEachBadField) {
  DemoOptions o;
  EXPECT_EQ(refusal(o), "");
  o.layout = "esd";
  EXPECT_EQ(refusal(o), "demo: layout 'esd': expected vocaset or biwi");
  o.layout = "biwi";
  o.subjects = 1;
  EXPECT_EQ(refusal(o), "demo: subjects 1: expected 2..12");
  o.subjects = 12;
  o.sentences = 41;
  EXPECT_EQ(refusal(o), "demo: sentences 41: expected 1..40");
  o.sentences = 1;
  o.model_steps = -1;
  EXPECT_EQ(refusal(o), "demo: model_steps -1: expected 0..100000");
  o.model_steps = 0;
  o.out.clear();
  EXPECT_EQ(refusal(o), "demo: out is empty");
}

TEST(PipelineOptions, TrainingDataRefusesEachBadField) {
  TrainingDataOptions o;
  EXPECT_EQ(refusal(o), "training data: give the dataset folder");
  o.dataset_dir = "corpus";
  EXPECT_EQ(refusal(o), "");
  o.stage = 3;
  EXPECT_EQ(refusal(o), "training data: stage must be 1 or 2, not 3");
  o.stage = 1;
  o.max_items = -1;
  EXPECT_EQ(refusal(o), "training data: max_items must be >= 0, not -1");
}

// train's options: the flags go over the file, the stage's defaults and the presets.
TEST(PipelineOptions, TrainBaseOptionsApplyTheStageAndThePresets) {
  TrainCommand c;
  EXPECT_EQ(train_base_options(c), TrainOptions{});  // Stage II, lap_mod: the defaults
  c.options.stage = 1;
  const TrainOptions s1 = train_base_options(c);
  EXPECT_EQ(s1.schedule, LrSchedule::kNoam);
  EXPECT_EQ(s1.lr, 0.0);
  EXPECT_EQ(s1.warmup, 4000);
  c.options.stage = 2;
  c.schedule = SchedulePreset::kPaper;
  c.loss = LossPreset::kVerOnly;
  const TrainOptions paper = train_base_options(c);
  EXPECT_EQ(paper.schedule, LrSchedule::kNoam);
  EXPECT_EQ(paper.lr, 0.01);
  EXPECT_EQ(paper.warmup, 1600);
  EXPECT_FALSE(paper.loss.vertex_mask);
  EXPECT_FALSE(paper.loss.landmarks);
  EXPECT_EQ(paper.loss.regulariser, Regulariser::kNone);
  c.regulariser = Regulariser::kTikhonov;
  EXPECT_EQ(train_base_options(c).loss.regulariser, Regulariser::kTikhonov);
  for (const auto& e : loss_preset_names().entries()) EXPECT_NO_THROW(loss_preset(e.value).regulariser) << e.name;
}

TEST(MetricOptions, VertexPassChecksItsSetsAgainstTheMesh) {
  auto refused = [](const VertexPassOptions& o, std::int64_t vertices) {
    try {
      o.check(vertices);
      return std::string();
    } catch (const ShapeError& e) {
      return std::string(e.what());
    }
  };
  VertexPassOptions o;
  EXPECT_EQ(refused(o, 4), "");
  const VertexSet upper = VertexSet::from_ids("upper", {0, 1});
  o.upper_face = &upper;
  EXPECT_EQ(refused(o, 4), "fdd needs the subject's template mesh");
  const std::vector<float> tmpl(12, 0.0f);
  o.template_v3 = tmpl.data();
  EXPECT_EQ(refused(o, 4), "");
  EXPECT_NE(refused(o, 1), "");  // vertex 1 of a one-vertex mesh
  const VertexSet none = VertexSet::from_ids("lips", {});
  o.lips = &none;
  EXPECT_EQ(refused(o, 4), "lip set 'lips' is empty");
  o.lips = nullptr;
  const std::vector<std::int32_t> unsorted = {2, 1};
  o.gather_ids = &unsorted;
  EXPECT_EQ(refused(o, 4), "vertex pass: gathered ids must be sorted and within 4 vertices");
  const std::vector<std::int32_t> sorted = {1, 2};
  o.gather_ids = &sorted;
  EXPECT_EQ(refused(o, 4), "");
  EXPECT_NE(refused(o, 2), "");
}

// Options of switches alone: every value passes (their check() is there so
// that every options struct has one).
TEST(MetricOptions, SwitchOnlyOptionsPassEveryValue) {
  for (const bool a : {false, true}) {
    for (const bool b : {false, true}) {
      LipPassOptions lip;
      lip.plain = a;
      lip.centred = b;
      EXPECT_NO_THROW(lip.check());
      AnimateOptions animate;
      animate.head_motion = a;
      animate.seed = b ? 18446744073709551615ull : 0;
      EXPECT_NO_THROW(animate.check());
      EvaluateOptions e;
      e.vertex_error_map = a;
      e.mouth_series = b;
      e.length = b ? LengthPolicy::kPredToGt : LengthPolicy::kMin;
      EXPECT_NO_THROW(e.check());
    }
  }
  EvaluateOptions bad;
  bad.length = static_cast<LengthPolicy>(7);
  EXPECT_EQ(refusal(bad), "EvaluateOptions.length: 7 is not a length policy (min or pred_to_gt)");
}

// The host checks the struct's form; its values are the plugin's
// RenderOptions::check's (tests/render: RenderPlugin.ErrorsKeepTypeMessageAndPlace).
TEST(RenderOptions, ThePluginsOptionsHaveTheirArraysBeforeTheCall) {
  TbRenderOptions o{};
  EXPECT_EQ(refusal(o), "");  // zeroed: every default
  o.size_px = 32;
  o.error_max = NAN;
  EXPECT_EQ(refusal(o), "");  // the plugin's to refuse, naming its place
  o.mask_level_count = 2;  // and no array
  EXPECT_THROW(o.check(), InternalError);
  const double levels[] = {0.5, 1.5};
  o.mask_levels = levels;
  EXPECT_EQ(refusal(o), "");
  o.mask_quantile_count = 1;
  EXPECT_THROW(o.check(), InternalError);
}

}  // namespace
}  // namespace tb
