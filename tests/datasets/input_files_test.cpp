// Dataset folders holding a FIFO (named pipe) where a data file belongs. The
// rule: a FIFO where an item's file belongs (an npy, a wav, an ESD wav, a
// BIWI frame or template) skips that item with the reason, the one line
// every reader gives ("x: is a FIFO (named pipe), not a regular file;
// talkbench reads only regular files"); a FIFO where a file the whole layout
// needs belongs (templates.pkl, data_verts.npy, metadata.csv) stops the open
// with that line. A FIFO is never taken for a missing file, and nothing
// blocks on one.

#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.h"
#include "datasets/dataset.h"
#include "datasets/formats/wav.h"
#include "datasets/inspect_dir.h"
#include "tests/datasets/corpus_writers.h"
#include "tests/formats/fifo_test_util.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

namespace fs = std::filesystem;
using testing::make_fifo;
using testing::returns_without_blocking;
using testing::TempDir;

const std::vector<std::string> kFifoSubjects = {"FaceTalk_170728_03272_TA", "FaceTalk_170904_00128_TA"};

std::string refusal(const fs::path& p) {
  return p.string() + ": is a FIFO (named pipe), not a regular file; talkbench reads only regular files";
}

// "item: reason" of every skipped item, one a line.
std::string skipped_text(const Dataset& ds) {
  std::string all;
  for (const SkippedItem& s : ds.skipped()) all += s.item + ": " + s.reason + "\n";
  return all;
}

// The message of the Error `f` throws; "(no error)" when it throws none.
template <class F>
std::string error_of(F f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(InputFiles, FifosInAProcessedFolderSkipTheirItemsWithTheReason) {
  TempDir dir;
  testing::write_vocaset_processed(dir.path(), testing::make_tiny_vocaset(kFifoSubjects, 2, 3));
  const std::string s0 = kFifoSubjects[0] + "_sentence";
  const fs::path npy = make_fifo(dir / "vertices_npy" / (kFifoSubjects[1] + "_sentence05.npy"));
  fs::remove(dir / "wav" / (s0 + "02.wav"));
  const fs::path wav = make_fifo(dir / "wav" / (s0 + "02.wav"));
  const fs::path tg = make_fifo(dir / "alignments" / (s0 + "01.TextGrid"));
  std::unique_ptr<Dataset> ds;
  ASSERT_TRUE(returns_without_blocking({npy, wav, tg}, [&] { ds = open_dataset("vocaset", dir.path()); }));
  const std::string all = skipped_text(*ds);
  EXPECT_NE(all.find(npy.string() + ": unreadable npy: " + refusal(npy)), std::string::npos) << all;
  EXPECT_NE(all.find("unreadable wav: " + refusal(wav)), std::string::npos) << all;
  EXPECT_EQ(ds->skipped().size(), 2u) << all;
  EXPECT_EQ(ds->list().size(), 3u);
  // The alignment is the sample's own problem: the sample loads, the refusal is its alignment error.
  ASSERT_EQ(ds->list().front().id, s0 + "01");
  Sample s;
  ASSERT_TRUE(returns_without_blocking(tg, [&] { s = ds->load(ds->list().front()); }));
  EXPECT_FALSE(s.alignment.has_value());
  EXPECT_EQ(s.alignment_error, refusal(tg));

  // inspect DIR lists the same skips and returns.
  nlohmann::json j;
  ASSERT_TRUE(returns_without_blocking({npy, wav}, [&] { j = inspect_dataset(dir.path()); }));
  EXPECT_EQ(j["sequences"], 3);
  EXPECT_NE(j["skipped"].dump().find("is a FIFO (named pipe)"), std::string::npos) << j["skipped"].dump();

  // Scoring reads no audio: the FIFO wav is kept, with a note saying why it is unreadable.
  DatasetOptions no_audio;
  no_audio.load_audio = false;
  ASSERT_TRUE(returns_without_blocking({npy, wav}, [&] { ds = open_dataset("vocaset", dir.path(), no_audio); }));
  EXPECT_EQ(ds->list().size(), 4u);
  ASSERT_EQ(ds->notes().size(), 1u);
  EXPECT_NE(ds->notes()[0].reason.find("unreadable wav: " + refusal(wav)), std::string::npos) << ds->notes()[0].reason;
}

TEST(InputFiles, AFifoAsAFileTheLayoutNeedsStopsTheOpenInOneLine) {
  TempDir dir;
  testing::write_vocaset_processed(dir / "processed", testing::make_tiny_vocaset(kFifoSubjects, 1, 3));
  fs::remove(dir / "processed" / "templates.pkl");
  const fs::path templates = make_fifo(dir / "processed" / "templates.pkl");
  std::string message;
  ASSERT_TRUE(returns_without_blocking(
      templates, [&] { message = error_of([&] { open_dataset("vocaset", dir / "processed"); }); }));
  EXPECT_EQ(message, refusal(templates));

  testing::write_vocaset_original(dir / "original", testing::make_tiny_vocaset(kFifoSubjects, 1, 3));
  fs::remove(dir / "original" / "data_verts.npy");
  const fs::path verts = make_fifo(dir / "original" / "data_verts.npy");
  ASSERT_TRUE(returns_without_blocking(verts, [&] { message = detect_layout(dir / "original"); }));
  EXPECT_EQ(message, "vocaset-original");  // found by its files, then refused by its reader
  ASSERT_TRUE(returns_without_blocking(
      verts, [&] { message = error_of([&] { open_dataset("vocaset-original", dir / "original"); }); }));
  EXPECT_EQ(message, refusal(verts));

  fs::create_directories(dir / "lj" / "wavs");
  const fs::path csv = make_fifo(dir / "lj" / "metadata.csv");
  ASSERT_TRUE(returns_without_blocking(csv, [&] { message = error_of([&] { open_dataset("ljspeech", dir / "lj"); }); }));
  EXPECT_EQ(message, refusal(csv));
}

TEST(InputFiles, FifosInAudioOnlyLayoutsSkipTheirItemsWithTheReason) {
  TempDir dir;
  // LJSpeech: a FIFO wav.
  testing::write_bytes(dir / "lj" / "metadata.csv", "LJ001-0001|a|a\nLJ001-0002|b|b\n");
  fs::create_directories(dir / "lj" / "wavs");
  write_wav(dir / "lj" / "wavs" / "LJ001-0001.wav", testing::tone(0.05, 22050));
  const fs::path lj_wav = make_fifo(dir / "lj" / "wavs" / "LJ001-0002.wav");
  std::unique_ptr<Dataset> ds;
  ASSERT_TRUE(returns_without_blocking(lj_wav, [&] { ds = open_dataset("ljspeech", dir / "lj"); }));
  EXPECT_EQ(ds->list().size(), 1u);
  EXPECT_EQ(skipped_text(*ds), "LJ001-0002: " + refusal(lj_wav) + "\n");
  nlohmann::json j;
  ASSERT_TRUE(returns_without_blocking(lj_wav, [&] { j = inspect_dataset(dir / "lj"); }));
  EXPECT_EQ(j["sequences"], 1);

  // ESD: a FIFO transcript (that speaker skipped) and a FIFO wav (that line skipped, once).
  testing::write_bytes(dir / "esd" / "0011" / "0011.txt", "0011_000001\ta\tNeutral\n0011_000002\tb\tNeutral\n");
  fs::create_directories(dir / "esd" / "0011" / "Neutral" / "train");
  write_wav(dir / "esd" / "0011" / "Neutral" / "train" / "0011_000001.wav", testing::tone(0.05, 16000));
  const fs::path esd_wav = make_fifo(dir / "esd" / "0011" / "Neutral" / "train" / "0011_000002.wav");
  const fs::path esd_txt = make_fifo(dir / "esd" / "0012" / "0012.txt");
  ASSERT_TRUE(returns_without_blocking({esd_wav, esd_txt}, [&] { ds = open_dataset("esd", dir / "esd"); }));
  EXPECT_EQ(ds->list().size(), 1u);
  EXPECT_EQ(skipped_text(*ds), esd_wav.string() + ": " + refusal(esd_wav) + "\n" + esd_txt.string() + ": " +
                                   refusal(esd_txt) + "\n");
}

}  // namespace
}  // namespace tb
