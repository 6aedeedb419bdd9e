// Inputs that once hung, read without end or crashed a command, given to the
// real binary as a user gives them: a FIFO (named pipe) or /dev/zero where a
// file belongs, text beyond its cap, 70,000 nested '[' inside a checkpoint's
// metadata, a layout typo, a WAV whose rate is 0. Each command runs under
// `timeout -s KILL`, so a hang fails the test (exit 137) instead of holding
// the suite; a crash is exit 139, never the one line expected.

#include <sys/stat.h>

#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/strings.h"
#include "datasets/dataset.h"
#include "datasets/formats/safetensors.h"
#include "datasets/formats/wav.h"
#include "datasets/synth/synth.h"
#include "tests/formats/fifo_test_util.h"
#include "tests/runners/cli_test_util.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

namespace fs = std::filesystem;
using cli_test::q;
using cli_test::read_json;
using testing::make_fifo;

// talkbench ARGS, killed after `limit_s` seconds (exit 137) if it hangs.
testing::CommandResult run(const std::string& args, int limit_s = 120) {
  return testing::run_command(fmt::format("timeout -s KILL {} {} {}", limit_s, TB_TALKBENCH_BIN, args));
}

// The output is exactly one line, "talkbench: " + `want` (or, with
// `prefix`, a line starting so).
void expect_one_line(const testing::CommandResult& r, int exit_code, const std::string& want, bool prefix = false) {
  EXPECT_EQ(r.exit_code, exit_code) << r.out;
  std::string line = r.out;
  ASSERT_FALSE(line.empty());
  ASSERT_EQ(line.back(), '\n') << r.out;
  line.pop_back();
  EXPECT_EQ(line.find('\n'), std::string::npos) << "more than one line:\n" << r.out;
  if (prefix) {
    EXPECT_EQ(line.substr(0, want.size() + 11), "talkbench: " + want) << r.out;
  } else {
    EXPECT_EQ(line, "talkbench: " + want);
  }
}

std::string fifo_refusal(const fs::path& p) {
  return p.string() + ": is a FIFO (named pipe), not a regular file; talkbench reads only regular files";
}
std::string device_refusal(const std::string& p) {
  return p + ": is a character device, not a regular file; talkbench reads only regular files";
}

// One small synthetic VOCAset corpus (2 subjects x 2 sentences) and a
// faceformer folder predicting it exactly, for every test here.
class Inputs : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir();
    SynthOptions o;
    o.layout = "vocaset";
    o.subjects = 2;
    o.sentences = 2;
    o.seed = 4;
    o.progress = false;
    write_synthetic_corpus(o, corpus());
    fs::create_directories(preds());
    for (const auto& e : fs::directory_iterator(corpus() / "vertices_npy")) {
      fs::copy_file(e.path(), preds() / (e.path().stem().string() + "_condition_X.npy"));
    }
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static fs::path root() { return dir_->path(); }
  static fs::path corpus() { return dir_->path() / "voca"; }
  static fs::path preds() { return dir_->path() / "preds"; }
  static std::string score_args(const fs::path& dataset, const fs::path& pred, const fs::path& out) {
    return "score --dataset vocaset:" + q(dataset) + " --pred faceformer:" + q(pred) +
           " --metrics d_ver --bootstrap 20 --out " + q(out);
  }
  static inline testing::TempDir* dir_ = nullptr;
};

// A FIFO named as a prediction or as a dataset .npy once held score forever
// (Ctrl-C did not stop it): now each is skipped with the reason, and the run
// ends by itself.
TEST_F(Inputs, ScoreSkipsAFifoPredictionOrDatasetNpyAndEnds) {
  const fs::path pred = root() / "preds_fifo";
  fs::copy(preds(), pred);
  const std::string id = fs::directory_iterator(corpus() / "vertices_npy")->path().stem().string();
  fs::remove(pred / (id + "_condition_X.npy"));
  const fs::path pred_fifo = make_fifo(pred / (id + "_condition_X.npy"));
  auto r = run(score_args(corpus(), pred, root() / "run_pred_fifo"));
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const nlohmann::json s = read_json(root() / "run_pred_fifo" / "summary.json");
  EXPECT_NE(s.dump().find(fifo_refusal(pred_fifo)), std::string::npos) << s.dump(2);

  const fs::path data = root() / "voca_fifo";
  fs::copy(corpus(), data, fs::copy_options::recursive);
  fs::remove(data / "vertices_npy" / (id + ".npy"));
  const fs::path data_fifo = make_fifo(data / "vertices_npy" / (id + ".npy"));
  r = run(score_args(data, preds(), root() / "run_data_fifo"));
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_NE(read_json(root() / "run_data_fifo" / "summary.json").dump().find(fifo_refusal(data_fifo)),
            std::string::npos);
}

TEST_F(Inputs, DevicesAndFifosGivenAsFilesAreOneLine) {
  // --lips /dev/zero once read 4.2 GB in 20 s.
  expect_one_line(run(score_args(corpus(), preds(), root() / "run_lips") + " --lips /dev/zero"), 1,
                  device_refusal("/dev/zero"));
  const fs::path fifo = make_fifo(root() / "in.txt");
  expect_one_line(run(score_args(corpus(), preds(), root() / "run_lips") + " --lips " + q(fifo)), 1,
                  fifo_refusal(fifo));
  expect_one_line(run("g2p --file /dev/zero"), 1, device_refusal("/dev/zero"));
  expect_one_line(run("g2p --file " + q(fifo)), 1, fifo_refusal(fifo));
  expect_one_line(run("inspect " + q(fifo)), 1, fifo_refusal(fifo));
  expect_one_line(run("inspect /dev/zero"), 1, device_refusal("/dev/zero"));
  const fs::path fifo_cfg = make_fifo(root() / "ablate.json");
  expect_one_line(run("ablate " + q(fifo_cfg) + " --out " + q(root() / "abl")), 1, fifo_refusal(fifo_cfg));
  expect_one_line(run("ablate /dev/zero --out " + q(root() / "abl")), 1, device_refusal("/dev/zero"));
  // A transcript beyond the text cap (a sparse file: no disk, no time) is refused before it is read.
  const fs::path big = root() / "big.txt";
  testing::write_bytes(big, "hello");
  fs::resize_file(big, (std::uint64_t{256} << 20) + 1);
  expect_one_line(run("g2p --file " + q(big)), 1, big.string() + ": 268435457 bytes; a text input holds at most 268435456");
}

TEST_F(Inputs, InspectOfADatasetWithAFifoInsideEnds) {
  const fs::path data = root() / "voca_inspect";
  fs::copy(corpus(), data, fs::copy_options::recursive);
  const fs::path fifo = make_fifo(data / "vertices_npy" / "FaceTalk_190101_10017_TA_sentence07.npy");
  const auto r = run("inspect --json " + q(data));
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["sequences"], 4);
  EXPECT_NE(j["skipped"].dump().find(fifo_refusal(fifo)), std::string::npos) << j.dump(2);
}

// The header's rate field is at byte 24; libsndfile's own reason names no offset.
TEST_F(Inputs, InspectOfAWavWithRateZeroNamesTheByte) {
  const fs::path wav = root() / "rate0.wav";
  std::string bytes = encode_wav(read_wav(corpus() / "wav" / "FaceTalk_190101_10017_TA_sentence01.wav"),
                                 WavEncoding::kPcm16, "w");
  for (int i = 24; i < 28; ++i) bytes[static_cast<std::size_t>(i)] = '\0';
  testing::write_bytes(wav, bytes);
  expect_one_line(run("inspect " + q(wav)), 1,
                  wav.string() + ": byte 24: the fmt chunk at byte 12 gives a sample rate of 0 Hz (expected a positive rate)",
                  /*prefix=*/true);
}

TEST_F(Inputs, ALayoutTypoIsNamedWithTheClosestLayout) {
  // The layout table's own test spells the list out (tests/datasets/dataset_test.cpp).
  const std::string want =
      "unknown layout 'vocasett' (did you mean vocaset?); known layouts: " + join(layout_names(), ", ");
  const std::string spec = "vocasett:" + corpus().string();
  expect_one_line(run("train --dataset " + q(spec) + " --out " + q(root() / "tr")), 1, want);
  testing::write_bytes(root() / "ck.safetensors", "not opened: the layout is checked first");
  expect_one_line(run("styles --checkpoint " + q(root() / "ck.safetensors") + " --dataset " + q(spec) + " --out " +
                      q(root() / "st")),
                  1, want);
  expect_one_line(run("score --dataset " + q(spec) + " --pred faceformer:" + q(preds()) + " --out " + q(root() / "sc")), 1,
                  want);
  EXPECT_FALSE(fs::exists(root() / "tr"));
  EXPECT_FALSE(fs::exists(root() / "sc" / "summary.json"));
}

TEST_F(Inputs, SynthNamesAnUnknownLayoutAsItsOption) {
  expect_one_line(run("synth --layout nosuch --out " + q(root() / "s")), 2,
                  "synth: --layout 'nosuch' is not one of vocaset, vocaset-original, biwi, esd, ljspeech");
  expect_one_line(run("synth --layout vocasett --out " + q(root() / "s")), 2,
                  "synth: --layout 'vocasett' is not one of vocaset, vocaset-original, biwi, esd, ljspeech (did you "
                  "mean vocaset?)");
  expect_one_line(run("synth --layout esd --subjects 11 --out " + q(root() / "s")), 2,
                  "synth: --subjects 11 is more than ESD's 10 English speakers (0011-0020)");
  EXPECT_FALSE(fs::exists(root() / "s"));
}

#ifdef TB_WITH_MODEL
// A checkpoint as `talkbench checkpoint` writes it, with one metadata value replaced.
fs::path checkpoint_with(const fs::path& ck, const fs::path& out, const std::string& key, const std::string& value) {
  const SafeTensors st = SafeTensors::read(ck);
  std::vector<std::pair<std::string, NdArray>> tensors;
  for (const auto& t : st.tensors()) tensors.emplace_back(t.name, st.tensor(t.name));
  std::map<std::string, std::string> meta = st.metadata();
  meta[key] = value;
  write_safetensors(out, tensors, meta);
  return out;
}
#endif

// inspect CK: the tensors (name, dtype, shape) and the metadata, from the
// header (no libtorch); a downloaded checkpoint with 70,000 nested '[' in its
// metadata (once SIGSEGV in score --pred model: and infer) is one line.
TEST_F(Inputs, CheckpointsAreInspectedAndHostileMetadataIsOneLine) {
#ifndef TB_WITH_MODEL
  GTEST_SKIP() << "built without the model (TB_BUILD_MODEL=OFF)";
#else
  const fs::path ck = root() / "small.safetensors";
  ASSERT_EQ(run("checkpoint --config small --seed 1 --out " + q(ck)).exit_code, 0);
  auto r = run("inspect --json " + q(ck));
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["format"], "safetensors");
  EXPECT_EQ(j["checkpoint"]["config"], "small");
  EXPECT_EQ(j["checkpoint"]["status"], "untrained");
  EXPECT_EQ(j["metadata"]["talkbench.config"]["name"], "small");
  EXPECT_EQ(j["metadata"]["talkbench.provenance"]["seed"], "1");
  std::uint64_t params = 0;
  for (const auto& t : j["tensors"]) {
    EXPECT_EQ(t["dtype"], "F32") << t;
    std::uint64_t n = 1;
    for (const auto& d : t["shape"]) n *= d.get<std::uint64_t>();
    params += n;
  }
  EXPECT_EQ(j["parameters"], params);
  EXPECT_EQ(j["tensors"].size(), SafeTensors::read(ck).tensors().size());
  r = run("inspect " + q(ck));
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_NE(r.out.find("  checkpoint:\n"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("    config: small\n"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find(fmt::format("  tensors: {} item(s)\n", j["tensors"].size())), std::string::npos) << r.out;
  const nlohmann::json& first = j["tensors"][0];
  EXPECT_NE(r.out.find(fmt::format("    - {} F32 {}\n", first["name"].get<std::string>(), first["shape"].dump())),
            std::string::npos)
      << r.out;

  const std::string deep(70000, '[');
  const fs::path bad_config = checkpoint_with(ck, root() / "deep_config.safetensors", "talkbench.config", deep);
  const fs::path bad_training = checkpoint_with(ck, root() / "deep_training.safetensors", "talkbench.training", deep);
  const std::string wav = q(corpus() / "wav" / "FaceTalk_190101_10017_TA_sentence01.wav");
  const std::string tg = q(corpus() / "alignments" / "FaceTalk_190101_10017_TA_sentence01.TextGrid");
  const std::string too_deep = ": byte 128: arrays and objects nest deeper than 128 levels";
  for (const auto& [file, key] : {std::pair{bad_config, "talkbench.config"}, std::pair{bad_training, "talkbench.training"}}) {
    SCOPED_TRACE(key);
    expect_one_line(run("infer --checkpoint " + q(file) + " --audio " + wav + " --alignment " + tg + " --template " +
                        q((corpus() / "templates.pkl").string() + ":FaceTalk_190101_10017_TA") + " --out " +
                        q(root() / "inf")),
                    1, file.string() + ": " + key + too_deep);
    expect_one_line(run("score --dataset vocaset:" + q(corpus()) + " --pred model:" + q(file) + " --metrics d_ver --out " +
                        q(root() / "run_deep")),
                    1, file.string() + ": " + key + too_deep, /*prefix=*/true);
  }
  // inspect shows such a file, the problem named.
  r = run("inspect --json " + q(bad_config));
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_EQ(nlohmann::json::parse(r.out)["problems"][0], bad_config.string() + ": metadata talkbench.config" + too_deep);
  // So is a configuration file given to checkpoint --config.
  testing::write_bytes(root() / "deep.json", deep);
  expect_one_line(run("checkpoint --config " + q(root() / "deep.json") + " --out " + q(root() / "x.safetensors")), 1,
                  (root() / "deep.json").string() + too_deep, /*prefix=*/true);
#endif
}

}  // namespace
}  // namespace tb
