#include <algorithm>
#include <random>
#include <set>

#include <gtest/gtest.h>

#include "core/atomic_file.h"
#include "core/error.h"
#include "datasets/dataset.h"
#include "datasets/loader_common.h"
#include "datasets/split.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

// A dataset that is only a list, for split arithmetic.
class FakeDataset final : public Dataset {
 public:
  explicit FakeDataset(std::vector<SampleInfo> list) : list_(std::move(list)) {}
  std::string layout() const override { return "fake"; }
  const std::filesystem::path& root() const override { return root_; }
  const std::vector<SampleInfo>& list() const override { return list_; }
  Sample load(const SampleInfo&) const override { throw DatasetError("fake"); }
  const std::vector<SkippedItem>& skipped() const override { return skipped_; }
  double fps() const override { return 0; }
  std::string units() const override { return ""; }
  std::int64_t vertices_per_frame() const override { return 0; }

 private:
  std::filesystem::path root_;
  std::vector<SampleInfo> list_;
  std::vector<SkippedItem> skipped_;
};

const std::vector<std::string> kFaceFormerTrain = {
    "FaceTalk_170728_03272_TA", "FaceTalk_170904_00128_TA", "FaceTalk_170725_00137_TA", "FaceTalk_170915_00223_TA",
    "FaceTalk_170811_03274_TA", "FaceTalk_170913_03279_TA", "FaceTalk_170904_03276_TA", "FaceTalk_170912_03278_TA"};
const std::vector<std::string> kFaceFormerVal = {"FaceTalk_170811_03275_TA", "FaceTalk_170908_03277_TA"};
const std::vector<std::string> kFaceFormerTest = {"FaceTalk_170809_00138_TA", "FaceTalk_170731_00024_TA"};

FakeDataset vocaset_like() {
  std::vector<std::string> subjects = kFaceFormerTrain;
  subjects.insert(subjects.end(), kFaceFormerVal.begin(), kFaceFormerVal.end());
  subjects.insert(subjects.end(), kFaceFormerTest.begin(), kFaceFormerTest.end());
  std::sort(subjects.begin(), subjects.end());
  std::vector<SampleInfo> list;
  for (const auto& s : subjects) {
    for (int q = 1; q <= 40; ++q) {
      SampleInfo i;
      i.subject = s;
      i.sentence_number = q;
      i.sentence = vocaset_sequence_id("", q).substr(1);
      i.id = vocaset_sequence_id(s, q);
      list.push_back(i);
    }
  }
  return FakeDataset(list);
}

std::vector<std::string> subjects_of(const std::vector<SplitRule>& rules) {
  std::vector<std::string> out;
  for (const auto& r : rules) out.push_back(r.subject);
  return out;
}

TEST(Split, FaceFormerListsAreExact) {
  const Split s = load_split("vocaset-faceformer");
  EXPECT_EQ(subjects_of(s.train), kFaceFormerTrain);
  EXPECT_EQ(subjects_of(s.val), kFaceFormerVal);
  EXPECT_EQ(subjects_of(s.test), kFaceFormerTest);
  for (const auto& r : s.train) EXPECT_EQ(std::make_pair(r.first_sentence, r.last_sentence), std::make_pair(1, 40));
  for (const auto& r : s.val) EXPECT_EQ(std::make_pair(r.first_sentence, r.last_sentence), std::make_pair(21, 40));
  for (const auto& r : s.test) EXPECT_EQ(std::make_pair(r.first_sentence, r.last_sentence), std::make_pair(21, 40));
  const FakeDataset ds = vocaset_like();
  EXPECT_EQ(select(ds, s, SplitPart::kTrain).size(), 320u);
  const auto val = select(ds, s, SplitPart::kVal);
  ASSERT_EQ(val.size(), 40u);
  EXPECT_EQ(val.front().sentence_number, 21);
  EXPECT_EQ(select(ds, s, SplitPart::kTest).size(), 40u);
  EXPECT_EQ(condition_subjects(ds, s), kFaceFormerTrain);  // train order, not sorted
}

TEST(Split, BiwiTestAAndB) {
  std::vector<SampleInfo> list;
  for (const char* s : {"F1", "F2", "F3", "F4", "F5", "F6", "F7", "F8", "M1", "M2", "M3", "M4", "M5", "M6"}) {
    for (int q = 1; q <= 40; ++q) {
      SampleInfo i;
      i.subject = s;
      i.sentence_number = q;
      i.id = biwi_sequence_id(s, q);
      list.push_back(i);
    }
  }
  const FakeDataset ds(list);
  const Split a = load_split("biwi-test-a");
  const Split b = load_split("biwi-test-b");
  const std::vector<std::string> train = {"F2", "F3", "F4", "M3", "M4", "M5"};
  EXPECT_EQ(subjects_of(a.test), train);
  EXPECT_EQ(subjects_of(b.test), (std::vector<std::string>{"F1", "F5", "F6", "F7", "F8", "M1", "M2", "M6"}));
  const auto ta = select(ds, a, SplitPart::kTest);
  EXPECT_EQ(ta.size(), 24u);
  for (const auto& i : ta) EXPECT_GE(i.sentence_number, 37);
  EXPECT_EQ(select(ds, b, SplitPart::kTest).size(), 32u);
  EXPECT_EQ(select(ds, a, SplitPart::kTrain).size(), 6u * 32);
  EXPECT_EQ(select(ds, a, SplitPart::kVal).size(), 6u * 4);
  EXPECT_EQ(condition_subjects(ds, a), train);
  EXPECT_EQ(condition_subjects(ds, b), train);
}

TEST(Split, NamesAndErrors) {
  const auto names = split_names();
  for (const char* n : {"all", "biwi-test-a", "biwi-test-b", "esd-default", "ljspeech-2k", "vocaset-faceformer",
                        "vocaset-paper-80-10-10"})
    EXPECT_NE(std::find(names.begin(), names.end(), n), names.end()) << n;
  for (const auto& n : names) EXPECT_EQ(load_split(n).name, n);
  try {
    load_split("vocaset-facefromer");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("closest: vocaset-faceformer"), std::string::npos) << e.what();
  }
  EXPECT_THROW(load_split("ratio:80-10"), ConfigError);
  EXPECT_THROW(load_split("ratio:80-10-20"), ConfigError);
  EXPECT_THROW(load_split("ratio:80-10-10:sed=1"), ConfigError);
  EXPECT_THROW(load_split("ratio:80-x-10"), ConfigError);
  EXPECT_THROW(parse_split_json("{\"name\": \"x\"}", "t"), ConfigError);
  EXPECT_THROW(parse_split_json("{\"name\": \"x\", \"train\": [{\"subject\": 3}]}", "t"), ConfigError);
  EXPECT_THROW(parse_split_json("{\"name\": \"x\", \"train\": [{\"sentences\": [5, 1]}]}", "t"), ConfigError);
  EXPECT_THROW(parse_split_json("{\"name\": \"x\", \"trian\": []}", "t"), ConfigError);
  EXPECT_THROW(parse_split_json("not json", "t"), ConfigError);
  // 70,000 nested '[' (once SIGSEGV in the parser's recursion): one line naming the split and the byte.
  try {
    parse_split_json("{\"name\": \"x\", \"train\": " + std::string(70000, '['), "split deep");
    FAIL() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_STREQ(e.what(), "split deep: byte 150: arrays and objects nest deeper than 128 levels");
  }
  EXPECT_EQ(parse_split_part("evaluation"), SplitPart::kVal);
  EXPECT_THROW(parse_split_part("dev"), ConfigError);
  const Split r = load_split("ratio:70-20-10:seed=9:n=50");
  EXPECT_EQ(r.ratio, (std::vector<int>{70, 20, 10}));
  EXPECT_EQ(r.seed, 9u);
  EXPECT_EQ(r.sample, 50);
}

TEST(Split, EmbeddedCopiesMatchTheJsonFiles) {
  const std::filesystem::path dir = testing::source_dir() / "datasets" / "splits";
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    if (e.path().extension() != ".json") continue;
    ++files;
    const std::string name = e.path().stem().string();
    const Split disk = parse_split_json(read_file(e.path()), e.path().string());
    const Split embedded = load_split(name);
    EXPECT_EQ(disk.name, name);
    EXPECT_EQ(embedded.description, disk.description) << name;
    EXPECT_EQ(subjects_of(embedded.train), subjects_of(disk.train)) << name;
    EXPECT_EQ(subjects_of(embedded.test), subjects_of(disk.test)) << name;
    EXPECT_EQ(embedded.ratio, disk.ratio) << name;
  }
  EXPECT_EQ(files + 1, static_cast<int>(split_names().size()));  // + "all"
}

// Values from tests/datasets/shuffle_reference.py, an independent Python
// MT19937-64 and Fisher-Yates.
TEST(Split, SeededShuffleMatchesTheReference) {
  std::mt19937_64 engine;  // the standard pins the 10000th output for seed 5489
  engine.discard(9999);
  EXPECT_EQ(engine(), 9981545732273789042ull);
  std::vector<std::size_t> a(10);
  for (std::size_t i = 0; i < a.size(); ++i) a[i] = i;
  auto b = a;
  seeded_shuffle(a, 0);
  EXPECT_EQ(a, (std::vector<std::size_t>{7, 2, 0, 8, 3, 9, 6, 1, 5, 4}));
  seeded_shuffle(b, 7);
  EXPECT_EQ(b, (std::vector<std::size_t>{0, 7, 4, 9, 3, 1, 2, 8, 6, 5}));
}

FakeDataset ljspeech_like() {
  std::vector<SampleInfo> list;
  for (int i = 0; i < 13100; ++i) {
    SampleInfo s;
    s.subject = "LJ";
    s.id = s.sentence = "clip" + std::to_string(100000 + i);
    list.push_back(s);
  }
  return FakeDataset(list);
}

TEST(Split, LjSpeech2kIsASeeded2000ClipSampleSplit801010) {
  const FakeDataset ds = ljspeech_like();
  const Split s = load_split("ljspeech-2k");
  const auto train = select(ds, s, SplitPart::kTrain);
  const auto val = select(ds, s, SplitPart::kVal);
  const auto test = select(ds, s, SplitPart::kTest);
  EXPECT_EQ(train.size(), 1600u);
  EXPECT_EQ(val.size(), 200u);
  EXPECT_EQ(test.size(), 200u);
  std::set<std::string> ids;
  for (const auto* part : {&train, &val, &test})
    for (const auto& i : *part) ids.insert(i.id);
  EXPECT_EQ(ids.size(), 2000u);
  // Positions in list() order, from the Python reference.
  const auto pos = [](const SampleInfo& i) { return std::stoi(i.id.substr(4)) - 100000; };
  EXPECT_EQ(pos(train[0]), 18);
  EXPECT_EQ(pos(train[4]), 43);
  EXPECT_EQ(pos(val[0]), 37);
  EXPECT_EQ(pos(val[4]), 424);
  EXPECT_EQ(pos(test[0]), 142);
  EXPECT_EQ(pos(test[4]), 427);
  // Deterministic; another seed gives another sample.
  EXPECT_EQ(select(ds, load_split("ljspeech-2k"), SplitPart::kTest)[17].id, test[17].id);
  const auto other = select(ds, load_split("ratio:80-10-10:seed=1:n=2000"), SplitPart::kTest);
  EXPECT_EQ(other.size(), 200u);
  EXPECT_NE(other[0].id, test[0].id);
  const auto same = select(ds, load_split("ratio:80-10-10:seed=0:n=2000"), SplitPart::kTest);
  EXPECT_EQ(same[0].id, test[0].id);
}

TEST(Split, PaperRatioAndAllAndOnTheFlyRatio) {
  const FakeDataset ds = vocaset_like();
  const Split p = load_split("vocaset-paper-80-10-10");
  EXPECT_EQ(select(ds, p, SplitPart::kTrain).size(), 384u);  // 480 * 0.8
  EXPECT_EQ(select(ds, p, SplitPart::kVal).size(), 48u);
  EXPECT_EQ(select(ds, p, SplitPart::kTest).size(), 48u);
  EXPECT_EQ(condition_subjects(ds, p).size(), 12u);
  EXPECT_EQ(condition_subjects(ds, p)[0], "FaceTalk_170728_03272_TA");
  const Split all = load_split("all");
  EXPECT_EQ(select(ds, all, SplitPart::kTest).size(), 480u);
  const auto cond = condition_subjects(ds, all);
  EXPECT_EQ(cond.size(), 12u);
  EXPECT_TRUE(std::is_sorted(cond.begin(), cond.end()));  // list() order
  // 7 items, 80-10-10: floor(5.6) = 5 train, floor(0.7) = 0 val, 2 test.
  std::vector<SampleInfo> seven(ds.list().begin(), ds.list().begin() + 7);
  const FakeDataset small(seven);
  const Split r = load_split("ratio:80-10-10");
  EXPECT_EQ(select(small, r, SplitPart::kTrain).size(), 5u);
  EXPECT_EQ(select(small, r, SplitPart::kVal).size(), 0u);
  EXPECT_EQ(select(small, r, SplitPart::kTest).size(), 2u);
}

// sentences:...: whole sentences held out for every subject, so no
// validation sentence is spoken by anyone in training.
TEST(Split, SentencesHoldsOutWholeSentencesForEverySubject) {
  const FakeDataset ds = vocaset_like();  // 12 subjects x 40 sentences
  const Split s = load_split("sentences:train=1-30:val=31-32,40:test=33-35");
  EXPECT_EQ(s.name, "sentences:train=1-30:val=31-32,40:test=33-35");
  const auto train = select(ds, s, SplitPart::kTrain), val = select(ds, s, SplitPart::kVal),
             test = select(ds, s, SplitPart::kTest);
  EXPECT_EQ(train.size(), 12u * 30);
  EXPECT_EQ(val.size(), 12u * 3);
  EXPECT_EQ(test.size(), 12u * 3);
  std::set<int> train_sentences, val_sentences;
  std::set<std::string> val_subjects;
  for (const auto& i : train) train_sentences.insert(i.sentence_number);
  for (const auto& i : val) {
    val_sentences.insert(i.sentence_number);
    val_subjects.insert(i.subject);
  }
  EXPECT_EQ(val_sentences, (std::set<int>{31, 32, 40}));
  EXPECT_EQ(val_subjects.size(), 12u);  // every subject, seen in training
  for (int n : val_sentences) EXPECT_EQ(train_sentences.count(n), 0u) << n;
  EXPECT_EQ(condition_subjects(ds, s).size(), 12u);
  EXPECT_TRUE(part_may_hold(s, SplitPart::kVal, val.front()));
  EXPECT_FALSE(part_may_hold(s, SplitPart::kVal, train.front()));
  // Test may be left out; a single number is a range of one.
  const Split t = load_split("sentences:train=1-39:val=40");
  EXPECT_EQ(select(ds, t, SplitPart::kVal).size(), 12u);
  EXPECT_TRUE(select(ds, t, SplitPart::kTest).empty());
  for (const std::string bad : {"sentences:", "sentences:train=1-5", "sentences:val=1-5", "sentences:train=1-5:val=5-6",
                                "sentences:train=5-1:val=6", "sentences:train=0-3:val=4", "sentences:train=1-3:val=x",
                                "sentences:train=1-3:val=4:tset=5", "sentences:train=1-3:train=4:val=5",
                                "sentences:train=1-3:val=4-", "sentences:train=1-3:val=4:test=2"}) {
    EXPECT_THROW(load_split(bad), ConfigError) << bad;
  }
  try {
    load_split("sentences:train=1-5:val=5-6");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("sentence 5 is in both train and val"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace tb
