#pragma once
// Speech for the synthetic corpus: libflite's cmu_us_slt, cmu_us_rms and
// cmu_us_awb voices at 16 kHz, with flite's own phone segments as the exact
// alignment.
//
// Alignment: one phone interval per item of the utterance's "Segment"
// relation (start = the previous segment's "end", the first starts at 0, the
// last ends at the audio's end); labels are ARPABET upper case (flite's "ax"
// is written AH), vowels (ph_vc "+") carry the stress digit of their syllable
// (flite's lexicon gives 0 or 1), silence ("pau") is the empty label. Words
// come from the segments' words in the "Word" relation (SylStructure);
// a clitic word ("'s") is joined to the word before it, as MFA's dictionary
// writes "experiment's".
//
// flite is not re-entrant: every call here holds one process-wide lock. Its
// excitation noise comes from the C library's rand(), which each call reseeds
// (srand(1)) under that lock: the same text, voice and factors give the same
// samples, provided nothing else calls rand() concurrently.
//
// Example: synthesize_speech("bob", 0) gives phones "", "B", "AA1", "B", "".

#include <cstdint>
#include <mutex>
#include <string>
#include <vector>

#include "core/alignment.h"
#include "datasets/formats/textgrid.h"
#include "datasets/formats/wav.h"

namespace tb {

inline constexpr int kSynthSampleRateHz = 16000;

struct Speech {
  std::vector<std::int16_t> pcm16;  // mono, flite's samples
  int sample_rate_hz = kSynthSampleRateHz;
  Alignment alignment;              // covers [0, duration_s()]
  double duration_s() const { return static_cast<double>(pcm16.size()) / sample_rate_hz; }
  // Samples as floats pcm / 32768, so that a PCM16 wav written from them (by
  // write_wav, which clips and scales by 32768) holds exactly `pcm16` again.
  Audio audio() const;
  // Tiers "words" and "phones" over [0, duration_s()], gaps as empty intervals.
  TextGrid textgrid() const;
};

// voice: 0 cmu_us_slt (female), 1 cmu_us_rms (male), 2 cmu_us_awb (male).
// f0_shift and duration_stretch are flite's utterance features (1 = the
// voice's own). Throws ConfigError on a bad voice or factor, DatasetError when
// flite returns no audio. Audio not at 16 kHz is resampled to it.
Speech synthesize_speech(const std::string& text, int voice, double f0_shift = 1.0, double duration_stretch = 1.0);

const char* voice_name(int voice);  // "cmu_us_slt", ...

// The one process-wide lock around every flite call in talkbench: synthesis
// here, and the lexicon look-ups of speech/g2p.cpp. flite keeps global state
// (and its excitation noise uses rand()), so any code that calls into flite
// must hold it for the whole call.
std::mutex& flite_mutex();

// The built-in English sentences (lower case), rich in B, P and M; includes
// "gregory and tom chose to watch cartoons in the afternoon" and
// "our experiment's positive outcome". At least 40.
const std::vector<std::string>& synth_sentences();

}  // namespace tb
