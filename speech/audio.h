#pragma once
// Speech audio as the model's front ends take it (DESIGN.md section 7):
// 16 kHz, mono, scaled to peak 1.0, with a record of what was done to it.
//
// The steps, in this order, on any input:
//   1. mix to mono: x_t = (1/C) sum_c x_tc  (datasets/formats/wav.h to_mono);
//   2. resample to 16 kHz with libsamplerate's SRC_SINC_BEST_QUALITY
//      (tb::resample; skipped when the source is already at 16 kHz);
//   3. scale to peak 1: y_t = g x_t, g = 1 / max_t |x_t| (after steps 1-2).
// The record (SpeechAudio's source_* fields and gain) goes into run
// provenance through to_json().
//
// Errors, each naming the source (file, or file[subject][sentence]):
//   FormatError  no samples; a non-finite sample; silence (peak 0, also a
//                stereo file whose channels cancel in the mix); a peak so
//                small that 1/peak overflows a float; an unreadable file; a
//                pickle entry whose array is not (S,) or (S, C) of int16 or
//                float; a sample rate outside [1000, 1000000] Hz;
//   DatasetError a pickle without the subject or the sentence (the message
//                lists the keys that are there);
//   IoError      a file that cannot be opened.
//
// Example (audio_test.cpp): 1 s of a 440 Hz tone, 44.1 kHz stereo, left at
// amplitude 0.3 and right 0.1 (the mono mix peaks at 0.2), gives 16000 (+-1)
// samples at 16 kHz, peak 1, gain 5 (to 0.01: the resampler's ripple),
// source_rate_hz 44100, source_channels 2, 440 zero crossings upward a second.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "datasets/formats/ndarray.h"
#include "datasets/formats/wav.h"

namespace tb {

inline constexpr int kSpeechSampleRateHz = 16000;

struct SpeechAudio {
  std::vector<float> samples;                // mono, 16 kHz, max |x| == 1
  int sample_rate_hz = kSpeechSampleRateHz;  // always 16000
  int source_rate_hz = 0;                    // the input's rate
  int source_channels = 0;                   // the input's channel count (mixed to mono)
  std::int64_t source_frames = 0;            // the input's frames (samples per channel)
  float gain = 1.0f;                         // g of step 3: samples = g * resampled mono mix
  std::string source;                        // file name, or "file[subject][sentence]"

  double duration_s() const { return static_cast<double>(samples.size()) / sample_rate_hz; }
  // {"source": "a.wav", "source_rate_hz": 44100, "source_channels": 2,
  //  "source_frames": 44100, "sample_rate_hz": 16000, "frames": 16000,
  //  "duration_s": 1.0, "mixed_to_mono": true,
  //  "resampler": "libsamplerate SRC_SINC_BEST_QUALITY (<version>)" (or "none"),
  //  "gain": 5.0, "peak": 1.0}
  nlohmann::json to_json() const;
};

// Steps 1-3 on audio in memory; `name` is the source named in errors and in
// SpeechAudio::source. Throws as listed above (and ShapeError when the sample
// count is not a whole number of frames).
SpeechAudio normalise_speech_audio(const Audio& audio, const std::string& name);

// Any file libsndfile reads (WAV, FLAC, Ogg Vorbis/Opus, AIFF, ...), then
// normalise_speech_audio.
SpeechAudio load_speech_audio(const std::filesystem::path& path);

// One entry of a VOCAset-style pickle (raw_audio_fixed.pkl):
//   {subject: {sentence: {'audio': int16 (S,) or (S, C), 'sample_rate': int}}}
// int16 samples are scaled by 1/32768 (as a PCM16 WAV reads), float arrays
// taken as they are. Source "<pkl>[<subject>][<sentence>]".
SpeechAudio load_speech_audio_pickle(const std::filesystem::path& pkl, const std::string& subject,
                                     const std::string& sentence);

// The samples of a pickled or npy audio array as Audio: shape (S,) is mono,
// (S, C) C channels; dtype int16 (scaled by 1/32768) or float32/float64.
// `what` names the array in errors (FormatError on another shape or dtype).
Audio audio_from_ndarray(const NdArray& array, int sample_rate_hz, const std::string& what);

}  // namespace tb
