#include "datasets/synth/speech.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <mutex>

extern "C" {
#include <flite/flite.h>
cst_voice* register_cmu_us_slt(const char* voxdir);
cst_voice* register_cmu_us_rms(const char* voxdir);
cst_voice* register_cmu_us_awb(const char* voxdir);
}

#include "core/error.h"

namespace tb {

std::mutex& flite_mutex() {
  static std::mutex m;
  return m;
}

namespace {

// Called with the lock held.
cst_voice* voice_of(int voice) {
  static cst_voice* voices[3] = {nullptr, nullptr, nullptr};
  static bool initialised = false;
  if (!initialised) {
    flite_init();
    voices[0] = register_cmu_us_slt(nullptr);
    voices[1] = register_cmu_us_rms(nullptr);
    voices[2] = register_cmu_us_awb(nullptr);
    initialised = true;
  }
  cst_voice* v = voices[voice];
  TB_CHECK(v != nullptr, DatasetError, "flite voice {} could not be registered", voice_name(voice));
  return v;
}

std::string arpabet(const char* flite_phone, bool vowel, const char* stress) {
  std::string p(flite_phone);
  if (p == "pau" || p == "h#" || p == "brth") return "";
  if (p == "ax") p = "ah";
  for (char& c : p) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  if (vowel) p += (stress != nullptr && std::strcmp(stress, "1") == 0) ? "1" : "0";
  return p;
}

}  // namespace

const char* voice_name(int voice) {
  static const char* kNames[3] = {"cmu_us_slt", "cmu_us_rms", "cmu_us_awb"};
  TB_CHECK(voice >= 0 && voice < 3, ConfigError, "voice {} is outside [0, 3)", voice);
  return kNames[voice];
}

Audio Speech::audio() const {
  Audio a;
  a.sample_rate_hz = sample_rate_hz;
  a.channels = 1;
  a.samples.resize(pcm16.size());
  for (std::size_t i = 0; i < pcm16.size(); ++i) a.samples[i] = static_cast<float>(pcm16[i]) / 32768.0f;
  return a;
}

TextGrid Speech::textgrid() const { return from_alignment(alignment, duration_s()); }

namespace {

// What flite gives for one utterance: its samples and its segments.
struct FliteSegment {
  std::string label;  // ARPABET, "" for silence
  double end_s;
  int word;  // index into FliteUtterance::word_names, -1 for silence
};
struct FliteUtterance {
  std::vector<FliteSegment> segments;
  std::vector<std::string> word_names;
  int sample_rate_hz = 0;
  std::vector<std::int16_t> samples;
};

FliteUtterance run_flite(const std::string& text, int voice, double f0_shift, double duration_stretch) {
  FliteUtterance out;
  const cst_item* last_word = nullptr;
  std::lock_guard<std::mutex> lock(flite_mutex());
  cst_voice* v = voice_of(voice);
  // flite's excitation noise draws from rand(): reseed it so the same text
  // and voice give the same samples.
  std::srand(1);
  cst_utterance* utt = new_utterance();
  utt_set_input_text(utt, text.c_str());
  utt_init(utt, v);
  feat_set_float(utt->features, "f0_shift", static_cast<float>(f0_shift));
  feat_set_float(utt->features, "duration_stretch", static_cast<float>(duration_stretch));
  utt_synth(utt);
  const cst_wave* w = utt_wave(utt);
  if (w == nullptr || w->num_samples <= 0) {
    delete_utterance(utt);
    throw DatasetError(fmt::format("flite returned no audio for \"{}\"", text));
  }
  out.sample_rate_hz = w->sample_rate;
  out.samples.assign(w->samples, w->samples + w->num_samples * std::max(1, w->num_channels));
  for (const cst_item* s = relation_head(utt_relation(utt, "Segment")); s != nullptr; s = item_next(s)) {
    const bool vowel = std::strcmp(ffeature_string(s, "ph_vc"), "+") == 0;
    const cst_item* syl = item_parent(item_as(s, "SylStructure"));
    const cst_item* word = syl != nullptr ? item_parent(syl) : nullptr;
    const char* stress = syl != nullptr ? ffeature_string(syl, "stress") : "0";
    if (word != nullptr && word != last_word) out.word_names.emplace_back(item_name(word));
    last_word = word;
    out.segments.push_back({arpabet(item_name(s), vowel, stress), ffeature_float(s, "end"),
                            word != nullptr ? static_cast<int>(out.word_names.size()) - 1 : -1});
  }
  delete_utterance(utt);
  return out;
}

// Audio not at kSynthSampleRateHz resampled to it, back in PCM16.
void to_synth_rate(Speech& out) {
  if (out.sample_rate_hz == kSynthSampleRateHz) return;
  Audio a = out.audio();
  a = resample(a, kSynthSampleRateHz);
  out.pcm16.resize(a.samples.size());
  for (std::size_t i = 0; i < a.samples.size(); ++i) {
    out.pcm16[i] = static_cast<std::int16_t>(std::clamp(std::lround(a.samples[i] * 32768.0f), -32768L, 32767L));
  }
  out.sample_rate_hz = kSynthSampleRateHz;
}

// Phones from the segments (clipped to the audio), each with its word index.
std::vector<std::pair<int, Interval>> add_phones(const std::vector<FliteSegment>& segs, Speech& out) {
  const double duration = out.duration_s();
  double start = 0.0;
  std::vector<std::pair<int, Interval>> phone_words;
  for (std::size_t i = 0; i < segs.size(); ++i) {
    double end = std::min(static_cast<double>(segs[i].end_s), duration);
    if (i + 1 == segs.size()) end = duration;
    if (end <= start) continue;  // a segment past the audio's end
    Interval iv{start, end, segs[i].label};
    out.alignment.phones.push_back(iv);
    phone_words.emplace_back(segs[i].word, iv);
    start = end;
  }
  return phone_words;
}

// Words: consecutive phones of one word item; clitics join the word before.
void add_words(const std::vector<std::pair<int, Interval>>& phone_words, const std::vector<std::string>& word_names,
               Speech& out) {
  for (std::size_t i = 0; i < phone_words.size();) {
    const int w = phone_words[i].first;
    if (w < 0) {
      ++i;
      continue;
    }
    Interval word{phone_words[i].second.start_s, phone_words[i].second.end_s, word_names[static_cast<std::size_t>(w)]};
    std::size_t j = i;
    while (j < phone_words.size() && phone_words[j].first == w) word.end_s = phone_words[j++].second.end_s;
    const bool clitic = !word.label.empty() && word.label[0] == '\'';
    if (clitic && !out.alignment.words.empty() &&
        std::abs(out.alignment.words.back().end_s - word.start_s) < 1e-9) {
      out.alignment.words.back().end_s = word.end_s;
      out.alignment.words.back().label += word.label;
    } else {
      out.alignment.words.push_back(word);
    }
    i = j;
  }
}

}  // namespace

Speech synthesize_speech(const std::string& text, int voice, double f0_shift, double duration_stretch) {
  voice_name(voice);
  TB_CHECK(f0_shift > 0.25 && f0_shift < 4.0, ConfigError, "f0_shift {} is outside (0.25, 4)", f0_shift);
  TB_CHECK(duration_stretch > 0.25 && duration_stretch < 4.0, ConfigError, "duration_stretch {} is outside (0.25, 4)",
           duration_stretch);
  FliteUtterance utt = run_flite(text, voice, f0_shift, duration_stretch);
  Speech out;
  out.pcm16 = std::move(utt.samples);
  out.sample_rate_hz = utt.sample_rate_hz;
  to_synth_rate(out);
  add_words(add_phones(utt.segments, out), utt.word_names, out);
  return out;
}

const std::vector<std::string>& synth_sentences() {
  static const std::vector<std::string> kSentences = {
      "gregory and tom chose to watch cartoons in the afternoon",
      "our experiment's positive outcome",
      "bob bought a big blue map at the market",
      "the puppy bumped into my mother's purple bag",
      "please pass me the maple syrup and the bread",
      "my brother baked a plum pie for the picnic",
      "a bumblebee buzzed above the pink blossoms",
      "the museum opened a new exhibit about maps",
      "pam picked up the empty basket by the pump",
      "maybe the baby will sleep better by morning",
      "the bishop paid for the broken lamp",
      "we promised to meet them by the bay at nine",
      "a map of the empire hung above the mantel",
      "the plumber came back with a bigger pipe",
      "mom made meatballs and mashed potatoes",
      "the submarine emerged beside the ship",
      "peter played the bass in a small band",
      "the umpire bumped the ball with his palm",
      "bring me the paper from the cupboard",
      "the impossible problem puzzled the whole committee",
      "a brown bear bathed in the pebbled brook",
      "the mayor promised better public buses",
      "my cab broke down by the bridge in the rain",
      "the ambassador embraced the prime minister",
      "a pair of purple pumps matched my dress",
      "the members voted to approve the budget",
      "his jumbo sandwich was mostly lamb and pepper",
      "the beams of the lamp lit up the empty room",
      "be patient with people who make mistakes",
      "a camper paddled past the marble pier",
      "the baker mixed maple and pumpkin butter",
      "please remember to bring the umbrella",
      "a mob of pigeons swooped above the temple",
      "my mom bought a bamboo mat at the bazaar",
      "the boy blew bubbles by the pump house",
      "a map maker measured the mountain pass",
      "the lamb bleated by the barn at midnight",
      "both players hoped to beat the champion",
      "the moon appeared above the misty bay",
      "bake the potatoes for about an hour",
      "my pen broke in the middle of the exam",
      "the people of the pueblo made pottery",
      "a big parade passed by the public library",
      "mister brown paid the bill with a blue pen",
      "the boxer punched the bag a hundred times",
      "you may borrow my map of boston",
      "the pilot spotted a bump in the pavement",
      "bob and pam made a bamboo boat",
  };
  return kSentences;
}

}  // namespace tb
