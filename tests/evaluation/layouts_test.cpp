// Every layout that `talkbench synth` writes, through score and the report:
// the numbers a planted shift must give, in each family's units.

#include <filesystem>
#include <string>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "core/atomic_file.h"
#include "core/error.h"
#include "datasets/dataset.h"
#include "datasets/family.h"
#include "datasets/formats/npy.h"
#include "datasets/synth/synth.h"
#include "evaluation/run_dir.h"
#include "evaluation/score.h"
#include "reports/report_html.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// A corpus of `layout` (2 subjects x 2 sentences) and FaceFormer-format
// predictions: every ground-truth sequence, as loaded, shifted by dx in x.
void write_corpus_and_predictions(const std::string& layout, const fs::path& corpus, const fs::path& preds, float dx) {
  SynthOptions o;
  o.layout = layout;
  o.subjects = 2;
  o.sentences = 2;
  o.seed = 11;
  o.progress = false;
  write_synthetic_corpus(o, corpus);
  DatasetOptions d;
  d.load_audio = false;
  const auto ds = open_dataset(layout, corpus, d);
  fs::create_directories(preds);
  for (const SampleInfo& info : ds->list()) {
    VertexSequence p = ds->load(info).vertices.copy();
    float* v = p.mutable_data();
    for (std::size_t k = 0; k < p.size(); k += 3) v[k] += dx;
    write_npy(preds / fmt::format("{}_condition_{}.npy", info.id, info.subject), p.data(),
              {p.frames(), p.vertices() * 3});
  }
}

class Layouts : public ::testing::TestWithParam<std::string> {};

TEST_P(Layouts, ScoreAndReportOnEveryMeshLayout) {
  const std::string layout = GetParam();
  const DatasetFamily* family = family_of_layout(layout);
  ASSERT_NE(family, nullptr);
  testing::TempDir dir;
  const float dx = 0.002f;
  write_corpus_and_predictions(layout, dir / "corpus", dir / "pred", dx);
  ScoreOptions o;
  o.layout = layout;
  o.dataset_dir = dir / "corpus";
  o.preds = {parse_pred_spec("faceformer:" + (dir / "pred").string() + "=shifted")};
  o.out = dir / "run";
  o.bootstrap_resamples = 100;
  o.quiet = true;
  const ScoreResult r = score_run(o);
  write_run_reports(o.out, r.summary);
  EXPECT_EQ(r.sequences, 4);
  const json& m = r.summary.at("methods").at("shifted").at("metrics");
  // A rigid shift of dx: d_ver = dx in the family's scaled units, lve_sq =
  // dx^2 raw, d_sigma 0 (the variance is unchanged).
  EXPECT_NEAR(m.at("d_ver").at("mean").get<double>(), dx * family->scale, 1e-6 * family->scale);
  EXPECT_NEAR(m.at("mve").at("mean").get<double>(), dx, 1e-6);
  EXPECT_NEAR(m.at("lve_sq").at("mean").get<double>(), double(dx) * dx, 1e-8);
  EXPECT_NEAR(m.at("d_sigma").at("mean").get<double>(), 0.0, 1e-3 * family->scale);
  EXPECT_EQ(m.at("d_ver").at("n"), 4);
  const std::string scaled_unit = family->scale == 100.0 ? "cm (m x 100)" : family->units;
  EXPECT_EQ(m.at("d_ver").at("unit"), scaled_unit);
  EXPECT_EQ(m.at("lve_sq").at("unit"), family->units + "^2");
  EXPECT_EQ(m.at("lip_max_mm").at("unit"),
            family->mm_per_unit > 0 ? "mm" : family->units + " (mm per unit unknown)");
  EXPECT_EQ(r.summary.at("run").at("dataset").at("units"), family->units);
  // The run folder that render reads, and the report.
  const RunDir run(o.out);
  for (const fs::path& f : {run.summary_json(), run.metrics_csv(), run.tables_md(), run.report_html(),
                            run.maps_meta(), run.template_ply(), run.method_map("shifted"), run.gt_variation_map()})
    EXPECT_TRUE(fs::exists(f)) << f;
  const json meta = json::parse(read_file(run.maps_meta()));
  EXPECT_EQ(meta.at("layout"), layout);
  EXPECT_EQ(meta.at("units"), family->units);
  EXPECT_EQ(meta.at("fps"), family->fps);
  const auto map = read_npy(run.method_map("shifted")).to_vector<float>();
  EXPECT_EQ(static_cast<std::int64_t>(map.size()), family->vertices);
  EXPECT_NEAR(map[0], dx * family->scale, 1e-5 * family->scale);
  EXPECT_NE(read_file(run.tables_md()).find("| shifted |"), std::string::npos);
}

INSTANTIATE_TEST_SUITE_P(Synth, Layouts, ::testing::Values("vocaset", "vocaset-original", "biwi"));

TEST(Layouts, AudioOnlyLayoutsSayTheyHoldNoVertices) {
  for (const std::string layout : {"esd", "ljspeech"}) {
    testing::TempDir dir;
    SynthOptions so;
    so.layout = layout;
    so.subjects = 1;
    so.sentences = 1;
    so.progress = false;
    write_synthetic_corpus(so, dir / "corpus");
    fs::create_directories(dir / "pred");
    testing::write_bytes(dir / "pred" / "x_condition_y.npy", "");
    ScoreOptions o;
    o.layout = layout;
    o.dataset_dir = dir / "corpus";
    o.preds = {parse_pred_spec("faceformer:" + (dir / "pred").string())};
    o.out = dir / "run";
    o.quiet = true;
    try {
      score_run(o);
      FAIL() << layout << ": expected a DatasetError";
    } catch (const DatasetError& e) {
      EXPECT_NE(std::string(e.what()).find("holds audio only"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(layout), std::string::npos) << e.what();
    }
    EXPECT_FALSE(fs::exists(dir / "run" / "summary.json"));
  }
}

}  // namespace
}  // namespace tb
