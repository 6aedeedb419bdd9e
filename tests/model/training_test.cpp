// Stage I and Stage II training on a tiny planted problem (model/training.h):
// losses fall, the frozen parts stay, a resumed run ends bit-identical to an
// uninterrupted one, and a state of another request is refused.

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "core/error.h"
#include "core/topology.h"
#include "datasets/formats/safetensors.h"
#include "model/checkpoint.h"
#include "model/training.h"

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
  const LoadedCheckpoint after = load_checkpoint(out / "checkpoint.safetensors");
  const auto b = before->named_parameters();
  int changed = 0, frozen_changed = 0;
  for (const auto& p : after.net->named_parameters()) {
    const bool same = torch::equal(p.value(), b[p.key()]);
    const bool frozen = p.key().rfind("encoder.", 0) == 0 || p.key().rfind("mel_linear.", 0) == 0;
    if (frozen && !same) ++frozen_changed;
    if (!frozen && !same) ++changed;
  }
  EXPECT_EQ(frozen_changed, 0);
  EXPECT_GT(changed, 10);
  EXPECT_FALSE(torch::equal(after.net->vertex_out->weight, before->vertex_out->weight));
  const nlohmann::json training = nlohmann::json::parse(after.metadata.at("talkbench.training"));
  EXPECT_EQ(training["step"], 40);
  EXPECT_EQ(training["data"], d.digest);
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
  const nlohmann::json second = train_network(request(2, b, 14), d, {});
  EXPECT_EQ(second["resumed_from"], 6);
  EXPECT_EQ(second["step"], 14);
  EXPECT_TRUE(bytes_of(a / "checkpoint.safetensors") == bytes_of(b / "checkpoint.safetensors"));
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

}  // namespace
}  // namespace tb
