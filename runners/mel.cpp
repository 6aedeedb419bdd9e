// talkbench mel: the 80-bin log-Mel spectrum of one audio file or one entry
// of a VOCAset raw_audio_fixed.pkl, after the front end's audio
// normalisation (speech/audio.h, speech/mel.h).

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <filesystem>
#include <string>

#include <fmt/format.h>

#include "core/error.h"
#include "datasets/formats/npy.h"
#include "runners/cli.h"
#include "runners/commands.h"
#include "speech/audio.h"
#include "speech/mel.h"

namespace tb {

namespace {

bool is_pickle(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext == ".pkl" || ext == ".pickle";
}

bool all_digits(const std::string& s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](unsigned char c) { return std::isdigit(c) != 0; });
}

}  // namespace

int run_mel(const Args& args) {
  std::filesystem::path audio_path, out, audio_out;
  std::string subject, sentence;
  MelOptions o;
  ArgParser p("mel", "The 80-bin log-Mel spectrum of an audio file, as the model's front end computes it.");
  p.positional("AUDIO", "an audio file libsndfile reads (wav, flac, ogg, ...) or a raw_audio_fixed.pkl", &audio_path);
  p.option("--out", "FILE.npy", "where to write the (frames, 80) float32 spectrum", &out, /*required=*/true);
  p.flag("--power", "filter the power spectrum |X|^2 (default: the magnitude |X|)", &o.power, SpectrumPower::kPower);
  p.option("--floor", "F", "floor of the natural log, ln(max(E, F)), in (0, 1]", &o.log_floor, Range::left_open(0, 1));
  p.option("--subject", "S", "with a .pkl: the subject key (FaceTalk_170725_00137_TA)", &subject);
  p.option("--sentence", "N", "with a .pkl: the sentence key (sentence01; digits alone mean sentenceNN)", &sentence);
  p.option("--audio-out", "FILE.npy", "also write the normalised 16 kHz mono samples (float32) the spectrum is of",
           &audio_out);
  p.epilog(
      "The audio is mixed to mono, resampled to 16 kHz (libsamplerate, best quality) and scaled to peak 1;\n"
      "then n_fft 1024 (periodic Hann), hop 256 (16 ms), centred frames with reflect padding, 80 Slaney\n"
      "mel filters with Slaney area normalisation over 0-8000 Hz, natural log with a floor (speech/mel.h;\n"
      "torchaudio's MelSpectrogram(norm='slaney', mel_scale='slaney') to 1e-4).\n"
      "Frames: 1 + floor(S / 256), S the 16 kHz samples.\n"
      "Examples:\n"
      "  talkbench mel speech.wav --out speech_mel.npy\n"
      "  talkbench mel raw_audio_fixed.pkl --subject FaceTalk_170725_00137_TA --sentence 1 --out mel.npy\n");
  if (!p.parse(args)) return 0;

  SpeechAudio audio;
  if (is_pickle(audio_path)) {
    if (subject.empty() || sentence.empty())
      throw UsageError(
          fmt::format("mel: {} is a pickle: name its entry with --subject S --sentence N", audio_path.string()));
    if (all_digits(sentence)) sentence = fmt::format("sentence{:02d}", std::stoi(sentence.substr(0, 6)));
    audio = load_speech_audio_pickle(audio_path, subject, sentence);
  } else {
    if (!subject.empty() || !sentence.empty())
      throw UsageError(
          fmt::format("mel: --subject and --sentence name an entry of a .pkl; {} is not one", audio_path.string()));
    audio = load_speech_audio(audio_path);
  }
  const MelSpectrogram mel(o);
  const MelSpectrum spectrum = mel.compute(audio.samples);
  write_npy(out, spectrum.values.data(), {spectrum.frames, spectrum.n_mels});
  if (!audio_out.empty()) write_npy(audio_out, audio.samples.data(), {static_cast<std::int64_t>(audio.samples.size())});

  const bool power = o.power == SpectrumPower::kPower;
  std::string from = fmt::format("{} Hz", audio.source_rate_hz);
  if (audio.source_channels > 1) from += fmt::format(", {} channels", audio.source_channels);
  const std::string line = fmt::format(
      "{}: {} frames x {} mels ({} spectrum, {:g} ms hop) of {:.2f} s of audio from {} ({} -> 16 kHz mono, gain "
      "{:.4g}){}\n",
      out.string(), spectrum.frames, spectrum.n_mels, power ? "power" : "magnitude", 1000.0 * o.hop / o.sample_rate_hz,
      audio.duration_s(), audio.source, from, audio.gain,
      audio_out.empty() ? "" : fmt::format("; samples in {}", audio_out.string()));
  std::fputs(line.c_str(), stdout);
  return 0;
}

}  // namespace tb
