// talkbench checkpoint, infer, edit, w2v2 and score --pred model: /
// torchscript:, run as a user runs them (the real binary, which opens the
// model plugin).

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "datasets/formats/npy.h"
#include "datasets/loader_common.h"
#include "datasets/formats/wav.h"
#include "datasets/synth/synth.h"
#include "model/spline.h"
#include "tests/runners/cli_test_util.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

namespace fs = std::filesystem;
using namespace cli_test;  // talkbench(), q(), read_text(), read_json()

class ModelCommands : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
#ifndef TB_WITH_MODEL
    return;
#else
    dir_ = new testing::TempDir();
    SynthOptions o;
    o.layout = "vocaset";
    o.subjects = 2;
    o.sentences = 2;
    o.seed = 5;
    o.progress = false;
    write_synthetic_corpus(o, corpus());
    const auto r = talkbench("checkpoint --config small --out " + q(ck()));
    ASSERT_EQ(r.exit_code, 0) << r.out;
#endif
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  void SetUp() override {
#ifndef TB_WITH_MODEL
    GTEST_SKIP() << "built without the model (TB_BUILD_MODEL=OFF)";
#endif
  }
  static fs::path corpus() { return dir_->path() / "voca"; }
  static fs::path ck() { return dir_->path() / "ck.safetensors"; }
  // The animated subject's template (the small configuration's checkpoints are displacement ones).
  static std::string tmpl() { return " --template " + q((corpus() / "templates.pkl").string() + ":FaceTalk_190101_10017_TA") + " "; }
  static fs::path wav(const std::string& id) { return corpus() / "wav" / (id + ".wav"); }
  static fs::path tg(const std::string& id) { return corpus() / "alignments" / (id + ".TextGrid"); }
  static inline testing::TempDir* dir_ = nullptr;
};

const std::string kSeq = "FaceTalk_190101_10017_TA_sentence01";

std::vector<float> read_template_from(const fs::path& pkl, const std::string& subject) {
  std::vector<SkippedItem> skipped;
  return read_templates(pkl, 5023, skipped).at(subject);
}
const std::string kOther = "FaceTalk_190102_10154_TA_sentence02";

TEST_F(ModelCommands, InferWritesVerticesAtTheDatasetRateInFaceFormersLayout) {
  testing::TempDir out;
  const auto r = talkbench("infer --checkpoint " + q(ck()) + tmpl() + " --audio " + q(wav(kSeq)) + " --alignment " + q(tg(kSeq)) +
                           " --style-audio " + q(wav(kOther)) + " --out " + q(out.path()));
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const fs::path v = out / (kSeq + "_condition_" + kOther + ".npy");
  ASSERT_TRUE(fs::exists(v)) << r.out;
  const NdArray a = read_npy(v);
  const Audio audio = read_wav(wav(kSeq));
  const std::int64_t mel = 1 + static_cast<std::int64_t>(audio.samples.size()) / 256;
  EXPECT_EQ(a.shape, (std::vector<std::int64_t>{resampled_frames(mel, 0.016, 30.0), 3 * 5023}));
  for (float x : a.to_vector<float>()) ASSERT_TRUE(std::isfinite(x));
  EXPECT_EQ(read_npy(out / (kSeq + "_style.npy")).shape, (std::vector<std::int64_t>{64}));
  const auto j = read_json(out / (kSeq + "_infer.json"));
  EXPECT_EQ(j["checkpoint"]["config"], "small");
  EXPECT_EQ(j["frames"], a.shape[0]);
  EXPECT_TRUE(fs::exists(out / (kSeq + ".TextGrid")));
  // The same call again gives the same bytes (inference is deterministic).
  testing::TempDir out2;
  ASSERT_EQ(talkbench("infer --checkpoint " + q(ck()) + tmpl() + " --audio " + q(wav(kSeq)) + " --alignment " + q(tg(kSeq)) +
                      " --style-audio " + q(wav(kOther)) + " --out " + q(out2.path()))
                .exit_code,
            0);
  EXPECT_EQ(read_npy(out2 / (kSeq + "_condition_" + kOther + ".npy")).to_vector<float>(), a.to_vector<float>());
  // Another style gives another animation of the same content.
  testing::TempDir out3;
  ASSERT_EQ(talkbench("infer --checkpoint " + q(ck()) + tmpl() + " --audio " + q(wav(kSeq)) + " --alignment " + q(tg(kSeq)) +
                      " --out " + q(out3.path()))
                .exit_code,
            0);
  EXPECT_NE(read_npy(out3 / (kSeq + "_condition_" + kSeq + ".npy")).to_vector<float>(), a.to_vector<float>());
}

TEST_F(ModelCommands, EditReplacesAndMutesWordsAndNamesAMissingOne) {
  testing::TempDir out;
  const auto r = talkbench("edit --checkpoint " + q(ck()) + tmpl() + " --audio " + q(wav(kSeq)) + " --alignment " + q(tg(kSeq)) +
                           " --replace 'watch cartoons=read books' --mute afternoon --out " + q(out.path()));
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const auto j = read_json(out / (kSeq + "_edit.json"));
  ASSERT_EQ(j["edits"].size(), 2u);
  std::ifstream in(out / (kSeq + ".TextGrid"));
  std::stringstream ss;
  ss << in.rdbuf();
  EXPECT_NE(ss.str().find("\"books\""), std::string::npos);
  EXPECT_EQ(ss.str().find("\"cartoons\""), std::string::npos);
  EXPECT_EQ(ss.str().find("\"afternoon\""), std::string::npos);
  const auto bad = talkbench("edit --checkpoint " + q(ck()) + tmpl() + " --audio " + q(wav(kSeq)) + " --alignment " +
                             q(tg(kSeq)) + " --mute cartoonz --out " + q(out.path()));
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.out.find("cartoons"), std::string::npos) << bad.out;
  EXPECT_EQ(std::count(bad.out.begin(), bad.out.end(), '\n'), 1) << bad.out;
}

TEST_F(ModelCommands, BadInputsAreOneLineAndExitOne) {
  testing::TempDir out;
  // A config with a typo.
  {
    std::ofstream f(out / "c.json");
    f << R"({"name": "x"})";
  }
  auto r = talkbench("checkpoint --config " + q(out / "c.json") + " --out " + q(out / "x.safetensors"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.out.find("'encoder' is missing"), std::string::npos) << r.out;
  // Hugging Face weights given as a checkpoint.
  r = talkbench("infer --checkpoint " + q(testing::fixture("model/tiny_w2v2/model.safetensors")) + " --audio " +
                q(wav(kSeq)) + " --alignment " + q(tg(kSeq)) + " --out " + q(out.path()));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.out.find("not a talkbench checkpoint"), std::string::npos) << r.out;
  // A style audio too short for Wav2Vec2.
  Audio tiny;
  tiny.sample_rate_hz = 16000;
  tiny.samples.assign(200, 0.1f);
  write_wav(out / "tiny.wav", tiny);
  r = talkbench("infer --checkpoint " + q(ck()) + tmpl() + " --audio " + q(wav(kSeq)) + " --alignment " + q(tg(kSeq)) +
                " --style-audio " + q(out / "tiny.wav") + " --out " + q(out.path()));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.out.find("the style audio has 200 samples"), std::string::npos) << r.out;
  EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << r.out;
  // Neither --text nor --alignment.
  r = talkbench("infer --checkpoint " + q(ck()) + tmpl() + " --audio " + q(wav(kSeq)) + " --out " + q(out.path()));
  EXPECT_EQ(r.exit_code, 2);
  // A displacement checkpoint without its template, or with one it cannot use.
  const std::string base = "infer --checkpoint " + q(ck()) + " --audio " + q(wav(kSeq)) + " --alignment " + q(tg(kSeq)) +
                           " --out " + q(out.path());
  r = talkbench(base);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.out.find("give --template"), std::string::npos) << r.out;
  EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << r.out;
  r = talkbench(base + " --template " + q((corpus() / "templates.pkl").string() + ":FaceTalk_190101_10017_TB"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.out.find("has no template of FaceTalk_190101_10017_TB (did you mean FaceTalk_190101_10017_TA?)"),
            std::string::npos)
      << r.out;
  const std::vector<float> wrong(3 * 100, 0.0f);
  write_npy(out / "wrong.npy", wrong.data(), {100, 3});
  r = talkbench(base + " --template " + q(out / "wrong.npy"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.out.find("the template has 100 vertices; the checkpoint animates 5023"), std::string::npos) << r.out;
  r = talkbench(base + " --template " + q(out / "c.json"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.out.find("give FILE.npy, FILE.ply, FILE.obj or FILE.pkl:SUBJECT"), std::string::npos) << r.out;
}

// A displacement checkpoint animates the motion around the template it is
// given: another template moves every frame by the difference, exactly.
TEST_F(ModelCommands, TheTemplateIsAddedToTheMotion) {
  testing::TempDir out;
  const std::string base = "infer --checkpoint " + q(ck()) + " --audio " + q(wav(kSeq)) + " --alignment " + q(tg(kSeq));
  ASSERT_EQ(talkbench(base + tmpl() + " --out " + q(out / "a")).exit_code, 0);
  const std::vector<float> shifted = read_npy(out / "a" / (kSeq + "_condition_" + kSeq + ".npy")).to_vector<float>();
  // The same template moved by (0.01, -0.02, 0.03), as a (V, 3) npy.
  std::vector<float> tpl = read_template_from(corpus() / "templates.pkl", "FaceTalk_190101_10017_TA");
  const float d[3] = {0.01f, -0.02f, 0.03f};
  for (std::size_t i = 0; i < tpl.size(); ++i) tpl[i] += d[i % 3];
  write_npy(out / "moved.npy", tpl.data(), {static_cast<std::int64_t>(tpl.size() / 3), 3});
  const auto r = talkbench(base + " --template " + q(out / "moved.npy") + " --out " + q(out / "b"));
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const std::vector<float> b = read_npy(out / "b" / (kSeq + "_condition_" + kSeq + ".npy")).to_vector<float>();
  ASSERT_EQ(b.size(), shifted.size());
  double worst = 0;
  for (std::size_t i = 0; i < b.size(); ++i) worst = std::max(worst, std::abs(double(b[i]) - shifted[i] - d[i % 3]));
  EXPECT_LT(worst, 1e-6);
  EXPECT_EQ(read_json(out / "b" / (kSeq + "_infer.json"))["template"], (out / "moved.npy").string());
}

// The CLI's hidden states equal PyTorch's for the tiny Hugging Face checkpoint.
TEST_F(ModelCommands, W2v2WritesHuggingFacesHiddenStates) {
  testing::TempDir out;
  Audio a;
  a.sample_rate_hz = 16000;
  a.samples = read_npy(testing::fixture("model/clip_a.npy")).to_vector<float>();
  write_wav(out / "clip_a.wav", a, WavEncoding::kFloat32);
  const auto r = talkbench("w2v2 --weights " + q(testing::fixture("model/tiny_w2v2/pytorch_model.bin")) + " --audio " +
                           q(out / "clip_a.wav") + " --out " + q(out / "w"));
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const NdArray expected = read_npy(testing::fixture("model/tiny_w2v2/tiny_clip_a_hidden_states.npy"));
  const std::vector<float> e = expected.to_vector<float>();
  const std::int64_t per = expected.shape[1] * expected.shape[2];
  for (std::int64_t i = 0; i < expected.shape[0]; ++i) {
    const std::vector<float> got = read_npy(out / "w" / fmt::format("hidden_state_{:02d}.npy", i)).to_vector<float>();
    ASSERT_EQ(static_cast<std::int64_t>(got.size()), per);
    double err = 0, peak = 0;
    for (std::int64_t k = 0; k < per; ++k) {
      err = std::max(err, std::abs(static_cast<double>(got[k]) - e[i * per + k]));
      peak = std::max(peak, std::abs(static_cast<double>(e[i * per + k])));
    }
    EXPECT_LT(err / peak, 1e-4) << "hidden state " << i;
  }
  const auto j = read_json(out / "w" / "w2v2.json");
  EXPECT_EQ(j["unused"].size(), 6u);
}

// --raw: the wav's samples as read (int16 / 32768), as PyTorch reads them,
// give PyTorch's hidden states; the default input (scaled to peak 1, the
// model's) gives others, and the help says which to compare.
TEST_F(ModelCommands, W2v2RawMatchesPyTorchOnTheWavAsReadAndTheDefaultIsThePeakOneInput) {
  testing::TempDir out;
  const fs::path wav = testing::fixture("model/tiny_w2v2/clip_a_half.wav");
  const NdArray expected = read_npy(testing::fixture("model/tiny_w2v2/tiny_clip_a_half_raw_hidden_states.npy"));
  const std::vector<float> e = expected.to_vector<float>();
  const std::int64_t per = expected.shape[1] * expected.shape[2];
  // The largest difference to PyTorch's over every hidden state, over the peak.
  auto error_of = [&](const fs::path& dir) {
    double worst = 0;
    for (std::int64_t i = 0; i < expected.shape[0]; ++i) {
      const std::vector<float> got = read_npy(dir / fmt::format("hidden_state_{:02d}.npy", i)).to_vector<float>();
      EXPECT_EQ(static_cast<std::int64_t>(got.size()), per);
      double err = 0, peak = 0;
      for (std::int64_t k = 0; k < per && k < static_cast<std::int64_t>(got.size()); ++k) {
        err = std::max(err, std::abs(static_cast<double>(got[k]) - e[i * per + k]));
        peak = std::max(peak, std::abs(static_cast<double>(e[i * per + k])));
      }
      worst = std::max(worst, err / peak);
    }
    return worst;
  };
  const std::string cmd = "w2v2 --weights " + q(testing::fixture("model/tiny_w2v2/pytorch_model.bin")) + " --audio " +
                          q(wav) + " --out ";
  auto r = talkbench(cmd + q(out / "raw") + " --raw");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_LT(error_of(out / "raw"), 1e-4);
  const auto raw = read_json(out / "raw" / "w2v2.json")["audio"];
  EXPECT_EQ(raw["gain"], 1.0);
  EXPECT_NEAR(raw["peak"].get<double>(), 0.5, 1e-4);
  r = talkbench(cmd + q(out / "model"));
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_GT(error_of(out / "model"), 1e-3);
  EXPECT_NEAR(read_json(out / "model" / "w2v2.json")["audio"]["gain"].get<double>(), 2.0, 1e-3);
  r = talkbench("w2v2 --help");
  EXPECT_NE(r.out.find("give\n--raw and compare with PyTorch"), std::string::npos) << r.out;
}

// --out naming a folder is refused before the weights are made (it failed at
// the rename, after the work).
TEST_F(ModelCommands, CheckpointOutAFolderIsOneLineBeforeAnyWork) {
  testing::TempDir out;
  const fs::path dir = out / "ck";
  fs::create_directories(dir);
  const auto r = talkbench("checkpoint --config small --out " + q(dir));
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << r.out;
  EXPECT_NE(r.out.find("checkpoint --out " + dir.string() + ": is a folder; give the checkpoint's file name (e.g. " +
                       (dir / "untrained.safetensors").string() + ")"),
            std::string::npos)
      << r.out;
  EXPECT_TRUE(fs::is_empty(dir));
  EXPECT_EQ(std::distance(fs::directory_iterator(out.path()), fs::directory_iterator()), 1);
}

TEST_F(ModelCommands, ScoreRunsACheckpointAndATorchScriptModelAndReusesThem) {
  testing::TempDir out;
  const std::string cmd = "score --dataset " + q(corpus()) + " --pred model:" + q(ck()) + "=Ours --pred torchscript:" +
                          q(testing::fixture("model/torchscript/good.pt")) + "=TS --out " + q(out.path());
  auto r = talkbench(cmd);
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_NE(r.out.find("Ours: 4 sequences run, 0 reused"), std::string::npos) << r.out;
  const auto s = read_json(out / "summary.json");
  EXPECT_NE(s.dump().find("\"Ours\""), std::string::npos);
  EXPECT_NE(s.dump().find("\"TS\""), std::string::npos);
  r = talkbench(cmd);
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_NE(r.out.find("Ours: 0 sequences run, 4 reused"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("TS: 0 sequences run, 4 reused"), std::string::npos) << r.out;
  // A fixed style source changes every prediction; an unknown one is named.
  r = talkbench("score --dataset " + q(corpus()) + " --pred model:" + q(ck()) + "=Ours --style-audio " +
                "FaceTalk_190102_10154_TA:sentence02 --out " + q(out.path()));
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_NE(r.out.find("Ours: 4 sequences run, 0 reused"), std::string::npos) << r.out;
  r = talkbench("score --dataset " + q(corpus()) + " --pred model:" + q(ck()) + " --style-audio nobody:sentence01 --out " +
                q(out.path()));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.out.find("--style-audio nobody:sentence01: the dataset has no such sequence"), std::string::npos) << r.out;
  // A TorchScript model of another signature.
  r = talkbench("score --dataset " + q(corpus()) + " --pred torchscript:" +
                q(testing::fixture("model/torchscript/wrong_signature.pt")) + " --out " + q(out / "w"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.out.find("talkbench runs forward(self, audio: Tensor, phone_ids: Optional[Tensor]"), std::string::npos)
      << r.out;
  EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << r.out;
}

// BIWI: 23370 vertices at 25 fps; a checkpoint for VOCAset's head is refused.
TEST_F(ModelCommands, ScoreRunsABiwiCheckpointOnBiwiAndRefusesAVocasetOne) {
  testing::TempDir out;
  SynthOptions o;
  o.layout = "biwi";
  o.subjects = 2;
  o.sentences = 1;
  o.progress = false;
  write_synthetic_corpus(o, out / "biwi");
  auto r = talkbench("checkpoint --config small --vertices 23370 --fps 25 --out " + q(out / "b.safetensors"));
  ASSERT_EQ(r.exit_code, 0) << r.out;
  r = talkbench("score --dataset " + q(out / "biwi") + " --pred model:" + q(out / "b.safetensors") + "=Ours --out " +
                q(out / "run"));
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_NE(r.out.find("Ours: 2 sequences run"), std::string::npos) << r.out;
  const NdArray v = read_npy(out / "run" / "predictions" / "Ours" /
                             (read_json(out / "run" / "predictions" / "Ours.json")["sequences"].begin().value()["file"]
                                  .get<std::string>()));
  EXPECT_EQ(v.shape[1], 3 * 23370);
  r = talkbench("score --dataset " + q(out / "biwi") + " --pred model:" + q(ck()) + " --out " + q(out / "run2"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.out.find("the checkpoint animates at 30 fps; the biwi sequences are at 25 fps"), std::string::npos)
      << r.out;
}

}  // namespace
}  // namespace tb
