// A layout added from outside datasets/: a tiny loader and one row of the
// layout table (register_layout), and nothing else. It is detected, opened
// through a spec, listed, loaded, inspected and split by its own default
// split, as a built-in layout is.
//
// The toy layout: <root>/toy.list (its signature) and clips/<subj>_tNN.wav,
// audio only; ids "<subj>_tNN" from (subject, sentence number).

#include <algorithm>
#include <optional>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "core/error.h"
#include "datasets/dataset.h"
#include "datasets/inspect_dir.h"
#include "datasets/split.h"
#include "tests/datasets/corpus_writers.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

namespace fs = std::filesystem;
using testing::TempDir;

std::string toy_id(const std::string& subject, int sentence) { return fmt::format("{}_t{:02d}", subject, sentence); }

std::optional<SequenceName> parse_toy_id(const std::string& id) {
  const std::size_t at = id.rfind("_t");
  if (at == std::string::npos || at == 0 || id.size() != at + 4) return std::nullopt;
  const std::string digits = id.substr(at + 2);
  if (!std::all_of(digits.begin(), digits.end(), [](char c) { return c >= '0' && c <= '9'; })) return std::nullopt;
  return SequenceName{id.substr(0, at), "t" + digits, std::stoi(digits)};
}

fs::path toy_wav(const fs::path& root, const SampleInfo& info) { return root / "clips" / (info.id + ".wav"); }

// The loader: every clips/*.wav whose name parses, in (subject, sentence) order.
class ToyDataset final : public Dataset {
 public:
  explicit ToyDataset(fs::path root) : root_(std::move(root)) {
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(root_ / "clips", ec)) {
      const std::optional<SequenceName> n = parse_toy_id(e.path().stem().string());
      if (e.path().extension() != ".wav" || !n) {
        skipped_.push_back({e.path().filename().string(), "not <subj>_tNN.wav"});
        continue;
      }
      SampleInfo info;
      info.id = e.path().stem().string();
      info.subject = n->subject;
      info.sentence = n->sentence;
      info.sentence_number = n->number;
      list_.push_back(info);
    }
    TB_CHECK(!ec, DatasetError, "{}: no clips/ folder (a toy folder holds toy.list and clips/)", root_.string());
    std::sort(list_.begin(), list_.end(), [](const SampleInfo& a, const SampleInfo& b) { return a.id < b.id; });
  }
  std::string layout() const override { return "toy"; }
  const fs::path& root() const override { return root_; }
  const std::vector<SampleInfo>& list() const override { return list_; }
  Sample load(const SampleInfo& info) const override {
    Sample s;
    s.info = info;
    s.audio = read_wav(toy_wav(root_, info));
    return s;
  }
  const std::vector<SkippedItem>& skipped() const override { return skipped_; }
  double fps() const override { return 0.0; }
  std::string units() const override { return ""; }
  std::int64_t vertices_per_frame() const override { return 0; }

 private:
  fs::path root_;
  std::vector<SampleInfo> list_;
  std::vector<SkippedItem> skipped_;
};

// The one row.
LayoutEntry toy_row() {
  return {"toy",
          [](const fs::path& root, const DatasetOptions&) { return std::make_unique<ToyDataset>(root); },
          [](const fs::path& root) { return fs::exists(root / "toy.list"); },
          "toy.list",
          toy_id,
          parse_toy_id,
          "sentences:train=1-2:val=3",
          false,
          toy_wav};
}

// Registers the toy row for one test and removes it afterwards, so the other
// tests of this binary see the built-in table.
class ToyLayout : public ::testing::Test {
 protected:
  void SetUp() override { register_layout(toy_row()); }
  void TearDown() override { unregister_layout("toy"); }

  // Subjects A and B, sentences 1-3, 0.5 s each at 16 kHz, and a stray file.
  void write_corpus() {
    fs::create_directories(dir_ / "clips");
    testing::write_bytes(dir_ / "toy.list", "A B\n");
    for (const char* subject : {"A", "B"}) {
      for (int k = 1; k <= 3; ++k) write_wav(dir_ / "clips" / (toy_id(subject, k) + ".wav"), testing::tone(0.5, 16000));
    }
    testing::write_bytes(dir_ / "clips" / "notes.txt", "stray");
  }
  TempDir dir_;
};

TEST_F(ToyLayout, IsDetectedOpenedListedLoadedAndSplitByItsDefault) {
  write_corpus();
  EXPECT_EQ(layout_names().back(), "toy");
  EXPECT_NO_THROW(check_layout_name("toy"));
  EXPECT_EQ(detect_layout(dir_.path()), "toy");

  const std::unique_ptr<Dataset> ds = open_dataset(parse_dataset_spec(dir_.path().string()));
  EXPECT_EQ(ds->layout(), "toy");
  ASSERT_EQ(ds->list().size(), 6u);
  EXPECT_EQ(ds->list()[0].id, "A_t01");
  EXPECT_EQ(ds->list()[5].id, "B_t03");
  EXPECT_EQ(ds->list()[4].sentence_number, 2);
  ASSERT_EQ(ds->skipped().size(), 1u);
  EXPECT_EQ(ds->skipped()[0].item, "notes.txt");
  const Sample s = ds->load(ds->list()[1]);
  EXPECT_EQ(s.info.id, "A_t02");
  EXPECT_EQ(s.audio.sample_rate_hz, 16000);
  EXPECT_EQ(s.audio.frames(), 8000);
  EXPECT_EQ(open_dataset(parse_dataset_spec("toy:" + dir_.path().string()))->list().size(), 6u);

  // The row's id scheme, default split and wav path, as the rest of the tree reads them.
  EXPECT_EQ(sequence_id("toy", "B", 3), "B_t03");
  EXPECT_EQ(find_layout("toy").parse_id("A_t02")->number, 2);
  EXPECT_EQ(default_split("toy", ds.get()), "sentences:train=1-2:val=3");
  const Split split = load_split(default_split("toy"));
  std::vector<std::string> train, val;
  for (const SampleInfo& i : select(*ds, split, SplitPart::kTrain)) train.push_back(i.id);
  for (const SampleInfo& i : select(*ds, split, SplitPart::kVal)) val.push_back(i.id);
  EXPECT_EQ(train, (std::vector<std::string>{"A_t01", "A_t02", "B_t01", "B_t02"}));
  EXPECT_EQ(val, (std::vector<std::string>{"A_t03", "B_t03"}));
  EXPECT_TRUE(select(*ds, split, SplitPart::kTest).empty());
  const nlohmann::json j = inspect_dataset(dir_.path());  // durations from the wav headers at wav_path
  EXPECT_EQ(j["layout"], "toy");
  EXPECT_EQ(j["sequences"], 6);
  EXPECT_EQ(j["subjects"], 2);
  EXPECT_DOUBLE_EQ(j["duration_s"].get<double>(), 3.0);
}

TEST_F(ToyLayout, DetectionIsLastAndItsSignatureIsNamed) {
  // A folder of another layout is still that layout: the toy row is asked last.
  testing::write_bytes(dir_ / "metadata.csv", "LJ001-0001|a|a\n");
  fs::create_directories(dir_ / "wavs");
  testing::write_bytes(dir_ / "toy.list", "");
  EXPECT_EQ(detect_layout(dir_.path()), "ljspeech");
  TempDir empty;
  try {
    detect_layout(empty.path());
    FAIL() << "no error";
  } catch (const DatasetError& e) {
    EXPECT_NE(std::string(e.what()).find("metadata.csv + wavs/ (ljspeech), toy.list (toy)"), std::string::npos)
        << e.what();
  }
  EXPECT_THROW(register_layout(toy_row()), ConfigError);  // the name is taken
  LayoutEntry nameless = toy_row();
  nameless.name = "";
  EXPECT_THROW(register_layout(nameless), ConfigError);
  EXPECT_THROW(sequence_id("esd", "0011", 1), ConfigError);  // a row without an id scheme
}

TEST(ToyLayoutGone, UnregisteredTheTableIsTheBuiltInOne) {
  register_layout(toy_row());
  EXPECT_EQ(layout_names().size(), 7u);
  unregister_layout("toy");
  EXPECT_EQ(layout_names().size(), 6u);
  EXPECT_THROW(check_layout_name("toy"), ConfigError);
  EXPECT_THROW(find_layout("toy"), ConfigError);
  EXPECT_EQ(default_split("esd"), "esd-default");
  EXPECT_EQ(default_split("biwi"), "ratio:80-10-10");
  EXPECT_EQ(default_split("vocaset"), "vocaset-paper-80-10-10");
  EXPECT_EQ(find_layout("biwi-raw").sequence_id("F2", 37), "F2_e37");
  SampleInfo clip;
  clip.id = "LJ001-0001";
  EXPECT_EQ(find_layout("ljspeech").wav_path("/d", clip), fs::path("/d/wavs/LJ001-0001.wav"));
  EXPECT_FALSE(find_layout("vocaset-original").wav_path);  // its audio is in a pickle
}

}  // namespace
}  // namespace tb
