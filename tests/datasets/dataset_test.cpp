#include <functional>
#include <set>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.h"
#include "datasets/dataset.h"
#include "datasets/inspect_dir.h"
#include "datasets/loader_common.h"
#include "tests/datasets/corpus_writers.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

namespace fs = std::filesystem;
using testing::TempDir;

TEST(SequenceIds, FormatAndParseFromTheRight) {
  EXPECT_EQ(vocaset_sequence_id("FaceTalk_170728_03272_TA", 1), "FaceTalk_170728_03272_TA_sentence01");
  EXPECT_EQ(biwi_sequence_id("F2", 37), "F2_e37");
  EXPECT_EQ(sequence_id("vocaset-original", "S", 40), "S_sentence40");
  EXPECT_EQ(sequence_id("biwi-raw", "M1", 5), "M1_e05");
  EXPECT_THROW(sequence_id("esd", "0011", 1), ConfigError);
  const auto v = parse_vocaset_id("FaceTalk_170728_03272_TA_sentence01");
  ASSERT_TRUE(v);
  EXPECT_EQ(v->subject, "FaceTalk_170728_03272_TA");
  EXPECT_EQ(v->sentence, "sentence01");
  EXPECT_EQ(v->number, 1);
  const auto b = parse_biwi_id("my_subj_e12");
  ASSERT_TRUE(b);
  EXPECT_EQ(b->subject, "my_subj");
  EXPECT_EQ(b->number, 12);
  EXPECT_FALSE(parse_vocaset_id("sentence01"));
  EXPECT_FALSE(parse_vocaset_id("S_sentence"));
  EXPECT_FALSE(parse_vocaset_id("S_sentence1x"));
  EXPECT_FALSE(parse_biwi_id("F2_x01"));
  EXPECT_EQ(trailing_number("frame_012"), 12);
  EXPECT_FALSE(trailing_number("frame_"));
}

TEST(Layouts, DetectAndOpenRefuseClearly) {
  TempDir dir;
  try {
    detect_layout(dir.path());
    FAIL();
  } catch (const DatasetError& e) {
    EXPECT_NE(std::string(e.what()).find("metadata.csv"), std::string::npos);
  }
  EXPECT_THROW(open_dataset("vocaset", dir.path()), DatasetError);
  EXPECT_THROW(open_dataset("biwi-raw", dir.path()), DatasetError);
  EXPECT_THROW(open_dataset("ljspeech", dir.path()), DatasetError);
  EXPECT_THROW(open_dataset("esd", dir.path()), DatasetError);
  EXPECT_THROW(open_dataset("vocaset-original", dir.path()), DatasetError);
  EXPECT_THROW(open_dataset("vocaset", dir / "absent"), DatasetError);
  EXPECT_THROW(open_dataset("voca", dir.path()), ConfigError);
  // A typo is named, with the closest layout, before the folder is looked at.
  for (const auto& open : std::vector<std::function<void()>>{[] { check_layout_name("vocasett"); },
                                                             [] { open_dataset("vocasett", "/nonexistent"); }}) {
    try {
      open();
      FAIL() << "no error";
    } catch (const ConfigError& e) {
      EXPECT_STREQ(e.what(), "unknown layout 'vocasett' (did you mean vocaset?); known layouts: vocaset-original, "
                             "vocaset, biwi, biwi-raw, esd, ljspeech");
    }
  }
  for (const auto& name : layout_names()) EXPECT_NO_THROW(check_layout_name(name));
  DatasetOptions o;
  o.fps = -1;
  EXPECT_THROW(o.check(), ConfigError);
  EXPECT_EQ(layout_names().size(), 6u);
}

TEST(DatasetSpecs, LayoutColonFolderOrAFolderAlone) {
  const DatasetSpec a = parse_dataset_spec("vocaset:/data/v");
  EXPECT_EQ(a.layout, "vocaset");
  EXPECT_EQ(a.dir, "/data/v");
  // A colon after a '/' belongs to the folder's name; so does one at the start.
  const DatasetSpec b = parse_dataset_spec("/data/a:b");
  EXPECT_EQ(b.layout, "");
  EXPECT_EQ(b.dir, "/data/a:b");
  EXPECT_EQ(parse_dataset_spec(":x").dir, ":x");
  EXPECT_EQ(parse_dataset_spec("biwi:rel/dir").dir, "rel/dir");
  try {
    parse_dataset_spec("vocasett:/data/v");
    FAIL() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("did you mean vocaset?"), std::string::npos) << e.what();
  }
  // The layout left out is detected from the folder, given or not.
  TempDir dir;
  testing::write_vocaset_processed(dir.path(), testing::make_tiny_vocaset({"FaceTalk_A"}, 2, 1));
  EXPECT_EQ(resolved_layout({"", dir.path()}), "vocaset");
  EXPECT_EQ(resolved_layout({"biwi", dir.path()}), "biwi");  // given: not looked at
  EXPECT_EQ(open_dataset(DatasetSpec{"", dir.path()})->list().size(), open_dataset("vocaset", dir.path())->list().size());
  EXPECT_THROW(resolved_layout({"", dir / "absent"}), DatasetError);
}

TEST(WavInfo, HeaderOnlyMatchesTheWriter) {
  TempDir dir;
  write_wav(dir / "a.wav", testing::tone(0.5, 22050));
  const WavInfo w = read_wav_info(dir / "a.wav");
  EXPECT_EQ(w.sample_rate_hz, 22050);
  EXPECT_EQ(w.channels, 1);
  EXPECT_EQ(w.bits_per_sample, 16);
  EXPECT_EQ(w.frames, 11025);
  EXPECT_DOUBLE_EQ(w.duration_s(), 0.5);
  testing::write_bytes(dir / "b.wav", "RIFF\x10\x00\x00\x00WAVEjunk");
  EXPECT_THROW(read_wav_info(dir / "b.wav"), FormatError);
  testing::write_bytes(dir / "c.wav", "RIFX");
  EXPECT_THROW(read_wav_info(dir / "c.wav"), FormatError);
  EXPECT_THROW(read_wav_info(dir / "absent.wav"), IoError);
}

TEST(InspectDataset, ShapeAndCountsFromHeaders) {
  TempDir dir;
  const auto corpus = testing::make_tiny_vocaset({"FaceTalk_170728_03272_TA", "FaceTalk_170904_00128_TA"}, 2, 9);
  testing::write_vocaset_processed(dir.path(), corpus);
  fs::remove(dir / "wav" / "FaceTalk_170904_00128_TA_sentence02.wav");
  const nlohmann::json j = inspect_dataset(dir.path());
  std::set<std::string> keys;
  for (auto it = j.begin(); it != j.end(); ++it) keys.insert(it.key());
  EXPECT_EQ(keys, (std::set<std::string>{"layout", "subjects", "sequences", "frames", "duration_s", "skipped"}));
  EXPECT_EQ(j["layout"], "vocaset");
  EXPECT_EQ(j["subjects"], 2);
  EXPECT_EQ(j["sequences"], 3);
  // 60 fps lengths 6, 9, 10 (the fourth, 13, is skipped) -> 3 + 5 + 5 frames at 30 fps.
  EXPECT_EQ(j["frames"], 13);
  EXPECT_NEAR(j["duration_s"].get<double>(), 13.0 / 30.0, 1e-12);
  ASSERT_EQ(j["skipped"].size(), 1u);
  EXPECT_NE(j["skipped"][0]["item"].get<std::string>().find("FaceTalk_170904_00128_TA_sentence02"), std::string::npos);
  EXPECT_NE(j["skipped"][0]["reason"].get<std::string>().find("missing wav"), std::string::npos);
}

TEST(InspectDataset, AudioOnlyLayoutsSumWavDurations) {
  TempDir dir;
  testing::write_bytes(dir / "metadata.csv", "LJ001-0001|a|a\nLJ001-0002|b|b\n");
  fs::create_directories(dir / "wavs");
  write_wav(dir / "wavs" / "LJ001-0001.wav", testing::tone(0.5, 22050));
  write_wav(dir / "wavs" / "LJ001-0002.wav", testing::tone(0.25, 22050));
  const nlohmann::json j = inspect_dataset(dir.path());
  EXPECT_EQ(j["layout"], "ljspeech");
  EXPECT_EQ(j["subjects"], 1);
  EXPECT_EQ(j["sequences"], 2);
  EXPECT_EQ(j["frames"], 0);
  EXPECT_NEAR(j["duration_s"].get<double>(), (11025.0 + 5513.0) / 22050.0, 1e-12);  // 5512.5 rounds up
  EXPECT_TRUE(j["skipped"].is_array());
  EXPECT_TRUE(j["skipped"].empty());
  EXPECT_THROW(inspect_dataset(dir / "wavs"), DatasetError);
}

}  // namespace
}  // namespace tb
