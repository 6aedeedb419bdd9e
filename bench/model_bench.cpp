// BM_StageTwoStep: one Stage II training step; BM_StageTwoLoss: its loss (below).
// BM_Infer5s, BM_Decode5s: inference of the reference network for 5 s of audio, everything after the
// front ends (audio normalisation, Mel, text, alignment): the style encoder
// on 5 s of reference audio, the phoneme encoder, length regulation, decoder,
// F_s2 and the spline resampling to 30 fps, for a VOCAset head (5023
// vertices). Arguments: configuration (0 small, 1 paper) and libtorch threads.
//
//   build/bench/model_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
//
// The paper: under 0.1 s on an RTX 3070 GPU (FaceFormer 2.5 s).

#include <cmath>

#include <benchmark/benchmark.h>

#include <ATen/Parallel.h>

#include "datasets/synth/head.h"
#include "model/losses.h"
#include "model/network.h"
#include "model/phones.h"
#include "model/spline.h"

namespace {

constexpr std::int64_t kModelSamples = 5 * 16000;
constexpr std::int64_t kMelFrames = 1 + kModelSamples / 256;  // 313

struct Item {
  torch::Tensor ids, durations, audio, samples;
  std::int64_t out_frames = 0;
};

// 5 s of speech-like content: 60 phones (about 12 per second, as read
// speech has) over the 313 Mel frames; the reference audio a chirp.
Item make_item() {
  Item it;
  const std::int64_t phones = 60;
  std::vector<std::int64_t> ids, durs;
  for (std::int64_t i = 0; i < phones; ++i) {
    ids.push_back(2 + (i * 7) % (tb::phone_vocabulary_size() - 2));
    durs.push_back(kMelFrames / phones + (i < kMelFrames % phones ? 1 : 0));
  }
  it.ids = torch::tensor(ids, torch::kInt64).unsqueeze(0);
  it.durations = torch::tensor(durs, torch::kInt64).unsqueeze(0);
  const auto t = torch::arange(kModelSamples, torch::kFloat32) / 16000.0;
  it.audio = torch::sin(2 * M_PI * (200 + 100 * t) * t).unsqueeze(0);
  it.samples = torch::tensor({kModelSamples}, torch::kInt64);
  it.out_frames = tb::resampled_frames(kMelFrames, 0.016, 30.0);
  return it;
}

// The configuration of range(0) (0 small, 1 paper) on range(1) threads.
tb::nn::Network bench_network(benchmark::State& state) {
  const bool paper = state.range(0) == 1;
  tb::nn::tune_cpu_runtime(static_cast<int>(state.range(1)));
  torch::manual_seed(0);
  tb::nn::Network net(tb::ModelConfig::preset(paper ? "paper" : "small"));
  net->eval();
  state.SetLabel(paper ? "paper" : "small");
  return net;
}

void BM_Infer5s(benchmark::State& state) {
  tb::nn::Network net = bench_network(state);
  const Item it = make_item();
  torch::NoGradGuard no_grad;
  for (auto _ : state) {
    const auto style = net->style(it.audio, it.samples);
    const auto d = net->decode(it.ids, it.durations, style);
    auto v = net->vertices(d, {it.out_frames});
    benchmark::DoNotOptimize(v.data_ptr<float>());
  }
}
BENCHMARK(BM_Infer5s)->ArgsProduct({{0}, {1, 2}})->Unit(benchmark::kMillisecond)->MinTime(2.0)->UseRealTime();
BENCHMARK(BM_Infer5s)->ArgsProduct({{1}, {1, 2}})->Unit(benchmark::kMillisecond)->MinTime(5.0)->UseRealTime();

// The same without the style encoder (the style vector given), to show where
// the time goes.
void BM_Decode5s(benchmark::State& state) {
  tb::nn::Network net = bench_network(state);
  const Item it = make_item();
  torch::NoGradGuard no_grad;
  const auto style = torch::zeros({1, net->config.style_dim});
  for (auto _ : state) {
    const auto d = net->decode(it.ids, it.durations, style);
    auto v = net->vertices(d, {it.out_frames});
    benchmark::DoNotOptimize(v.data_ptr<float>());
  }
}
BENCHMARK(BM_Decode5s)->ArgsProduct({{0, 1}, {1, 2}})->Unit(benchmark::kMillisecond)->MinTime(2.0)->UseRealTime();

// Lap-Mod against the Laplacian of every predicted frame, one training
// step's loss term (forward and backward) at BIWI's size: 23370 vertices,
// a batch of 8 x 150 frames, F_s2's last layer 100 -> 70110. Lap-Mod needs W
// alone; the per-frame loss needs the frames (W h + b) and its gradient
// flows back through them to W and h. Argument: 0 Lap-Mod, 1 per frame
// (the frames computed in the step), 2 per frame with the frames given.
void BM_LaplacianLoss(benchmark::State& state) {
  tb::nn::tune_cpu_runtime(1);
  static const tb::HeadMesh head = tb::make_head(tb::HeadPreset::kBiwi);
  static const torch::Tensor lap = tb::nn::laplacian_tensor(head.topology.uniform_laplacian());
  const std::int64_t v = head.topology.num_vertices(), d = 100;
  torch::manual_seed(0);
  torch::nn::Linear out(d, 3 * v);
  const auto h = torch::randn({8, 150, d}, torch::requires_grad());
  // Arg 2: the frames already computed (as the vertex loss needs them):
  // only the term's own forward and backward into the frames.
  torch::Tensor frames;
  if (state.range(0) == 2) {
    torch::NoGradGuard no_grad;
    frames = out(h).detach().requires_grad_(true);
  }
  for (auto _ : state) {
    out->zero_grad();
    if (frames.defined()) frames.mutable_grad() = torch::Tensor();
    torch::Tensor loss = state.range(0) == 0   ? tb::nn::lap_mod_loss(out->weight, lap)
                         : state.range(0) == 1 ? tb::nn::frame_laplacian_loss(out(h), torch::Tensor(), lap)
                                               : tb::nn::frame_laplacian_loss(frames, torch::Tensor(), lap);
    loss.backward();
    benchmark::DoNotOptimize(loss.item<float>());
  }
  state.SetLabel(state.range(0) == 0 ? "Lap-Mod(W)" : state.range(0) == 1 ? "every frame" : "every frame, frames given");
}
BENCHMARK(BM_LaplacianLoss)->Arg(0)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->MinTime(2.0)->UseRealTime();

// One Stage II training step as model/training.cpp runs it: the style
// encoder, the phoneme encoder (eval mode, frozen), length regulation, the
// decoder, F_s2 with the resampling to 30 fps, nn::stage_two_loss with the
// defaults of StageTwoLoss (weighted vertices, landmarks, temporal terms,
// Lap-Mod with the cotangent Laplacian), the backward pass, the gradient-norm
// clip and the Adam update, for a VOCAset head (5023 vertices) and a batch
// of 8 utterances of about 4 s (120 frames at 30 fps, about 12 phones per
// second; the style audio is the utterance's own; make_step_batch).
// Arguments: configuration (0 small, 1 paper), libtorch threads, whether the
// Wav2Vec2 feature encoders are frozen (nn::frozen_in_stage_two; their
// features then computed once per clip, so a step of a later epoch, as every
// step after the first here), and the batch (0 bucketed, 1 spread over 3-5 s).
// The network starts from the seed (the tensors' values do not change the
// work done).
struct StepBatch {
  torch::Tensor ids, durations, audio, samples, target, pad;
  std::vector<std::int64_t> frames;
};

// Utterances of (bucketed) 3.9, 3.93, ..., 4.1 s, as a length-bucketed
// batch of a VOCAset-size corpus holds (model/training_plan.h: sorted by
// length, cut into consecutive batches), or (spread) 3.0, 3.29, ..., 5.0 s,
// the whole range in one batch (the decoder and the style transformer then
// run 20% padding). The same 32 s of audio in all.
StepBatch make_step_batch(std::int64_t items, std::int64_t vertices, bool spread = false) {
  StepBatch b;
  std::vector<double> seconds;
  for (std::int64_t i = 0; i < items; ++i) {
    const double u = static_cast<double>(i) / static_cast<double>(std::max<std::int64_t>(items - 1, 1));
    seconds.push_back(spread ? 3.0 + 2.0 * u : 3.9 + 0.2 * u);
  }
  const auto s_max = static_cast<std::int64_t>(seconds.back() * 16000);
  std::int64_t p_max = 0, f_max = 0;
  std::vector<std::vector<std::int64_t>> ids(items), durs(items);
  for (std::int64_t i = 0; i < items; ++i) {
    const auto samples = static_cast<std::int64_t>(seconds[i] * 16000);
    const std::int64_t mel = 1 + samples / 256;
    const auto phones = static_cast<std::int64_t>(std::lround(12 * seconds[i]));
    for (std::int64_t k = 0; k < phones; ++k) {
      ids[i].push_back(2 + (k * 7 + i) % (tb::phone_vocabulary_size() - 2));
      durs[i].push_back(mel / phones + (k < mel % phones ? 1 : 0));
    }
    p_max = std::max(p_max, phones);
    b.frames.push_back(tb::resampled_frames(mel, 0.016, 30.0));
    f_max = std::max(f_max, b.frames.back());
  }
  b.ids = torch::zeros({items, p_max}, torch::kInt64);
  b.durations = torch::zeros({items, p_max}, torch::kInt64);
  b.audio = torch::zeros({items, s_max});
  b.samples = torch::zeros({items}, torch::kInt64);
  b.target = torch::zeros({items, f_max, 3 * vertices});
  b.pad = torch::ones({items, f_max}, torch::kBool);
  const auto face = 10 * torch::randn({1, 3 * vertices});
  for (std::int64_t i = 0; i < items; ++i) {
    const auto n = static_cast<std::int64_t>(ids[i].size());
    b.ids[i].slice(0, 0, n).copy_(torch::tensor(ids[i], torch::kInt64));
    b.durations[i].slice(0, 0, n).copy_(torch::tensor(durs[i], torch::kInt64));
    const auto samples = static_cast<std::int64_t>(seconds[i] * 16000);
    const auto t = torch::arange(samples, torch::kFloat32) / 16000.0;
    b.audio[i].slice(0, 0, samples).copy_(torch::sin(2 * M_PI * (150 + 40 * i + 100 * t) * t) + 0.05 * torch::randn({samples}));
    b.samples[i] = samples;
    // Faces about 10 units from 0 (VOCAset x 100), a subject's own by about
    // 0.5, moving by about 0.1.
    b.target[i].slice(0, 0, b.frames[i]).copy_(face + 0.5 * torch::randn({1, 3 * vertices}) +
                                               0.1 * torch::randn({b.frames[i], 3 * vertices}));
    b.pad[i].slice(0, 0, b.frames[i]).fill_(false);
  }
  return b;
}

tb::nn::StageTwoLossContext step_loss_context(const tb::HeadMesh& head) {
  const std::int64_t v = head.num_vertices();
  tb::nn::StageTwoLossContext c;
  // The two VOCAset levels of the weighting mask, 0.5 and 1.5.
  c.weights = torch::full({v}, 0.5f);
  c.weights.slice(0, 0, v / 5).fill_(1.5f);
  c.ones = torch::ones({v});
  std::vector<std::int32_t> ids;
  std::vector<float> bary;
  for (const auto& l : head.landmarks.landmarks()) {
    ids.insert(ids.end(), l.vertices.begin(), l.vertices.end());
    bary.insert(bary.end(), l.weights.begin(), l.weights.end());
  }
  c.set_landmarks(ids, bary, v);
  c.landmark_weights = tb::nn::landmark_weights(68, 2.0);
  c.laplacian = tb::nn::laplacian_tensor(head.topology.cotangent_laplacian(head.positions.data(), v));
  return c;
}

// Stage II's loss alone, forward and backward from F_s2's resampled hidden
// frames x [8, F, 64] (the small configuration's) through its last layer,
// for the step's (bucketed) batch: argument 0 the formulas term by term from the
// vertices (nn::stage_two_loss_reference: the vertices formed, masked, the
// landmarks as dense [68 x 5023] products; the loss of training before the
// fused pass), 1 nn::stage_two_loss (the fused pass, landmarks from W's rows).
void BM_StageTwoLoss(benchmark::State& state) {
  tb::nn::tune_cpu_runtime(1);
  static const tb::HeadMesh head = tb::make_head(tb::HeadPreset::kVoca);
  torch::manual_seed(0);
  const StepBatch b = make_step_batch(8, head.num_vertices());
  const tb::nn::StageTwoLossContext lc = step_loss_context(head);
  const tb::StageTwoLoss o;
  torch::nn::Linear out(64, 3 * head.num_vertices());
  const auto valid = b.pad.logical_not().unsqueeze(-1);
  const auto x = (torch::randn({8, b.target.size(1), 64}) * valid).requires_grad_(true);
  for (auto _ : state) {
    out->zero_grad();
    x.mutable_grad() = torch::Tensor();
    const tb::nn::StageTwoTerms loss =
        state.range(0) == 0
            ? tb::nn::stage_two_loss_reference(o, lc, out(x).masked_fill(valid.logical_not(), 0.0), b.target, b.pad,
                                               out->weight)
            : tb::nn::stage_two_loss(o, lc, x, b.target, b.pad, out->weight, out->bias);
    loss.total.backward();
    benchmark::DoNotOptimize(out->weight.grad().data_ptr<float>());
  }
  state.SetLabel(state.range(0) == 0 ? "formulas" : "fused");
}
BENCHMARK(BM_StageTwoLoss)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->MinWarmUpTime(1.0)->MinTime(2.0)->UseRealTime();

void BM_StageTwoStep(benchmark::State& state) {
  tb::nn::Network net = bench_network(state);
  static const tb::HeadMesh head = tb::make_head(tb::HeadPreset::kVoca);
  torch::manual_seed(0);
  const StepBatch b = make_step_batch(8, head.num_vertices(), state.range(3) == 1);
  const tb::nn::StageTwoLossContext lc = step_loss_context(head);
  const tb::StageTwoLoss o;  // the defaults
  // Stage II trains the style encoder, the decoder and F_s2.
  std::vector<torch::Tensor> params, adam_m, adam_v;
  for (auto& p : net->named_parameters()) {
    const bool frozen = p.key().rfind("encoder.", 0) == 0 || p.key().rfind("mel_linear.", 0) == 0 ||
                        (state.range(2) == 1 && tb::nn::frozen_in_stage_two(p.key()));
    p.value().set_requires_grad(!frozen);
    if (frozen) continue;
    params.push_back(p.value());
    adam_m.push_back(torch::zeros_like(p.value()));
    adam_v.push_back(torch::zeros_like(p.value()));
  }
  {
    // F_s2's bias at the batch's mean frame, as training starts it (at the training items' mean).
    torch::NoGradGuard no_grad;
    const auto valid = b.pad.logical_not().unsqueeze(-1).to(torch::kFloat32);
    net->vertex_out->bias.copy_((b.target * valid).sum(std::vector<std::int64_t>{0, 1}) / valid.sum());
  }
  net->train();
  net->encoder->eval();
  std::int64_t step = 0;
  double first_loss = 0;
  for (auto _ : state) {
    for (auto& p : params) p.mutable_grad() = torch::Tensor();
    const auto style = net->style(b.audio, b.samples);
    const auto d = net->decode(b.ids, b.durations, style);
    const auto x = net->resampled(d, b.frames);
    const tb::nn::StageTwoTerms loss =
        tb::nn::stage_two_loss(o, lc, x, b.target, b.pad, net->vertex_out->weight, net->vertex_out->bias);
    loss.total.backward();
    if (step == 0) first_loss = loss.total.item<double>();
    // The clip (1.0) and Adam (lr 1e-4, betas 0.9 and 0.98) of the training loop.
    torch::NoGradGuard no_grad;
    double norm_sq = 0;
    for (auto& p : params) {
      if (p.grad().defined()) norm_sq += p.grad().pow(2).sum().item<double>();
    }
    const double norm = std::sqrt(norm_sq), scale = norm > 1.0 ? 1.0 / (norm + 1e-6) : 1.0;
    ++step;
    const double bc1 = 1.0 - std::pow(0.9, step), bc2 = 1.0 - std::pow(0.98, step);
    for (std::size_t i = 0; i < params.size(); ++i) {
      if (!params[i].grad().defined()) continue;
      const auto g = params[i].grad() * scale;
      adam_m[i].mul_(0.9).add_(g, 0.1);
      adam_v[i].mul_(0.98).addcmul_(g, g, 0.02);
      params[i].addcdiv_(adam_m[i], (adam_v[i] / bc2).sqrt_().add_(1e-9), -1e-4 / bc1);
    }
  }
  state.counters["first_loss"] = first_loss;  // the same in every version that computes the same loss
}
BENCHMARK(BM_StageTwoStep)
    ->ArgsProduct({{0}, {1, 2}, {0, 1}, {0, 1}})
    ->Unit(benchmark::kMillisecond)
    ->MinWarmUpTime(2.0)
    ->MinTime(3.0)
    ->UseRealTime();
// The paper configuration: one step after one warm-up step (many seconds each).
BENCHMARK(BM_StageTwoStep)
    ->ArgsProduct({{1}, {1}, {0, 1}, {0}})
    ->Unit(benchmark::kMillisecond)
    ->MinWarmUpTime(0.1)
    ->MinTime(1.0)
    ->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
