// The pipelines' options structs: check() refuses each bad field with a
// ConfigError naming it, and passes the defaults with the required fields.

#include <string>

#include <gtest/gtest.h>

#include "core/error.h"
#include "pipelines/ablation.h"
#include "pipelines/styles.h"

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

}  // namespace
}  // namespace tb
