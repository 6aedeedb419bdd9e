// score --shard I/N and merge (evaluation/shard.h): the partition, and a run
// cut into shards and merged against the same run on one machine, with
// skipped sequences, NaN predictions, several conditions, a killed shard and
// shards that do not belong together.

#include "evaluation/shard.h"
#include "evaluation/summary.h"

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <functional>
#include <set>
#include <string>
#include <tuple>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "core/atomic_file.h"
#include "core/error.h"
#include "datasets/dataset.h"
#include "datasets/formats/npy.h"
#include "datasets/synth/synth.h"
#include "evaluation/result_cache.h"
#include "evaluation/run_dir.h"
#include "evaluation/score.h"
#include "reports/report_html.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

SampleInfo sample(const std::string& id, std::int64_t frames) {
  SampleInfo s;
  s.id = id;
  s.frames = frames;
  return s;
}

TEST(ShardPartition, CoversEverySequenceOnceBalancedByFramesTheSameEveryTime) {
  std::vector<SampleInfo> samples;
  for (int i = 0; i < 23; ++i) samples.push_back(sample(fmt::format("s{:02d}", i), 40 + (i * 37) % 113));
  for (int count : {1, 2, 3, 4, 7}) {
    const std::vector<int> a = shard_assignment(samples, count);
    EXPECT_EQ(a, shard_assignment(samples, count));  // deterministic
    std::vector<std::int64_t> load(static_cast<std::size_t>(count), 0);
    std::int64_t longest = 0;
    for (std::size_t i = 0; i < samples.size(); ++i) {
      ASSERT_GE(a[i], 1);
      ASSERT_LE(a[i], count);
      load[static_cast<std::size_t>(a[i] - 1)] += samples[i].frames;
      longest = std::max(longest, samples[i].frames);
    }
    const auto [lo, hi] = std::minmax_element(load.begin(), load.end());
    EXPECT_LE(*hi - *lo, longest) << count << " shards";
    // shard_samples: the union of the parts is the split, each in the split's order.
    std::multiset<std::string> seen;
    for (int k = 1; k <= count; ++k) {
      const auto part = shard_samples(samples, {k, count});
      for (std::size_t j = 1; j < part.size(); ++j) EXPECT_LT(part[j - 1].id, part[j].id);
      for (const auto& s : part) seen.insert(s.id);
    }
    EXPECT_EQ(seen.size(), samples.size());
    EXPECT_EQ(std::set<std::string>(seen.begin(), seen.end()).size(), samples.size());
  }
  // More shards than sequences: some shards are empty, none holds two.
  const std::vector<int> a = shard_assignment({sample("a", 5), sample("b", 9)}, 4);
  EXPECT_EQ(a, (std::vector<int>{2, 1}));
}

TEST(ShardPartition, TheSpecIsIOfNAndABadOneIsNamed) {
  const ShardSpec s = parse_shard_spec("2/4");
  EXPECT_EQ(s.index, 2);
  EXPECT_EQ(s.count, 4);
  for (const std::string bad : {"0/4", "5/4", "2", "a/b", "2/0", "-1/3", "1/99999", "2/4/1", ""}) {
    try {
      parse_shard_spec(bad);
      ADD_FAILURE() << bad;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("--shard " + bad + ":"), std::string::npos) << e.what();
    }
  }
}

TEST(ShardPartition, FirstJsonDifferenceNamesThePath) {
  EXPECT_EQ(first_json_difference(json{{"a", 1}}, json{{"a", 1}}), "");
  EXPECT_EQ(first_json_difference(json{{"a", {{"b", {1, 2}}}}}, json{{"a", {{"b", {1, 3}}}}}), "a.b[1]: 2 vs 3");
  EXPECT_EQ(first_json_difference(json{{"a", 1}}, json::object()), "a: 1 vs absent");
  EXPECT_EQ(first_json_difference(json{1, 2}, json{1}), "(top): 2 item(s) vs 1");
  EXPECT_EQ(first_json_difference(json::parse("[8, 2.5]"), json{8, 2.5}), "");  // unsigned and signed 8 agree
  EXPECT_EQ(first_json_difference(json{{"a", 1}}, json{{"a", "1"}}), "a: 1 vs \"1\"");
}

// A corpus of 3 subjects x 3 sentences and methods whose outcomes differ by
// sequence: shifted, one NaN sequence, one missing file, two conditions.
class ShardRun : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir();
    SynthOptions o;
    o.layout = "vocaset";
    o.subjects = 3;
    o.sentences = 3;
    o.seed = 11;
    o.progress = false;
    write_synthetic_corpus(o, corpus());
    DatasetOptions d;
    d.load_audio = false;
    const auto ds = open_dataset("vocaset", corpus(), d);
    std::vector<SampleInfo> infos = ds->list();
    std::vector<std::string> subjects;
    for (const auto& info : infos)
      if (std::find(subjects.begin(), subjects.end(), info.subject) == subjects.end()) subjects.push_back(info.subject);
    for (std::size_t i = 0; i < infos.size(); ++i) {
      const VertexSequence gt = ds->load(infos[i]).vertices.copy();
      auto write = [&](const std::string& method, const std::string& cond, float dx, bool nan) {
        VertexSequence p = gt.copy();
        float* x = p.mutable_data();
        for (std::size_t k = 0; k < p.size(); k += 3) x[k] = nan && k < 30 ? std::nanf("") : x[k] + dx;
        const fs::path dir = root() / method;
        fs::create_directories(dir);
        write_npy(dir / fmt::format("{}_condition_{}.npy", infos[i].id, cond), p.data(),
                  {p.frames(), p.vertices() * 3});
      };
      // A: every sequence, two conditions (greedy picks the better).
      write("A", subjects[0], 0.001f * static_cast<float>(i % 3 + 1), false);
      write("A", subjects[1], 0.002f, false);
      // B: NaN in sequence 4, sequence 7 missing.
      if (i != 7) write("B", subjects[0], 0.0015f, i == 4);
    }
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static fs::path root() { return dir_->path(); }
  static fs::path corpus() { return dir_->path() / "corpus"; }

  static ScoreOptions options(const fs::path& out, const std::string& identity = "greedy") {
    ScoreOptions o;
    o.layout = "vocaset";
    o.dataset_dir = corpus();
    o.preds = {parse_pred_spec("faceformer:" + (root() / "A").string() + "=A"),
               parse_pred_spec("faceformer:" + (root() / "B").string() + "=B")};
    o.identity = parse_identity(identity);
    o.bootstrap_resamples = 300;
    o.out = out;
    o.quiet = true;
    o.threads = 2;
    return o;
  }

  // Runs the shards of `o` into out/shards/<i>; returns their folders.
  static std::vector<fs::path> run_shards(ScoreOptions o, const fs::path& out, int count) {
    std::vector<fs::path> dirs;
    for (int i = 1; i <= count; ++i) {
      o.shard = {i, count};
      o.out = out / "shards" / std::to_string(i);
      o.threads = i % 2 + 1;
      score_run(o);
      dirs.push_back(o.out);
    }
    return dirs;
  }

  static ScoreResult merge(const std::vector<fs::path>& dirs, const fs::path& out) {
    MergeOptions m;
    m.shards = dirs;
    m.out = out;
    m.quiet = true;
    return merge_runs(m);
  }

  // Everything of two run folders that a single machine and a merge must
  // write alike: the tables, metrics.csv, every map, summary.json but for
  // timings, resume counts, provenance and the merge's own list of shards.
  static void expect_same_run(const fs::path& a, const fs::path& b) {
    for (const char* f : {"metrics.csv", "tables.md", "tables.csv", "tables.tex", "maps/meta.json",
                          "maps/gt_variation.npy", "maps/A.npy", "maps/B.npy", "maps/template.ply"}) {
      if (!fs::exists(a / f)) continue;
      EXPECT_EQ(read_file(a / f), read_file(b / f)) << f;
    }
    for (const auto& e : fs::recursive_directory_iterator(a / "maps")) {
      if (!e.is_regular_file()) continue;
      const fs::path rel = fs::relative(e.path(), a);
      EXPECT_TRUE(fs::exists(b / rel)) << rel;
      if (fs::exists(b / rel)) {
        EXPECT_EQ(read_file(e.path()), read_file(b / rel)) << rel;
      }
    }
    json sa = json::parse(read_file(a / "summary.json")), sb = json::parse(read_file(b / "summary.json"));
    for (json* s : {&sa, &sb}) {
      s->erase("provenance");
      (*s)["run"].erase("timing_s");
      (*s)["run"].erase("resume");
      (*s)["run"].erase("merged_from");
    }
    EXPECT_EQ(first_json_difference(sa, sb), "");
  }

  static testing::TempDir* dir_;
};

testing::TempDir* ShardRun::dir_ = nullptr;

TEST_F(ShardRun, ThreeShardsMergedEqualOneMachineBitForBit) {
  const fs::path single = root() / "single1", sharded = root() / "sharded1";
  ScoreOptions o = options(single);
  const ScoreResult one = score_run(o);
  write_run_reports(single, one.summary);
  const auto dirs = run_shards(options(single), sharded, 3);
  // A shard writes its part and shard.json, never tables.
  EXPECT_TRUE(fs::exists(dirs[0] / "shard.json"));
  EXPECT_FALSE(fs::exists(dirs[0] / "summary.json"));
  const ScoreResult merged = merge(dirs, sharded);
  write_run_reports(sharded, merged.summary);
  EXPECT_EQ(merged.sequences, one.sequences);
  expect_same_run(single, sharded);
  // The skips are there, in the split's order, as one machine lists them.
  EXPECT_EQ(merged.summary["methods"]["B"]["skipped"], one.summary["methods"]["B"]["skipped"]);
  EXPECT_GE(one.summary["methods"]["B"]["skipped"].size(), 2u);
  EXPECT_EQ(merged.summary["run"]["merged_from"].size(), 3u);
  // A second merge into the same folder writes the same.
  const std::string before = read_file(sharded / "metrics.csv");
  merge(dirs, sharded);
  EXPECT_EQ(read_file(sharded / "metrics.csv"), before);
}

TEST_F(ShardRun, IdentityAllAndMoreShardsThanSequencesMergeAlike) {
  const fs::path single = root() / "single2", sharded = root() / "sharded2";
  const ScoreResult one = score_run(options(single, "all"));
  write_run_reports(single, one.summary);
  auto dirs = run_shards(options(single, "all"), sharded, 12);  // 9 sequences: 3 shards are empty
  const ScoreResult merged = merge({sharded}, sharded);  // the run folder stands for its shards/
  write_run_reports(sharded, merged.summary);
  expect_same_run(single, sharded);
}

TEST_F(ShardRun, AKilledShardIsNamedWithItsSequencesAndARerunCompletesTheRun) {
  const fs::path single = root() / "single3", sharded = root() / "sharded3";
  const ScoreResult one = score_run(options(single));
  write_run_reports(single, one.summary);
  ScoreOptions o = options(single);
  std::vector<fs::path> dirs;
  for (int i = 1; i <= 3; ++i) dirs.push_back(sharded / "shards" / std::to_string(i));
  for (int i : {1, 3}) {
    o.shard = {i, 3};
    o.out = dirs[static_cast<std::size_t>(i - 1)];
    score_run(o);
  }
  // Shard 2 killed (SIGKILL) after one sequence.
  o.shard = {2, 3};
  o.out = dirs[1];
  o.threads = 1;
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    setenv("TB_SCORE_KILL_AFTER", "1", 1);
    try {
      score_run(o);
    } catch (...) {
    }
    _exit(0);
  }
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL);
  const auto part = shard_samples(open_dataset("vocaset", corpus(), {})->list(), {2, 3});
  try {
    merge(dirs, sharded);
    ADD_FAILURE() << "merged with a killed shard";
  } catch (const DatasetError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(fmt::format("{} of the split's 9 sequences are missing", part.size())), std::string::npos)
        << what;
    EXPECT_NE(what.find("shard 2/3 (" + dirs[1].string() + "), which did not finish"), std::string::npos) << what;
    for (const auto& s : part) EXPECT_NE(what.find(s.id), std::string::npos) << s.id;
  }
  EXPECT_FALSE(fs::exists(sharded / "summary.json"));
  // Left out: named as the shard that should have scored them.
  try {
    merge({dirs[0], dirs[2]}, sharded);
    ADD_FAILURE();
  } catch (const DatasetError& e) {
    EXPECT_NE(std::string(e.what()).find("shard 2/3, not among the folders given"), std::string::npos) << e.what();
  }
  // Rerunning only shard 2 resumes it; the merge is then the single run.
  score_run(o);
  const ScoreResult merged = merge(dirs, sharded);
  write_run_reports(sharded, merged.summary);
  expect_same_run(single, sharded);
}

TEST_F(ShardRun, ShardsOfDifferentRunsDoubledOnesAndChangedResultsAreRefused) {
  const fs::path base = root() / "mixed";
  const auto dirs = run_shards(options(base), base / "a", 2);
  // Another metric list: named with both files and the first difference.
  ScoreOptions other = options(base);
  other.metrics = "d_ver,d_lmk";
  other.shard = {2, 2};
  other.out = base / "other2";
  score_run(other);
  try {
    merge({dirs[0], other.out}, base / "m");
    ADD_FAILURE();
  } catch (const ConfigError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("are shards of different runs; first difference: config.metrics"), std::string::npos) << what;
    EXPECT_NE(what.find((other.out / "shard.json").string()), std::string::npos) << what;
  }
  // Another bootstrap seed changes the numbers too.
  other = options(base);
  other.seed = 7;
  other.shard = {2, 2};
  other.out = base / "seed2";
  score_run(other);
  EXPECT_THROW(merge({dirs[0], other.out}, base / "m"), ConfigError);
  // Shard 1 of 2 and shard 1 of 3 overlap: doubled sequences are listed.
  ScoreOptions three = options(base);
  three.shard = {1, 3};
  three.out = base / "three1";
  score_run(three);
  try {
    merge({dirs[0], dirs[1], three.out}, base / "m");
    ADD_FAILURE();
  } catch (const DatasetError& e) {
    EXPECT_NE(std::string(e.what()).find("are in two shards"), std::string::npos) << e.what();
  }
  EXPECT_THROW(merge({dirs[0], dirs[0], dirs[1]}, base / "m"), ConfigError);  // given twice
  // A result changed after the shard finished.
  json man = json::parse(read_file(dirs[0] / "shard.json"));
  const std::string rel = man["outcomes"][0]["entries"][0]["result"].get<std::string>();
  testing::write_bytes(dirs[0] / rel, "{}");
  try {
    merge(dirs, base / "m");
    ADD_FAILURE();
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("was edited or damaged after the shard finished"), std::string::npos)
        << e.what();
  }
  // A damaged manifest is a FormatError naming it.
  testing::write_bytes(dirs[1] / "shard.json", "{\"format\": ");
  EXPECT_THROW(merge(dirs, base / "m"), FormatError);
}

// Flips one bit in the middle of a file, its size kept.
void flip_a_bit(const fs::path& file) {
  std::string bytes = read_file(file);
  bytes[bytes.size() / 2] ^= 1;
  testing::write_bytes(file, bytes);
}

// A result's number edited (the file still valid JSON), a map cut short, a
// ground-truth map cut short: a resumed score scores that sequence again and
// says so; a merge refuses the shard naming the file and the shard to rerun,
// and after that rerun merges what one machine writes.
TEST_F(ShardRun, AnEditedResultOrACutMapIsScoredAgainOnResumeAndRefusedByMerge) {
  const fs::path single = root() / "edited_single";
  const ScoreResult one = score_run(options(single));
  write_run_reports(single, one.summary);
  const json methods = one.summary["methods"];
  const RunDir run(single);
  const std::string id = open_dataset("vocaset", corpus(), {})->list()[0].id;
  const fs::path result = run.result_file("A", id, "greedy");
  const std::string gt_map = read_file(run.gt_variation_of(id));
  auto edit_result = [](const fs::path& file) {
    json j = json::parse(read_file(file));
    j["values"]["d_ver"]["value"] = j["values"]["d_ver"]["value"].get<double>() * 1.1;
    testing::write_bytes(file, j.dump());
  };
  auto cut = [](const fs::path& file) { testing::write_bytes(file, read_file(file).substr(0, 100)); };
  for (const auto& damage : std::vector<std::function<void()>>{[&] { edit_result(result); },
                                                                [&] { cut(run.sequence_map("A", id)); },
                                                                [&] { cut(run.gt_variation_of(id)); }}) {
    damage();
    const ScoreResult again = score_run(options(single));
    EXPECT_GE(again.changed, 1);
    EXPECT_EQ(again.summary["run"]["resume"]["changed"], again.changed);
    EXPECT_EQ(again.reused + again.scored, one.reused + one.scored);
    EXPECT_GE(again.scored, 1);
    EXPECT_EQ(first_json_difference(again.summary["methods"], methods), "");  // the numbers of a clean run
    EXPECT_EQ(read_file(run.gt_variation_of(id)), gt_map);
  }

  const fs::path sharded = root() / "edited_sharded";
  const auto dirs = run_shards(options(single), sharded, 2);
  const int owner = shard_assignment(open_dataset("vocaset", corpus(), {})->list(), 2)[0];
  const fs::path dir = dirs[static_cast<std::size_t>(owner - 1)];
  const RunDir shard_run(dir);
  for (const auto& [damage, file] : std::vector<std::pair<std::function<void()>, fs::path>>{
           {[&] { edit_result(shard_run.result_file("A", id, "greedy")); }, shard_run.result_file("A", id, "greedy")},
           {[&] { cut(shard_run.sequence_map("A", id)); }, shard_run.sequence_map("A", id)},
           {[&] { flip_a_bit(shard_run.gt_variation_of(id)); }, shard_run.gt_variation_of(id)}}) {
    damage();
    try {
      merge(dirs, sharded);
      ADD_FAILURE() << "merged a changed " << file;
    } catch (const FormatError& e) {
      const std::string what = e.what();
      EXPECT_EQ(what.rfind("merge: " + file.string(), 0), 0u) << what;
      EXPECT_NE(what.find(fmt::format("rerun shard {}/2 ({}) with its --shard {}/2", owner, dir.string(), owner)),
                std::string::npos)
          << what;
    }
    EXPECT_FALSE(fs::exists(sharded / "summary.json"));  // refused before anything was written
    EXPECT_FALSE(fs::exists(sharded / "results"));
    ScoreOptions o = options(single);
    o.shard = {owner, 2};
    o.out = dir;
    EXPECT_EQ(score_run(o).changed, 1);  // the rerun the message asks for
  }
  const ScoreResult merged = merge(dirs, sharded);
  write_run_reports(sharded, merged.summary);
  expect_same_run(single, sharded);
}

// Shards scored on different bytes of a file they share (templates.pkl
// edited between them, a lips list changed) are refused naming the file and
// both shards; VOCAset and BIWI.
TEST_F(ShardRun, ShardsThatReadDifferentBytesOfAnInputAreRefusedNamingIt) {
  const fs::path corpus_copy = root() / "changing_corpus";
  fs::copy(corpus(), corpus_copy, fs::copy_options::recursive);
  ScoreOptions o = options(root() / "changing");
  o.dataset_dir = corpus_copy;
  o.lips = (corpus_copy / "regions" / "lips.txt").string();
  auto shard = [&](const fs::path& out, int index) {
    o.shard = {index, 2};
    o.out = out / "shards" / std::to_string(index);
    score_run(o);
    return o.out;
  };
  const fs::path base = root() / "changing";
  const fs::path first = shard(base, 1);
  flip_a_bit(corpus_copy / "templates.pkl");
  const fs::path second = shard(base, 2);
  try {
    merge({first, second}, base);
    ADD_FAILURE() << "merged shards of two templates.pkl";
  } catch (const ConfigError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(fmt::format("shard 1/2 ({}) and shard 2/2 ({}) read different bytes of {}", first.string(),
                                    second.string(), (corpus_copy / "templates.pkl").string())),
              std::string::npos)
        << what;
  }
  EXPECT_FALSE(fs::exists(base / "summary.json"));
  // Both shards again on the same bytes merge; then a lips list changed between two shards.
  shard(base, 1);
  EXPECT_NO_THROW(merge({first, second}, base));
  const std::string lips = read_file(corpus_copy / "regions" / "lips.txt");
  testing::write_bytes(corpus_copy / "regions" / "lips.txt", lips.substr(0, lips.rfind(',')));  // one id fewer
  const fs::path other = shard(root() / "changing_lips", 2);
  try {
    merge({first, other}, root() / "changing_lips");
    ADD_FAILURE();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("first difference: input_digests.lips[0]"), std::string::npos) << e.what();
  }

  // BIWI: its templates.pkl too.
  const fs::path biwi = root() / "biwi";
  SynthOptions so;
  so.layout = "biwi";
  so.subjects = 2;
  so.sentences = 2;
  so.seed = 4;
  so.progress = false;
  write_synthetic_corpus(so, biwi);
  const auto ds = open_dataset("biwi", biwi, {});
  fs::create_directories(root() / "biwi_pred");
  for (const auto& info : ds->list()) {
    const VertexSequence gt = ds->load(info).vertices.copy();
    write_npy(root() / "biwi_pred" / fmt::format("{}_condition_{}.npy", info.id, info.subject), gt.data(),
              {gt.frames(), gt.vertices() * 3});
  }
  ScoreOptions b = options(root() / "biwi_run");
  b.layout = "biwi";
  b.dataset_dir = biwi;
  b.metrics = "d_ver";
  b.preds = {parse_pred_spec("faceformer:" + (root() / "biwi_pred").string() + "=P")};
  std::vector<fs::path> biwi_shards;
  for (int i = 1; i <= 2; ++i) {
    b.shard = {i, 2};
    b.out = root() / "biwi_run" / "shards" / std::to_string(i);
    score_run(b);
    biwi_shards.push_back(b.out);
    if (i == 1) flip_a_bit(biwi / "templates.pkl");
  }
  try {
    merge(biwi_shards, root() / "biwi_run");
    ADD_FAILURE() << "merged BIWI shards of two templates.pkl";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("read different bytes of " + (biwi / "templates.pkl").string()),
              std::string::npos)
        << e.what();
  }
}

// shard.json's index and count are held to --shard I/N's ranges, and a
// shard.json edited after the shard wrote it is refused.
TEST_F(ShardRun, AShardJsonWithAnIndexOutsideItsRangeOrEditedIsRefusedNamingIt) {
  const fs::path base = root() / "bad_index";
  const auto dirs = run_shards(options(base), base, 2);
  const fs::path manifest = dirs[1] / "shard.json";
  const std::string original = read_file(manifest);
  for (const auto& [index, count, shown] : std::vector<std::tuple<json, json, std::string>>{
           {json(18446744073709551615ull), json(2), "18446744073709551615 of 2"},
           {json(-1), json(0), "-1 of 0"},
           {json(3), json(2), "3 of 2"},
           {json(1), json(5000), "1 of 5000"},
           {json(1.5), json(2), "1.5 of 2"}}) {
    json j = json::parse(original);
    j["shard"]["index"] = index;
    j["shard"]["count"] = count;
    testing::write_bytes(manifest, dump_json(with_content_digest(j), 1));
    try {
      merge(dirs, base);
      ADD_FAILURE() << shown;
    } catch (const FormatError& e) {
      EXPECT_EQ(std::string(e.what()), fmt::format("merge: {}: shard {} is outside 1 <= I <= N <= 4096 (a damaged or "
                                                   "edited shard.json; rerun the shard)",
                                                   manifest.string(), shown));
    }
  }
  json j = json::parse(original);
  // Edited, its digest left as it was.
  j["outcomes"][0]["entries"][0]["skipped"].push_back({{"item", "x"}, {"reason", "edited"}});
  testing::write_bytes(manifest, j.dump());
  try {
    merge(dirs, base);
    ADD_FAILURE();
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find(manifest.string() + " was edited or damaged after the shard wrote it"),
              std::string::npos)
        << e.what();
  }
  testing::write_bytes(manifest, original);
  EXPECT_NO_THROW(merge(dirs, base));
}

TEST_F(ShardRun, AShardRefusesAlignAutoAndABadSpec) {
  ScoreOptions o = options(root() / "bad");
  o.shard = {3, 2};
  EXPECT_THROW(o.check(), ConfigError);
  o.shard = {1, 2};
  o.align = AlignSource::kAuto;
  EXPECT_THROW(o.check(), ConfigError);
}

TEST(MergeOptions, NoShardOrNoOutIsAConfigError) {
  MergeOptions m;
  EXPECT_THROW(m.check(), ConfigError);
  m.shards = {"s1"};
  EXPECT_THROW(m.check(), ConfigError);
  m.out = "merged";
  EXPECT_NO_THROW(m.check());
}

TEST(SummaryOptions, AUnitPerMetricAndValidAggregateOptions) {
  SummaryOptions o;
  o.metrics = {"d_ver", "d_lmk"};
  o.units = {"cm"};
  EXPECT_THROW(o.check(), ConfigError);  // metrics_csv would read past the units
  o.units.push_back("cm");
  EXPECT_NO_THROW(o.check());
  o.pooling = Pooling::kFrames;  // an enum: an unknown pooling is refused where its name is read
  EXPECT_NO_THROW(o.check());
  o.aggregate.bootstrap_resamples = 0;
  EXPECT_THROW(o.check(), ConfigError);
  o.aggregate.bootstrap_resamples = 2000;
  EXPECT_NO_THROW(o.check());
  RunResults rr;
  o.units.pop_back();
  EXPECT_THROW(metrics_csv(rr, {}, o), ConfigError);
}

}  // namespace
}  // namespace tb
