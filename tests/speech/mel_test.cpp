#include "speech/mel.h"

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdio>
#include <fstream>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "datasets/formats/npy.h"
#include "datasets/formats/pickle.h"
#include "datasets/formats/wav.h"
#include "runners/commands.h"
#include "speech/audio.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

std::vector<float> sine(int n, double hz, double amplitude, int rate_hz = 16000, double phase = 0.0) {
  std::vector<float> x(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i)
    x[i] = static_cast<float>(amplitude * std::sin(2.0 * std::numbers::pi * hz * i / rate_hz + phase));
  return x;
}

// ---------------------------------------------------------------- scale and filters

TEST(MelScale, SlaneyValuesByHand) {
  EXPECT_DOUBLE_EQ(mel_slaney(0.0), 0.0);
  EXPECT_DOUBLE_EQ(mel_slaney(500.0), 7.5);      // 500 / (200/3)
  EXPECT_DOUBLE_EQ(mel_slaney(1000.0), 15.0);    // the knee
  EXPECT_NEAR(mel_slaney(6400.0), 42.0, 1e-12);  // 15 + 27 ln(6.4) / ln(6.4)
  EXPECT_NEAR(mel_slaney(8000.0), 45.245640471924965, 1e-12);
  EXPECT_DOUBLE_EQ(hz_from_mel_slaney(7.5), 500.0);
  EXPECT_NEAR(hz_from_mel_slaney(42.0), 6400.0, 1e-9);
  for (double hz : {10.0, 999.0, 1000.0, 1234.5, 7999.0})
    EXPECT_NEAR(hz_from_mel_slaney(mel_slaney(hz)), hz, 1e-9 * hz);
}

TEST(MelFilterbank, HandValuesAndSlaneyArea) {
  const MelOptions o;
  const std::vector<double> fb = mel_filterbank(o);
  ASSERT_EQ(fb.size(), 513u * 80u);
  // Filter 0 rises from 0 Hz to f_1 = hz(45.2456 / 81) = 37.239 Hz and falls to
  // f_2 = 74.478 Hz; bin 1 sits at 15.625 Hz: (15.625 / 37.239) * 2 / 74.478.
  EXPECT_NEAR(fb[1 * 80 + 0], 0.011267280375145402, 1e-15);
  EXPECT_NEAR(fb[2 * 80 + 0], 0.022534560750290804, 1e-15);
  EXPECT_EQ(fb[0 * 80 + 0], 0.0);
  EXPECT_EQ(fb[5 * 80 + 0], 0.0);
  // Slaney's normalisation gives every triangle unit area in Hz; sampled on
  // 15.625 Hz bins the sums stay within 3% of 1 (torchaudio's: 0.973 to 1.039).
  for (int m = 0; m < 80; ++m) {
    double area = 0.0;
    int nonzero = 0;
    for (int k = 0; k < 513; ++k) {
      area += fb[static_cast<std::size_t>(k) * 80 + m] * 15.625;
      nonzero += fb[static_cast<std::size_t>(k) * 80 + m] > 0.0;
      EXPECT_GE(fb[static_cast<std::size_t>(k) * 80 + m], 0.0);
    }
    EXPECT_NEAR(area, 1.0, 0.04) << "filter " << m;
    EXPECT_GE(nonzero, 4) << "filter " << m;
  }
}

// ---------------------------------------------------------------- options

TEST(MelOptions, CheckNamesTheFieldAndValue) {
  const auto message = [](const MelOptions& o) {
    try {
      o.check();
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  MelOptions o;
  EXPECT_EQ(message(o), "no error");
  o = {};
  o.hop = 0;
  EXPECT_EQ(message(o), "MelOptions.hop: 0 is outside [1, 1024] (n_fft)");
  o = {};
  o.n_fft = 1000;
  EXPECT_EQ(message(o), "MelOptions.n_fft: 1000 is not a power of two in [16, 65536]");
  o = {};
  o.log_floor = 0.0;
  EXPECT_EQ(message(o), "MelOptions.log_floor: 0 is not a finite number > 0");
  o = {};
  o.log_floor = std::nan("");
  EXPECT_NE(message(o).find("MelOptions.log_floor"), std::string::npos);
  o = {};
  o.f_max_hz = 9000.0;
  EXPECT_EQ(message(o), "MelOptions.f_max_hz: 9000 is outside (0, 8000] (sample_rate_hz / 2)");
  o = {};
  o.f_min_hz = 8000.0;
  EXPECT_EQ(message(o), "MelOptions.f_min_hz: 8000 is outside [0, 8000) (f_max_hz)");
  o = {};
  o.n_mels = 0;
  EXPECT_EQ(message(o), "MelOptions.n_mels: 0 is outside [1, 513] (n_fft / 2 + 1)");
  o = {};
  o.power = static_cast<SpectrumPower>(3);
  EXPECT_EQ(message(o), "MelOptions.power: 3 is neither 1 (magnitude) nor 2 (power)");
  o = {};
  o.hop = 0;
  EXPECT_THROW(MelSpectrogram{o}, ConfigError);
  const nlohmann::json j = MelOptions{}.to_json();
  EXPECT_EQ(j.at("power"), "magnitude");
  EXPECT_EQ(j.at("n_mels"), 80);
  EXPECT_EQ(j.at("log_floor"), 1e-5);
}

// ---------------------------------------------------------------- the FFT

TEST(MelSpectrogram, SpectrumEqualsANaiveDft) {
  for (int n_fft : {16, 32, 64, 128, 256, 512, 1024, 2048}) {  // every mix of radix-4 and radix-2 passes
    MelOptions o;
    o.n_fft = n_fft;
    o.hop = n_fft / 4;
    o.n_mels = std::min(80, n_fft / 2 + 1);
    const MelSpectrogram mel(o);
    std::mt19937 rng(static_cast<unsigned>(n_fft));
    std::normal_distribution<float> normal;
    std::vector<float> frame(static_cast<std::size_t>(n_fft));
    for (float& v : frame) v = normal(rng);
    std::vector<double> got(static_cast<std::size_t>(n_fft) + 2);
    mel.spectrum(frame.data(), got.data());
    // e^(-2 pi i q / n) for q = j k mod n, in long double.
    std::vector<std::complex<long double>> root(static_cast<std::size_t>(n_fft));
    for (int q = 0; q < n_fft; ++q) root[q] = std::polar(1.0L, -2.0L * std::numbers::pi_v<long double> * q / n_fft);
    double worst = 0.0, scale = 0.0;
    for (int k = 0; k <= n_fft / 2; ++k) {
      std::complex<long double> sum = 0.0L;
      for (int j = 0; j < n_fft; ++j) {
        const long double w = 0.5L - 0.5L * root[j].real();  // Re root[j] = cos(2 pi j / n)
        sum +=
            static_cast<long double>(frame[j]) * w * root[static_cast<std::size_t>((static_cast<long>(j) * k) % n_fft)];
      }
      worst =
          std::max(worst, static_cast<double>(std::abs(sum - std::complex<long double>(got[2 * k], got[2 * k + 1]))));
      scale = std::max(scale, static_cast<double>(std::abs(sum)));
    }
    EXPECT_LT(worst, 1e-13 * scale) << "n_fft " << n_fft;
  }
}

// ---------------------------------------------------------------- shapes and exact values

TEST(MelSpectrogram, FrameCountIsOnePlusFloorNOverHop) {
  const MelSpectrogram mel;
  for (auto [n, frames] :
       std::vector<std::pair<int, int>>{{1, 1}, {255, 1}, {256, 2}, {700, 3}, {16000, 63}, {80000, 313}}) {
    const MelSpectrum s = mel.compute(sine(n, 440.0, 0.5));
    EXPECT_EQ(s.frames, frames) << n;
    EXPECT_EQ(s.n_mels, 80);
    EXPECT_EQ(s.values.size(), static_cast<std::size_t>(frames) * 80u);
    EXPECT_EQ(mel.frames(n), frames);
  }
  EXPECT_DOUBLE_EQ(mel.compute(sine(300, 440.0, 0.5)).frame_rate_hz, 62.5);
}

TEST(MelSpectrogram, SilenceIsTheLogFloorEverywhere) {
  const MelSpectrum s = log_mel_spectrogram(std::vector<float>(16000, 0.0f));
  ASSERT_EQ(s.frames, 63);
  for (float v : s.values) EXPECT_FLOAT_EQ(v, std::log(1e-5f));
  MelOptions o;
  o.log_floor = 1e-3;
  for (float v : log_mel_spectrogram(std::vector<float>(1000, 0.0f), o).values) EXPECT_FLOAT_EQ(v, std::log(1e-3f));
}

// A 1 kHz sine of amplitude 1 is exactly FFT bin 64 (1000 / 15.625): under the
// periodic Hann window an interior frame has |X[64]| = n/4 = 256 and
// |X[63]| = |X[65]| = n/8 = 128, every other bin 0. So
//   E[m] = 256 H_m[64] + 128 (H_m[63] + H_m[65])    (magnitude)
//   E[m] = 256^2 H_m[64] + 128^2 (H_m[63] + H_m[65])  (power)
// and the floor elsewhere (filters 25, 26, 27 hold those bins).
TEST(MelSpectrogram, IntegerBinSineGivesTheHannLinesThroughTheFilters) {
  const std::vector<float> x = sine(16000, 1000.0, 1.0, 16000, 0.3);
  const std::vector<double> fb = mel_filterbank(MelOptions{});
  const auto h = [&](int k, int m) { return fb[static_cast<std::size_t>(k) * 80 + m]; };
  for (SpectrumPower power : {SpectrumPower::kMagnitude, SpectrumPower::kPower}) {
    MelOptions o;
    o.power = power;
    o.log = false;
    const MelSpectrum s = log_mel_spectrogram(x, o);
    const double centre = power == SpectrumPower::kPower ? 256.0 * 256.0 : 256.0;
    const double side = power == SpectrumPower::kPower ? 128.0 * 128.0 : 128.0;
    int lit = 0;
    for (std::int64_t t = 2; t < s.frames - 2; ++t) {  // frames that do not reach the padding
      for (int m = 0; m < 80; ++m) {
        const double expected = centre * h(64, m) + side * (h(63, m) + h(65, m));
        if (expected > 0.0) {
          EXPECT_NEAR(s.at(t, m), expected, 2e-6 * expected) << "frame " << t << " filter " << m;
          lit += t == 2;
        } else {
          EXPECT_LT(s.at(t, m), 1e-6) << "frame " << t << " filter " << m;
        }
      }
    }
    EXPECT_EQ(lit, 3);
  }
  // In the log domain, filter 26 of a middle frame: ln(9.58867) = 2.2606.
  const MelSpectrum logs = log_mel_spectrogram(x);
  EXPECT_NEAR(logs.at(30, 26), std::log(9.588673078491253), 1e-5);
  EXPECT_FLOAT_EQ(logs.at(30, 0), std::log(1e-5f));
}

// Frames that reach past either end see the signal reflected (torch's
// reflect padding; repeated as numpy.pad does for clips shorter than n/2).
TEST(MelSpectrogram, EdgeFramesUseReflectPadding) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  for (int n : {300, 700, 5000}) {
    std::vector<float> x(static_cast<std::size_t>(n));
    for (float& v : x) v = u(rng);
    MelOptions o;
    o.log = false;
    o.power = SpectrumPower::kPower;
    const MelSpectrogram mel(o);
    const MelSpectrum s = mel.compute(x);
    const std::vector<double> fb = mel_filterbank(o);
    for (std::int64_t t : {std::int64_t{0}, s.frames - 1}) {
      std::vector<float> frame(1024);
      for (int j = 0; j < 1024; ++j) {
        std::int64_t i = t * 256 - 512 + j;  // reflect by hand, one bounce at a time
        while (i < 0 || i >= n) i = i < 0 ? -i : 2 * (n - 1) - i;
        frame[j] = x[static_cast<std::size_t>(i)];
      }
      std::vector<double> spec(1026);
      mel.spectrum(frame.data(), spec.data());
      for (int m = 0; m < 80; m += 7) {
        double e = 0.0;
        for (int k = 0; k <= 512; ++k)
          e += fb[static_cast<std::size_t>(k) * 80 + m] *
               (spec[2 * k] * spec[2 * k] + spec[2 * k + 1] * spec[2 * k + 1]);
        EXPECT_NEAR(s.at(t, m), e, 1e-5 * e + 1e-12) << "n " << n << " frame " << t << " filter " << m;
      }
    }
  }
}

TEST(MelSpectrogram, ComputeIntoEqualsComputeAndIsDeterministic) {
  const std::vector<float> x = sine(12345, 321.0, 0.7);
  const MelSpectrogram mel;
  const MelSpectrum a = mel.compute(x);
  std::vector<float> b(static_cast<std::size_t>(mel.frames(12345)) * 80);
  mel.compute_into(x, b.data());
  EXPECT_EQ(a.values, b);
  EXPECT_EQ(MelSpectrogram{}.compute(x).values, a.values);
}

TEST(MelSpectrogram, EmptyAndNonFiniteInputThrow) {
  const MelSpectrogram mel;
  EXPECT_THROW(mel.compute(std::vector<float>{}), ShapeError);
  std::vector<float> x(2000, 0.1f);
  x[12] = std::nanf("");
  try {
    mel.compute(x);
    FAIL() << "no error";
  } catch (const FormatError& e) {
    EXPECT_STREQ(e.what(), "mel spectrum: sample 12 is not a finite number");
  }
  x[12] = 0.0f;
  x[1999] = INFINITY;
  EXPECT_THROW(mel.compute(x), FormatError);
}

// ---------------------------------------------------------------- parity with torchaudio

// tests/fixtures/speech/make_mel_fixture.py: torchaudio's MelSpectrogram
// (norm and mel_scale "slaney", center, reflect) in float64, then the log.
// Where the expected value (before the log) is above the floor, the relative
// difference of the values must be <= 1e-4; where it is at the floor, ours
// must be too (up to the same 1e-4).
TEST(MelParity, TorchaudioFixtures) {
  const std::filesystem::path dir = testing::fixture("speech/mel");
  std::ifstream in(dir / "mel_cases.json");
  ASSERT_TRUE(in) << "missing " << (dir / "mel_cases.json");
  const nlohmann::json manifest = nlohmann::json::parse(in);
  ASSERT_GE(manifest.at("cases").size(), 8u);
  double worst_overall = 0.0;
  for (const auto& c : manifest.at("cases")) {
    const std::string name = c.at("name");
    const std::vector<float> x = read_npy(dir / c.at("input").get<std::string>()).to_vector<float>();
    const NdArray expected_array = read_npy(dir / c.at("expected").get<std::string>());
    const std::vector<double> expected = expected_array.to_vector<double>();  // float64 log values
    MelOptions o;
    o.power = c.at("power").get<int>() == 2 ? SpectrumPower::kPower : SpectrumPower::kMagnitude;
    o.log_floor = c.at("floor").get<double>();
    const MelSpectrum got = log_mel_spectrogram(x, o);
    ASSERT_EQ(expected_array.shape, (std::vector<std::int64_t>{got.frames, 80})) << name;
    const double log_floor = std::log(o.log_floor);
    double worst = 0.0;
    int above = 0;
    for (std::size_t i = 0; i < expected.size(); ++i) {
      const double e = expected[i], g = got.values[i];
      if (e > log_floor + 1e-6) {
        worst = std::max(worst, std::abs(std::expm1(g - e)));  // |exp(g) / exp(e) - 1|
        ++above;
      } else {
        EXPECT_LE(g, log_floor + 1e-4) << name << " value " << i;
      }
    }
    EXPECT_LE(worst, 1e-4) << name;
    EXPECT_GT(above, 0) << name;
    worst_overall = std::max(worst_overall, worst);
    std::printf("[ parity   ] %-20s %4lld frames, %5d values above the floor, max rel diff %.2e\n", name.c_str(),
                static_cast<long long>(got.frames), above, worst);
  }
  RecordProperty("max_rel_diff", std::to_string(worst_overall));
}

// ---------------------------------------------------------------- talkbench mel

struct CliRun {
  int code = 0;
  std::string out;
};
CliRun run_cli(const std::vector<std::string>& argv) {
  ::testing::internal::CaptureStdout();
  ::testing::internal::CaptureStderr();
  CliRun r;
  r.code = run_main(argv);
  r.out = ::testing::internal::GetCapturedStdout();
  r.out += ::testing::internal::GetCapturedStderr();
  return r;
}

TEST(MelCli, WritesTheSpectrumOfTheNormalisedAudio) {
  testing::TempDir dir;
  Audio a;
  a.sample_rate_hz = 22050;
  a.channels = 2;
  const std::vector<float> left = sine(22050, 440.0, 0.4, 22050);
  for (float v : left) {
    a.samples.push_back(v);
    a.samples.push_back(0.5f * v);
  }
  write_wav(dir / "in.wav", a, WavEncoding::kFloat32);
  const CliRun r = run_cli(
      {"mel", (dir / "in.wav").string(), "--out", (dir / "m.npy").string(), "--audio-out", (dir / "s.npy").string()});
  ASSERT_EQ(r.code, 0) << r.out;
  const SpeechAudio audio = load_speech_audio(dir / "in.wav");
  const MelSpectrum expected = log_mel_spectrogram(audio.samples);
  const NdArray m = read_npy(dir / "m.npy");
  EXPECT_EQ(m.dtype, "<f4");
  EXPECT_EQ(m.shape, (std::vector<std::int64_t>{expected.frames, 80}));
  EXPECT_EQ(m.to_vector<float>(), expected.values);
  EXPECT_EQ(read_npy(dir / "s.npy").to_vector<float>(), audio.samples);
  // One line: where, frames, duration, where the audio came from.
  EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << r.out;
  EXPECT_NE(r.out.find((dir / "m.npy").string()), std::string::npos) << r.out;
  EXPECT_NE(r.out.find(fmt::format("{} frames x 80 mels", expected.frames)), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("1.00 s of audio"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("22050 Hz, 2 channels"), std::string::npos) << r.out;

  // --power and --floor reach the options.
  ASSERT_EQ(
      run_cli({"mel", (dir / "in.wav").string(), "--out", (dir / "p.npy").string(), "--power", "--floor", "1e-3"}).code,
      0);
  MelOptions o;
  o.power = SpectrumPower::kPower;
  o.log_floor = 1e-3;
  EXPECT_EQ(read_npy(dir / "p.npy").to_vector<float>(), log_mel_spectrogram(audio.samples, o).values);
}

TEST(MelCli, ReadsAPickleEntry) {
  testing::TempDir dir;
  const std::vector<float> x = sine(8000, 300.0, 0.25, 22000);
  std::vector<std::int16_t> pcm(x.size());
  for (std::size_t i = 0; i < x.size(); ++i) pcm[i] = static_cast<std::int16_t>(std::lround(x[i] * 32767.0f));
  const PyValue entry = PyDict{{PyValue{std::string("audio")}, PyValue{NdArray::from_vector(pcm, {8000})}},
                               {PyValue{std::string("sample_rate")}, PyValue{std::int64_t{22000}}}};
  const PyValue sentences = PyDict{{PyValue{std::string("sentence02")}, entry}};
  write_pickle(dir / "raw_audio_fixed.pkl", PyDict{{PyValue{std::string("FaceTalk_A")}, sentences}});
  const std::string pkl = (dir / "raw_audio_fixed.pkl").string();
  const CliRun r =
      run_cli({"mel", pkl, "--subject", "FaceTalk_A", "--sentence", "2", "--out", (dir / "m.npy").string()});
  ASSERT_EQ(r.code, 0) << r.out;
  const SpeechAudio audio = load_speech_audio_pickle(pkl, "FaceTalk_A", "sentence02");
  EXPECT_EQ(read_npy(dir / "m.npy").to_vector<float>(), log_mel_spectrogram(audio.samples).values);
  EXPECT_NE(r.out.find("[FaceTalk_A][sentence02]"), std::string::npos) << r.out;

  // A pickle needs its entry named (usage, 2); a missing one is a user error (1).
  EXPECT_EQ(run_cli({"mel", pkl, "--out", (dir / "m.npy").string()}).code, 2);
  const CliRun missing =
      run_cli({"mel", pkl, "--subject", "FaceTalk_B", "--sentence", "2", "--out", (dir / "m.npy").string()});
  EXPECT_EQ(missing.code, 1);
  EXPECT_NE(missing.out.find("no subject 'FaceTalk_B' (subjects: FaceTalk_A)"), std::string::npos) << missing.out;
}

TEST(MelCli, BadFilesAndBadUsage) {
  testing::TempDir dir;
  testing::write_bytes(dir / "junk.wav", "RIFF not really a wav file");
  const CliRun junk = run_cli({"mel", (dir / "junk.wav").string(), "--out", (dir / "m.npy").string()});
  EXPECT_EQ(junk.code, 1);
  EXPECT_EQ(std::count(junk.out.begin(), junk.out.end(), '\n'), 1) << junk.out;
  EXPECT_NE(junk.out.find("junk.wav"), std::string::npos) << junk.out;
  EXPECT_FALSE(std::filesystem::exists(dir / "m.npy"));

  Audio silent;
  silent.sample_rate_hz = 16000;
  silent.samples.assign(4000, 0.0f);
  write_wav(dir / "silent.wav", silent);
  const CliRun s = run_cli({"mel", (dir / "silent.wav").string(), "--out", (dir / "m.npy").string()});
  EXPECT_EQ(s.code, 1);
  EXPECT_NE(s.out.find("silent.wav: silent"), std::string::npos) << s.out;

  EXPECT_EQ(run_cli({"mel", (dir / "absent.wav").string(), "--out", (dir / "m.npy").string()}).code, 1);
  EXPECT_EQ(run_cli({"mel", (dir / "silent.wav").string()}).code, 2);  // no --out
  const CliRun floor = run_cli({"mel", (dir / "silent.wav").string(), "--out", "x.npy", "--floor", "0"});
  EXPECT_EQ(floor.code, 2);
  EXPECT_NE(floor.out.find("--floor 0 is outside"), std::string::npos) << floor.out;
  EXPECT_EQ(run_cli({"mel", (dir / "silent.wav").string(), "--out", "x.npy", "--subject", "S"}).code, 2);
  const CliRun help = run_cli({"mel", "--help"});
  EXPECT_EQ(help.code, 0);
  EXPECT_NE(help.out.find("--power"), std::string::npos);
  EXPECT_NE(help.out.find("--subject"), std::string::npos);
}

}  // namespace
}  // namespace tb
