// talkbench styles, run as a user runs it (the real binary, which opens the
// model plugin): a tiny ESD corpus (3 speakers x 5 emotions x 2 sentences)
// under two untrained checkpoints of different seeds.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "datasets/formats/npy.h"
#include "datasets/formats/wav.h"
#include "datasets/synth/synth.h"
#include "tests/runners/cli_test_util.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

namespace fs = std::filesystem;
using namespace cli_test;  // talkbench(), q(), read_text(), read_json()

// One libtorch thread: many small style-encoder calls on a busy 2-core machine
// are many times slower with two threads spinning than with one.
const std::string kOneThread = " --threads 1";

// The width of a PNG from its IHDR; -1 when the file is not a PNG.
int png_width(const fs::path& p) {
  const std::string b = read_text(p);
  if (b.size() < 24 || b.compare(0, 8, "\x89PNG\r\n\x1a\n") != 0 || b.compare(12, 4, "IHDR") != 0) return -1;
  int w = 0;
  for (int i = 16; i < 20; ++i) w = (w << 8) | static_cast<unsigned char>(b[static_cast<std::size_t>(i)]);
  return w;
}

std::size_t lines_of(const std::string& s) { return static_cast<std::size_t>(std::count(s.begin(), s.end(), '\n')); }

void expect_score(const nlohmann::json& v, const std::string& what) {
  ASSERT_TRUE(v.is_number()) << what << ": " << v.dump();
  EXPECT_GE(v.get<double>(), -1.0) << what;
  EXPECT_LE(v.get<double>(), 1.0) << what;
}

// What a test needs is made on first use and kept for the suite (ctest runs
// each test in a process of its own, so each makes only what it uses).
class StylesCommand : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { dir_ = new testing::TempDir(); }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  void SetUp() override {
#ifndef TB_WITH_MODEL
    GTEST_SKIP() << "built without the model (TB_BUILD_MODEL=OFF)";
#endif
  }
  static fs::path corpus() {
    const fs::path dir = dir_->path() / "esd";
    if (!fs::exists(dir / "synth.json")) {
      SynthOptions o;
      o.layout = "esd";
      o.subjects = 3;
      o.sentences = 2;  // too few for ESD's evaluation and test folders: every item is in train
      o.seed = 3;
      o.progress = false;
      write_synthetic_corpus(o, dir);
    }
    return dir;
  }
  // Untrained small checkpoints, seed k - 1.
  static fs::path ck(int k) {
    const fs::path file = dir_->path() / ("ck" + std::to_string(k) + ".safetensors");
    if (!fs::exists(file)) {
      const auto r = talkbench("checkpoint --config small --seed " + std::to_string(k - 1) + " --out " + q(file));
      EXPECT_EQ(r.exit_code, 0) << r.out;
    }
    return file;
  }
  static inline testing::TempDir* dir_ = nullptr;
};

TEST_F(StylesCommand, TwoCheckpointsGiveTwoPanelsCountsAndScores) {
  testing::TempDir out;
  const auto r = talkbench("styles --checkpoint " + q(ck(1)) + " --checkpoint " + q(ck(2)) + " --dataset esd:" +
                           q(corpus()) + " --part train --out " + q(out.path()) + kOneThread);
  ASSERT_EQ(r.exit_code, 0) << r.out;
  // One line per output on stdout: two npy, two PNGs, styles.json.
  for (const char* f : {"styles_1.npy", "styles_2.npy", "styles_speaker.png", "styles_emotion.png", "styles.json"})
    EXPECT_NE(r.out.find((out / f).string() + ":"), std::string::npos) << f << "\n" << r.out;
  // Two 600 px panels side by side.
  EXPECT_EQ(png_width(out / "styles_speaker.png"), 1200);
  EXPECT_EQ(png_width(out / "styles_emotion.png"), 1200);

  const auto j = nlohmann::json::parse(read_text(out / "styles.json"));
  EXPECT_EQ(j["format"], "talkbench-styles-1");
  EXPECT_EQ(j["split"], "esd-default");
  EXPECT_EQ(j["part"], "train");
  EXPECT_EQ(j["counts"]["selected"], 30);
  EXPECT_EQ(j["counts"]["used"], 30);
  EXPECT_TRUE(j["subsampled"].is_null());
  EXPECT_TRUE(j["left_out"].empty());
  EXPECT_EQ(j["speakers"], nlohmann::json(synth_subject_names("esd", 3)));
  EXPECT_EQ(j["emotions"].size(), 5u);
  EXPECT_TRUE(j["provenance"].contains("git"));
  EXPECT_EQ(j["tsne_options"]["perplexity"], 30.0);
  ASSERT_EQ(j["checkpoints"].size(), 2u);
  std::vector<std::vector<float>> vectors;
  for (int k = 0; k < 2; ++k) {
    const auto& c = j["checkpoints"][k];
    EXPECT_EQ(c["checkpoint"], ck(k + 1).string());
    EXPECT_EQ(c["label"], "ck" + std::to_string(k + 1) + " (untrained)");
    EXPECT_TRUE(c["stage"].is_null());
    EXPECT_EQ(c["style_dim"], 64);
    EXPECT_EQ(c["count"], 30);
    EXPECT_TRUE(c["left_out"].empty());
    // Perplexity 30 clamped to (30 - 1) / 3.
    EXPECT_NEAR(c["tsne"]["perplexity_used"].get<double>(), 29.0 / 3.0, 1e-12);
    EXPECT_TRUE(std::isfinite(c["tsne"]["kl_divergence"].get<double>()));
    EXPECT_GE(c["tsne"]["kl_divergence"].get<double>(), 0.0);
    for (const char* by : {"speaker", "emotion"})
      for (const char* space : {"style_space", "tsne"})
        expect_score(c["silhouette"][by][space], std::string(by) + " " + space);
    EXPECT_EQ(c["silhouette"]["speaker"]["labels"], 3);
    EXPECT_EQ(c["silhouette"]["emotion"]["labels"], 5);
    // Every speaker and emotion is there, each item once; the json's vectors are the npy's.
    ASSERT_EQ(c["items"].size(), 30u);
    std::set<std::string> ids, speakers, emotions;
    for (const auto& it : c["items"]) {
      ids.insert(it["id"].get<std::string>());
      speakers.insert(it["subject"].get<std::string>());
      emotions.insert(it["emotion"].get<std::string>());
      EXPECT_EQ(it["style"].size(), 64u);
      EXPECT_EQ(it["tsne"].size(), 2u);
    }
    EXPECT_EQ(ids.size(), 30u);
    EXPECT_EQ(speakers.size(), 3u);
    EXPECT_EQ(emotions, std::set<std::string>(j["emotions"].begin(), j["emotions"].end()));
    const NdArray a = read_npy(out / c["vectors_file"].get<std::string>());
    EXPECT_EQ(a.shape, (std::vector<std::int64_t>{30, 64}));
    vectors.push_back(a.to_vector<float>());
    for (int i = 0; i < 64; ++i)
      EXPECT_EQ(c["items"][5]["style"][i].get<float>(), vectors.back()[static_cast<std::size_t>(5 * 64 + i)]);
  }
  // Another seed, other styles.
  EXPECT_NE(vectors[0], vectors[1]);
}

TEST_F(StylesCommand, SubsamplesWithTheSeedAndIsDeterministic) {
  testing::TempDir out1, out2, runs;
  // Two runs' checkpoints of the same name, told apart by their folders: a
  // (barely) trained Stage I one and an untrained one.
  const auto t = talkbench("train --stage 1 --dataset esd:" + q(corpus()) + " --out " + q(runs / "s1") +
                           " --steps 2 --batch-size 4 --threads 1");
  ASSERT_EQ(t.exit_code, 0) << t.out;
  fs::create_directories(runs / "s2");
  fs::copy_file(ck(2), runs / "s2" / "checkpoint.safetensors");
  const std::string args = "styles --checkpoint " + q(runs / "s1/checkpoint.safetensors") + " --checkpoint " +
                           q(runs / "s2/checkpoint.safetensors") + " --dataset " + q(corpus()) +
                           " --part all --max-points 12 --perplexity 3 --seed 4 --threads 1 --out ";
  const auto r1 = talkbench(args + q(out1.path()));
  ASSERT_EQ(r1.exit_code, 0) << r1.out;
  ASSERT_EQ(talkbench(args + q(out2.path())).exit_code, 0);
  EXPECT_EQ(png_width(out1 / "styles_speaker.png"), 1200);
  const auto j = nlohmann::json::parse(read_text(out1 / "styles.json"));
  EXPECT_EQ(j["part"], "all");
  EXPECT_EQ(j["counts"]["selected"], 30);
  EXPECT_EQ(j["counts"]["used"], 12);
  EXPECT_EQ(j["subsampled"]["from"], 30);
  EXPECT_EQ(j["subsampled"]["kept"], 12);
  EXPECT_EQ(j["subsampled"]["seed"], 4);
  ASSERT_EQ(j["checkpoints"].size(), 2u);
  EXPECT_EQ(j["checkpoints"][0]["label"], "s1/checkpoint (Stage I)");
  EXPECT_EQ(j["checkpoints"][0]["stage"], 1);
  EXPECT_EQ(j["checkpoints"][0]["training"]["step"], 2);
  EXPECT_EQ(j["checkpoints"][1]["label"], "s2/checkpoint (untrained)");
  EXPECT_TRUE(j["checkpoints"][1]["stage"].is_null());
  EXPECT_EQ(j["checkpoints"][0]["count"], 12);
  EXPECT_EQ(j["checkpoints"][0]["tsne"]["perplexity_used"], 3.0);
  // The automatic step for 12 points: max(12 / 12 / 4, 50).
  EXPECT_EQ(j["checkpoints"][0]["tsne"]["learning_rate_used"], 50.0);
  EXPECT_EQ(read_npy(out1 / "styles_1.npy").shape, (std::vector<std::int64_t>{12, 64}));
  // The same 12 items under both checkpoints.
  std::vector<std::string> ids[2];
  for (int k = 0; k < 2; ++k)
    for (const auto& it : j["checkpoints"][k]["items"]) ids[k].push_back(it["id"].get<std::string>());
  EXPECT_EQ(ids[0], ids[1]);
  EXPECT_TRUE(std::is_sorted(ids[0].begin(), ids[0].end()));
  // The same command, the same items, vectors and map.
  const auto j2 = nlohmann::json::parse(read_text(out2 / "styles.json"));
  EXPECT_EQ(j2["checkpoints"][0]["items"], j["checkpoints"][0]["items"]);
  EXPECT_EQ(read_text(out2 / "styles_speaker.png"), read_text(out1 / "styles_speaker.png"));
}

TEST_F(StylesCommand, OneSpeakerNoEmotionsGiveNullScoresWithReasonsAndShortAudioIsListed) {
  testing::TempDir dir;
  SynthOptions o;
  o.layout = "ljspeech";
  o.subjects = 2;
  o.sentences = 3;
  o.progress = false;
  write_synthetic_corpus(o, dir / "lj");
  // One clip shorter than the style encoders' receptive field (400 samples): left out and listed.
  const std::string short_id = synth_subject_names("ljspeech", 2)[1] + "-0002";
  ASSERT_TRUE(fs::exists(dir / "lj" / "wavs" / (short_id + ".wav")));
  Audio tiny;
  tiny.sample_rate_hz = 16000;
  for (int i = 0; i < 200; ++i) tiny.samples.push_back(0.5f * std::sin(0.1f * static_cast<float>(i)));
  write_wav(dir / "lj" / "wavs" / (short_id + ".wav"), tiny);
  const auto r = talkbench("styles --checkpoint " + q(ck(1)) + " --dataset ljspeech:" + q(dir / "lj") +
                           " --part all --out " + q(dir / "out") + kOneThread);
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_TRUE(fs::exists(dir / "out" / "styles_speaker.png"));
  EXPECT_FALSE(fs::exists(dir / "out" / "styles_emotion.png"));
  const auto j = nlohmann::json::parse(read_text(dir / "out" / "styles.json"));
  EXPECT_EQ(j["split"], "ljspeech-2k");
  EXPECT_EQ(j["counts"]["used"], 6);
  EXPECT_EQ(j["emotions"].size(), 0u);
  EXPECT_EQ(j["checkpoints"][0]["count"], 5);
  ASSERT_EQ(j["checkpoints"][0]["left_out"].size(), 1u);
  EXPECT_EQ(j["checkpoints"][0]["left_out"][0]["id"], short_id);
  EXPECT_NE(j["checkpoints"][0]["left_out"][0]["reason"].get<std::string>().find("the style encoder needs at least"),
            std::string::npos)
      << j["checkpoints"][0]["left_out"];
  EXPECT_EQ(j["checkpoints"][0]["items"].size(), 5u);
  EXPECT_EQ(read_npy(dir / "out" / "styles_1.npy").shape, (std::vector<std::int64_t>{5, 64}));
  const auto& s = j["checkpoints"][0]["silhouette"];
  for (const char* by : {"speaker", "emotion"}) {
    EXPECT_TRUE(s[by]["style_space"].is_null()) << by;
    EXPECT_TRUE(s[by]["tsne"].is_null()) << by;
    EXPECT_TRUE(s[by]["reason"].is_string()) << by;
  }
  EXPECT_NE(s["speaker"]["reason"].get<std::string>().find("fewer than 2 speakers"), std::string::npos);
  EXPECT_NE(s["emotion"]["reason"].get<std::string>().find("no emotion labels"), std::string::npos);
  // Without its audio the corpus has nothing to take styles from: one line naming why.
  fs::remove_all(dir / "lj" / "wavs");
  const auto bad = talkbench("styles --checkpoint " + q(ck(1)) + " --dataset ljspeech:" + q(dir / "lj") +
                             " --part all --out " + q(dir / "out2"));
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_EQ(lines_of(bad.out), 1u) << bad.out;
  EXPECT_NE(bad.out.find("selects no item"), std::string::npos) << bad.out;
  EXPECT_FALSE(fs::exists(dir / "out2" / "styles.json"));
}

TEST_F(StylesCommand, BadCommandLinesFailWithOneLine) {
  testing::TempDir out;
  const std::string data = " --dataset " + q(corpus()) + " --part train --out " + q(out.path());
  // Three checkpoints: at most two.
  auto r = talkbench("styles --checkpoint " + q(ck(1)) + " --checkpoint " + q(ck(1)) + " --checkpoint " + q(ck(1)) +
                     data);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(lines_of(r.out), 1u) << r.out;
  EXPECT_NE(r.out.find("at most 2"), std::string::npos) << r.out;
  // A checkpoint that is not there.
  r = talkbench("styles --checkpoint " + q(dir_->path() / "nope.safetensors") + data);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(lines_of(r.out), 1u) << r.out;
  EXPECT_NE(r.out.find("nope.safetensors: no such file"), std::string::npos) << r.out;
  // A file that is not a checkpoint.
  testing::write_bytes(out / "junk.safetensors", "not a checkpoint");
  r = talkbench("styles --checkpoint " + q(out / "junk.safetensors") + data);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(lines_of(r.out), 1u) << r.out;
  // No checkpoint: bad usage.
  r = talkbench("styles" + data);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(lines_of(r.out), 1u) << r.out;
  // A part that is not one.
  r = talkbench("styles --checkpoint " + q(ck(1)) + " --dataset " + q(corpus()) + " --part everything --out " +
                q(out.path()));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(lines_of(r.out), 1u) << r.out;
  EXPECT_NE(r.out.find("expected train, val, test or all"), std::string::npos) << r.out;
  // An empty selection: 2 sentences per emotion leave ESD's evaluation folders empty.
  r = talkbench("styles --checkpoint " + q(ck(1)) + " --dataset " + q(corpus()) + " --out " + q(out.path()));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(lines_of(r.out), 1u) << r.out;
  EXPECT_NE(r.out.find("selects no item for part 'val'"), std::string::npos) << r.out;
  // A folder of no known layout (no audio to take styles from).
  fs::create_directories(out / "empty");
  r = talkbench("styles --checkpoint " + q(ck(1)) + " --dataset " + q(out / "empty") + " --out " + q(out / "o"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(lines_of(r.out), 1u) << r.out;
  EXPECT_FALSE(fs::exists(out / "o" / "styles.json"));
}

}  // namespace
}  // namespace tb
