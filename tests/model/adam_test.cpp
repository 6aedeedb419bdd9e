// Adam (model/adam.h) against its formula, and the training state's
// write / read / restore (model/train_state.h) as a round trip.

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <torch/torch.h>

#include "core/error.h"
#include "datasets/formats/safetensors.h"
#include "model/adam.h"
#include "model/config.h"
#include "model/network.h"
#include "model/train_state.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

namespace fs = std::filesystem;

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

ModelConfig tiny() {
  ModelConfig c = ModelConfig::preset("small");
  c.encoder.layers = 1;
  c.decoder.layers = 1;
  c.speaker.num_hidden_layers = 1;
  c.emotion.num_hidden_layers = 1;
  c.vertices = 12;
  return c;
}

TEST(TrainState, WrittenThenReadAndRestoredGivesTheSameTensorsAndState) {
  testing::TempDir dir;
  const fs::path path = dir / "state.safetensors";
  torch::manual_seed(1);
  nn::Network a(tiny());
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
  nn::Network b(tiny());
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
