// talkbench w2v2: every hidden state of a Hugging Face Wav2Vec2 weights file
// on one audio file, as npy (model/, through the plugin).

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "core/atomic_file.h"
#include "core/input_file.h"
#include "core/json_text.h"
#include "datasets/formats/npy.h"
#include "datasets/formats/wav.h"
#include "model/model_run.h"
#include "runners/cli.h"
#include "runners/commands.h"
#include "speech/audio.h"

namespace tb {

namespace fs = std::filesystem;

int run_w2v2(const Args& args) {
  fs::path weights, config, audio_path, out;
  bool raw = false;
  ArgParser p("w2v2", "Run a Hugging Face Wav2Vec2 weights file on audio; write every hidden state as npy.");
  p.option("--weights", "FILE", "model.safetensors or pytorch_model.bin (Wav2Vec2Model or Wav2Vec2For*)", &weights,
           true);
  p.option("--config", "config.json", "its Hugging Face config.json (default: config.json beside the weights, "
           "else Wav2Vec2 base)", &config);
  p.option("--audio", "FILE", "the audio (mixed to mono, resampled to 16 kHz, scaled to peak 1 unless --raw)",
           &audio_path, true);
  p.flag("--raw", "the samples as read (a PCM16 wav: int16 / 32768), not scaled to peak 1", &raw);
  p.option("--out", "DIR", "where the npy files go", &out, true);
  p.epilog(
      "Writes extract_features.npy (F, C): the convolutions' output after feature_projection.layer_norm,\n"
      "as Hugging Face's Wav2Vec2Model returns it, and hidden_state_00.npy .. hidden_state_NN.npy (F, H),\n"
      "numbered as its hidden_states (00: the transformer's input; NN: the last layer's output), and\n"
      "w2v2.json (the tensors used, those ignored, the configuration, the audio and its gain).\n"
      "By default the audio is scaled to peak 1, as the model's style encoder takes it: these are the\n"
      "hidden states talkbench's model computes. To check that a checkpoint loads as it should, give\n"
      "--raw and compare with PyTorch on the same file as read:\n"
      "  wav, rate = soundfile.read(\"s.wav\", dtype=\"float32\")   # int16 / 32768; 16 kHz mono\n"
      "  model(torch.from_numpy(wav)[None], output_hidden_states=True).hidden_states\n"
      "(without --raw they differ from those: the scaling moves them by 1e-3 to 1e-2 of their peak).\n"
      "Examples:\n"
      "  talkbench w2v2 --weights superb-er/pytorch_model.bin --audio s.wav --raw --out w2v2_out/\n"
      "  talkbench w2v2 --weights superb-er/pytorch_model.bin --audio s.wav --out w2v2_model_input/\n");
  if (!p.parse(args)) return 0;
  std::string config_json, config_used = "Wav2Vec2 base (default)";
  fs::path cfg = config;
  if (cfg.empty() && fs::exists(weights.parent_path() / "config.json")) cfg = weights.parent_path() / "config.json";
  if (!cfg.empty()) {
    config_json = read_file(cfg);
    config_used = cfg.string();
  }
  // The checks of the model's input (no samples, non-finite, silence, a bad rate) and its record.
  const SpeechAudio audio = load_speech_audio(audio_path);
  nlohmann::json audio_record = audio.to_json();
  std::vector<float> input = audio.samples;
  if (raw) {
    // The same steps less the scaling (speech/audio.h): mono, 16 kHz.
    Audio mono = resample(to_mono(read_wav(audio_path)), kSpeechSampleRateHz);
    audio_record["gain"] = 1.0;
    audio_record["peak"] = peak(mono);
    input = std::move(mono.samples);
  }
  audio_record["input"] = raw ? "raw: the samples as read (PCM int16 / 32768), not scaled"
                              : "scaled to peak 1 (the model's input)";
  nlohmann::json report;
  const auto arrays = run_wav2vec2(weights, config_json, input, &report);
  fs::create_directories(out);
  for (const auto& [name, a] : arrays) write_npy(out / (name + ".npy"), a.values.data(), a.shape);
  report["config_file"] = config_used;
  report["audio"] = audio_record;
  write_file_atomic(out / "w2v2.json", dump_json(report, 2) + "\n");
  const auto& last = arrays.rbegin()->second;
  std::fputs(fmt::format("{}: {} hidden states of {} frames x {} from {:.2f} s of audio ({} tensors used, {} unused; "
                         "config {})\n",
                         out.string(), arrays.size() - 1, last.shape[0], last.shape[1], audio.duration_s(),
                         report.value("tensors_used", 0LL), report["unused"].size(), config_used)
                 .c_str(),
             stdout);
  return 0;
}

}  // namespace tb
