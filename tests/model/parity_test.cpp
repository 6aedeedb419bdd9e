// The network against PyTorch: outputs committed by
// tests/fixtures/model/make_model_fixtures.py (torchaudio's wav2vec2_base and
// a FastSpeech2 FFT block written from its description), with weights both
// sides generate from tests/model/fixture_weights.h.

#include <algorithm>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.h"
#include "datasets/formats/npy.h"
#include "datasets/formats/safetensors.h"
#include "model/checkpoint.h"
#include "model/network.h"
#include "tests/support/test_support.h"
#include "tests/model/fixture_weights.h"

namespace tb {
namespace {

using testing::fixture;

torch::Tensor load(const std::string& name) {
  const NdArray a = read_npy(fixture("model/" + name));
  if (a.dtype == "<i8") {
    std::vector<std::int64_t> v = a.to_vector<std::int64_t>();
    return torch::from_blob(v.data(), a.shape, torch::kInt64).clone();
  }
  return tensor_from_array(a);
}

// max |a - b| / max |b|.
double relative_error(const torch::Tensor& a, const torch::Tensor& b) {
  EXPECT_EQ(a.sizes(), b.sizes());
  if (a.sizes() != b.sizes()) return 1e9;
  return (a - b).abs().max().item<double>() / b.abs().max().item<double>();
}

// Sets every parameter of `m` from the generator under `prefix` + its name.
void fill(torch::nn::Module& m, const std::string& strip = "") {
  torch::NoGradGuard no_grad;
  for (auto& p : m.named_parameters()) {
    std::string name = p.key();
    if (!strip.empty() && name.rfind(strip, 0) == 0) name = name.substr(strip.size());
    const std::vector<std::int64_t> shape(p.value().sizes().begin(), p.value().sizes().end());
    std::vector<float> v = test::fixture_weights(name, shape);
    p.value().copy_(torch::from_blob(v.data(), shape, torch::kFloat32));
  }
}

TEST(Parity, FftBlockMatchesPyTorch) {
  nn::FftBlock block(256, 2, 1024, std::array<int, 2>{9, 1}, 0.2);
  block->eval();
  fill(*block);
  const auto x = load("fft_input.npy");
  const auto lengths = load("fft_lengths.npy");
  const auto expected = load("fft_output.npy");
  const auto pad = torch::arange(x.size(1)).unsqueeze(0) >= lengths.unsqueeze(1);
  torch::NoGradGuard no_grad;
  const auto y = block(x, pad);
  const double err = relative_error(y, expected);
  EXPECT_LT(err, 1e-4) << "FFT block, padded batch";
  // Padding does not leak: item 1 alone gives the same rows.
  const std::int64_t n1 = lengths[1].item<std::int64_t>();
  const auto alone = block(x[1].slice(0, 0, n1).unsqueeze(0), torch::zeros({1, n1}, torch::kBool));
  EXPECT_LT(relative_error(alone, load("fft_output_item1_alone.npy")), 1e-4);
  EXPECT_LT(relative_error(alone[0], y[1].slice(0, 0, n1)), 1e-5);
  // And the rows past its length are exactly zero.
  EXPECT_EQ(y[1].slice(0, n1).abs().max().item<float>(), 0.0f);
}

// Wav2Vec2 base with the generator's weights written under Hugging Face's
// names into a safetensors file, loaded as a user's checkpoint would be.
class Wav2Vec2Parity : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir;
    nn::Wav2Vec2 source{Wav2Vec2Config{}};
    std::vector<std::pair<std::string, NdArray>> tensors;
    for (auto& p : source->named_parameters()) {
      const std::vector<std::int64_t> shape(p.value().sizes().begin(), p.value().sizes().end());
      tensors.emplace_back("wav2vec2." + p.key(), NdArray::from_vector<float>(test::fixture_weights(p.key(), shape), shape));
    }
    // A classifier head, as the SUPERB checkpoints have: ignored and listed.
    tensors.emplace_back("classifier.weight", NdArray::from_vector<float>(std::vector<float>(4 * 256, 0.5f), {4, 256}));
    write_safetensors(dir_->path() / "model.safetensors", tensors, {{"format", "pt"}});
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static testing::TempDir* dir_;
};
testing::TempDir* Wav2Vec2Parity::dir_ = nullptr;

TEST_F(Wav2Vec2Parity, EveryHiddenStateMatchesTorchaudioOnTwoClips) {
  nn::Wav2Vec2 net{Wav2Vec2Config{}};
  const WeightsReport rep = load_wav2vec2_weights(net, dir_->path() / "model.safetensors");
  EXPECT_EQ(rep.tensors_used, static_cast<std::int64_t>(net->named_parameters().size()));
  EXPECT_EQ(rep.unused, std::vector<std::string>{"classifier.weight"});
  torch::NoGradGuard no_grad;
  for (const std::string clip : {"clip_a", "clip_b"}) {
    const auto audio = load(clip + ".npy").unsqueeze(0);
    const auto out = net(audio, true);
    EXPECT_LT(relative_error(out.extract_features[0], load("w2v2_" + clip + "_extract_features.npy")), 1e-4) << clip;
    const auto expected = load("w2v2_" + clip + "_hidden_states.npy");
    ASSERT_EQ(static_cast<std::int64_t>(out.hidden_states.size()), expected.size(0)) << clip;
    for (std::size_t i = 0; i < out.hidden_states.size(); ++i) {
      EXPECT_LT(relative_error(out.hidden_states[i][0], expected[static_cast<std::int64_t>(i)]), 1e-4)
          << clip << " hidden state " << i;
    }
  }
}

// The tiny Hugging Face checkpoint (a Wav2Vec2ForSequenceClassification),
// both as pytorch_model.bin (weight_g / weight_v) and as model.safetensors
// (parametrizations.weight.original0 / 1).
TEST(Parity, TinyHuggingFaceCheckpointLoadsFromBothFormats) {
  const auto config = nlohmann::json::parse(R"({"conv_dim": [16, 16, 16], "conv_kernel": [10, 3, 3],
      "conv_stride": [5, 2, 2], "hidden_size": 32, "num_hidden_layers": 2, "num_attention_heads": 4,
      "intermediate_size": 64, "num_conv_pos_embeddings": 8, "num_conv_pos_embedding_groups": 4})");
  const Wav2Vec2Config c = Wav2Vec2Config::from_json(config, "tiny");
  const auto expected = load("tiny_w2v2/tiny_clip_a_hidden_states.npy");
  const auto features = load("tiny_w2v2/tiny_clip_a_extract_features.npy");
  const auto audio = load("clip_a.npy").unsqueeze(0);
  for (const std::string file : {"pytorch_model.bin", "model.safetensors"}) {
    nn::Wav2Vec2 net(c);
    const WeightsReport rep = load_wav2vec2_weights(net, fixture("model/tiny_w2v2/" + file));
    std::vector<std::string> unused = rep.unused;
    std::sort(unused.begin(), unused.end());
    EXPECT_EQ(unused, (std::vector<std::string>{"classifier.bias", "classifier.weight", "layer_weights",
                                                "projector.bias", "projector.weight", "wav2vec2.masked_spec_embed"}))
        << file;
    torch::NoGradGuard no_grad;
    const auto out = net(audio, true);
    EXPECT_LT(relative_error(out.extract_features[0], features), 1e-4) << file;
    ASSERT_EQ(static_cast<std::int64_t>(out.hidden_states.size()), expected.size(0));
    for (std::size_t i = 0; i < out.hidden_states.size(); ++i) {
      EXPECT_LT(relative_error(out.hidden_states[i][0], expected[static_cast<std::int64_t>(i)]), 1e-4)
          << file << " hidden state " << i;
    }
  }
}

TEST(Parity, WeightsOfAnotherArchitectureAreRefusedNamingTheTensor) {
  nn::Wav2Vec2 base{Wav2Vec2Config{}};
  try {
    load_wav2vec2_weights(base, fixture("model/tiny_w2v2/model.safetensors"));
    FAIL() << "loaded tiny weights into Wav2Vec2 base";
  } catch (const ModelError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("model.safetensors: tensor 'feature_extractor.conv_layers.0.conv.weight' is [16, 1, 10] in the "
                     "file and [512, 1, 10] in the network"),
              std::string::npos)
        << m;
  }
  // A file without a network's tensors lists what is missing.
  testing::TempDir dir;
  write_safetensors(dir / "w.safetensors", {{"classifier.weight", NdArray::from_vector<float>({1, 2}, {2})}});
  try {
    load_wav2vec2_weights(base, dir / "w.safetensors");
    FAIL();
  } catch (const ModelError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("tensors are missing: feature_extractor.conv_layers.0.conv.weight"), std::string::npos) << m;
    EXPECT_NE(m.find("more"), std::string::npos) << m;
  }
}

TEST(Parity, AForbiddenPickleGlobalAndATruncatedBinAreRefused) {
  nn::Wav2Vec2 net{Wav2Vec2Config{}};
  for (const std::string file : {"evil.bin", "truncated.bin"}) {
    try {
      load_wav2vec2_weights(net, fixture("model/tiny_w2v2/" + file));
      FAIL() << file;
    } catch (const FormatError& e) {
      EXPECT_NE(std::string(e.what()).find(file), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace tb
