// The network's shapes, masks, length regulation, resampling, determinism
// and checkpoints (model/network.h, model/checkpoint.h), on the small
// configuration.

#include <cmath>
#include <map>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "core/error.h"
#include "datasets/formats/safetensors.h"
#include "model/checkpoint.h"
#include "model/network.h"
#include "model/phones.h"
#include "model/spline.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

ModelConfig small() {
  ModelConfig c = ModelConfig::preset("small");
  c.vertices = 50;  // a tiny head keeps the test fast; the structure is the same
  return c;
}

nn::Network make(std::uint64_t seed, const ModelConfig& c = small()) {
  torch::manual_seed(seed);
  nn::Network net(c);
  net->eval();
  return net;
}

torch::Tensor ids_of(const std::vector<std::string>& labels) {
  std::vector<std::int64_t> ids;
  for (const auto& l : labels) ids.push_back(phone_id(l));
  return torch::tensor(ids, torch::kInt64).unsqueeze(0);
}

TEST(LengthRegulate, ExpandsByHandMadeDurations) {
  // Two items: phones [a, b, c] with durations [2, 0, 3]; [d, pad] with [1, 0].
  const auto x = torch::tensor({1.0f, 2.0f, 3.0f, 4.0f, 0.0f, 0.0f}).view({2, 3, 1});
  const auto d = torch::tensor({2, 0, 3, 1, 0, 0}, torch::kInt64).view({2, 3});
  const auto y = nn::length_regulate(x, d);
  ASSERT_EQ(y.sizes(), (std::vector<std::int64_t>{2, 5, 1}));
  const std::vector<float> expected = {1, 1, 3, 3, 3, 4, 0, 0, 0, 0};
  const auto flat = y.flatten().contiguous();
  EXPECT_EQ(std::vector<float>(flat.data_ptr<float>(), flat.data_ptr<float>() + 10), expected);
  EXPECT_THROW(nn::length_regulate(x, torch::tensor({-1, 0, 0, 0, 0, 0}, torch::kInt64).view({2, 3})), ShapeError);
}

TEST(LengthRegulate, GradientsReachEveryPhoneThatHasFrames) {
  auto x = torch::ones({1, 3, 2}, torch::requires_grad());
  const auto d = torch::tensor({2, 0, 3}, torch::kInt64).view({1, 3});
  nn::length_regulate(x, d).sum().backward();
  const auto g = x.grad()[0].select(1, 0);
  EXPECT_FLOAT_EQ(g[0].item<float>(), 2.0f);
  EXPECT_FLOAT_EQ(g[1].item<float>(), 0.0f);
  EXPECT_FLOAT_EQ(g[2].item<float>(), 3.0f);
}

TEST(Sinusoid, TableFollowsFastSpeech2) {
  const auto t = nn::sinusoid_table(5, 4);
  EXPECT_FLOAT_EQ(t[0][0].item<float>(), 0.0f);
  EXPECT_FLOAT_EQ(t[0][1].item<float>(), 1.0f);
  EXPECT_NEAR(t[3][0].item<float>(), std::sin(3.0), 1e-6);
  EXPECT_NEAR(t[3][3].item<float>(), std::cos(3.0 / 100.0), 1e-6);  // 10000^(2/4) = 100
}

TEST(Network, ParameterNamesAndCountsFollowTheConfiguration) {
  const ModelConfig paper = ModelConfig::preset("paper");
  nn::Network net = make(0, paper);
  std::int64_t total = 0, speaker = 0;
  bool has_w = false;
  for (const auto& p : net->named_parameters()) {
    total += p.value().numel();
    if (p.key().rfind("style.speaker.", 0) == 0) speaker += p.value().numel();
    if (p.key() == "vertex_head.out.weight") {
      has_w = true;
      EXPECT_EQ(p.value().sizes(), (std::vector<std::int64_t>{3 * 5023, 100}));
    }
  }
  EXPECT_TRUE(has_w);
  EXPECT_EQ(speaker, wav2vec2_parameter_count(paper.speaker));
  EXPECT_TRUE(net->named_parameters().contains("encoder.layer_stack.3.pos_ffn.w_1.weight"));
  EXPECT_FALSE(net->named_parameters().contains("encoder.layer_stack.4.pos_ffn.w_1.weight"));
  EXPECT_TRUE(net->named_parameters().contains("decoder.layer_stack.5.slf_attn.w_qs.weight"));
  EXPECT_TRUE(net->named_parameters().contains("style.emotion.encoder.pos_conv_embed.conv.weight_g"));
  EXPECT_EQ(net->named_parameters()["encoder.layer_stack.0.pos_ffn.w_1.weight"].sizes(),
            (std::vector<std::int64_t>{1024, 256, 9}));
  EXPECT_GT(total, 2 * speaker);
  // Every parameter is a leaf that requires gradients, so an optimizer takes
  // it (weight_g was once computed from weight_v with its graph attached).
  for (const auto& p : net->named_parameters()) {
    EXPECT_TRUE(p.value().is_leaf() && p.value().requires_grad()) << p.key();
  }
  EXPECT_NO_THROW(torch::optim::Adam(net->parameters(), torch::optim::AdamOptions(1e-3)));
}

TEST(Network, PaddedBatchGivesTheSameOutputAsEachItemAlone) {
  nn::Network net = make(1);
  torch::NoGradGuard no_grad;
  const auto a_ids = ids_of({"<sil>", "W", "AA1", "CH", "<sil>"});
  const auto a_d = torch::tensor({3, 4, 6, 5, 2}, torch::kInt64).unsqueeze(0);
  const auto b_ids = ids_of({"B", "AA1", "B"});
  const auto b_d = torch::tensor({5, 7, 4}, torch::kInt64).unsqueeze(0);
  const auto style_a = torch::randn({1, 2400}), style_b = torch::randn({1, 1600});
  const auto sa = net->style(style_a, torch::tensor({2400}, torch::kInt64));
  const auto sb = net->style(style_b, torch::tensor({1600}, torch::kInt64));
  const auto fa = resampled_frames(20, 0.016, 30), fb = resampled_frames(16, 0.016, 30);
  const auto va = net->vertices(net->decode(a_ids, a_d, sa), {fa});
  const auto vb = net->vertices(net->decode(b_ids, b_d, sb), {fb});
  // The batch: b padded to 5 phones, its style audio zero-padded to 2400 samples.
  const auto ids = torch::cat({a_ids, torch::constant_pad_nd(b_ids, {0, 2})});
  const auto d = torch::cat({a_d, torch::constant_pad_nd(b_d, {0, 2})});
  const auto audio = torch::cat({style_a, torch::constant_pad_nd(style_b, {0, 800})});
  const auto s = net->style(audio, torch::tensor({2400, 1600}, torch::kInt64));
  EXPECT_LT((s[0] - sa[0]).abs().max().item<float>(), 1e-5);
  EXPECT_LT((s[1] - sb[0]).abs().max().item<float>(), 1e-5);
  const auto dec = net->decode(ids, d, s);
  EXPECT_EQ(dec.hidden.size(1), 20);
  EXPECT_TRUE(dec.pad[1].slice(0, 16).all().item<bool>());
  const auto v = net->vertices(dec, {fa, fb});
  ASSERT_EQ(v.sizes(), (std::vector<std::int64_t>{2, fa, 150}));
  EXPECT_LT((v[0] - va[0]).abs().max().item<float>(), 1e-5);
  EXPECT_LT((v[1].slice(0, 0, fb) - vb[0]).abs().max().item<float>(), 1e-5);
  EXPECT_EQ(v[1].slice(0, fb).abs().max().item<float>(), 0.0f);
  const auto mel = net->mel(dec);
  EXPECT_EQ(mel.sizes(), (std::vector<std::int64_t>{2, 20, 80}));
  EXPECT_EQ(mel[1].slice(0, 16).abs().max().item<float>(), 0.0f);
}

// The fault of Debian's libtorch 1.13 (model/network.cpp, GeluContiguousGrad):
// oneDNN's GELU backward with a strided incoming gradient returns
// uninitialised memory. At the libtorch level: the feature encoder's last
// GELU and the position convolution's are followed by a transpose.
TEST(Gelu, LibtorchBackwardWithAStridedGradientIsTheFaultTheNetworkAvoids) {
  torch::manual_seed(3);
  const auto x = torch::randn({2, 8, 50});                  // contiguous
  const auto g = torch::randn({2, 50, 8}).transpose(1, 2);  // strided, as behind x.transpose(1, 2)
  const auto ref = at::gelu_backward(g.to(torch::kFloat64), x.to(torch::kFloat64));
  EXPECT_LT((at::gelu_backward(g.contiguous(), x).to(torch::kFloat64) - ref).abs().max().item<double>(), 1e-5);
  // The faulty path writes nothing into its result: an out= tensor keeps its values.
  auto out = torch::empty({2, 50, 8}).transpose(1, 2).fill_(7.0f);
  at::gelu_backward_out(out, g, x);
  if (out.eq(7.0f).all().item<bool>()) {
    GTEST_SUCCEED() << "this libtorch has the fault";
  } else {
    EXPECT_LT((out.to(torch::kFloat64) - ref).abs().max().item<double>(), 1e-5) << "a libtorch without the fault";
  }
}

// The style encoder's gradients (both Wav2Vec2 networks: every convolution,
// the position convolution, the layers; the projections) in float32 against
// the same module in float64, on a ragged batch, five times over (the
// fault's garbage changed from run to run).
TEST(Network, StyleEncoderGradientsAgreeWithFloat64) {
  const ModelConfig c = small();
  torch::manual_seed(4);
  nn::StyleEncoder enc(c);
  torch::manual_seed(4);
  nn::StyleEncoder ref(c);
  ref->to(torch::kFloat64);
  {
    torch::NoGradGuard no_grad;
    const auto from = enc->named_parameters();
    for (auto& p : ref->named_parameters()) p.value().copy_(from[p.key()]);
  }
  enc->eval();  // the projection's dropout off; nothing else differs in eval mode
  ref->eval();
  const auto audio = torch::randn({2, 4000}) * 0.3;
  const auto samples = torch::tensor({4000, 3100}, torch::kInt64);
  const auto weights = torch::randn({2, c.style_dim});
  (ref(audio.to(torch::kFloat64), samples) * weights.to(torch::kFloat64)).sum().backward();
  std::map<std::string, torch::Tensor> want;
  for (const auto& p : ref->named_parameters()) want[p.key()] = p.value().grad().clone();
  // Every convolution and the position convolution of both networks are among them.
  for (const char* net : {"speaker", "emotion"}) {
    for (std::size_t i = 0; i < c.speaker.conv_dim.size(); ++i) {
      EXPECT_TRUE(want.count(fmt::format("{}.feature_extractor.conv_layers.{}.conv.weight", net, i))) << net << i;
    }
    for (const char* t : {"weight_g", "weight_v", "bias"}) {
      EXPECT_TRUE(want.count(fmt::format("{}.encoder.pos_conv_embed.conv.{}", net, t))) << net << t;
    }
  }
  for (int run = 0; run < 5; ++run) {
    enc->zero_grad();
    (enc(audio, samples) * weights).sum().backward();
    for (const auto& p : enc->named_parameters()) {
      ASSERT_TRUE(p.value().grad().defined()) << p.key();
      const auto& w = want.at(p.key());
      if (p.key().find("attention.k_proj.bias") != std::string::npos) {
        // Zero in exact arithmetic (softmax ignores a shift of every score
        // of a query): only rounding, small beside the keys' weights'.
        const double weight_scale = want.at(p.key().substr(0, p.key().size() - 4) + "weight").abs().max().item<double>();
        EXPECT_LT(p.value().grad().abs().max().item<double>(), 1e-6 * weight_scale) << p.key();
        continue;
      }
      const double scale = w.abs().max().item<double>();
      ASSERT_GT(scale, 0.0) << p.key();
      const double err = (p.value().grad().to(torch::kFloat64) - w).abs().max().item<double>();
      EXPECT_LT(err / scale, 1e-4) << p.key() << " run " << run << ": max |float32 - float64| " << err << " of "
                                   << scale;
    }
  }
}

TEST(Network, StageTwoFreezesTheFeatureEncodersAndItsFeaturesAreKeptPerClip) {
  nn::Network net = make(5);
  std::int64_t frozen = 0;
  for (auto& p : net->named_parameters()) {
    const bool f = nn::frozen_in_stage_two(p.key());
    EXPECT_EQ(f, p.key().find(".feature_extractor.") != std::string::npos && p.key().rfind("style.", 0) == 0) << p.key();
    frozen += f ? 1 : 0;
  }
  EXPECT_EQ(frozen, 2 * (7 + 2));  // per network: 7 convolution weights (no bias), the group norm's weight and bias
  EXPECT_FALSE(nn::frozen_in_stage_two("style.speaker.feature_projection.layer_norm.weight"));
  EXPECT_FALSE(nn::frozen_in_stage_two("style.emotion.encoder.pos_conv_embed.conv.weight_g"));

  auto& w2v = net->style->speaker;
  const auto clip = torch::randn({1, 3000}) * 0.3;
  const auto trained = w2v->features(clip);  // parameters that require gradients: computed, not kept
  for (auto& p : net->named_parameters()) {
    if (nn::frozen_in_stage_two(p.key())) p.value().set_requires_grad(false);
  }
  const auto first = w2v->features(clip);
  const auto again = w2v->features(clip.clone());
  EXPECT_TRUE(torch::equal(first, trained));
  EXPECT_EQ(again.data_ptr(), first.data_ptr());  // the kept result
  // Another clip, and two rows at once: each row as alone.
  const auto other = torch::randn({1, 3000});
  const auto both = w2v->features(torch::cat({other, clip}));
  EXPECT_TRUE(torch::equal(both[1], first[0]));
  EXPECT_LT((both[0] - w2v->features(other)[0]).abs().max().item<float>(), 1e-6f);
  // A changed parameter drops what was kept.
  {
    torch::NoGradGuard no_grad;
    w2v->convs[3]->weight.mul_(1.5f);
  }
  const auto changed = w2v->features(clip);
  EXPECT_GT((changed - first).abs().max().item<float>(), 1e-4f);
  w2v->convs[3]->weight.set_requires_grad(true);
  EXPECT_TRUE(torch::equal(w2v->features(clip), changed));
}

TEST(Dropout, DropsAFractionPAndScalesTheRestAsTorchDropout) {
  const auto x = torch::rand({1000, 1001}) + 1.0;  // odd count: the last element alone
  EXPECT_TRUE(nn::apply_dropout(x, 0.2, false).is_same(x));
  EXPECT_TRUE(nn::apply_dropout(x, 0.0, true).is_same(x));
  torch::manual_seed(11);
  const auto xg = x.clone().requires_grad_(true);
  const auto y = nn::apply_dropout(xg, 0.2, true);
  const auto dropped = y.eq(0.0f);
  const double fraction = dropped.to(torch::kFloat64).mean().item<double>();
  EXPECT_NEAR(fraction, 0.2, 0.002);  // 5 standard deviations of 1e6 draws
  const auto kept = dropped.logical_not();
  EXPECT_TRUE(torch::allclose(y.masked_select(kept), x.masked_select(kept) / 0.8f, 1e-6, 0.0));
  y.sum().backward();  // the gradient is the mask (scaled)
  EXPECT_TRUE(torch::equal(xg.grad().eq(0.0f), dropped));
  // Seeded: the same seed the same mask; the generator moves on.
  torch::manual_seed(11);
  EXPECT_TRUE(torch::equal(nn::apply_dropout(x, 0.2, true), y.detach()));
  EXPECT_FALSE(torch::equal(nn::apply_dropout(x, 0.2, true), y.detach()));
  EXPECT_THROW(nn::apply_dropout(x, 1.0, true), ConfigError);
}

// The style encoder runs a ragged batch's transformer once, its padded
// frames masked: each item's style and the parameters' gradients are those
// of the items alone (float32 rounding).
TEST(Network, StyleOfARaggedBatchAndItsGradientsAreThoseOfTheItemsAlone) {
  torch::manual_seed(8);
  nn::StyleEncoder enc(small());
  enc->eval();
  const std::vector<std::int64_t> lengths = {6400, 2100, 4800, 6400, 900};  // 19 to 5 frames at 320 samples
  auto audio = torch::zeros({5, 6400});
  std::vector<torch::Tensor> clips;
  for (std::size_t i = 0; i < lengths.size(); ++i) {
    clips.push_back(torch::randn({1, lengths[i]}) * 0.3);
    audio[static_cast<std::int64_t>(i)].slice(0, 0, lengths[i]).copy_(clips.back()[0]);
  }
  const auto weights = torch::randn({5, small().style_dim});
  const auto batch = enc(audio, torch::tensor(lengths, torch::kInt64));
  (batch * weights).sum().backward();
  std::map<std::string, torch::Tensor> batched;
  for (const auto& p : enc->named_parameters()) batched[p.key()] = p.value().grad().clone();
  enc->zero_grad();
  for (std::size_t i = 0; i < lengths.size(); ++i) {
    const auto alone = enc(clips[i], torch::tensor({lengths[i]}, torch::kInt64));
    EXPECT_LT((alone[0] - batch[static_cast<std::int64_t>(i)]).abs().max().item<float>(), 1e-5f) << "item " << i;
    (alone * weights[static_cast<std::int64_t>(i)]).sum().backward();  // accumulates over the items
  }
  for (const auto& p : enc->named_parameters()) {
    if (p.key().find("attention.k_proj.bias") != std::string::npos) continue;  // zero up to rounding (see above)
    const auto& want = p.value().grad();
    const double scale = want.abs().max().item<double>();
    ASSERT_GT(scale, 0.0) << p.key();
    EXPECT_LT((batched.at(p.key()) - want).abs().max().item<double>() / scale, 1e-4) << p.key();
  }
}

// The attention's scores as one product onto an additive mask: the output
// and the gradients of the formula softmax(masked(q k^T / sqrt(dk))) v.
TEST(Network, AttentionEqualsTheFormulaWithItsGradients) {
  torch::manual_seed(9);
  nn::MultiHeadAttention att(16, 2, 0.0);
  att->eval();
  const auto x0 = torch::randn({3, 7, 16});
  const auto pad = torch::arange(7).unsqueeze(0) >= torch::tensor({7, 3, 5}).unsqueeze(1);
  auto xa = x0.clone().requires_grad_(true), xb = x0.clone().requires_grad_(true);
  const auto ya = att(xa, pad);
  // The formula.
  auto split = [](const torch::Tensor& y) { return y.view({3, 7, 2, 8}).transpose(1, 2); };
  const auto q = split(att->w_qs(xb)), k = split(att->w_ks(xb)), v = split(att->w_vs(xb));
  auto scores = torch::matmul(q, k.transpose(-2, -1)) / std::sqrt(8.0);
  scores = scores.masked_fill(pad.view({3, 1, 1, 7}), -std::numeric_limits<float>::infinity());
  const auto o = torch::matmul(torch::softmax(scores, -1), v).transpose(1, 2).reshape({3, 7, 16});
  const auto yb = att->layer_norm(att->fc(o) + xb);
  EXPECT_LT((ya - yb).abs().max().item<float>(), 1e-5f);
  const auto w = torch::randn({3, 7, 16});
  std::map<std::string, torch::Tensor> ga;
  (ya * w).sum().backward();
  for (const auto& p : att->named_parameters()) ga[p.key()] = p.value().grad().clone();
  att->zero_grad();
  (yb * w).sum().backward();
  EXPECT_LT((xa.grad() - xb.grad()).abs().max().item<float>(), 1e-5f * xb.grad().abs().max().item<float>());
  for (const auto& p : att->named_parameters()) {
    if (p.key() == "w_ks.bias") continue;  // zero up to rounding
    const double scale = p.value().grad().abs().max().item<double>();
    EXPECT_LT((ga[p.key()] - p.value().grad()).abs().max().item<double>(), 1e-5 * scale) << p.key();
  }
}

// The feed-forward's kernel-1 convolution as a product: output and
// gradients of the two convolutions.
TEST(Network, FeedForwardEqualsItsConvolutionsWithTheirGradients) {
  torch::manual_seed(10);
  nn::PositionwiseFeedForward ff(16, 40, std::array<int, 2>{9, 1}, 0.0);
  ff->eval();
  const auto x0 = torch::randn({3, 11, 16});
  auto xa = x0.clone().requires_grad_(true), xb = x0.clone().requires_grad_(true);
  const auto ya = ff(xa);
  const auto yb = ff->layer_norm(ff->w_2(torch::relu(ff->w_1(xb.transpose(1, 2)))).transpose(1, 2) + xb);
  EXPECT_LT((ya - yb).abs().max().item<float>(), 1e-5f);
  const auto w = torch::randn({3, 11, 16});
  (ya * w).sum().backward();
  std::map<std::string, torch::Tensor> ga;
  for (const auto& p : ff->named_parameters()) ga[p.key()] = p.value().grad().clone();
  ff->zero_grad();
  (yb * w).sum().backward();
  EXPECT_LT((xa.grad() - xb.grad()).abs().max().item<float>(), 1e-5f * xb.grad().abs().max().item<float>());
  for (const auto& p : ff->named_parameters()) {
    const double scale = p.value().grad().abs().max().item<double>();
    EXPECT_LT((ga[p.key()] - p.value().grad()).abs().max().item<double>(), 1e-5 * scale) << p.key();
  }
}

TEST(Network, ResamplingCommutesWithTheLastLayer) {
  // vertices() applies the spline before the last Linear; applying it after
  // (to every 16 ms frame's vertices) gives the same result.
  nn::Network net = make(2);
  torch::NoGradGuard no_grad;
  const auto ids = ids_of({"<sil>", "M", "AA1", "M", "<sil>"});
  const auto d = torch::tensor({4, 6, 9, 5, 7}, torch::kInt64).unsqueeze(0);
  const auto s = net->style(torch::randn({1, 2000}), torch::tensor({2000}, torch::kInt64));
  const auto dec = net->decode(ids, d, s);
  const std::int64_t f = resampled_frames(31, 0.016, 30);
  const auto v = net->vertices(dec, {f});
  const auto per_frame = net->vertex_out(torch::tanh(net->vertex_hidden(dec.hidden)))[0];  // [31, 150]
  const std::vector<float> m = spline_resample_matrix(31, 0.016, f, 1.0 / 30);
  const auto mt = torch::from_blob(const_cast<float*>(m.data()), {f, 31}, torch::kFloat32);
  EXPECT_LT((torch::matmul(mt, per_frame) - v[0]).abs().max().item<float>(), 1e-4);
}

TEST(Network, SameSeedSameNetworkAndOutputs) {
  nn::Network a = make(7), b = make(7), c = make(8);
  const auto pa = a->named_parameters(), pb = b->named_parameters(), pc = c->named_parameters();
  bool all_equal = true, any_differs = false;
  for (const auto& p : pa) {
    all_equal = all_equal && torch::equal(p.value(), pb[p.key()]);
    any_differs = any_differs || !torch::equal(p.value(), pc[p.key()]);
  }
  EXPECT_TRUE(all_equal);
  EXPECT_TRUE(any_differs);
  torch::NoGradGuard no_grad;
  const auto ids = ids_of({"HH", "AH0", "L", "OW1"});
  const auto d = torch::tensor({3, 3, 4, 8}, torch::kInt64).unsqueeze(0);
  const auto audio = torch::sin(torch::arange(3200).to(torch::kFloat32) * 0.05).unsqueeze(0);
  auto run = [&](nn::Network& n) {
    const auto s = n->style(audio, torch::tensor({3200}, torch::kInt64));
    return n->vertices(n->decode(ids, d, s), {9});
  };
  EXPECT_TRUE(torch::equal(run(a), run(b)));
}

TEST(Checkpoint, RoundTripsAndRefusesAMismatchNamingTheFirstTensor) {
  testing::TempDir dir;
  nn::Network net = make(3);
  save_checkpoint(dir / "ck.safetensors", net, {{"talkbench.provenance", "{\"stage\": \"test\"}"}});
  const LoadedCheckpoint ck = load_checkpoint(dir / "ck.safetensors");
  EXPECT_EQ(ck.net->config, net->config);
  EXPECT_EQ(ck.metadata.at("format"), kCheckpointFormat);
  EXPECT_EQ(ck.metadata.at("talkbench.provenance"), "{\"stage\": \"test\"}");
  for (const auto& p : net->named_parameters()) {
    EXPECT_TRUE(torch::equal(p.value(), ck.net->named_parameters()[p.key()])) << p.key();
  }
  // The same tensors under a config with another head size.
  const SafeTensors st = SafeTensors::read(dir / "ck.safetensors");
  std::vector<std::pair<std::string, NdArray>> tensors;
  for (const auto& info : st.tensors()) tensors.emplace_back(info.name, st.tensor(info.name));
  ModelConfig other = net->config;
  other.vertices = 51;
  auto meta = st.metadata();
  meta["talkbench.config"] = other.to_json().dump();
  write_safetensors(dir / "bad.safetensors", tensors, meta);
  try {
    load_checkpoint(dir / "bad.safetensors");
    FAIL();
  } catch (const ModelError& e) {
    EXPECT_NE(std::string(e.what()).find("the first mismatching tensor is 'vertex_head.out.weight', [150, 64] in the "
                                         "file and [153, 64] in the network"),
              std::string::npos)
        << e.what();
  }
  // A tensor missing from the file, and one the network lacks.
  auto fewer = tensors;
  fewer.erase(fewer.begin());
  write_safetensors(dir / "fewer.safetensors", fewer, st.metadata());
  EXPECT_THROW(load_checkpoint(dir / "fewer.safetensors"), ModelError);
  auto more = tensors;
  more.emplace_back("extra.weight", NdArray::from_vector<float>({1.0f}, {1}));
  write_safetensors(dir / "more.safetensors", more, st.metadata());
  try {
    load_checkpoint(dir / "more.safetensors");
    FAIL();
  } catch (const ModelError& e) {
    EXPECT_NE(std::string(e.what()).find("'extra.weight' ([1]), which the file has and the network lacks"),
              std::string::npos)
        << e.what();
  }
  // Hugging Face weights given as a checkpoint say what they are.
  write_safetensors(dir / "hf.safetensors",
                    {{"wav2vec2.encoder.pos_conv_embed.conv.weight_g", NdArray::from_vector<float>({1.0f}, {1})}});
  try {
    load_checkpoint(dir / "hf.safetensors");
    FAIL();
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("not a talkbench checkpoint"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("Hugging Face Wav2Vec2 weights"), std::string::npos) << e.what();
  }
}

// Editing changes the decoder's input only inside the edited span; through
// the decoder's attention and convolutions the output changes everywhere,
// but the change decays away from the span. Measured on the small
// configuration (seed 4): outside the span widened by the convolutions'
// reach (decoder layers x (kernel - 1) / 2 frames each side) the largest
// change is 0.21 of the largest change inside (global attention carries it
// there); asserted below 0.3.
TEST(Network, AnEditChangesFramesMostlyInsideItsSpanPlusTheReceptiveField) {
  nn::Network net = make(4);
  torch::NoGradGuard no_grad;
  const auto s = net->style(torch::randn({1, 4000}), torch::tensor({4000}, torch::kInt64));
  const std::vector<std::string> before = {"<sil>", "W", "IY1", "W", "AA1", "CH", "K", "AA0", "R", "T",
                                           "UW1", "N", "Z", "T", "AH0", "D", "EY1", "<sil>"};
  std::vector<std::string> after = before;
  // "watch cartoons" (phones 3..12) -> "read books" in the same frames.
  const std::vector<std::string> edit = {"R", "IY1", "D", "B", "UH1", "K", "S", "S", "S", "S"};
  for (std::size_t i = 0; i < edit.size(); ++i) after[3 + i] = edit[i];
  std::vector<std::int64_t> d(before.size(), 6);
  d.front() = d.back() = 20;
  const auto dur = torch::tensor(d, torch::kInt64).unsqueeze(0);
  const auto x0 = net->decode(ids_of(before), dur, s).hidden[0];
  const auto x1 = net->decode(ids_of(after), dur, s).hidden[0];
  const std::int64_t span_begin = 20 + 6 * 2, span_end = span_begin + 6 * 10;
  const auto change = (x1 - x0).abs().amax(1);  // per frame
  const std::int64_t reach = net->config.decoder.layers * (net->config.decoder.kernels[0] - 1) / 2;
  const double inside = change.slice(0, span_begin, span_end).max().item<double>();
  const double outside = std::max(change.slice(0, 0, span_begin - reach).max().item<double>(),
                                  change.slice(0, span_end + reach).max().item<double>());
  RecordProperty("inside", std::to_string(inside));
  RecordProperty("outside", std::to_string(outside));
  EXPECT_GT(inside, 0.0);
  EXPECT_LT(outside, 0.3 * inside) << "inside " << inside << " outside " << outside;
}

}  // namespace
}  // namespace tb
