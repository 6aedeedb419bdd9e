#include <cstdlib>
#include <cstring>
#include <fstream>

#include <gtest/gtest.h>

#include "core/error.h"
#include "datasets/dataset.h"
#include "datasets/formats/npy.h"
#include "datasets/formats/textgrid.h"
#include "tests/datasets/corpus_writers.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

namespace fs = std::filesystem;
using testing::TempDir;

const std::vector<std::string> kSubjects = {"FaceTalk_170728_03272_TA", "FaceTalk_170904_00128_TA"};

const SkippedItem* find_skip(const Dataset& ds, const std::string& item_part, const std::string& reason_part) {
  for (const SkippedItem& s : ds.skipped()) {
    if (s.item.find(item_part) != std::string::npos && s.reason.find(reason_part) != std::string::npos) return &s;
  }
  return nullptr;
}

TEST(Vocaset, ProcessedReadsBackAt30Fps) {
  TempDir dir;
  const auto corpus = testing::make_tiny_vocaset(kSubjects, 3, 1);
  testing::write_vocaset_processed(dir.path(), corpus);
  const auto ds = open_dataset("vocaset", dir.path());
  EXPECT_EQ(ds->layout(), "vocaset");
  EXPECT_EQ(ds->fps(), 30.0);
  EXPECT_EQ(ds->units(), "m");
  EXPECT_EQ(ds->vertices_per_frame(), 5023);
  ASSERT_EQ(ds->list().size(), 6u);
  EXPECT_TRUE(ds->skipped().empty());
  const SampleInfo& info = ds->list()[1];
  EXPECT_EQ(info.id, "FaceTalk_170728_03272_TA_sentence02");
  EXPECT_EQ(info.subject, "FaceTalk_170728_03272_TA");
  EXPECT_EQ(info.sentence, "sentence02");
  EXPECT_EQ(info.sentence_number, 2);
  const testing::TinySequence& seq = corpus.sequences[1];
  ASSERT_EQ(seq.frames60, 9);
  EXPECT_EQ(info.frames, 5);  // frames 0, 2, 4, 6, 8
  EXPECT_DOUBLE_EQ(info.duration_s, 5.0 / 30.0);
  const Sample s = ds->load(info);
  ASSERT_EQ(s.vertices.frames(), 5);
  EXPECT_EQ(s.vertices.fps(), 30.0);
  for (std::int64_t t = 0; t < 5; ++t) {
    EXPECT_EQ(s.vertices.at(t, 0, 0), static_cast<float>(2 * t));
    EXPECT_EQ(s.vertices.at(t, 100, 1), seq.verts[static_cast<std::size_t>((2 * t * 5023 + 100) * 3 + 1)]);
  }
  EXPECT_EQ(s.audio.sample_rate_hz, 16000);
  EXPECT_EQ(s.audio.frames(), static_cast<std::int64_t>(seq.audio.size()));
  ASSERT_EQ(s.template_v3.size(), 5023u * 3);
  EXPECT_FLOAT_EQ(s.template_v3[7], corpus.templates.at(kSubjects[0])[7]);
  EXPECT_FALSE(s.alignment.has_value());
  EXPECT_EQ(s.normalisation, "");
}

TEST(Vocaset, Fps60KeepsEveryFrameAndOtherRatesAreRefused) {
  TempDir dir;
  const auto corpus = testing::make_tiny_vocaset({kSubjects[0]}, 1, 2);
  testing::write_vocaset_processed(dir.path(), corpus);
  DatasetOptions o;
  o.fps = 60;
  const auto ds = open_dataset("vocaset", dir.path(), o);
  const Sample s = ds->load(ds->list().at(0));
  EXPECT_EQ(s.vertices.frames(), 6);
  EXPECT_EQ(s.vertices.fps(), 60.0);
  EXPECT_EQ(s.vertices.at(5, 0, 0), 5.0f);
  o.fps = 25;
  EXPECT_THROW(open_dataset("vocaset", dir.path(), o), ConfigError);
  o.fps = 20;  // 60 / 3
  EXPECT_EQ(open_dataset("vocaset", dir.path(), o)->list().at(0).frames, 2);
}

void expect_same_datasets(const Dataset& a, const Dataset& b) {
  ASSERT_EQ(a.list().size(), b.list().size());
  for (std::size_t i = 0; i < a.list().size(); ++i) {
    const SampleInfo& ia = a.list()[i];
    const SampleInfo& ib = b.list()[i];
    EXPECT_EQ(ia.id, ib.id);
    EXPECT_EQ(ia.subject, ib.subject);
    EXPECT_EQ(ia.sentence_number, ib.sentence_number);
    EXPECT_EQ(ia.frames, ib.frames);
    const Sample sa = a.load(ia);
    const Sample sb = b.load(ib);
    ASSERT_EQ(sa.vertices.frames(), sb.vertices.frames()) << ia.id;
    ASSERT_EQ(sa.vertices.size(), sb.vertices.size());
    EXPECT_EQ(std::memcmp(sa.vertices.data(), sb.vertices.data(), sa.vertices.size() * sizeof(float)), 0) << ia.id;
    EXPECT_EQ(sa.vertices.fps(), sb.vertices.fps());
    EXPECT_EQ(sa.template_v3, sb.template_v3);
    EXPECT_EQ(sa.audio.sample_rate_hz, sb.audio.sample_rate_hz);
    ASSERT_EQ(sa.audio.samples.size(), sb.audio.samples.size());
    for (std::size_t k = 0; k < sa.audio.samples.size(); ++k)
      ASSERT_NEAR(sa.audio.samples[k], sb.audio.samples[k], 1.0 / 16384) << ia.id << " sample " << k;
  }
}

TEST(Vocaset, BothLayoutsGiveIdenticalSequences) {
  TempDir dir;
  const auto corpus = testing::make_tiny_vocaset(kSubjects, 3, 3, 22000);
  testing::write_vocaset_processed(dir / "processed", corpus);
  testing::write_vocaset_original(dir / "original", corpus);
  EXPECT_EQ(detect_layout(dir / "processed"), "vocaset");
  EXPECT_EQ(detect_layout(dir / "original"), "vocaset-original");
  for (double fps : {30.0, 60.0}) {
    DatasetOptions o;
    o.fps = fps;
    const auto p = open_dataset("vocaset", dir / "processed", o);
    const auto q = open_dataset("vocaset-original", dir / "original", o);
    EXPECT_TRUE(q->skipped().empty());
    expect_same_datasets(*p, *q);
  }
}

TEST(Vocaset, OriginalOrdersFramesByIndexNotPickleOrder) {
  TempDir dir;
  const auto corpus = testing::make_tiny_vocaset(kSubjects, 2, 4);
  testing::write_vocaset_original(dir.path(), corpus);
  DatasetOptions o;
  o.fps = 60;
  const auto ds = open_dataset("vocaset-original", dir.path(), o);
  ASSERT_EQ(ds->list().size(), 4u);
  for (std::size_t k = 0; k < 4; ++k) {
    const Sample s = ds->load(ds->list()[k]);
    const testing::TinySequence& seq = corpus.sequences[k];
    ASSERT_EQ(s.vertices.frames(), seq.frames60);
    for (std::int64_t t = 0; t < seq.frames60; ++t) EXPECT_EQ(s.vertices.at(t, 0, 0), static_cast<float>(t));
    EXPECT_EQ(std::memcmp(s.vertices.data(), seq.verts.data(), seq.verts.size() * sizeof(float)), 0);
    // Sample rate from the pickle, int16 scaled by 1/32768.
    EXPECT_EQ(s.audio.sample_rate_hz, 16000);
    EXPECT_FLOAT_EQ(s.audio.samples.at(3), seq.audio[3] / 32768.0f);
  }
}

TEST(Vocaset, ProcessedSkipsBadItemsAndNamesThem) {
  TempDir dir;
  const auto corpus = testing::make_tiny_vocaset(kSubjects, 3, 5);
  testing::write_vocaset_processed(dir.path(), corpus);
  const std::string s0 = "FaceTalk_170728_03272_TA_sentence";
  fs::remove(dir / ("wav/" + s0 + "01.wav"));
  testing::write_bytes(dir / ("vertices_npy/" + s0 + "02.npy"), "\x93NUMPY garbage");
  write_wav(dir / ("wav/" + s0 + "03.wav"), testing::tone(5.0, 16000));  // vertices last 0.2 s
  testing::write_bytes(dir / "vertices_npy/not_a_sequence.npy", "x");
  std::vector<float> small(3 * 10, 0.0f);
  write_npy(dir / "vertices_npy/FaceTalk_170904_00128_TA_sentence09.npy", small.data(), {1, 30});
  const auto ds = open_dataset("vocaset", dir.path());
  EXPECT_EQ(ds->list().size(), 3u);
  EXPECT_EQ(ds->skipped().size(), 5u);
  EXPECT_NE(find_skip(*ds, s0 + "01", "missing wav"), nullptr);
  EXPECT_NE(find_skip(*ds, s0 + "02", "unreadable npy"), nullptr);
  EXPECT_NE(find_skip(*ds, s0 + "03", "length mismatch"), nullptr);
  EXPECT_NE(find_skip(*ds, "not_a_sequence", "<subject>_sentenceNN"), nullptr);
  EXPECT_NE(find_skip(*ds, "sentence09", "shape"), nullptr);
  SampleInfo bad;
  bad.id = s0 + "01";
  bad.subject = kSubjects[0];
  try {
    ds->load(bad);
    FAIL() << "expected DatasetError";
  } catch (const DatasetError& e) {
    EXPECT_NE(std::string(e.what()).find(bad.id), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("missing wav"), std::string::npos);
  }
  // Disabling the length check keeps sentence03.
  DatasetOptions o;
  o.max_length_mismatch_s = -1;
  EXPECT_EQ(open_dataset("vocaset", dir.path(), o)->list().size(), 4u);
}

TEST(Vocaset, OriginalSkipsBadItems) {
  TempDir dir;
  auto corpus = testing::make_tiny_vocaset({kSubjects[0]}, 2, 6);
  testing::write_vocaset_original(dir.path(), corpus);
  // Rewrite the index: sentence01 points past data_verts, sentence03 has audio only.
  const Pickle audio = read_pickle(dir / "raw_audio_fixed.pkl");
  PyDict subj = audio.value.dict()[0].second.dict();
  subj.emplace_back(testing::py_str("sentence03"), subj[0].second);
  write_pickle(dir / "raw_audio_fixed.pkl", testing::py_dict({{testing::py_str(kSubjects[0]), PyValue{subj}}}));
  const Pickle index = read_pickle(dir / "subj_seq_to_idx.pkl");
  PyDict seqs = index.value.dict()[0].second.dict();
  seqs[0].second = testing::py_dict({{testing::py_int(0), testing::py_int(0)}, {testing::py_int(1), testing::py_int(999999)}});
  write_pickle(dir / "subj_seq_to_idx.pkl", testing::py_dict({{testing::py_str(kSubjects[0]), PyValue{seqs}}}));
  const auto ds = open_dataset("vocaset-original", dir.path());
  ASSERT_EQ(ds->list().size(), 1u);
  EXPECT_EQ(ds->list()[0].sentence, "sentence02");
  EXPECT_NE(find_skip(*ds, "sentence01", "outside data_verts.npy"), nullptr);
  EXPECT_NE(find_skip(*ds, "sentence03", "no frames in subj_seq_to_idx.pkl"), nullptr);
  fs::remove(dir / "templates.pkl");
  EXPECT_THROW(open_dataset("vocaset-original", dir.path()), DatasetError);
}

TEST(Vocaset, AlignmentIsReadWhenPresent) {
  TempDir dir;
  const auto corpus = testing::make_tiny_vocaset({kSubjects[0]}, 2, 7);
  testing::write_vocaset_processed(dir.path(), corpus);
  Alignment a;
  a.words = {{0.0, 0.1, "mama"}};
  a.phones = {{0.0, 0.05, "M"}, {0.05, 0.1, "AA1"}};
  fs::create_directories(dir / "alignments");
  write_textgrid(dir / "alignments" / "FaceTalk_170728_03272_TA_sentence01.TextGrid", from_alignment(a, 0.1));
  const auto ds = open_dataset("vocaset", dir.path());
  const Sample s1 = ds->load(ds->list()[0]);
  ASSERT_TRUE(s1.alignment.has_value());
  ASSERT_EQ(s1.alignment->phones.size(), 2u);
  EXPECT_EQ(s1.alignment->phones[0].label, "M");
  EXPECT_DOUBLE_EQ(s1.alignment->phones[1].end_s, 0.1);
  EXPECT_FALSE(ds->load(ds->list()[1]).alignment.has_value());
  // Another folder through the options.
  DatasetOptions o;
  o.alignments_dir = dir / "elsewhere";
  EXPECT_FALSE(open_dataset("vocaset", dir.path(), o)->load(ds->list()[0]).alignment.has_value());
}

// A (N, 5023, 3) float32 npy header for a file of N frames, padded to 64 bytes.
std::string npy_header(std::int64_t n) {
  std::string dict = "{'descr': '<f4', 'fortran_order': False, 'shape': (" + std::to_string(n) + ", 5023, 3), }";
  while ((10 + dict.size() + 1) % 64 != 0) dict += ' ';
  dict += '\n';
  std::string h = "\x93NUMPY";
  h += '\x01';
  h += '\x00';
  h += static_cast<char>(dict.size() & 0xFF);
  h += static_cast<char>(dict.size() >> 8);
  return h + dict;
}

TEST(Vocaset, OriginalDataVertsIsReadByTheRowsOfTheSample) {
  TempDir dir;
  const std::int64_t n = 5000;  // 301 MB, sparse
  const std::string header = npy_header(n);
  const std::uintmax_t size = header.size() + static_cast<std::uintmax_t>(n) * 5023 * 3 * 4;
  {
    std::ofstream out(dir / "data_verts.npy", std::ios::binary);
    out << header;
  }
  fs::resize_file(dir / "data_verts.npy", size);
  const std::string subject = kSubjects[0];
  PyDict frames;
  for (int f = 0; f < 120; ++f) frames.emplace_back(testing::py_int(f), testing::py_int(3000 + f));
  write_pickle(dir / "subj_seq_to_idx.pkl",
               testing::py_dict({{testing::py_str(subject), testing::py_dict({{testing::py_str("sentence01"), PyValue{frames}}})}}));
  std::vector<std::int16_t> audio(32000, 0);
  write_pickle(dir / "raw_audio_fixed.pkl",
               testing::py_dict({{testing::py_str(subject),
                                  testing::py_dict({{testing::py_str("sentence01"),
                                                     testing::py_dict({{testing::py_str("audio"), testing::py_array(testing::int16_array(audio))},
                                                                       {testing::py_str("sample_rate"), testing::py_int(16000)}})}})}}));
  write_pickle(dir / "templates.pkl",
               testing::py_dict({{testing::py_str(subject),
                                  testing::py_array(NdArray::from_vector<double>(std::vector<double>(5023 * 3, 0.0), {5023, 3}))}}));
  const std::size_t before = testing::resident_bytes();
  DatasetOptions o;
  o.fps = 60;
  const auto ds = open_dataset("vocaset-original", dir.path(), o);
  ASSERT_EQ(ds->list().size(), 1u);
  const Sample s = ds->load(ds->list()[0]);
  EXPECT_EQ(s.vertices.frames(), 120);
  EXPECT_FALSE(s.vertices.is_view());  // the rows are read into the sequence's own buffer, never mapped
  // What was read: the sample's rows (120 x 5023 x 3 float32), the index and the templates.
  ASSERT_EQ(s.inputs.size(), 3u);
  EXPECT_EQ(s.inputs[0].bytes, 120u * 5023 * 3 * 4);
  EXPECT_NE(s.inputs[0].path.find("data_verts.npy[rows of "), std::string::npos) << s.inputs[0].path;
  EXPECT_EQ(s.inputs[0].xxh3, xxh3_64(s.vertices.data(), s.vertices.size() * 4));
  EXPECT_EQ(s.inputs[1], digest_file(dir / "subj_seq_to_idx.pkl"));
  EXPECT_EQ(s.inputs[2], digest_file(dir / "templates.pkl"));
  double sum = 0;
  for (std::size_t i = 0; i < s.vertices.size(); ++i) sum += s.vertices.data()[i];
  EXPECT_EQ(sum, 0.0);
  const std::size_t after = testing::resident_bytes();
  RecordProperty("resident_growth_bytes", std::to_string(after - std::min(after, before)));
  EXPECT_LT(after - std::min(after, before), size / 8) << "resident growth " << (after - before) << " bytes for a "
                                                      << size << "-byte file";
}

TEST(Vocaset, ReadsFilesWrittenByNumpyAndPickle) {
  if (std::system("/usr/bin/python3 -c 'import numpy' > /dev/null 2>&1") != 0) GTEST_SKIP() << "no python3 with numpy";
  TempDir dir;
  const std::string cmd = "/usr/bin/python3 " + testing::fixture("make_dataset_fixtures.py").string() + " " + dir.path().string();
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  EXPECT_EQ(detect_layout(dir / "original"), "vocaset-original");
  DatasetOptions o;
  o.fps = 60;
  const auto q = open_dataset("vocaset-original", dir / "original", o);
  const auto p = open_dataset("vocaset", dir / "processed", o);
  EXPECT_TRUE(q->skipped().empty());
  EXPECT_TRUE(p->skipped().empty());
  ASSERT_EQ(q->list().size(), 4u);
  const Sample s = q->load(q->list()[3]);
  EXPECT_EQ(s.vertices.frames(), 13);
  for (std::int64_t t = 0; t < 13; ++t) EXPECT_EQ(s.vertices.at(t, 0, 0), static_cast<float>(t));
  EXPECT_EQ(s.audio.sample_rate_hz, 22000);
  expect_same_datasets(*p, *q);
}

}  // namespace
}  // namespace tb
