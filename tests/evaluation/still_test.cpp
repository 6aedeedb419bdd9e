// The still template (baselines/still.h), the reference that does nothing:
// what it predicts, and the metrics it gets against a ground truth that is
// the template plus a known displacement (hand values).

#include <cmath>
#include <filesystem>
#include <string>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "baselines/still.h"
#include "core/error.h"
#include "core/landmarks.h"
#include "datasets/dataset.h"
#include "datasets/formats/index_list.h"
#include "datasets/formats/npy.h"
#include "datasets/synth/synth.h"
#include "evaluation/score.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// A synthetic VOCAset corpus (2 subjects x 2 sentences) whose ground truth is
// rewritten: every frame is the subject's template, the lip vertices moved by
// (0, 0, a_t) with a_t = 1 mm on even frames and 3 mm on odd ones (at 30 fps:
// the 60 fps file holds each frame twice, [::2] keeps one of each pair).
void write_corpus(const fs::path& dir) {
  SynthOptions o;
  o.layout = "vocaset";
  o.subjects = 2;
  o.sentences = 2;
  o.seed = 5;
  o.progress = false;
  write_synthetic_corpus(o, dir);
  DatasetOptions d;
  d.load_audio = false;
  const auto ds = open_dataset("vocaset", dir, d);
  const auto lips = read_index_list(dir / "regions" / "lips.txt");
  for (const SampleInfo& info : ds->list()) {
    const Sample s = ds->load(info);
    const std::int64_t T = s.vertices.frames(), V = s.vertices.vertices();
    std::vector<float> g;
    for (std::int64_t t = 0; t < T; ++t) {
      std::vector<float> f = s.template_v3;
      for (const auto v : lips) f[static_cast<std::size_t>(v * 3 + 2)] += t % 2 == 0 ? 0.001f : 0.003f;
      for (int k = 0; k < 2; ++k) g.insert(g.end(), f.begin(), f.end());  // 60 fps on disk
    }
    write_npy(dir / "vertices_npy" / (info.id + ".npy"), g.data(), {2 * T, V * 3});
  }
}

TEST(Still, PredictsTheTemplateForTheGroundTruthsFrames) {
  testing::TempDir dir;
  write_corpus(dir / "corpus");
  DatasetOptions d;
  d.load_audio = false;
  const auto ds = open_dataset("vocaset", dir / "corpus", d);
  const auto still = open_still_adapter(*ds, ds->list());
  EXPECT_EQ(still->name(), "still");
  ASSERT_EQ(still->list().size(), 4u);
  EXPECT_TRUE(still->files_of(still->list().front()).empty());
  for (const PredictionKey& k : still->list()) {
    EXPECT_EQ(k.condition, "");
    const SampleInfo* info = nullptr;
    for (const auto& i : ds->list())
      if (i.id == k.sequence) info = &i;
    ASSERT_NE(info, nullptr);
    const Sample s = ds->load(*info);
    const VertexSequence p = still->load(k);
    EXPECT_EQ(p.frames(), s.vertices.frames()) << k.sequence;
    EXPECT_EQ(p.vertices(), s.vertices.vertices());
    EXPECT_EQ(p.fps(), 30.0);
    EXPECT_EQ(p.units(), "m");
    for (std::int64_t t = 0; t < p.frames(); ++t)
      for (std::int64_t i = 0; i < 3 * p.vertices(); ++i)
        ASSERT_EQ(p.frame_data(t)[i], s.template_v3[static_cast<std::size_t>(i)]) << k.sequence << " " << t;
  }
  PredictionKey none;
  none.sequence = "FaceTalk_000000_00000_TA_sentence09";
  EXPECT_THROW(still->load(none), DatasetError);
}

TEST(Still, ScoresTheDisplacementFromTheTemplate) {
  testing::TempDir dir;
  write_corpus(dir / "corpus");
  ScoreOptions o;
  o.layout = "vocaset";
  o.dataset_dir = dir / "corpus";
  o.preds = {parse_pred_spec("still")};
  o.metrics = "d_ver,lip_max_mm,d_close_0,d_close_3";
  o.out = dir / "run";
  o.bootstrap_resamples = 50;
  o.quiet = true;
  const ScoreResult r = score_run(o);
  ASSERT_EQ(r.sequences, 4);
  const json& m = r.summary.at("methods").at("still-template");
  EXPECT_FALSE(m.value("reference", "").empty());
  // Hand values, from the displacements alone. d_ver: |D_tv| = a_t on the lip
  // vertices, 0 elsewhere, in cm (x 100); lip_max_mm: max over lips = a_t, in mm.
  DatasetOptions d;
  d.load_audio = false;
  const auto ds = open_dataset("vocaset", dir / "corpus", d);
  const auto lips = read_index_list(dir / "corpus" / "regions" / "lips.txt");
  const double V = 5023, L = static_cast<double>(lips.size());
  double dver = 0, lipmax = 0, close = 0;
  const LandmarkEmbedding lmk = LandmarkEmbedding::read_text(dir / "corpus" / "landmarks_68.txt");
  for (const SampleInfo& info : ds->list()) {
    const std::int64_t T = info.frames;
    double sum_a = 0;
    for (std::int64_t t = 0; t < T; ++t) sum_a += t % 2 == 0 ? 0.001 : 0.003;
    dver += sum_a / static_cast<double>(T) * L / V * 100.0;
    lipmax += sum_a / static_cast<double>(T) * 1000.0;
    // d_close_k: the predicted inner-mouth distance at every event, here the
    // template's own: mean of |L61 - L67|, |L62 - L66|, |L63 - L65| (0-based 60..67).
    const Sample s = ds->load(info);
    double mt = 0;
    for (const auto& [a, b] : {std::pair{61, 67}, {62, 66}, {63, 65}})
      mt += (lmk.apply_frame(s.template_v3.data(), a) - lmk.apply_frame(s.template_v3.data(), b)).norm() / 3.0;
    close += mt * 100.0;
  }
  const json& x = m.at("metrics");
  EXPECT_NEAR(x.at("d_ver").at("mean").get<double>(), dver / 4, 1e-6);
  EXPECT_NEAR(x.at("lip_max_mm").at("mean").get<double>(), lipmax / 4, 1e-4);
  EXPECT_NEAR(lipmax / 4, 2.0, 0.05);  // about (1 + 3) / 2 mm
  EXPECT_NEAR(x.at("d_close_0").at("mean").get<double>(), close / 4, 1e-4);
  EXPECT_NEAR(x.at("d_close_3").at("mean").get<double>(), close / 4, 1e-4);
  EXPECT_GT(close, 0.0);
}

TEST(Still, PredSpecFormsAndRefusals) {
  const PredSpec a = parse_pred_spec("still");
  EXPECT_EQ(a.adapter, "still");
  EXPECT_EQ(a.label, "still-template");
  EXPECT_TRUE(a.dir.empty());
  EXPECT_FALSE(a.reference.empty());
  EXPECT_EQ(parse_pred_spec("still=Nothing").label, "Nothing");
  EXPECT_THROW(parse_pred_spec("still=bad label"), ConfigError);
  EXPECT_THROW(parse_pred_spec("still:/some/dir"), ConfigError);
  EXPECT_TRUE(parse_pred_spec("faceformer:/x").reference.empty());
}

}  // namespace
}  // namespace tb
