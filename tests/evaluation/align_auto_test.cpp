// score --align auto: sequences without a TextGrid are aligned from their
// audio and transcript once (kept in OUT/alignments), their closure events
// are said to come from that alignment, and d_close_k is then close to what
// the corpus's exact TextGrids give.

#include <filesystem>
#include <fstream>
#include <string>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "core/atomic_file.h"
#include "core/error.h"
#include "datasets/dataset.h"
#include "datasets/formats/npy.h"
#include "datasets/formats/textgrid.h"
#include "datasets/synth/synth.h"
#include "evaluation/run_dir.h"
#include "evaluation/score.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

class AlignAuto : public ::testing::Test {
 protected:
  void SetUp() override {
    SynthOptions so;
    so.layout = "vocaset";
    so.subjects = 2;
    so.sentences = 2;
    so.seed = 5;
    so.progress = false;
    write_synthetic_corpus(so, dir_ / "corpus");
    // The exact TextGrids move out of the corpus; their words become a TSV
    // of transcripts, as VOCAset's are kept apart from its release.
    fs::rename(dir_ / "corpus" / "alignments", dir_ / "truth");
    std::ofstream tsv(dir_ / "transcripts.tsv");
    for (const auto& e : fs::directory_iterator(dir_ / "truth")) {
      const fs::path& tg = e.path();
      std::string text;
      for (const Interval& w : to_alignment(read_textgrid(tg), tg.string()).words) {
        if (is_silence(w.label)) continue;
        text += (text.empty() ? "" : " ") + w.label;
      }
      tsv << tg.stem().string() << '\t' << text << '\n';
    }
    tsv.close();
    // Predictions: the ground truth lagged by two frames.
    DatasetOptions d;
    d.load_audio = false;
    const auto ds = open_dataset("vocaset", dir_ / "corpus", d);
    fs::create_directories(dir_ / "pred");
    for (const SampleInfo& info : ds->list()) {
      const VertexSequence g = ds->load(info).vertices;
      std::vector<float> p(g.data(), g.data() + g.size());
      const std::size_t row = static_cast<std::size_t>(g.vertices()) * 3;
      for (std::int64_t t = g.frames() - 1; t >= 2; --t)
        std::copy_n(g.data() + (t - 2) * row, row, p.data() + t * row);
      write_npy(dir_ / "pred" / fmt::format("{}_condition_{}.npy", info.id, info.subject), p.data(),
                {g.frames(), g.vertices() * 3});
    }
  }

  ScoreOptions options(const std::string& out) const {
    ScoreOptions o;
    o.layout = "vocaset";
    o.dataset_dir = dir_ / "corpus";
    o.preds = {parse_pred_spec("faceformer:" + (dir_ / "pred").string() + "=lag2")};
    o.metrics = "d_close_0,d_close_2";
    o.out = dir_ / out;
    o.bootstrap_resamples = 50;
    o.quiet = true;
    return o;
  }

  static double mean(const ScoreResult& r, const std::string& metric) {
    return r.summary.at("methods").at("lag2").at("metrics").at(metric).at("mean").get<double>();
  }

  testing::TempDir dir_;
};

TEST_F(AlignAuto, AlignsOnceSaysSoAndAgreesWithTheExactTextGrids) {
  ScoreOptions truth = options("truth_run");
  truth.alignments_dir = dir_ / "truth";
  const ScoreResult exact = score_run(truth);
  EXPECT_EQ(exact.summary.at("run").at("closure_events").at("alignment"), 4);

  const ScoreResult geometry = score_run(options("given_run"));
  EXPECT_EQ(geometry.summary.at("run").at("closure_events").at("geometry"), 4);

  ScoreOptions o = options("auto_run");
  o.align = AlignSource::kAuto;
  o.transcripts = dir_ / "transcripts.tsv";
  const ScoreResult aligned = score_run(o);
  const json& run = aligned.summary.at("run");
  EXPECT_EQ(run.at("closure_events").at("aligned"), 4);
  EXPECT_EQ(run.at("closure_events").at("geometry"), 0);
  EXPECT_EQ(run.at("align").at("aligned"), 4);
  EXPECT_TRUE(run.at("align").at("failed").empty());
  const RunDir rd(o.out);
  for (const auto& e : fs::directory_iterator(dir_ / "truth"))
    EXPECT_TRUE(fs::is_regular_file(rd.alignment_of(e.path().stem().string()))) << e.path();
  // The aligner's events are the exact ones to within a frame or so: d_close
  // within 0.015 of the exact TextGrids' (the geometry's events differ more).
  // The aligner writes frame edges, as MFA does; flite's exact times are
  // acoustic onsets about 10 ms later (docs/speech.md), which moves a few
  // closure centres by one 30 fps frame (0.0109 measured for d_close_0).
  for (const std::string m : {"d_close_0", "d_close_2"}) {
    EXPECT_NEAR(mean(aligned, m), mean(exact, m), 0.015) << m;
  }
  EXPECT_GT(std::abs(mean(geometry, "d_close_0") - mean(exact, "d_close_0")),
            std::abs(mean(aligned, "d_close_0") - mean(exact, "d_close_0")));

  // A rerun aligns nothing and reuses every result.
  const ScoreResult again = score_run(o);
  EXPECT_EQ(again.summary.at("run").at("align").at("kept"), 4);
  EXPECT_EQ(again.summary.at("run").at("align").at("aligned"), 0);
  EXPECT_EQ(again.reused, 4);
  EXPECT_EQ(mean(again, "d_close_0"), mean(aligned, "d_close_0"));

  // A cached TextGrid that is damaged is aligned again; the aligner is
  // deterministic, so the same bytes come back and the result stays valid.
  const fs::path truth_tg = fs::directory_iterator(dir_ / "truth")->path();
  const fs::path one = rd.alignment_of(truth_tg.stem().string());
  const std::string before = read_file(one);
  testing::write_bytes(one, "File type = \"ooTextFile\"\n");
  const ScoreResult third = score_run(o);
  EXPECT_EQ(third.summary.at("run").at("align").at("aligned"), 1);
  EXPECT_EQ(read_file(one), before);
  EXPECT_EQ(third.scored, 0);
  // A cached TextGrid replaced by another valid one is kept, and the result
  // that read the old one is scored again (its digest changed).
  fs::copy_file(truth_tg, one, fs::copy_options::overwrite_existing);
  const ScoreResult fourth = score_run(o);
  EXPECT_EQ(fourth.summary.at("run").at("align").at("kept"), 4);
  EXPECT_EQ(fourth.scored, 1);
  EXPECT_EQ(fourth.reused, 3);
}

TEST_F(AlignAuto, WithoutTranscriptsTheEventsComeFromGeometryAndTheReportSaysWhy) {
  ScoreOptions o = options("no_tx");
  o.align = AlignSource::kAuto;
  const ScoreResult r = score_run(o);
  const json& run = r.summary.at("run");
  EXPECT_EQ(run.at("closure_events").at("geometry"), 4);
  EXPECT_EQ(run.at("align").at("failed").size(), 4u);
  bool said = false;
  for (const auto& n : run.at("notes")) said = said || n.get<std::string>().find("could not align 4 of 4") != std::string::npos;
  EXPECT_TRUE(said) << run.at("notes").dump();
}

TEST(AlignAutoOptions, TranscriptsNeedAutoAndAlignIsChecked) {
  ScoreOptions o;
  o.dataset_dir = "x";
  o.out = "y";
  o.preds = {parse_pred_spec("faceformer:p=a")};
  EXPECT_EQ(align_source_names().find("sometimes"), std::nullopt);  // refused where the name is read
  o.align = AlignSource::kGiven;
  o.transcripts = "t.tsv";
  EXPECT_THROW(o.check(), ConfigError);
  o.align = AlignSource::kAuto;
  EXPECT_NO_THROW(o.check());
}

}  // namespace
}  // namespace tb
