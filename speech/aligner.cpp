#include "speech/aligner.h"

#include <unistd.h>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <mutex>
#include <string_view>

#include <fmt/format.h>

extern "C" {
#include <pocketsphinx.h>
#include <sphinxbase/err.h>
#include <sphinxbase/fsg_model.h>
#include <sphinxbase/logmath.h>
}

#include "core/atomic_file.h"

namespace tb {

namespace {

// The model's phones (mdef), silence and the noise phones excluded.
const std::vector<std::string> kPhones = {"AA", "AE", "AH", "AO", "AW", "AY", "B",  "CH", "D", "DH", "EH", "ER", "EY",
                                          "F",  "G",  "HH", "IH", "IY", "JH", "K",  "L",  "M", "N",  "NG", "OW", "OY",
                                          "P",  "R",  "S",  "SH", "T",  "TH", "UH", "UW", "V", "W",  "Y",  "Z",  "ZH"};
constexpr const char* kSilenceWord = "<sil>";
constexpr const char* kSearch = "align";

void quiet_log(void*, err_lvl_t, const char*, ...) {}

// sphinxbase logs through one process-wide callback: set it once, before any
// decoder exists (TB_DEBUG keeps pocketsphinx's own log on stderr).
void init_logging() {
  static std::once_flag once;
  std::call_once(once, [] {
    if (std::getenv("TB_DEBUG") != nullptr) return;
    err_set_callback(quiet_log, nullptr);
    err_set_logfp(nullptr);  // ps_init prints its configuration to this stream
  });
}

// "AA1" -> "AA"; AX -> AH, AXR -> ER; "" when the model has no such phone.
std::string model_phone(std::string_view label) {
  std::string p = phone_base(label);
  if (p == "AX") p = "AH";
  if (p == "AXR") p = "ER";
  return std::find(kPhones.begin(), kPhones.end(), p) != kPhones.end() ? p : std::string();
}

std::string beam_text(double beam) { return fmt::format("{:g}", beam); }

// The retry's beams (a probability just above the smallest normal double).
constexpr double kWidestBeam = 1e-300;
// Decodes again after refusing loud pauses, at most (each refuses at least
// one more boundary).
constexpr int kPausePasses = 4;

struct Word {
  std::string label;
  std::size_t first = 0, count = 0;  // into the utterance's phones
};

struct Seg {
  std::string word;
  int sf = 0, ef = 0;  // first and last frame
};

// Decodes `pcm` with the linear phone grammar of `words` (phones `model`):
// in_b -(<sil> | eps)-> out_b at each word boundary b = 0..n (eps only where
// !allow_sil[b]), and word k's
// phones from out_{k-1} to in_k. Returns pocketsphinx's segments (none when
// the search reached no final state).
std::vector<Seg> run_search(ps_decoder_t* ps, const std::vector<Word>& words, const std::vector<std::string>& model,
                            const std::vector<std::int16_t>& pcm, double silence_prob,
                            const std::vector<bool>& allow_sil, const std::string& name) {
  const int nw = static_cast<int>(words.size());
  int states = 2 * (nw + 1);
  for (const Word& w : words) states += static_cast<int>(w.count) - 1;
  logmath_t* lmath = ps_get_logmath(ps);
  fsg_model_t* fsg = fsg_model_init(kSearch, lmath, 1.0f, states);
  const int sil = fsg_model_word_add(fsg, kSilenceWord);
  const std::int32_t lp_sil = logmath_log(lmath, silence_prob);
  const std::int32_t lp_skip = logmath_log(lmath, 1.0 - silence_prob);
  auto in = [](int b) { return 2 * b; };
  auto out = [](int b) { return 2 * b + 1; };
  int next = 2 * (nw + 1);
  for (int b = 0; b <= nw; ++b) {
    if (allow_sil[static_cast<std::size_t>(b)]) {
      fsg_model_trans_add(fsg, in(b), out(b), lp_sil, sil);
      fsg_model_null_trans_add(fsg, in(b), out(b), lp_skip);
    } else {
      fsg_model_null_trans_add(fsg, in(b), out(b), 0);
    }
  }
  for (int k = 0; k < nw; ++k) {
    const Word& w = words[static_cast<std::size_t>(k)];
    int from = out(k);
    for (std::size_t j = 0; j < w.count; ++j) {
      const int to = j + 1 == w.count ? in(k + 1) : next++;
      fsg_model_trans_add(fsg, from, to, 0, fsg_model_word_add(fsg, model[w.first + j].c_str()));
      from = to;
    }
  }
  fsg->start_state = in(0);
  fsg->final_state = out(nw);
  fsg_model_null_trans_closure(fsg, nullptr);
  const int set = ps_set_fsg(ps, kSearch, fsg);
  fsg_model_free(fsg);
  TB_CHECK(set == 0 && ps_set_search(ps, kSearch) == 0, InternalError, "{}: pocketsphinx refused the phone grammar",
           name);
  TB_CHECK(ps_start_utt(ps) == 0, InternalError, "{}: pocketsphinx could not start an utterance", name);
  ps_process_raw(ps, pcm.data(), pcm.size(), FALSE, TRUE);
  ps_end_utt(ps);
  std::vector<Seg> segs;
  std::int32_t score = 0;
  if (ps_get_hyp(ps, &score) == nullptr) return segs;
  for (ps_seg_t* s = ps_seg_iter(ps); s != nullptr; s = ps_seg_next(s)) {
    Seg g;
    g.word = ps_seg_word(s);
    ps_seg_frames(s, &g.sf, &g.ef);
    segs.push_back(std::move(g));
  }
  return segs;
}

}  // namespace

void AlignerOptions::check() const {
  TB_CHECK(silence_prob > 0.0 && silence_prob < 1.0, ConfigError, "AlignerOptions::silence_prob: {} is outside (0, 1)",
           silence_prob);
  TB_CHECK(beam > 0.0 && beam <= 1e-10, ConfigError, "AlignerOptions::beam: {:g} is outside (0, 1e-10]", beam);
  TB_CHECK(topn > 0 && topn <= 256, ConfigError, "AlignerOptions::topn: {} is outside [1, 256]", topn);
  TB_CHECK(std::isfinite(boundary_offset_s) && std::abs(boundary_offset_s) < 0.05, ConfigError,
           "AlignerOptions::boundary_offset_s: {} is outside (-0.05, 0.05)", boundary_offset_s);
  TB_CHECK(frame_rate >= 100 && frame_rate <= 400, ConfigError, "AlignerOptions::frame_rate: {} is outside [100, 400]",
           frame_rate);
  TB_CHECK(std::isfinite(max_pause_loudness) && max_pause_loudness >= 0.0 && max_pause_loudness <= 10.0, ConfigError,
           "AlignerOptions::max_pause_loudness: {} is outside [0, 10]", max_pause_loudness);
  TB_CHECK(!model_dir.empty(), ConfigError, "AlignerOptions::model_dir is empty");
}

const std::vector<std::string>& aligner_phones() { return kPhones; }

std::string aligner_version() { return "pocketsphinx 5prealpha (Debian 0.8+5prealpha), en-us PTM acoustic model"; }

struct Aligner::Impl {
  AlignerOptions options;
  std::mutex mutex;
  std::vector<ps_decoder_t*> idle;  // decoders not in use

  ~Impl() {
    for (ps_decoder_t* ps : idle) ps_free(ps);
  }

  // A new decoder with the phone dictionary. The dictionary file is written
  // to a private temporary file, read by ps_init, then removed.
  ps_decoder_t* make_decoder(double beam_prob) const {
    std::string dict;
    for (const std::string& p : kPhones) dict += p + " " + p + "\n";
    // In the temporary folder ($TMPDIR, else /tmp).
    const std::filesystem::path tmp_dir = std::filesystem::temp_directory_path();
    std::string tmpl_text = (tmp_dir / "tb_align_dict_XXXXXX").string();
    char* tmpl = tmpl_text.data();
    const int fd = ::mkstemp(tmpl);
    TB_CHECK(fd >= 0, IoError, "aligner: cannot create a temporary dictionary file in {}", tmp_dir.string());
    const bool wrote = ::write(fd, dict.data(), dict.size()) == static_cast<ssize_t>(dict.size());
    ::close(fd);
    if (!wrote) {
      ::unlink(tmpl);
      throw IoError(fmt::format("aligner: cannot write a temporary dictionary file in {}", tmp_dir.string()));
    }
    const std::string hmm = options.model_dir.string();
    const std::string fdict = (options.model_dir / "noisedict").string();
    const std::string beam = beam_text(beam_prob);
    const std::string topn = std::to_string(options.topn);
    const std::string frate = std::to_string(options.frame_rate);
    cmd_ln_t* config = cmd_ln_init(nullptr, ps_args(), TRUE,                                     //
                                   "-hmm", hmm.c_str(), "-dict", tmpl, "-fdict", fdict.c_str(),  //
                                   "-fsgusefiller", "no", "-bestpath", "no",                     //
                                   "-remove_noise", "no", "-remove_silence", "no",               //
                                   "-beam", beam.c_str(), "-pbeam", beam.c_str(), "-wbeam", beam.c_str(), "-maxhmmpf",
                                   "-1", "-topn", topn.c_str(), "-frate", frate.c_str(),  //
                                   "-dither", "no", "-cmn", "batch", nullptr);
    ps_decoder_t* ps = config != nullptr ? ps_init(config) : nullptr;
    if (config != nullptr) cmd_ln_free_r(config);
    ::unlink(tmpl);
    TB_CHECK(ps != nullptr, ConfigError, "aligner: pocketsphinx could not load the acoustic model in {}", hmm);
    return ps;
  }

  ps_decoder_t* acquire() {
    {
      std::lock_guard<std::mutex> lock(mutex);
      if (!idle.empty()) {
        ps_decoder_t* ps = idle.back();
        idle.pop_back();
        return ps;
      }
    }
    return make_decoder(options.beam);
  }
  void release(ps_decoder_t* ps) {
    std::lock_guard<std::mutex> lock(mutex);
    idle.push_back(ps);
  }
};

Aligner::Aligner(AlignerOptions options) : options_(std::move(options)), impl_(std::make_unique<Impl>()) {
  options_.check();
  for (const char* f : {"mdef", "means", "variances", "transition_matrices", "noisedict", "feat.params"}) {
    TB_CHECK(std::filesystem::is_regular_file(options_.model_dir / f), ConfigError,
             "AlignerOptions::model_dir: {} has no {} (is pocketsphinx-en-us installed?)", options_.model_dir.string(),
             f);
  }
  impl_->options = options_;
  init_logging();
  impl_->release(impl_->make_decoder(options_.beam));
}

Aligner::~Aligner() = default;

Alignment Aligner::align(const std::vector<float>& samples_16k, const std::vector<Pronunciation>& words,
                         const std::string& name) const {
  // The phones to place, per word, as the model spells them.
  std::vector<Word> kept;
  std::vector<std::string> labels, model;
  for (const Pronunciation& w : words) {
    if (w.phones.empty()) continue;
    Word k{w.word, labels.size(), w.phones.size()};
    for (const std::string& p : w.phones) {
      const std::string m = model_phone(p);
      TB_CHECK(!m.empty(), AlignError, "{}: word \"{}\": phone \"{}\" is not an ARPABET phone of the acoustic model",
               name, w.word, p);
      labels.push_back(p);
      model.push_back(m);
    }
    kept.push_back(std::move(k));
  }
  TB_CHECK(!labels.empty(), AlignError, "{}: the transcript has no phones to align ({} words, none with phones)", name,
           words.size());
  for (std::size_t i = 0; i < samples_16k.size(); ++i) {
    TB_CHECK(std::isfinite(samples_16k[i]), AlignError, "{}: sample {} is not a finite number", name, i);
  }
  const double duration_s = static_cast<double>(samples_16k.size()) / kAlignerSampleRateHz;
  const int frate = options_.frame_rate;
  const std::int64_t shift = kAlignerSampleRateHz / frate;
  const std::int64_t window = 410;  // -wlen 0.025625 s at 16 kHz
  const std::int64_t n = static_cast<std::int64_t>(samples_16k.size());
  const std::int64_t frames = n >= window ? (n - window) / shift + 1 : 0;
  const std::int64_t needed = 3 * static_cast<std::int64_t>(labels.size());
  TB_CHECK(frames >= needed, AlignError,
           "{}: {:.3f} s of audio ({} frames) is too short for {} phones (3 frames, {:.0f} ms, each at least)", name,
           duration_s, frames, labels.size(), 3000.0 / frate);

  std::vector<std::int16_t> pcm(samples_16k.size());
  for (std::size_t i = 0; i < pcm.size(); ++i) {
    pcm[i] = static_cast<std::int16_t>(std::clamp(std::lround(samples_16k[i] * 32767.0f), -32768L, 32767L));
  }

  // The grammar's word sequence: phone i of the utterance is model[i].
  // allow_sil[b]: an optional silence at word boundary b (0: before the first
  // word, n: after the last).
  std::vector<bool> allow_sil(kept.size() + 1, true);
  std::vector<std::pair<int, int>> frames_of;  // per phone, first and last frame
  struct Pause {
    std::size_t boundary;
    int sf, ef;
  };
  std::vector<Pause> pauses;
  std::size_t reached = 0;
  auto decode = [&](ps_decoder_t* ps) {
    std::vector<Seg> segs = run_search(ps, kept, model, pcm, options_.silence_prob, allow_sil, name);
    frames_of.clear();
    pauses.clear();
    std::size_t word = 0;  // words whose phones are all placed
    for (const Seg& s : segs) {
      if (s.word == kSilenceWord) pauses.push_back({word, s.sf, s.ef});
      // Silences, and the grammar's null transitions (reported as "(NULL)").
      if (s.word == kSilenceWord || s.word == "(NULL)" || s.word == "<s>" || s.word == "</s>") continue;
      if (frames_of.size() >= model.size() || s.word != model[frames_of.size()]) break;
      frames_of.emplace_back(s.sf, s.ef);
      while (word < kept.size() && frames_of.size() >= kept[word].first + kept[word].count) ++word;
    }
    reached = std::max(reached, frames_of.size());
    return frames_of.size() == model.size();
  };
  // Decodes with the pooled decoder, then (when the path was pruned away)
  // once more with the widest beams on a decoder of its own.
  auto decode_any = [&] {
    ps_decoder_t* ps = impl_->acquire();
    bool found = false;
    try {
      found = decode(ps);
    } catch (...) {
      impl_->release(ps);
      throw;
    }
    impl_->release(ps);
    if (found) return true;
    ps_decoder_t* wide = impl_->make_decoder(kWidestBeam);
    try {
      found = decode(wide);
    } catch (...) {
      ps_free(wide);
      throw;
    }
    ps_free(wide);
    return found;
  };
  bool found = decode_any();
  // A pause between words over audio as loud as speech is the silence model
  // absorbing speech the phone models fit badly (seen on espeak-ng's formant
  // speech: 400 ms of "P R AE K" taken as silence, the phones squeezed to 30
  // ms each after it). Forbid a pause there and decode again (kPausePasses times at most).
  if (found && options_.max_pause_loudness > 0.0) {
    std::vector<double> rms(static_cast<std::size_t>(frames));
    for (std::int64_t f = 0; f < frames; ++f) {
      double e = 0.0;
      for (std::int64_t i = f * shift; i < f * shift + window && i < n; ++i) {
        e += static_cast<double>(samples_16k[static_cast<std::size_t>(i)]) * samples_16k[static_cast<std::size_t>(i)];
      }
      rms[static_cast<std::size_t>(f)] = std::sqrt(e / static_cast<double>(window));
    }
    auto mean_rms = [&](int sf, int ef) {
      double e = 0.0;
      int k = 0;
      for (int f = std::max(sf, 0); f <= ef && f < frames; ++f, ++k) e += rms[static_cast<std::size_t>(f)];
      return k > 0 ? e / k : 0.0;
    };
    for (int pass = 0; pass < kPausePasses && found; ++pass) {
      std::vector<double> speech;
      for (const auto& [sf, ef] : frames_of) {
        for (int f = sf; f <= ef && f < frames; ++f) speech.push_back(rms[static_cast<std::size_t>(f)]);
      }
      std::nth_element(speech.begin(), speech.begin() + static_cast<std::ptrdiff_t>(speech.size() / 2), speech.end());
      const double level = speech.empty() ? 0.0 : speech[speech.size() / 2];
      bool changed = false;
      for (const Pause& p : pauses) {
        const bool inner = p.boundary > 0 && p.boundary < kept.size();
        if (inner && mean_rms(p.sf, p.ef) > options_.max_pause_loudness * level) {
          allow_sil[p.boundary] = false;
          changed = true;
        }
      }
      if (!changed) break;
      found = decode_any();
    }
  }
  TB_CHECK(found, AlignError,
           "{}: the search found no path through the {} phones, even with the widest beams (it reached phone {})", name,
           model.size(), reached);
  std::vector<std::pair<double, double>> times;
  for (const auto& [sf, ef] : frames_of) {
    times.emplace_back(static_cast<double>(sf) / frate, static_cast<double>(ef + 1) / frate);
  }

  // Boundaries, shifted, clamped and kept increasing; the edges are 0 and
  // the duration.
  const double off = options_.boundary_offset_s;
  for (auto& [a, b] : times) {
    a = std::clamp(a + off, 0.0, duration_s);
    b = std::clamp(b + off, 0.0, duration_s);
  }
  if (times.back().second > duration_s - 1.0 / frate) times.back().second = duration_s;
  if (times.front().first < 1.0 / frate) times.front().first = 0.0;
  Alignment al;
  double t = 0.0;
  for (std::size_t i = 0; i < times.size(); ++i) {
    double a = std::max(times[i].first, t);
    double b = std::max(times[i].second, a);
    if (a > t) al.phones.push_back({t, a, ""});
    al.phones.push_back({a, b, labels[i]});
    t = b;
  }
  if (t < duration_s) al.phones.push_back({t, duration_s, ""});
  // Words from their phones (the phone intervals in order, silences skipped).
  std::vector<const Interval*> placed;
  for (const Interval& iv : al.phones) {
    if (!iv.label.empty()) placed.push_back(&iv);
  }
  t = 0.0;
  for (const Word& w : kept) {
    const double a = placed[w.first]->start_s, b = placed[w.first + w.count - 1]->end_s;
    if (a > t) al.words.push_back({t, a, ""});
    al.words.push_back({a, b, w.label});
    t = b;
  }
  if (t < duration_s) al.words.push_back({t, duration_s, ""});
  return al;
}

}  // namespace tb
