#include "speech/audio.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include <fmt/format.h>

#include "core/error.h"
#include "datasets/formats/pickle.h"

namespace tb {

namespace {

constexpr int kMinRateHz = 1000;
constexpr int kMaxRateHz = 1000000;

// "a, b, c" of at most `limit` dict keys, "... (N in all)" beyond.
std::string key_list(const PyDict& dict, std::size_t limit = 12) {
  std::string out;
  std::size_t n = 0;
  for (const auto& [key, value] : dict) {
    if (n == limit) {
      out += fmt::format(", ... ({} in all)", dict.size());
      break;
    }
    std::string text;
    try {
      text = key.key_string();
    } catch (const FormatError&) {
      text = fmt::format("<{}>", key.type_name());
    }
    out += (n == 0 ? "" : ", ") + text;
    ++n;
  }
  return out.empty() ? "none" : out;
}

}  // namespace

nlohmann::json SpeechAudio::to_json() const {
  const bool resampled = source_rate_hz != sample_rate_hz;
  return nlohmann::json{
      {"source", source},
      {"source_rate_hz", source_rate_hz},
      {"source_channels", source_channels},
      {"source_frames", source_frames},
      {"sample_rate_hz", sample_rate_hz},
      {"frames", samples.size()},
      {"duration_s", duration_s()},
      {"mixed_to_mono", source_channels > 1},
      {"resampler",
       resampled ? fmt::format("libsamplerate SRC_SINC_BEST_QUALITY ({})", samplerate_version()) : std::string("none")},
      {"gain", gain},
      {"peak", 1.0},
  };
}

SpeechAudio normalise_speech_audio(const Audio& audio, const std::string& name) {
  TB_CHECK(audio.channels >= 1, ShapeError, "{}: {} channels", name, audio.channels);
  TB_CHECK(audio.samples.size() % static_cast<std::size_t>(audio.channels) == 0, ShapeError,
           "{}: {} samples is not a whole number of {}-channel frames", name, audio.samples.size(), audio.channels);
  if (audio.sample_rate_hz < kMinRateHz || audio.sample_rate_hz > kMaxRateHz) {
    throw format_error(
        name, "",
        fmt::format("sample rate {} Hz is outside [{}, {}] Hz", audio.sample_rate_hz, kMinRateHz, kMaxRateHz));
  }
  if (audio.samples.empty()) throw format_error(name, "", "no audio samples (an empty recording)");
  for (std::size_t i = 0; i < audio.samples.size(); ++i) {
    if (!std::isfinite(audio.samples[i])) {
      throw format_error(name, fmt::format("frame {}", i / static_cast<std::size_t>(audio.channels)),
                         "a sample that is not a finite number");
    }
  }
  SpeechAudio out;
  out.source = name;
  out.source_rate_hz = audio.sample_rate_hz;
  out.source_channels = audio.channels;
  out.source_frames = audio.frames();
  Audio mono = resample(to_mono(audio), kSpeechSampleRateHz);
  if (mono.samples.empty()) {
    throw format_error(name, "",
                       fmt::format("{} frames at {} Hz is too short to resample to {} Hz", out.source_frames,
                                   audio.sample_rate_hz, kSpeechSampleRateHz));
  }
  const float p = peak(mono);
  if (!(p > 0.0f)) {
    throw format_error(name, "",
                       audio.channels > 1 && peak(audio) > 0.0f
                           ? "silent after mixing to mono (the channels cancel): peak 0, nothing to normalise"
                           : "silent: every sample is 0 (peak 0), nothing to normalise");
  }
  const double gain = 1.0 / static_cast<double>(p);
  if (!(gain <= static_cast<double>(std::numeric_limits<float>::max()))) {
    throw format_error(name, "", fmt::format("peak {:g} is too small to scale to 1", p));
  }
  out.gain = static_cast<float>(gain);
  out.samples = std::move(mono.samples);
  for (float& x : out.samples) x = static_cast<float>(static_cast<double>(x) * gain);
  return out;
}

SpeechAudio load_speech_audio(const std::filesystem::path& path) {
  return normalise_speech_audio(read_wav(path), path.string());
}

Audio audio_from_ndarray(const NdArray& a, int sample_rate_hz, const std::string& what) {
  if (!(a.shape.size() == 1 || (a.shape.size() == 2 && a.shape[1] > 0))) {
    std::string shape;
    for (std::size_t i = 0; i < a.shape.size(); ++i) shape += (i ? ", " : "") + std::to_string(a.shape[i]);
    throw FormatError(fmt::format("{}: expected an audio array of shape (S,) or (S, C), got ({})", what, shape));
  }
  const std::string dtype = normalise_dtype(a.dtype);
  Audio audio;
  audio.sample_rate_hz = sample_rate_hz;
  audio.channels = a.shape.size() == 2 ? static_cast<int>(a.shape[1]) : 1;
  if (dtype == "<i2") {
    const std::vector<std::int16_t> pcm = a.to_vector<std::int16_t>();
    audio.samples.resize(pcm.size());
    for (std::size_t i = 0; i < pcm.size(); ++i) audio.samples[i] = static_cast<float>(pcm[i]) / 32768.0f;
  } else if (dtype == "<f4" || dtype == "<f8") {
    audio.samples = a.to_vector<float>();
  } else {
    throw FormatError(fmt::format("{}: expected int16 or float audio samples, got dtype '{}'", what, a.dtype));
  }
  return audio;
}

SpeechAudio load_speech_audio_pickle(const std::filesystem::path& pkl, const std::string& subject,
                                     const std::string& sentence) {
  const std::string file = pkl.string();
  const std::string name = fmt::format("{}[{}][{}]", file, subject, sentence);
  const Pickle pickle = read_pickle(pkl);
  if (!pickle.value.is_dict()) {
    throw format_error(file, "",
                       fmt::format("expected a dict {{subject: {{sentence: {{'audio', 'sample_rate'}}}}}}, got a {}",
                                   pickle.value.type_name()));
  }
  const PyValue* subj = pickle.value.find(subject);
  if (subj == nullptr) {
    throw DatasetError(fmt::format("{}: no subject '{}' (subjects: {})", file, subject, key_list(pickle.value.dict())));
  }
  if (!subj->is_dict())
    throw format_error(file, subject, fmt::format("expected a dict of sentences, got a {}", subj->type_name()));
  const PyValue* entry = subj->find(sentence);
  if (entry == nullptr) {
    throw DatasetError(fmt::format("{}: subject '{}' has no sentence '{}' (sentences: {})", file, subject, sentence,
                                   key_list(subj->dict())));
  }
  if (!entry->is_dict()) {
    throw format_error(file, fmt::format("{}/{}", subject, sentence),
                       fmt::format("expected a dict with 'audio' and 'sample_rate', got a {}", entry->type_name()));
  }
  const PyValue* samples = entry->find("audio");
  const PyValue* rate = entry->find("sample_rate");
  if (samples == nullptr || rate == nullptr) {
    throw format_error(file, fmt::format("{}/{}", subject, sentence),
                       fmt::format("expected the keys 'audio' and 'sample_rate', got {}", key_list(entry->dict())));
  }
  if (!samples->is_array()) {
    throw format_error(file, fmt::format("{}/{}", subject, sentence),
                       fmt::format("'audio' is a {}, expected a numpy array", samples->type_name()));
  }
  if (!rate->is_int()) {
    throw format_error(file, fmt::format("{}/{}", subject, sentence),
                       fmt::format("'sample_rate' is a {}, expected an int", rate->type_name()));
  }
  const std::int64_t rate_hz = rate->integer();
  if (rate_hz < kMinRateHz || rate_hz > kMaxRateHz) {
    throw format_error(name, "",
                       fmt::format("sample rate {} Hz is outside [{}, {}] Hz", rate_hz, kMinRateHz, kMaxRateHz));
  }
  return normalise_speech_audio(audio_from_ndarray(samples->array(), static_cast<int>(rate_hz), name), name);
}

}  // namespace tb
