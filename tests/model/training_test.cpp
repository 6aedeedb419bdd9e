// Stage I and Stage II training on a tiny planted problem (model/training.h):
// losses fall, the frozen parts stay, a resumed run ends bit-identical to an
// uninterrupted one, and a state of another request is refused.
// Data-parallel training: two ranks (two processes of this binary, through
// c10d Gloo on loopback with a file:// rendezvous) end with one process's
// weights; a rank whose peers never come fails naming the rendezvous.

#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <thread>

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <fmt/format.h>

#include "core/error.h"
#include "core/topology.h"
#include "datasets/formats/safetensors.h"
#include "model/adam.h"
#include "model/checkpoint.h"
#include "model/distributed.h"
#include "model/train_state.h"
#include "model/training.h"
#include "tests/support/test_support.h"

extern char** environ;

namespace tb {
namespace {

namespace fs = std::filesystem;

// A 4 x 3 grid of vertices (two triangles per cell).
constexpr int kCols = 4, kRows = 3, kV = kCols * kRows;

Topology grid() {
  std::vector<Topology::Face> faces;
  for (int r = 0; r + 1 < kRows; ++r) {
    for (int c = 0; c + 1 < kCols; ++c) {
      const int a = r * kCols + c, b = a + 1, d = a + kCols, e = d + 1;
      faces.push_back({a, b, e});
      faces.push_back({a, e, d});
    }
  }
  return Topology(kV, faces);
}

ModelConfig tiny_config() {
  ModelConfig c = ModelConfig::preset("small");
  c.encoder.layers = 1;
  c.decoder.layers = 1;
  c.speaker.num_hidden_layers = 1;
  c.emotion.num_hidden_layers = 1;
  c.vertices = kV;
  c.fps = 25;
  return c;
}

// Items whose vertices move with their phones: vertex v's z is the phone id's
// planted value times a per-vertex gain, so the network can learn it.
TrainData planted_data(int stage, int items, std::uint64_t seed) {
  std::mt19937 rng(static_cast<unsigned>(seed));
  TrainData d;
  d.fps = 25;
  d.vertices = kV;
  for (int i = 0; i < items; ++i) {
    TrainItem it;
    it.id = "item" + std::to_string(i);
    it.subject = "s" + std::to_string(i % 2);
    it.validation = i % 5 == 4;
    const int phones = 4 + static_cast<int>(rng() % 4);
    std::int64_t frames = 0;
    for (int p = 0; p < phones; ++p) {
      it.phone_ids.push_back(2 + static_cast<std::int64_t>(rng() % 20));
      it.durations.push_back(3 + static_cast<std::int64_t>(rng() % 5));
      frames += it.durations.back();
    }
    it.style_audio.resize(static_cast<std::size_t>(frames * 256));
    for (auto& x : it.style_audio) x = std::uniform_real_distribution<float>(-1, 1)(rng);
    if (stage == 1) {
      it.target_frames = frames;
      std::int64_t f = 0;
      for (int p = 0; p < phones; ++p) {
        for (std::int64_t r = 0; r < it.durations[static_cast<std::size_t>(p)]; ++r, ++f) {
          for (int m = 0; m < 80; ++m) it.target.push_back(std::sin(0.1f * m * it.phone_ids[static_cast<std::size_t>(p)]));
        }
      }
    } else {
      const double duration_s = static_cast<double>(frames) * 0.016;
      it.target_frames = static_cast<std::int64_t>(duration_s * 25);
      for (std::int64_t f = 0; f < it.target_frames; ++f) {
        // The phone at this frame's time.
        const double t = static_cast<double>(f) / 25.0;
        std::int64_t acc = 0, phone = it.phone_ids[0];
        for (int p = 0; p < phones; ++p) {
          if (t >= static_cast<double>(acc) * 0.016) phone = it.phone_ids[static_cast<std::size_t>(p)];
          acc += it.durations[static_cast<std::size_t>(p)];
        }
        for (int v = 0; v < kV; ++v) {
          it.target.push_back(static_cast<float>(v % kCols));
          it.target.push_back(static_cast<float>(v / kCols));
          it.target.push_back(static_cast<float>(0.1 * (phone % 7) * (1 + v % 3)));
        }
      }
    }
    d.items.push_back(std::move(it));
  }
  if (stage == 2) {
    d.vertex_weights.assign(kV, 1.0f);
    for (int v = 0; v < kV; ++v) d.vertex_weights[static_cast<std::size_t>(v)] = v % 3 == 0 ? 1.5f : 0.5f;
    const auto l = grid().uniform_laplacian();
    for (int k = 0; k < l.outerSize(); ++k) {
      for (Eigen::SparseMatrix<double>::InnerIterator it(l, k); it; ++it) {
        d.lap_rows.push_back(static_cast<std::int32_t>(it.row()));
        d.lap_cols.push_back(static_cast<std::int32_t>(it.col()));
        d.lap_values.push_back(static_cast<float>(it.value()));
      }
    }
  }
  d.digest = "planted-" + std::to_string(stage) + "-" + std::to_string(items) + "-" + std::to_string(seed);
  return d;
}

TrainRequest request(int stage, const fs::path& out, std::int64_t steps) {
  TrainRequest r;
  r.options.stage = stage;
  r.options.steps = steps;
  r.options.batch_size = 4;
  r.options.lr = stage == 1 ? 3e-3 : 1e-2;
  r.options.warmup = 5;
  r.options.checkpoint_every = 4;
  r.options.loss.landmarks = false;
  r.config = tiny_config();
  r.out_dir = out;
  return r;
}

fs::path fresh_dir(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("tb_training_test_" + name);
  fs::remove_all(p);
  return p;
}

std::string bytes_of(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

double first_loss(const nlohmann::json& s) { return s["history"]["train"][0][1].get<double>(); }
double last_mean(const nlohmann::json& s, int n) {
  const auto& t = s["history"]["train"];
  double acc = 0;
  for (std::size_t i = t.size() - static_cast<std::size_t>(n); i < t.size(); ++i) acc += t[i][1].get<double>();
  return acc / n;
}

TEST(Training, StageTwoLowersTheLossAndTrainsOnlyItsParts) {
  torch::set_num_threads(1);
  const fs::path out = fresh_dir("s2");
  TrainRequest r = request(2, out, 40);
  const TrainData d = planted_data(2, 10, 1);
  torch::manual_seed(r.options.seed);
  nn::Network before(r.config);
  const nlohmann::json s = train_network(r, d, {});
  EXPECT_EQ(s["status"], "completed");
  EXPECT_EQ(s["step"], 40);
  EXPECT_LT(last_mean(s, 5), 0.5 * first_loss(s)) << s["history"]["terms"].dump();
  EXPECT_TRUE(s["history"]["terms"][0].contains("lap_mod"));
  ASSERT_FALSE(s["history"]["val"].empty());
  EXPECT_TRUE(std::isfinite(s["history"]["val"].back()["val_dver"].get<double>()));
  // From scratch every module learns but F_s1 and the style networks'
  // convolutional feature encoders (its phoneme encoder too).
  const LoadedCheckpoint after = load_checkpoint(out / "last.safetensors");
  const auto b = before->named_parameters();
  int changed = 0, frozen_changed = 0, encoder_changed = 0;
  for (const auto& p : after.net->named_parameters()) {
    const bool same = torch::equal(p.value(), b[p.key()]);
    const bool frozen = p.key().rfind("mel_linear.", 0) == 0 || nn::frozen_in_stage_two(p.key());
    if (frozen && !same) ++frozen_changed;
    if (!frozen && !same) ++changed;
    if (p.key().rfind("encoder.", 0) == 0 && !same) ++encoder_changed;
  }
  EXPECT_EQ(frozen_changed, 0);
  EXPECT_GT(changed, 10);
  EXPECT_GT(encoder_changed, 3);
  EXPECT_FALSE(torch::equal(after.net->vertex_out->weight, before->vertex_out->weight));
  const nlohmann::json training = nlohmann::json::parse(after.metadata.at("talkbench.training"));
  EXPECT_EQ(training["step"], 40);
  EXPECT_EQ(training["data"], d.digest);
  EXPECT_EQ(training["weights"], "last");
  // The checkpoint holds the best validation pass's weights.
  const LoadedCheckpoint best = load_checkpoint(out / "checkpoint.safetensors");
  const nlohmann::json bt = nlohmann::json::parse(best.metadata.at("talkbench.training"));
  EXPECT_EQ(bt["weights"], "best");
  double lowest = INFINITY;
  std::int64_t at = -1;
  for (const auto& e : s["history"]["val"]) {
    if (e["val_dver"].get<double>() < lowest) {
      lowest = e["val_dver"].get<double>();
      at = e["step"].get<std::int64_t>();
    }
  }
  EXPECT_EQ(bt["best"]["step"], at);
  EXPECT_DOUBLE_EQ(bt["best"]["score"].get<double>(), lowest);
  EXPECT_EQ(s["best"]["step"], at);
  EXPECT_FALSE(fs::exists(out / "best.safetensors"));  // removed at the end
}

TEST(Training, TheCheckpointHoldsTheBestValidationPassAndLastTheLastWeights) {
  // The noam schedule does not depend on the number of steps, so a run of
  // fewer steps is the longer run's beginning: its last weights at the best
  // step are what the longer run's checkpoint must hold.
  torch::set_num_threads(1);
  const TrainData d = planted_data(2, 10, 11);
  TrainRequest r = request(2, fresh_dir("best_long"), 30);
  r.options.schedule = LrSchedule::kNoam;
  r.options.lr = 0.05;  // large, so validation goes up and down
  r.options.eval_every = 1;
  const nlohmann::json s = train_network(r, d, {});
  const std::int64_t at = s["best"]["step"].get<std::int64_t>();
  ASSERT_GE(at, 1);
  TrainRequest shorter = r;
  shorter.out_dir = fresh_dir("best_short");
  shorter.options.steps = at;
  train_network(shorter, d, {});
  const auto weights = [](const fs::path& p) {
    const SafeTensors st = SafeTensors::read(p);
    std::map<std::string, std::vector<float>> out;
    for (const auto& info : st.tensors()) out[info.name] = st.tensor(info.name).to_vector<float>();
    return out;
  };
  EXPECT_TRUE(weights(r.out_dir / "checkpoint.safetensors") == weights(shorter.out_dir / "last.safetensors"));
  if (at != 30) {
    EXPECT_FALSE(weights(r.out_dir / "checkpoint.safetensors") == weights(r.out_dir / "last.safetensors"));
  }
  // The still template's error beside it: with a displacement output, doing
  // nothing is the displacement 0, so it is the validation targets' mean norm
  // (over the frames: the two validation items are one batch).
  double sum = 0;
  std::int64_t n = 0;
  for (const TrainItem& it : d.items) {
    if (!it.validation) continue;
    for (std::int64_t f = 0; f < it.target_frames; ++f, ++n) {
      double frame = 0;
      for (int v = 0; v < kV; ++v) {
        const float* p = it.target.data() + (f * kV + v) * 3;
        frame += std::sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
      }
      sum += frame / kV;
    }
  }
  ASSERT_TRUE(s["history"]["val"][0].contains("val_dver_still"));
  EXPECT_NEAR(s["history"]["val"][0]["val_dver_still"].get<double>(), sum / static_cast<double>(n), 1e-5 * sum / static_cast<double>(n));
}

TEST(Training, StageOneLowersTheMelLoss) {
  torch::set_num_threads(1);
  const fs::path out = fresh_dir("s1");
  TrainRequest r = request(1, out, 30);
  const nlohmann::json s = train_network(r, planted_data(1, 10, 2), {});
  EXPECT_LT(last_mean(s, 5), 0.7 * first_loss(s)) << s["history"]["train"].dump();
}

TEST(Training, AStoppedRunResumesToTheSameCheckpointBitForBit) {
  torch::set_num_threads(1);
  const TrainData d = planted_data(2, 10, 3);
  const fs::path a = fresh_dir("resume_a"), b = fresh_dir("resume_b");
  train_network(request(2, a, 14), d, {});
  // Stopped after step 6 (the last resume point is step 4, so steps 5-6 run twice).
  int calls = 0;
  TrainEvents stop;
  stop.should_stop = [&] { return ++calls > 6; };
  const nlohmann::json first = train_network(request(2, b, 14), d, stop);
  EXPECT_EQ(first["status"], "interrupted");
  EXPECT_EQ(first["step"], 6);
  EXPECT_FALSE(fs::exists(b / "checkpoint.safetensors"));
  EXPECT_TRUE(fs::exists(b / "best.safetensors"));  // the best weights so far survive the stop
  const nlohmann::json second = train_network(request(2, b, 14), d, {});
  EXPECT_EQ(second["resumed_from"], 6);
  EXPECT_EQ(second["step"], 14);
  EXPECT_TRUE(bytes_of(a / "checkpoint.safetensors") == bytes_of(b / "checkpoint.safetensors"));
  EXPECT_TRUE(bytes_of(a / "last.safetensors") == bytes_of(b / "last.safetensors"));
  // And again: a finished run is left as it is.
  const nlohmann::json third = train_network(request(2, b, 14), d, {});
  EXPECT_EQ(third["resumed_from"], 14);
  EXPECT_TRUE(bytes_of(a / "checkpoint.safetensors") == bytes_of(b / "checkpoint.safetensors"));
}

TEST(Training, AStateOfAnotherRequestIsRefusedNamingTheDifference) {
  torch::set_num_threads(1);
  const TrainData d = planted_data(2, 10, 4);
  const fs::path out = fresh_dir("other");
  train_network(request(2, out, 3), d, {});
  TrainRequest r = request(2, out, 3);
  r.options.loss.lambda = 10;
  try {
    train_network(r, d, {});
    FAIL() << "a state of another request was accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("options.loss.lambda"), std::string::npos) << e.what();
  }
}

TEST(Training, StageTwoStartsFromAStageOneCheckpoint) {
  torch::set_num_threads(1);
  const fs::path s1 = fresh_dir("init_s1"), s2 = fresh_dir("init_s2");
  train_network(request(1, s1, 3), planted_data(1, 10, 5), {});
  TrainRequest r = request(2, s2, 2);
  r.init = s1 / "checkpoint.safetensors";
  const nlohmann::json s = train_network(r, planted_data(2, 10, 5), {});
  const LoadedCheckpoint one = load_checkpoint(s1 / "checkpoint.safetensors");
  const LoadedCheckpoint two = load_checkpoint(s2 / "checkpoint.safetensors");
  EXPECT_GT(s["init"]["tensors_copied"].get<int>(), 10);
  // The frozen encoder is Stage I's exactly.
  EXPECT_TRUE(torch::equal(one.net->src_word_emb->weight, two.net->src_word_emb->weight));
  EXPECT_TRUE(torch::equal(one.net->mel_linear->weight, two.net->mel_linear->weight));
}

TEST(Training, TheBudgetStopsTheRunAndSaysSo) {
  torch::set_num_threads(1);
  const fs::path out = fresh_dir("budget");
  TrainRequest r = request(2, out, 100000);
  r.options.budget_minutes = 0.02;  // 1.2 s
  const nlohmann::json s = train_network(r, planted_data(2, 10, 6), {});
  EXPECT_EQ(s["status"], "budget");
  EXPECT_LT(s["step"].get<std::int64_t>(), 100000);
  EXPECT_TRUE(fs::exists(out / "checkpoint.safetensors"));
  const LoadedCheckpoint c = load_checkpoint(out / "checkpoint.safetensors");
  EXPECT_EQ(nlohmann::json::parse(c.metadata.at("talkbench.training"))["status"], "budget");
}

TEST(Training, ItemsThatDoNotFitAreRefused) {
  TrainData d = planted_data(2, 3, 7);
  d.items[1].target.pop_back();
  EXPECT_THROW(train_network(request(2, fresh_dir("bad"), 2), d, {}), ShapeError);
  TrainData none = planted_data(2, 1, 7);
  none.items[0].validation = true;
  EXPECT_THROW(train_network(request(2, fresh_dir("none"), 2), none, {}), ConfigError);
}

// Data-parallel training. The equivalence run: Stage II, dropout 0 (dropout
// masks are drawn per rank, so with dropout the runs differ by design), global
// batch 4 (each rank 2 items), 6 steps over 8 training items, validation at
// every epoch's end, resume points every 2 steps.
constexpr std::int64_t kDpSteps = 6;
// The two runs differ only in float32 rounding (a rank's batch of 2 is summed
// and padded otherwise than the whole batch of 4). Adam (eps 1e-9) divides
// each step by the gradient's own scale, so a parameter whose gradient is at
// rounding level moves by up to lr per step in a sign the rounding picks.
// The attention key biases (w_ks.bias, k_proj.bias) are such parameters in
// both runs: their gradient is 0 in exact arithmetic (softmax is invariant to
// adding q.b to every key's score) and they change no output, so they are
// compared through the outputs alone. Measured on this VM after 6 steps: every
// other parameter within 3.0e-5, the key biases within 2.1e-3, the predicted
// vertices within 4.8e-7.
constexpr double kDpTolerance = 2e-4;      // max |p_2ranks - p_1process|, key biases aside
constexpr double kDpPredTolerance = 1e-3;  // max |vertices_2ranks - vertices_1process| (scaled units)

TrainRequest data_parallel_request(const fs::path& out) {
  TrainRequest r = request(2, out, kDpSteps);
  r.options.checkpoint_every = 2;
  r.config.encoder.dropout = 0;
  r.config.decoder.dropout = 0;
  r.config.style_dropout = 0;
  return r;
}

TrainData data_parallel_data() { return planted_data(2, 10, 9); }

std::string env_or(const char* name, const std::string& fallback) {
  const char* v = std::getenv(name);
  return v != nullptr ? v : fallback;
}

// One rank, run as a process of its own by the tests below (skipped by
// default: GoogleTest runs disabled tests only when asked). The environment
// says what to run: TB_DP_RANK, TB_DP_WORLD, TB_DP_RENDEZVOUS, TB_DP_OUT, and
// optionally TB_DP_STOP_AFTER (should_stop after that many steps),
// TB_DP_LAMBDA and TB_DP_DROPOUT; it writes {"status", "step", "resumed_from"} or {"error"} to
// TB_DP_REPORT.
TEST(Training, DISABLED_OneRankOfADataParallelRun) {
  torch::set_num_threads(1);
  TrainRequest r = data_parallel_request(env_or("TB_DP_OUT", ""));
  r.options.loss.lambda = std::stod(env_or("TB_DP_LAMBDA", "1"));
  const double dropout = std::stod(env_or("TB_DP_DROPOUT", "0"));
  r.config.encoder.dropout = r.config.decoder.dropout = r.config.style_dropout = dropout;
  r.distributed.rank = std::stoi(env_or("TB_DP_RANK", "0"));
  r.distributed.world_size = std::stoi(env_or("TB_DP_WORLD", "1"));
  r.distributed.rendezvous = env_or("TB_DP_RENDEZVOUS", "");
  r.distributed.timeout_s = 30;
  const int stop_after = std::stoi(env_or("TB_DP_STOP_AFTER", "0"));
  int polls = 0;
  TrainEvents ev;
  if (stop_after > 0) ev.should_stop = [&] { return ++polls > stop_after; };
  nlohmann::json report;
  try {
    const nlohmann::json s = train_network(r, data_parallel_data(), ev);
    report = {{"status", s["status"]}, {"step", s["step"]}, {"resumed_from", s["resumed_from"]},
              {"history", s["history"]}};
  } catch (const std::exception& e) {
    report = {{"error", e.what()}};
  }
  std::ofstream(env_or("TB_DP_REPORT", "/dev/null")) << report.dump();
}

// Starts this test binary as ranks 0 .. world - 1 of a run (envs[r]: each
// rank's extra variables), waits for them (60 s at most) and returns their
// reports.
std::vector<nlohmann::json> run_ranks(const fs::path& dir, const std::vector<std::vector<std::string>>& envs) {
  const std::string self = fs::read_symlink("/proc/self/exe").string();
  std::vector<pid_t> pids;
  std::vector<fs::path> reports;
  for (std::size_t r = 0; r < envs.size(); ++r) {
    reports.push_back(dir / ("report" + std::to_string(r) + ".json"));
    fs::remove(reports.back());
    std::vector<std::string> env;
    for (char** e = environ; *e != nullptr; ++e) env.emplace_back(*e);
    env.push_back("TB_DP_RANK=" + std::to_string(r));
    env.push_back("TB_DP_WORLD=" + std::to_string(envs.size()));
    env.push_back("TB_DP_REPORT=" + reports.back().string());
    env.insert(env.end(), envs[r].begin(), envs[r].end());
    std::vector<std::string> args = {self, "--gtest_also_run_disabled_tests",
                                     "--gtest_filter=Training.DISABLED_OneRankOfADataParallelRun"};
    std::vector<char*> argv, envp;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    for (auto& e : env) envp.push_back(e.data());
    envp.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);  // the child's GoogleTest report
    pid_t pid = -1;
    EXPECT_EQ(posix_spawn(&pid, self.c_str(), &fa, nullptr, argv.data(), envp.data()), 0);
    posix_spawn_file_actions_destroy(&fa);
    pids.push_back(pid);
  }
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  for (const pid_t pid : pids) {
    int status = 0;
    while (pid > 0 && waitpid(pid, &status, WNOHANG) == 0) {
      if (std::chrono::steady_clock::now() > deadline) {
        ADD_FAILURE() << "a rank did not finish within 60 s";
        kill(pid, SIGKILL);
        waitpid(pid, &status, 0);
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }
  std::vector<nlohmann::json> out;
  for (const auto& p : reports) {
    std::ifstream in(p);
    out.push_back(in ? nlohmann::json::parse(in, nullptr, false) : nlohmann::json{{"error", "no report"}});
  }
  return out;
}

bool key_bias(const std::string& name) {
  return name.find("w_ks.bias") != std::string::npos || name.find("k_proj.bias") != std::string::npos;
}

// The largest |a - b| over the parameters (key biases: those only, else the others).
double max_abs_difference(const LoadedCheckpoint& a, const LoadedCheckpoint& b, bool key_biases) {
  const auto pb = b.net->named_parameters();
  double d = 0;
  for (const auto& p : a.net->named_parameters()) {
    if (key_bias(p.key()) != key_biases) continue;
    d = std::max(d, (p.value() - pb[p.key()]).abs().max().item<double>());
  }
  return d;
}

// The largest |a - b| of the two networks' vertices over every item (eval mode, one item at a time).
double max_prediction_difference(nn::Network a, nn::Network b, const TrainData& data) {
  torch::NoGradGuard no_grad;
  a->eval();
  b->eval();
  double d = 0;
  for (const TrainItem& it : data.items) {
    const auto n = static_cast<std::int64_t>(it.phone_ids.size());
    const auto ids = torch::tensor(it.phone_ids, torch::kInt64).view({1, n});
    const auto durs = torch::tensor(it.durations, torch::kInt64).view({1, n});
    const auto audio = torch::tensor(it.style_audio, torch::kFloat32).view({1, -1});
    const auto samples = torch::tensor({static_cast<std::int64_t>(it.style_audio.size())}, torch::kInt64);
    auto run = [&](nn::Network net) {
      return net->vertices(net->decode(ids, durs, net->style(audio, samples)), {it.target_frames});
    };
    d = std::max(d, (run(a) - run(b)).abs().max().item<double>());
  }
  return d;
}

TEST(Training, TwoRanksThroughGlooEndWithTheWeightsOfOneProcess) {
  torch::set_num_threads(1);
  testing::TempDir tmp;
  const fs::path one = tmp.path() / "one", rank0 = tmp.path() / "rank0", rank1 = tmp.path() / "rank1";
  const nlohmann::json single = train_network(data_parallel_request(one), data_parallel_data(), {});
  const std::string rdv = "TB_DP_RENDEZVOUS=file://" + (tmp.path() / "rdv" / "store").string();
  // Rank 1 alone is asked to stop after step 3: both stop there (the stop is
  // agreed on), rank 0 writes the resume point, and the rerun continues it.
  auto first = run_ranks(tmp.path(), {{rdv, "TB_DP_OUT=" + rank0.string()},
                                      {rdv, "TB_DP_OUT=" + rank1.string(), "TB_DP_STOP_AFTER=3"}});
  for (const auto& r : first) {
    ASSERT_FALSE(r.contains("error")) << r.dump();
    EXPECT_EQ(r["status"], "interrupted");
    EXPECT_EQ(r["step"], 3);
  }
  EXPECT_TRUE(fs::exists(rank0 / "state.safetensors"));
  EXPECT_FALSE(fs::exists(rank0 / "checkpoint.safetensors"));
  auto second = run_ranks(tmp.path(), {{rdv, "TB_DP_OUT=" + rank0.string()}, {rdv, "TB_DP_OUT=" + rank1.string()}});
  for (const auto& r : second) {
    ASSERT_FALSE(r.contains("error")) << r.dump();
    EXPECT_EQ(r["status"], "completed");
    EXPECT_EQ(r["resumed_from"], 3);  // rank 1 too: rank 0's state reached it
    EXPECT_EQ(r["step"], kDpSteps);
  }
  // Rank 1 wrote nothing (its out_dir is its own here, so that shows).
  EXPECT_FALSE(fs::exists(rank1));
  EXPECT_FALSE(fs::exists(tmp.path() / "rdv" / "store"));  // the file store is removed at a clean exit
  // The last weights (the best pass's step could differ by rounding between the runs).
  const LoadedCheckpoint a = load_checkpoint(one / "last.safetensors");
  const LoadedCheckpoint b = load_checkpoint(rank0 / "last.safetensors");
  const double diff = max_abs_difference(a, b, false), key = max_abs_difference(a, b, true);
  const double pred = max_prediction_difference(a.net, b.net, data_parallel_data());
  RecordProperty("max_abs_parameter_difference", std::to_string(diff));
  RecordProperty("max_abs_prediction_difference", std::to_string(pred));
  std::printf("1 process vs 2 ranks: max |parameter difference| %.3g (tolerance %.3g), key biases %.3g, "
              "max |vertex difference| %.3g (tolerance %.3g)\n",
              diff, kDpTolerance, key, pred, kDpPredTolerance);
  EXPECT_LE(diff, kDpTolerance);
  EXPECT_LE(pred, kDpPredTolerance);
  // Training moved the parameters far more than the tolerance (F_s2's last
  // bias aside: it starts at the mean face).
  torch::manual_seed(data_parallel_request(one).options.seed);
  nn::Network seed(data_parallel_request(one).config);
  const auto initial = seed->named_parameters();
  double moved = 0;
  for (const auto& p : a.net->named_parameters()) {
    if (key_bias(p.key()) || p.key() == "vertex_head.out.bias") continue;
    moved = std::max(moved, (p.value() - initial[p.key()]).abs().max().item<double>());
  }
  EXPECT_GT(moved, 100 * kDpTolerance);
  // The losses each rank recorded are the whole batches' (the ranks' parts summed).
  const auto& h1 = single["history"];
  for (const auto& r : second) {
    const auto& h2 = r["history"];
    ASSERT_EQ(h2["train"].size(), h1["train"].size());
    for (std::size_t i = 0; i < h1["train"].size(); ++i) {
      EXPECT_NEAR(h2["train"][i][1].get<double>(), h1["train"][i][1].get<double>(), 1e-4) << "step " << i + 1;
    }
    ASSERT_EQ(h2["val"].size(), h1["val"].size());
    for (std::size_t i = 0; i < h1["val"].size(); ++i) {
      EXPECT_NEAR(h2["val"][i]["val_loss"].get<double>(), h1["val"][i]["val_loss"].get<double>(), 1e-4);
      EXPECT_NEAR(h2["val"][i]["val_dver"].get<double>(), h1["val"][i]["val_dver"].get<double>(), 1e-4);
    }
  }
}

TEST(Training, TwoRanksWithDropoutResumeToTheUninterruptedRunBitForBit) {
  // Each rank's dropout generator is in the resume point: a stopped and
  // resumed 2-rank run ends with the uninterrupted 2-rank run's bytes.
  testing::TempDir tmp;
  const std::string rdv = "TB_DP_RENDEZVOUS=file://" + (tmp.path() / "store").string(), drop = "TB_DP_DROPOUT=0.2";
  const std::string a = "TB_DP_OUT=" + (tmp.path() / "a").string(), b = "TB_DP_OUT=" + (tmp.path() / "b").string();
  for (const auto& r : run_ranks(tmp.path(), {{rdv, drop, a}, {rdv, drop, a}})) ASSERT_FALSE(r.contains("error")) << r;
  for (const auto& r : run_ranks(tmp.path(), {{rdv, drop, b, "TB_DP_STOP_AFTER=3"}, {rdv, drop, b}})) {
    ASSERT_FALSE(r.contains("error")) << r;
    EXPECT_EQ(r["step"], 3);
  }
  for (const auto& r : run_ranks(tmp.path(), {{rdv, drop, b}, {rdv, drop, b}})) {
    ASSERT_FALSE(r.contains("error")) << r;
    EXPECT_EQ(r["resumed_from"], 3);
  }
  EXPECT_TRUE(bytes_of(tmp.path() / "a" / "checkpoint.safetensors") ==
              bytes_of(tmp.path() / "b" / "checkpoint.safetensors"));
  EXPECT_TRUE(bytes_of(tmp.path() / "a" / "last.safetensors") == bytes_of(tmp.path() / "b" / "last.safetensors"));
}

// A TCP port that was free a moment ago (bound to port 0, then closed).
int free_port() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t n = sizeof a;
  const bool ok = bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 &&
                  getsockname(fd, reinterpret_cast<sockaddr*>(&a), &n) == 0;
  close(fd);
  return ok ? ntohs(a.sin_port) : 29500;
}

TEST(Training, RanksOfDifferentRequestsAreRefusedBeforeTheFirstStep) {
  // Through a tcp:// rendezvous (rank 0 serves the TCPStore).
  testing::TempDir tmp;
  const std::string rdv = "TB_DP_RENDEZVOUS=tcp://127.0.0.1:" + std::to_string(free_port());
  const std::string out = "TB_DP_OUT=" + (tmp.path() / "run").string();
  const auto r = run_ranks(tmp.path(), {{rdv, out}, {rdv, out, "TB_DP_LAMBDA=10"}});
  for (std::size_t k = 0; k < r.size(); ++k) {
    ASSERT_TRUE(r[k].contains("error")) << r[k].dump();
    const std::string e = r[k]["error"];
    EXPECT_NE(e.find("rank 1 differ"), std::string::npos) << e;
    EXPECT_NE(e.find(fmt::format("rank {} of 2", k)), std::string::npos) << e;
  }
  EXPECT_FALSE(fs::exists(tmp.path() / "run" / "checkpoint.safetensors"));
}

TEST(Training, ARankWhoseOthersNeverComeFailsNamingTheRendezvousAndTheRank) {
  testing::TempDir tmp;
  TrainRequest r = data_parallel_request(tmp.path() / "run");
  r.distributed.rank = 1;
  r.distributed.world_size = 2;
  r.distributed.rendezvous = "file://" + (tmp.path() / "store").string();
  r.distributed.timeout_s = 1.5;
  const auto t0 = std::chrono::steady_clock::now();
  try {
    train_network(r, data_parallel_data(), {});
    FAIL() << "a rank without its peers trained";
  } catch (const ModelError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("rank 1 of 2"), std::string::npos) << m;
    EXPECT_NE(m.find(r.distributed.rendezvous), std::string::npos) << m;
    EXPECT_NE(m.find("1.5 s"), std::string::npos) << m;
    EXPECT_EQ(m.find('\n'), std::string::npos) << m;
  }
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 20.0);
  EXPECT_FALSE(fs::exists(tmp.path() / "run"));
}

TEST(Training, BadDistributedOptionsAreAConfigErrorNamingTheField) {
  auto bad = [](const nlohmann::json& j, const std::string& expected) {
    try {
      DistributedOptions::from_json(j, "test");
      ADD_FAILURE() << j.dump() << " was accepted";
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
    }
  };
  bad({{"rank", 2}, {"world_size", 2}, {"rendezvous", "file:///tmp/x"}}, "rank 2 is outside [0, 2)");
  bad({{"rank", 0}, {"world_size", 0}}, "world_size 0");
  bad({{"rank", 0}, {"world_size", 2}, {"rendezvous", "http://x"}}, "neither file://PATH nor tcp://HOST:PORT");
  bad({{"rank", 0}, {"world_size", 2}, {"rendezvous", "tcp://node0"}}, "with a port");
  bad({{"rank", 0}, {"world_size", 2}, {"rendezvous", "file:///x"}, {"timeout_s", 0}}, "timeout_s 0");
  bad({{"rank", "one"}}, "test");
  bad({{"ranks", 1}}, "unknown key 'ranks'");
  const auto ok =
      DistributedOptions::from_json({{"rank", 1}, {"world_size", 2}, {"rendezvous", "tcp://[::1]:29500"}}, "t");
  EXPECT_TRUE(ok.enabled());
  EXPECT_EQ(DistributedOptions::from_json(ok.to_json(), "t").to_json(), ok.to_json());
}

// Adam (model/adam.h) against its formula, and the training state's write /
// read / restore (model/train_state.h) as a round trip.
TEST(Adam, StepsAsTheFormulaWithScaleAndBiasCorrection) {
  auto p = torch::tensor({1.0f, -2.0f, 0.5f});
  auto q = torch::tensor({3.0f});  // no gradient: untouched
  Adam adam({p, q}, 0.9, 0.98, 1e-9);
  const std::vector<std::vector<float>> grads = {{0.5f, -1.0f, 2.0f}, {-0.25f, 0.0f, 1.0f}, {1.0f, 1.0f, -1.0f}};
  std::vector<double> x = {1.0, -2.0, 0.5}, m(3, 0.0), v(3, 0.0);
  const double lr = 0.01, scale = 0.5;
  for (std::size_t t = 1; t <= grads.size(); ++t) {
    p.mutable_grad() = torch::tensor(grads[t - 1]);
    q.mutable_grad() = torch::Tensor();
    double norm = 0;
    for (float g : grads[t - 1]) norm += static_cast<double>(g) * g;
    EXPECT_NEAR(adam.grad_norm(), std::sqrt(norm), 1e-6);
    adam.step(lr, static_cast<std::int64_t>(t), scale);
    for (std::size_t i = 0; i < 3; ++i) {
      const double g = scale * grads[t - 1][i];
      m[i] = 0.9 * m[i] + 0.1 * g;
      v[i] = 0.98 * v[i] + 0.02 * g * g;
      const double mh = m[i] / (1 - std::pow(0.9, t)), vh = v[i] / (1 - std::pow(0.98, t));
      x[i] -= lr * mh / (std::sqrt(vh) + 1e-9);
      EXPECT_NEAR(p[static_cast<std::int64_t>(i)].item<float>(), x[i], 1e-6) << "step " << t << ", element " << i;
      EXPECT_NEAR(adam.first_moments()[0][static_cast<std::int64_t>(i)].item<float>(), m[i], 1e-7);
      EXPECT_NEAR(adam.second_moments()[0][static_cast<std::int64_t>(i)].item<float>(), v[i], 1e-7);
    }
  }
  EXPECT_EQ(q.item<float>(), 3.0f);
  EXPECT_EQ(adam.second_moments()[1].item<float>(), 0.0f);
}

TEST(TrainState, WrittenThenReadAndRestoredGivesTheSameTensorsAndState) {
  testing::TempDir dir;
  const fs::path path = dir / "state.safetensors";
  torch::manual_seed(1);
  nn::Network a(tiny_config());
  std::vector<std::string> names;
  std::vector<torch::Tensor> params;
  for (auto& p : a->named_parameters()) {
    if (p.key().rfind("decoder.", 0) != 0) continue;
    names.push_back(p.key());
    params.push_back(p.value());
  }
  ASSERT_FALSE(names.empty());
  Adam adam(params, 0.9, 0.98, 1e-9);
  for (std::size_t i = 0; i < params.size(); ++i) {
    adam.first_moments()[i].uniform_(-1, 1);
    adam.second_moments()[i].uniform_(0, 1);
  }
  const nlohmann::json state = {{"step", 7}, {"history", {{"train", {{1, 0.5}}}}}, {"generator", "00ff"}};
  write_train_state(path, a, names, adam, state);

  torch::manual_seed(2);  // other weights, zero moments
  nn::Network b(tiny_config());
  std::vector<torch::Tensor> bparams;
  for (const auto& n : names) bparams.push_back(b->named_parameters()[n]);
  Adam badam(bparams, 0.9, 0.98, 1e-9);
  const TrainStateFile f = read_train_state(path);
  EXPECT_EQ(f.state, state);
  restore_train_state(f, b, names, badam);
  for (const auto& p : a->named_parameters())
    EXPECT_TRUE(torch::equal(p.value(), b->named_parameters()[p.key()])) << p.key();
  for (std::size_t i = 0; i < names.size(); ++i) {
    EXPECT_TRUE(torch::equal(adam.first_moments()[i], badam.first_moments()[i])) << names[i];
    EXPECT_TRUE(torch::equal(adam.second_moments()[i], badam.second_moments()[i])) << names[i];
  }

  // Another safetensors file is no training state: one line naming it.
  write_safetensors(dir / "other.safetensors", {{"w", NdArray::from_vector<float>({1, 2}, {2})}}, {});
  try {
    read_train_state(dir / "other.safetensors");
    FAIL() << "accepted";
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("other.safetensors: not a talkbench training state"), std::string::npos)
        << e.what();
  }
  // A state without a moment the names ask for: the tensor is named.
  std::vector<std::string> more = names;
  more.push_back("decoder.absent");
  std::vector<torch::Tensor> mp = bparams;
  mp.push_back(torch::zeros({1}));
  Adam madam(mp, 0.9, 0.98, 1e-9);
  EXPECT_THROW(restore_train_state(f, b, more, madam), FormatError);
}

}  // namespace
}  // namespace tb
