// The log-Mel front end (speech/mel.h) on 5 s of 16 kHz audio, one thread,
// against two references in the same process:
//   reference/fft_313_frames    the windowed 1024-point real FFTs alone
//                               (MelSpectrogram::spectrum on 313 frames, the
//                               count 5 s gives), so mel / fft is what the
//                               rest (padding, |X|, filters, log) costs on top;
//   reference/pass_over_samples one pass over the 80000 samples (a double sum),
//                               so mel / pass is the cost in units of reading
//                               the input once.
// Data: seeded white noise plus a tone (the values do not change the work).
// The goal (issue 13) is under 2 ms for mel/5s.
//
//   mel_bench --benchmark_repetitions=10 --benchmark_report_aggregates_only=true
//
// After the runs, the medians and their ratios are printed, one line each.

#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdio>
#include <map>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "speech/mel.h"

namespace {

using namespace tb;

constexpr int kSamples = 5 * 16000;

const std::vector<float>& audio() {
  static const std::vector<float> x = [] {
    std::vector<float> v(kSamples);
    std::mt19937 rng(5);
    std::normal_distribution<float> noise(0.0f, 0.1f);
    for (int i = 0; i < kSamples; ++i)
      v[i] = noise(rng) + 0.5f * static_cast<float>(std::sin(2.0 * std::numbers::pi * 220.0 * i / 16000.0));
    return v;
  }();
  return x;
}

void mel_5s(benchmark::State& state) {
  const MelSpectrogram mel;
  std::vector<float> out(static_cast<std::size_t>(mel.frames(kSamples)) * 80);
  for (auto _ : state) {
    mel.compute_into(audio(), out.data());
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  state.counters["frames"] = static_cast<double>(mel.frames(kSamples));
}

void mel_5s_with_plan(benchmark::State& state) {
  for (auto _ : state) {
    MelSpectrum s = log_mel_spectrogram(audio());
    benchmark::DoNotOptimize(s.values.data());
  }
}

void fft_313_frames(benchmark::State& state) {
  const MelSpectrogram mel;
  const std::int64_t frames = mel.frames(kSamples);
  std::vector<double> bins(1026);
  for (auto _ : state) {
    for (std::int64_t t = 0; t < frames; ++t) {
      // Interior frames of the same signal (the edge frames' padding is the mel run's own cost).
      const std::int64_t start = std::min<std::int64_t>(t * 256, kSamples - 1024);
      mel.spectrum(audio().data() + start, bins.data());
      benchmark::DoNotOptimize(bins.data());
    }
  }
}

void pass_over_samples(benchmark::State& state) {
  for (auto _ : state) {
    double sum = 0.0;
    for (float v : audio()) sum += v;
    benchmark::DoNotOptimize(sum);
  }
}

// Keeps the median real and CPU time of each benchmark (over the
// repetitions; a single run's own without them) to print ratios at the end.
class RatioReporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    ConsoleReporter::ReportRuns(runs);
    for (const Run& r : runs) {
      const bool median = r.run_type == Run::RT_Aggregate && r.aggregate_name == "median";
      const bool single = r.run_type == Run::RT_Iteration && medians_.count(r.run_name.function_name) == 0;
      if (median || single)  // in the benchmark's unit (us)
        medians_[r.run_name.function_name] = {r.GetAdjustedRealTime(), r.GetAdjustedCPUTime()};
    }
  }
  void print_ratios() const {
    const auto get = [&](const std::string& name) {
      const auto it = medians_.find(name);
      return it != medians_.end() ? it->second : Times{std::nan(""), std::nan("")};
    };
    const Times mel = get("mel/5s"), plan = get("mel/5s_with_plan"), fft = get("reference/fft_313_frames"),
                pass = get("reference/pass_over_samples");
    std::printf(
        "\nmedians, real (cpu) us: mel/5s %.0f (%.0f), mel/5s_with_plan %.0f (%.0f), fft alone %.0f (%.0f), "
        "one pass %.1f (%.1f)\n",
        mel.real, mel.cpu, plan.real, plan.cpu, fft.real, fft.cpu, pass.real, pass.cpu);
    std::printf("ratios, real (cpu): mel / fft %.2f (%.2f), mel / pass %.1f (%.1f); goal mel/5s < 2000 us: %s\n",
                mel.real / fft.real, mel.cpu / fft.cpu, mel.real / pass.real, mel.cpu / pass.cpu,
                mel.real < 2000.0 ? "met" : "NOT met (real time)");
  }

 private:
  struct Times {
    double real, cpu;
  };
  std::map<std::string, Times> medians_;
};

}  // namespace

int main(int argc, char** argv) {
  benchmark::RegisterBenchmark("mel/5s", mel_5s)->Unit(benchmark::kMicrosecond)->UseRealTime();
  benchmark::RegisterBenchmark("mel/5s_with_plan", mel_5s_with_plan)->Unit(benchmark::kMicrosecond)->UseRealTime();
  benchmark::RegisterBenchmark("reference/fft_313_frames", fft_313_frames)
      ->Unit(benchmark::kMicrosecond)
      ->UseRealTime();
  benchmark::RegisterBenchmark("reference/pass_over_samples", pass_over_samples)
      ->Unit(benchmark::kMicrosecond)
      ->UseRealTime();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  RatioReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  reporter.print_ratios();
  benchmark::Shutdown();
  return 0;
}
