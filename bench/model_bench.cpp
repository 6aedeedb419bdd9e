// BM_Infer5s, BM_Decode5s: inference of the reference network for 5 s of audio, everything after the
// front ends (audio normalisation, Mel, text, alignment): the style encoder
// on 5 s of reference audio, the phoneme encoder, length regulation, decoder,
// F_s2 and the spline resampling to 30 fps, for a VOCAset head (5023
// vertices). Arguments: configuration (0 small, 1 paper) and libtorch threads.
//
//   build/bench/model_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
//
// The paper: under 0.1 s on an RTX 3070 GPU (FaceFormer 2.5 s).

#include <benchmark/benchmark.h>

#include <ATen/Parallel.h>

#include "datasets/synth/head.h"
#include "model/losses.h"
#include "model/network.h"
#include "model/phones.h"
#include "model/spline.h"

namespace {

constexpr std::int64_t kSamples = 5 * 16000;
constexpr std::int64_t kMelFrames = 1 + kSamples / 256;  // 313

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
  const auto t = torch::arange(kSamples, torch::kFloat32) / 16000.0;
  it.audio = torch::sin(2 * M_PI * (200 + 100 * t) * t).unsqueeze(0);
  it.samples = torch::tensor({kSamples}, torch::kInt64);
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

}  // namespace

BENCHMARK_MAIN();
