#include "speech/audio.h"

#include <sndfile.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <numbers>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.h"
#include "datasets/formats/pickle.h"
#include "datasets/formats/wav.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

Audio tone(int rate_hz, int channels, double seconds, double hz, std::vector<double> gains) {
  Audio a;
  a.sample_rate_hz = rate_hz;
  a.channels = channels;
  const auto frames = static_cast<std::size_t>(std::lround(seconds * rate_hz));
  for (std::size_t t = 0; t < frames; ++t) {
    const double s = std::sin(2.0 * std::numbers::pi * hz * static_cast<double>(t) / rate_hz);
    for (int c = 0; c < channels; ++c) a.samples.push_back(static_cast<float>(gains[static_cast<std::size_t>(c)] * s));
  }
  return a;
}

float max_abs(const std::vector<float>& x) {
  float p = 0.0f;
  for (float v : x) p = std::max(p, std::fabs(v));
  return p;
}

// Upward zero crossings per second: the frequency of a clean tone.
double crossings_per_s(const std::vector<float>& x, int rate_hz) {
  int n = 0;
  for (std::size_t i = 1; i < x.size(); ++i) n += x[i - 1] < 0.0f && x[i] >= 0.0f;
  return n * static_cast<double>(rate_hz) / static_cast<double>(x.size());
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "no error";
}

// ---------------------------------------------------------------- end to end from files

TEST(SpeechAudio, StereoAt44kBecomes16kMonoAtPeakOne) {
  testing::TempDir dir;
  // 1 s of 440 Hz, left at 0.3 and right at 0.1: the mono mix has peak 0.2.
  write_wav(dir / "stereo.wav", tone(44100, 2, 1.0, 440.0, {0.3, 0.1}), WavEncoding::kFloat32);
  const SpeechAudio a = load_speech_audio(dir / "stereo.wav");
  EXPECT_EQ(a.sample_rate_hz, 16000);
  EXPECT_EQ(a.source_rate_hz, 44100);
  EXPECT_EQ(a.source_channels, 2);
  EXPECT_EQ(a.source_frames, 44100);
  EXPECT_NEAR(static_cast<double>(a.samples.size()), 16000.0, 1.0);
  EXPECT_FLOAT_EQ(max_abs(a.samples), 1.0f);
  EXPECT_NEAR(a.gain, 5.0f, 0.01f);  // 1 / 0.2, up to the resampler's ripple
  EXPECT_NEAR(crossings_per_s(a.samples, 16000), 440.0, 2.0);
  EXPECT_EQ(a.source, (dir / "stereo.wav").string());
  const nlohmann::json j = a.to_json();
  EXPECT_EQ(j.at("source"), (dir / "stereo.wav").string());
  EXPECT_EQ(j.at("source_rate_hz"), 44100);
  EXPECT_EQ(j.at("source_channels"), 2);
  EXPECT_EQ(j.at("sample_rate_hz"), 16000);
  EXPECT_EQ(j.at("frames"), a.samples.size());
  EXPECT_EQ(j.at("mixed_to_mono"), true);
  EXPECT_EQ(j.at("gain"), a.gain);
  EXPECT_NE(j.at("resampler").get<std::string>().find("SRC_SINC_BEST_QUALITY"), std::string::npos);
}

TEST(SpeechAudio, AlreadyAt16kMonoIsOnlyScaled) {
  Audio a = tone(16000, 1, 0.25, 1000.0, {0.5});
  const SpeechAudio s = normalise_speech_audio(a, "memory");
  ASSERT_EQ(s.samples.size(), a.samples.size());
  const float p = max_abs(a.samples);
  EXPECT_FLOAT_EQ(s.gain, 1.0f / p);
  for (std::size_t i = 0; i < a.samples.size(); i += 97)
    EXPECT_FLOAT_EQ(s.samples[i], static_cast<float>(static_cast<double>(a.samples[i]) / p));
  EXPECT_EQ(s.to_json().at("resampler"), "none");
  EXPECT_EQ(s.to_json().at("mixed_to_mono"), false);
  EXPECT_DOUBLE_EQ(s.duration_s(), 0.25);
}

TEST(SpeechAudio, SilentEmptyAndNonFiniteInputsAreErrorsNamingTheSource) {
  testing::TempDir dir;
  Audio silent;
  silent.sample_rate_hz = 22050;
  silent.samples.assign(5000, 0.0f);
  write_wav(dir / "silent.wav", silent);
  const std::string silent_path = (dir / "silent.wav").string();
  EXPECT_THROW(load_speech_audio(dir / "silent.wav"), FormatError);
  EXPECT_EQ(error_of([&] { load_speech_audio(dir / "silent.wav"); }),
            silent_path + ": silent: every sample is 0 (peak 0), nothing to normalise");

  // Left and right in antiphase cancel in the mono mix.
  write_wav(dir / "cancel.wav", tone(16000, 2, 0.1, 300.0, {0.5, -0.5}), WavEncoding::kFloat32);
  EXPECT_EQ(error_of([&] { load_speech_audio(dir / "cancel.wav"); }),
            (dir / "cancel.wav").string() +
                ": silent after mixing to mono (the channels cancel): peak 0, nothing to normalise");

  Audio empty;
  empty.sample_rate_hz = 16000;
  write_wav(dir / "empty.wav", empty);
  EXPECT_EQ(error_of([&] { load_speech_audio(dir / "empty.wav"); }),
            (dir / "empty.wav").string() + ": no audio samples (an empty recording)");

  Audio nan = tone(16000, 1, 0.01, 100.0, {0.5});
  nan.samples[3] = std::nanf("");
  EXPECT_EQ(error_of([&] { normalise_speech_audio(nan, "clip.wav"); }),
            "clip.wav: frame 3: a sample that is not a finite number");
  nan.samples[3] = INFINITY;
  EXPECT_THROW(normalise_speech_audio(nan, "clip.wav"), FormatError);
  // A float WAV holding a NaN is refused by the reader, naming the file.
  nan.samples[3] = std::nanf("");
  write_wav(dir / "nan.wav", nan, WavEncoding::kFloat32);
  const std::string nan_error = error_of([&] { load_speech_audio(dir / "nan.wav"); });
  EXPECT_NE(nan_error.find((dir / "nan.wav").string()), std::string::npos) << nan_error;
  EXPECT_NE(nan_error.find("not a finite number"), std::string::npos) << nan_error;

  // A peak so small that 1 / peak is not a float.
  Audio tiny = tone(16000, 1, 0.01, 100.0, {1e-39});
  EXPECT_NE(error_of([&] { normalise_speech_audio(tiny, "tiny"); }).find("tiny: peak"), std::string::npos);

  Audio bad_rate = tone(16000, 1, 0.01, 100.0, {0.5});
  bad_rate.sample_rate_hz = 10;
  EXPECT_EQ(error_of([&] { normalise_speech_audio(bad_rate, "r.wav"); }),
            "r.wav: sample rate 10 Hz is outside [1000, 1000000] Hz");
  EXPECT_THROW(load_speech_audio(dir / "absent.wav"), IoError);
}

// libsndfile's own writer for the compressed containers.
bool write_with_sndfile(const std::filesystem::path& path, int format, const Audio& a) {
  SF_INFO info{};
  info.samplerate = a.sample_rate_hz;
  info.channels = a.channels;
  info.format = format;
  if (!sf_format_check(&info)) return false;
  SNDFILE* f = sf_open(path.c_str(), SFM_WRITE, &info);
  if (f == nullptr) return false;
  const sf_count_t frames = a.frames();
  const bool ok = sf_writef_float(f, a.samples.data(), frames) == frames;
  sf_close(f);
  return ok;
}

TEST(SpeechAudio, ReadsFlacAndOgg) {
  testing::TempDir dir;
  const Audio a = tone(48000, 2, 0.5, 500.0, {0.6, 0.2});
  // FLAC is lossless at 16 bits: the same samples as the PCM16 WAV.
  ASSERT_TRUE(write_with_sndfile(dir / "a.flac", SF_FORMAT_FLAC | SF_FORMAT_PCM_16, a)) << "libsndfile without FLAC";
  ASSERT_TRUE(write_with_sndfile(dir / "a.wav", SF_FORMAT_WAV | SF_FORMAT_PCM_16, a));  // the same conversion to int16
  const SpeechAudio flac = load_speech_audio(dir / "a.flac");
  const SpeechAudio wav = load_speech_audio(dir / "a.wav");
  EXPECT_EQ(flac.source_rate_hz, 48000);
  EXPECT_EQ(flac.source_channels, 2);
  EXPECT_EQ(flac.samples, wav.samples);
  EXPECT_EQ(flac.gain, wav.gain);

  ASSERT_TRUE(write_with_sndfile(dir / "a.ogg", SF_FORMAT_OGG | SF_FORMAT_VORBIS, a)) << "libsndfile without Vorbis";
  const SpeechAudio ogg = load_speech_audio(dir / "a.ogg");
  EXPECT_EQ(ogg.source_rate_hz, 48000);
  EXPECT_EQ(ogg.source_channels, 2);
  EXPECT_NEAR(static_cast<double>(ogg.samples.size()), 8000.0, 2.0);
  EXPECT_FLOAT_EQ(max_abs(ogg.samples), 1.0f);
  EXPECT_NEAR(crossings_per_s(ogg.samples, 16000), 500.0, 4.0);
  // Lossy, but the same waveform: correlation with the WAV's samples near 1.
  double xy = 0.0, xx = 0.0, yy = 0.0;
  for (std::size_t i = 0; i < std::min(ogg.samples.size(), wav.samples.size()); ++i) {
    xy += ogg.samples[i] * wav.samples[i];
    xx += ogg.samples[i] * ogg.samples[i];
    yy += wav.samples[i] * wav.samples[i];
  }
  EXPECT_GT(xy / std::sqrt(xx * yy), 0.99);
}

// ---------------------------------------------------------------- VOCAset's raw_audio_fixed.pkl

PyValue entry(const NdArray& audio, std::int64_t rate) {
  return PyDict{{PyValue{std::string("audio")}, PyValue{audio}}, {PyValue{std::string("sample_rate")}, PyValue{rate}}};
}

TEST(SpeechAudio, PickleEntryAsVocasetStoresIt) {
  testing::TempDir dir;
  // int16 at 22 kHz, as raw_audio_fixed.pkl holds it.
  const Audio a = tone(22000, 1, 0.5, 250.0, {0.25});
  std::vector<std::int16_t> pcm(a.samples.size());
  for (std::size_t i = 0; i < pcm.size(); ++i) pcm[i] = static_cast<std::int16_t>(std::lround(a.samples[i] * 32768.0f));
  const PyValue subject = PyDict{
      {PyValue{std::string("sentence01")}, entry(NdArray::from_vector(pcm, {11000}), 22000)},
      {PyValue{std::string("sentence02")}, entry(NdArray::from_vector(a.samples, {11000}), 22000)},
      {PyValue{std::string("sentence03")}, entry(NdArray::from_vector(std::vector<std::int32_t>(4, 1), {4}), 22000)},
      {PyValue{std::string("sentence04")}, PyValue{std::string("not a dict")}}};
  write_pickle(dir / "raw_audio_fixed.pkl", PyDict{{PyValue{std::string("FaceTalk_170725_00137_TA")}, subject}});
  const auto pkl = dir / "raw_audio_fixed.pkl";
  const SpeechAudio s = load_speech_audio_pickle(pkl, "FaceTalk_170725_00137_TA", "sentence01");
  EXPECT_EQ(s.source, pkl.string() + "[FaceTalk_170725_00137_TA][sentence01]");
  EXPECT_EQ(s.source_rate_hz, 22000);
  EXPECT_EQ(s.source_channels, 1);
  EXPECT_EQ(s.source_frames, 11000);
  EXPECT_NEAR(static_cast<double>(s.samples.size()), 8000.0, 1.0);
  EXPECT_FLOAT_EQ(max_abs(s.samples), 1.0f);
  EXPECT_NEAR(s.gain, 4.0f, 0.01f);
  // The int16 entry equals the same samples in memory scaled by 1/32768.
  Audio expected;
  expected.sample_rate_hz = 22000;
  for (std::int16_t v : pcm) expected.samples.push_back(static_cast<float>(v) / 32768.0f);
  EXPECT_EQ(s.samples, normalise_speech_audio(expected, "x").samples);
  // float arrays are taken as they are.
  EXPECT_EQ(load_speech_audio_pickle(pkl, "FaceTalk_170725_00137_TA", "sentence02").samples,
            normalise_speech_audio(a, "x").samples);

  EXPECT_EQ(error_of([&] { load_speech_audio_pickle(pkl, "FaceTalk_X", "sentence01"); }),
            pkl.string() + ": no subject 'FaceTalk_X' (subjects: FaceTalk_170725_00137_TA)");
  EXPECT_THROW(load_speech_audio_pickle(pkl, "FaceTalk_X", "sentence01"), DatasetError);
  EXPECT_EQ(error_of([&] { load_speech_audio_pickle(pkl, "FaceTalk_170725_00137_TA", "sentence09"); }),
            pkl.string() +
                ": subject 'FaceTalk_170725_00137_TA' has no sentence 'sentence09' (sentences: sentence01, "
                "sentence02, sentence03, sentence04)");
  const std::string dtype = error_of([&] { load_speech_audio_pickle(pkl, "FaceTalk_170725_00137_TA", "sentence03"); });
  EXPECT_NE(dtype.find("[sentence03]: expected int16 or float audio samples, got dtype '<i4'"), std::string::npos)
      << dtype;
  EXPECT_THROW(load_speech_audio_pickle(pkl, "FaceTalk_170725_00137_TA", "sentence04"), FormatError);
  testing::write_bytes(dir / "junk.pkl", "\x80\x02junk");
  EXPECT_THROW(load_speech_audio_pickle(dir / "junk.pkl", "a", "b"), FormatError);
}

TEST(SpeechAudio, NdArrayShapes) {
  const Audio two = audio_from_ndarray(NdArray::from_vector(std::vector<float>{1, 2, 3, 4, 5, 6}, {3, 2}), 8000, "a");
  EXPECT_EQ(two.channels, 2);
  EXPECT_EQ(two.frames(), 3);
  EXPECT_EQ(two.samples, (std::vector<float>{1, 2, 3, 4, 5, 6}));
  EXPECT_EQ(error_of([] {
              audio_from_ndarray(NdArray::from_vector(std::vector<float>(8, 0.0f), {2, 2, 2}), 8000, "a");
            }),
            "a: expected an audio array of shape (S,) or (S, C), got (2, 2, 2)");
}

}  // namespace
}  // namespace tb
