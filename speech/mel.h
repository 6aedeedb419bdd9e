#pragma once
// The log-Mel spectrum of the model's front end (DESIGN.md section 7), equal
// to torchaudio's
//   MelSpectrogram(sample_rate=16000, n_fft=1024, win_length=1024, hop_length=256,
//                  f_min=0, f_max=8000, n_mels=80, power=1, center=True,
//                  pad_mode="reflect", norm="slaney", mel_scale="slaney")
// followed by log(max(x, floor)) (tests/fixtures/speech/make_mel_fixture.py
// checks it against torchaudio computed in float64).
//
// Input: x, N >= 1 mono samples at sample_rate_hz (16 kHz: speech/audio.h).
// Output: (T, M) float32, row-major, M = n_mels (80),
//   T = 1 + floor(N / hop)                 (centred frames)
// frame t centred on sample t * hop, i.e. t * hop / sample_rate_hz seconds
// (16 ms steps at hop 256, 16 kHz: 62.5 frames per second).
//
// Step by step, with n = n_fft (1024), K = n/2 + 1 (513) frequency bins:
//   1. padding: x is extended by n/2 samples on each side by reflection
//      without repeating the edge, x[-i] = x[i], x[N-1+i] = x[N-1-i]
//      (torch's reflect padding; for N <= n/2, where torch refuses, the
//      reflection repeats, as numpy.pad(mode="reflect") does: the padded
//      signal is x at index r(i), r(i) = |i| mod 2(N-1), folded as
//      2(N-1) - r when r >= N; a single sample is repeated);
//   2. window: periodic Hann, w[j] = 0.5 - 0.5 cos(2 pi j / n), j in [0, n);
//   3. spectrum: X_t[k] = sum_j w[j] xpad[t hop + j] e^(-2 pi i j k / n),
//      k in [0, K), by a real FFT of size n (a complex FFT of size n/2 on the
//      even/odd samples, then the split step), in double precision;
//      S_t[k] = |X_t[k]| (kMagnitude, the default, as the FastSpeech2 and
//      HiFi-GAN front ends use) or |X_t[k]|^2 (kPower);
//   4. Mel filterbank, Slaney's scale (Auditory Toolbox, librosa htk=False):
//        mel(f) = 3 f / 200                          for f < 1000 Hz,
//        mel(f) = 15 + 27 ln(f / 1000) / ln(6.4)     for f >= 1000 Hz,
//      M + 2 points equally spaced in mel from mel(f_min) to mel(f_max),
//      mapped back to Hz: f_0 < f_1 < ... < f_{M+1}; bin k sits at
//      k * (sample_rate_hz / 2) / (K - 1) Hz; filter m (0-based) is the
//      triangle rising from f_m to 1 at f_{m+1}, falling to 0 at f_{m+2},
//      scaled by Slaney's area normalisation 2 / (f_{m+2} - f_m)
//      (so each filter has unit area in Hz); E_t[m] = sum_k H_m[k] S_t[k],
//      applied sparsely (each filter spans only the bins inside
//      (f_m, f_{m+2})); at M = 80, 0 to 8 kHz, 16 kHz, each filter spans
//      4 to 37 bins (1001 weights in all, of 513 x 80);
//   5. log: Y_t[m] = ln(max(E_t[m], log_floor)) (natural log; floor 1e-5,
//      so Y >= ln(1e-5) = -11.51); or E itself with log = false.
//
// Scale: a 1 kHz sine of amplitude 1 is exactly bin 64 (1000 / 15.625 Hz);
// under the periodic Hann window a frame inside the signal has |X[64]| =
// n/4 = 256, |X[63]| = |X[65]| = n/8 = 128 and every other bin 0, so
// E[m] = 256 H_m[64] + 128 (H_m[63] + H_m[65]): filters 25, 26, 27 get 2.983,
// 9.589, 0.808 (ln: 1.093, 2.261, -0.213), every other filter ln(1e-5).
// Silence gives ln(floor) everywhere.
//
// Cost: about (N / hop) real FFTs of n points and a few thousand
// multiply-adds per frame; bench/mel_bench.cpp measures it. Deterministic:
// the same samples give the same bits (one thread, no FMA contraction).
//
// Example: 16000 samples of silence -> T = 1 + floor(16000 / 256) = 63 frames
// of 80 values, each ln(1e-5).

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace tb {

// What each FFT bin contributes before the filterbank.
enum class SpectrumPower {
  kMagnitude = 1,  // |X| (torchaudio power=1)
  kPower = 2,      // |X|^2 (torchaudio power=2)
};

struct MelOptions {
  int sample_rate_hz = 16000;                       // rate of the input samples
  int n_fft = 1024;                                 // FFT size = Hann window length; a power of two in [16, 65536]
  int hop = 256;                                    // samples between frame centres, in [1, n_fft]
  int n_mels = 80;                                  // filters, in [1, n_fft / 2 + 1]
  double f_min_hz = 0.0;                            // lowest filter edge, in [0, f_max_hz)
  double f_max_hz = 8000.0;                         // highest filter edge, in (f_min_hz, sample_rate_hz / 2]
  SpectrumPower power = SpectrumPower::kMagnitude;  // magnitude (default) or power spectrum
  bool log = true;                                  // natural log with the floor below; false: linear E
  double log_floor = 1e-5;                          // ln(max(E, log_floor)); finite, > 0

  // Throws ConfigError naming the field and its value ("MelOptions.hop: 0 is
  // outside [1, 1024]").
  void check() const;
  // Every field, for run provenance.
  nlohmann::json to_json() const;
};

// (frames, n_mels) float32, row-major: values[t * n_mels + m].
struct MelSpectrum {
  std::vector<float> values;
  std::int64_t frames = 0;
  int n_mels = 0;
  double frame_rate_hz = 0.0;  // sample_rate_hz / hop (62.5)
  float at(std::int64_t t, int m) const { return values[static_cast<std::size_t>(t * n_mels + m)]; }
};

// Slaney's mel scale (formula in step 4 above) and its inverse.
// Example: mel_slaney(1000) == 15, mel_slaney(6400) == 42, hz_from_mel_slaney(7.5) == 500.
double mel_slaney(double hz);
double hz_from_mel_slaney(double mel);

// The filterbank of step 4 as a dense (n_fft / 2 + 1, n_mels) row-major
// matrix, torchaudio.functional.melscale_fbanks(..., norm="slaney",
// mel_scale="slaney") in double. Throws ConfigError as check().
std::vector<double> mel_filterbank(const MelOptions& options);

// A plan: the window, FFT tables and sparse filterbank, computed once; then
// compute() on any number of signals (const: one plan may serve threads).
class MelSpectrogram {
 public:
  // Throws ConfigError as options.check().
  explicit MelSpectrogram(const MelOptions& options = {});

  // Steps 1-5 on samples at options().sample_rate_hz. Throws ShapeError on
  // no samples, FormatError("sample 12 is not a finite number") on NaN/inf.
  MelSpectrum compute(std::span<const float> samples) const;
  // The same into out[0, frames(n) * n_mels) (no allocation beyond a frame buffer).
  void compute_into(std::span<const float> samples, float* out) const;
  // 1 + floor(n / hop).
  std::int64_t frames(std::int64_t n) const { return 1 + n / options_.hop; }
  const MelOptions& options() const { return options_; }

  // Step 3 alone for one padded frame of n_fft samples: the K = n_fft/2 + 1
  // complex bins X[k] (re, im interleaved: 2K doubles) of the windowed
  // frame. For tests and the benchmark's reference run.
  void spectrum(const float* frame, double* out_re_im) const;

 private:
  struct Filter {
    int first_bin = 0;            // first bin with a nonzero weight
    std::vector<double> weights;  // weights of bins first_bin, first_bin + 1, ...
  };
  // The complex FFT of size n_fft/2 of z[k] = w[2k] f[2k] + i w[2k+1] f[2k+1]
  // (f: n_fft samples), in natural order, into re, im (n_fft/2 each).
  void transform(const float* frame, double* re, double* im) const;
  // |X[k]|^2, k in [0, n_fft/2], from transform()'s output.
  void power_spectrum(const double* re, const double* im, double* power) const;

  MelOptions options_;
  int half_ = 0;                       // n_fft / 2
  std::vector<int> gather_;            // 2 * bitrev(p): the even sample that lands at FFT position p
  std::vector<double> gather_w_even_;  // w[gather_[p]]
  std::vector<double> gather_w_odd_;   // w[gather_[p] + 1]
  // Per radix-4 pass of span 4h: w^(2j), w^j, w^(3j) (re then im, h each),
  // w = e^(-2 pi i / 4h); for a last radix-2 pass of span 2h: e^(-2 pi i j / 2h).
  std::vector<double> twiddles_;
  std::vector<double> split_re_, split_im_;  // e^(-2 pi i k / n_fft), k in [0, n_fft/2]
  std::vector<Filter> filters_;
};

// MelSpectrogram(options).compute(samples).
MelSpectrum log_mel_spectrogram(std::span<const float> samples, const MelOptions& options = {});

}  // namespace tb
