// Throughput of the metric kernels against one plain read of the same bytes.
//
// Data: a BIWI-size sequence (300 frames x 23370 vertices) and a VOCAset-size
// test split (40 sequences x 150 frames x 5023 vertices), prediction and
// ground truth, seeded random. Bytes processed = the vertex data of both
// (2 x T x V x 3 x 4 bytes), so every figure is GB/s of vertex data and the
// ratio read / metric is the cost of the metric in units of one read.
// Vertex sets of the real sizes (BIWI lips 4996, upper face 7784; FLAME lips
// 250, forehead-like 1787), seeded random ids.
//
//   bench_metrics --benchmark_repetitions=5 --benchmark_report_aggregates_only=true

#include <benchmark/benchmark.h>

#include <algorithm>
#include <numeric>
#include <random>
#include <thread>

#include "core/digest.h"
#include "metrics/registry.h"

namespace {

using namespace tb;

struct Data {
  std::vector<VertexSequence> pred, gt;
  std::vector<float> tmpl;
  VertexSet lips, upper, lip_pair;
  LandmarkEmbedding landmarks;
  std::int64_t bytes = 0;
};

VertexSet random_set(const char* name, std::int64_t vertices, std::int64_t n, std::uint64_t seed) {
  std::vector<std::int64_t> ids(static_cast<std::size_t>(vertices));
  std::iota(ids.begin(), ids.end(), 0);
  std::mt19937_64 rng(seed);
  std::shuffle(ids.begin(), ids.end(), rng);
  ids.resize(static_cast<std::size_t>(n));
  return VertexSet::from_ids(name, ids);
}

Data make_data(int sequences, std::int64_t frames, std::int64_t vertices, std::int64_t lips, std::int64_t upper) {
  Data d;
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<float> u(-0.1f, 0.1f);
  d.tmpl.resize(static_cast<std::size_t>(3 * vertices));
  for (float& x : d.tmpl) x = u(rng);
  for (int s = 0; s < sequences; ++s) {
    for (auto* list : {&d.pred, &d.gt}) {
      VertexSequence x(frames, vertices, 30.0, "m");
      float* p = x.mutable_data();
      for (std::int64_t t = 0; t < frames; ++t) {
        for (std::int64_t i = 0; i < 3 * vertices; ++i) p[t * 3 * vertices + i] = d.tmpl[i] + 0.001f * u(rng);
      }
      d.bytes += static_cast<std::int64_t>(x.size() * sizeof(float));
      list->push_back(std::move(x));
    }
  }
  d.lips = random_set("lips", vertices, lips, 2);
  d.upper = random_set("upper", vertices, upper, 3);
  d.lip_pair = random_set("lip_pair", vertices, 2, 4);
  std::vector<LandmarkEmbedding::Landmark> lm(68);
  std::uniform_int_distribution<std::int32_t> vid(0, static_cast<std::int32_t>(vertices - 1));
  for (auto& l : lm) {
    l.vertices = {vid(rng), vid(rng), vid(rng)};
    l.weights = {0.2f, 0.3f, 0.5f};
  }
  d.landmarks = LandmarkEmbedding(lm);
  return d;
}

const Data& biwi() {
  static const Data d = make_data(1, 300, 23370, 4996, 7784);
  return d;
}
const Data& voca() {
  static const Data d = make_data(40, 150, 5023, 250, 1787);
  return d;
}

MetricContext context_of(const Data& d) {
  MetricContext c;
  c.units = "m";
  c.scale = 100;
  c.mm_per_unit = 1000;
  c.lips = &d.lips;
  c.upper_face = &d.upper;
  c.landmarks = &d.landmarks;
  c.lip_pair = &d.lip_pair;
  return c;
}

// The reference: one plain read (a float sum) of the same bytes.
double read_range(const Data& d, std::size_t first, std::size_t last) {
  double total = 0.0;
  for (std::size_t s = first; s < last; ++s) {
    for (const VertexSequence* x : {&d.pred[s], &d.gt[s]}) {
      const float* p = x->data();
      const std::size_t n = x->size();
      float acc[8] = {0, 0, 0, 0, 0, 0, 0, 0};
      for (std::size_t i = 0; i + 8 <= n; i += 8) {
        for (int k = 0; k < 8; ++k) acc[k] += p[i + k];
      }
      for (float a : acc) total += a;
    }
  }
  return total;
}

double score_range(const Data& d, MetricEvaluator& e, std::size_t first, std::size_t last) {
  double total = 0.0;
  for (std::size_t s = first; s < last; ++s) {
    const SequenceScores r = e.evaluate({&d.pred[s], &d.gt[s], d.tmpl.data()});
    for (const SequenceValue& v : r.values) total += v.value;
  }
  return total;
}

void run_read(benchmark::State& state, const Data* d, int threads) {
  for (auto _ : state) {
    if (threads == 1) {
      benchmark::DoNotOptimize(read_range(*d, 0, d->pred.size()));
    } else {
      double a = 0, b = 0;
      const std::size_t half = d->pred.size() / 2;
      std::thread t([&] { a = read_range(*d, 0, half); });
      b = read_range(*d, half, d->pred.size());
      t.join();
      benchmark::DoNotOptimize(a + b);
    }
  }
  state.SetBytesProcessed(state.iterations() * d->bytes);
}

// xxh3 of the same bytes: what the resume fingerprints (core/digest.h) add to
// each read, in units of one read.
void run_hash(benchmark::State& state, const Data* d) {
  for (auto _ : state) {
    std::uint64_t h = 0;
    for (std::size_t s = 0; s < d->pred.size(); ++s)
      h ^= xxh3_64(d->pred[s].data(), d->pred[s].size() * sizeof(float)) ^
           xxh3_64(d->gt[s].data(), d->gt[s].size() * sizeof(float));
    benchmark::DoNotOptimize(h);
  }
  state.SetBytesProcessed(state.iterations() * d->bytes);
}

void run_metrics(benchmark::State& state, const Data* d, std::vector<std::string> names, bool maps, int threads) {
  EvaluateOptions o;
  o.vertex_error_map = maps;
  o.gt_variation_map = maps;
  o.mouth_series = maps;
  MetricEvaluator e1(names, context_of(*d), o), e2(names, context_of(*d), o);
  for (auto _ : state) {
    if (threads == 1) {
      benchmark::DoNotOptimize(score_range(*d, e1, 0, d->pred.size()));
    } else {
      double a = 0, b = 0;
      const std::size_t half = d->pred.size() / 2;
      std::thread t([&] { a = score_range(*d, e1, 0, half); });
      b = score_range(*d, e2, half, d->pred.size());
      t.join();
      benchmark::DoNotOptimize(a + b);
    }
  }
  state.SetBytesProcessed(state.iterations() * d->bytes);
}

void register_all() {
  const std::pair<const char*, const Data* (*)()> sets[] = {{"biwi_1x300x23370", [] { return &biwi(); }},
                                                            {"voca_40x150x5023", [] { return &voca(); }}};
  for (const auto& [label, get] : sets) {
    const Data* d = get();
    const std::string l = label;
    benchmark::RegisterBenchmark(("read/" + l).c_str(), run_read, d, 1)->Unit(benchmark::kMillisecond)->UseRealTime();
    benchmark::RegisterBenchmark(("xxh3/" + l).c_str(), run_hash, d)->Unit(benchmark::kMillisecond)->UseRealTime();
    for (const std::string& m : metric_names()) {
      benchmark::RegisterBenchmark(("metric/" + l + "/" + m).c_str(), run_metrics, d, std::vector<std::string>{m},
                                   false, 1)
          ->Unit(benchmark::kMillisecond)
          ->UseRealTime();
    }
    benchmark::RegisterBenchmark(("all_metrics/" + l).c_str(), run_metrics, d, metric_names(), false, 1)
        ->Unit(benchmark::kMillisecond)
        ->UseRealTime();
    benchmark::RegisterBenchmark(("all_metrics_and_maps/" + l).c_str(), run_metrics, d, metric_names(), true, 1)
        ->Unit(benchmark::kMillisecond)
        ->UseRealTime();
    if (d->pred.size() >= 2) {
      benchmark::RegisterBenchmark(("read_2threads/" + l).c_str(), run_read, d, 2)
          ->Unit(benchmark::kMillisecond)
          ->UseRealTime();
      benchmark::RegisterBenchmark(("all_metrics_and_maps_2threads/" + l).c_str(), run_metrics, d, metric_names(),
                                   true, 2)
          ->Unit(benchmark::kMillisecond)
          ->UseRealTime();
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  register_all();
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
