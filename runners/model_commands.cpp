// The commands that run the reference model (model/, through the plugin):
//   talkbench checkpoint  an untrained checkpoint of a configuration (optionally with Wav2Vec2 weights)
//   talkbench infer       vertices for driving audio + its content + a style's reference audio
//   talkbench edit        the same with words of the content replaced or muted (pipelines/model_inference.h)

#include <cstdio>
#include <filesystem>
#include <string>

#include <fmt/format.h>

#include "core/error.h"
#include "core/provenance.h"
#include "model/model_run.h"
#include "pipelines/model_inference.h"
#include "runners/cli.h"
#include "runners/commands.h"

namespace tb {

namespace fs = std::filesystem;

int run_checkpoint(const Args& args) {
  std::string config = "small";
  fs::path out, spk, emo;
  int vertices = 0;
  double fps = 0;
  std::uint64_t seed = 0;
  ArgParser p("checkpoint", "Write an untrained checkpoint of a model configuration (the start of training).");
  p.option("--config", "paper|small|FILE.json", "the configuration (model/config.h; default {})", &config);
  p.option("--out", "FILE.safetensors", "the checkpoint to write", &out, /*required=*/true);
  p.option("--speaker-weights", "FILE", "Hugging Face Wav2Vec2 weights for the speaker network (model.safetensors "
           "or pytorch_model.bin)", &spk);
  p.option("--emotion-weights", "FILE", "the same for the emotion network", &emo);
  p.option("--vertices", "N", "N_v of the head topology (default the configuration's; 5023 VOCAset, 23370 BIWI)",
           &vertices, Range{1, 10000000});
  p.option("--fps", "F", "the dataset's frame rate (default the configuration's; 30 VOCAset, 25 BIWI)", &fps,
           Range::left_open(0, 1000));
  p.seed("--seed", "N", "the parameters' random seed", &seed);
  p.epilog(
      "The checkpoint is a safetensors file with the configuration and provenance in its metadata.\n"
      "Wav2Vec2 weights: the SUPERB speaker-identification and emotion-recognition models the paper\n"
      "uses (their classifier heads are ignored and listed); their architecture must match the\n"
      "configuration's style networks (paper: Wav2Vec2 base).\n"
      "Example:\n"
      "  talkbench checkpoint --config small --out untrained.safetensors\n");
  if (!p.parse(args)) return 0;
  // Before any work: the checkpoint is a file (it would fail at the rename, after the weights are made).
  TB_CHECK(!fs::is_directory(out), ConfigError,
           "checkpoint --out {}: is a folder; give the checkpoint's file name (e.g. {})", out.string(),
           (out / "untrained.safetensors").string());
  ModelConfig c = ModelConfig::from_spec(config);
  if (p.given("--vertices")) c.vertices = vertices;
  if (p.given("--fps")) c.fps = fps;
  c.check(config);
  std::vector<std::string> command = {"talkbench", "checkpoint"};
  command.insert(command.end(), args.begin(), args.end());
  const nlohmann::json prov = Provenance::capture(command, seed).to_json();
  const nlohmann::json rep = create_checkpoint(c, seed, spk, emo, out, prov);
  std::string line = fmt::format("{}: untrained '{}' checkpoint, {} parameters, {} vertices at {:g} fps", out.string(),
                                 c.name, rep.value("parameters", 0LL), c.vertices, c.fps);
  for (const char* net : {"speaker", "emotion"}) {
    if (!rep.contains(net)) continue;
    line += fmt::format("; {} network from {} ({} tensors, {} unused: {})", net, rep[net].value("file", ""),
                        rep[net].value("tensors_used", 0LL), rep[net]["unused"].size(),
                        rep[net]["unused"].empty() ? std::string("none") : rep[net]["unused"].dump());
  }
  std::fputs((line + "\n").c_str(), stdout);
  return 0;
}

namespace {

std::string model_epilog(const std::string& cmd) {
  return "Outputs in DIR (FaceFormer's layout, so 'score --pred faceformer:DIR' reads them):\n"
         "  <audio>_condition_<style>.npy   vertices (T, 3 N_v) float32 at the checkpoint's fps\n"
         "  <audio>_style.npy               the style vector\n"
         "  <audio>.TextGrid                the alignment used (after the edits for 'edit')\n"
         "  <audio>_" + cmd + ".json          what was run: checkpoint, inputs and their digests, spans, timing\n"
         "  frames/<audio>_NNNNN.ply        with --ply\n"
         "A checkpoint of output.mode displacement (the default) animates the motion around the neutral\n"
         "template of the subject: give it with --template (a templates.pkl entry as VOCAset and BIWI ship\n"
         "them, a mesh, or a (V, 3) npy); an absolute checkpoint (output.mode absolute) takes none.\n"
         "Examples:\n" +
         (cmd == "edit"
              ? std::string("  talkbench edit --checkpoint ck.safetensors --audio s.wav --alignment s.TextGrid \\\n"
                            "    --replace \"watch cartoons=read books\" --style-audio other.wav --out edited/\n")
              : std::string("  talkbench infer --checkpoint ck.safetensors --audio s.wav --text \"we watch cartoons\" "
                            "--out out/\n"));
}

int run_model(const Args& args, bool edit) {
  InferCommand c;
  c.edit = edit;
  const std::string cmd = edit ? "edit" : "infer";
  ArgParser p(cmd, edit ? "Animate audio with words of its content replaced or muted (optionally in another style)."
                        : "Animate driving audio: its content (aligned phones) in the style of a reference audio.");
  p.option("--checkpoint", "FILE", "a model checkpoint (talkbench checkpoint, or training)", &c.checkpoint, true);
  p.option("--audio", "FILE", "the driving audio (any file libsndfile reads)", &c.audio, true);
  p.option("--text", "\"...\"", "its transcript: aligned to the audio here (speech/aligner.h)", &c.text);
  p.option("--alignment", "FILE.TextGrid", "its MFA-style alignment (instead of --text)", &c.alignment);
  p.option("--style-audio", "FILE", "the style's reference audio (default: the driving audio itself)", &c.style_audio);
  p.option("--template", "FILE.npy|FILE.ply|FILE.obj|FILE.pkl:SUBJECT",
           "the animated subject's neutral template (needed by a displacement checkpoint: the default)",
           &c.template_spec);
  if (edit) {
    p.multi("--replace", "\"WORDS=NEW WORDS\"", "replace words of the content", &c.replaces);
    p.multi("--mute", "\"WORDS\"", "turn words of the content into silence", &c.mutes);
  }
  p.option("--out", "DIR", "where the outputs go", &c.out, true);
  p.option("--condition", "NAME", "the condition part of the output's name (default: the style audio's name)",
           &c.condition);
  p.flag("--ply", "also write every frame as a PLY (faces from --mesh when given)", &c.ply);
  p.option("--mesh", "FILE", "a PLY/OBJ of the head topology, for --ply faces", &c.mesh);
  p.option("--threads", "N", "libtorch threads, 1 to 64", &c.threads, Range{1, 64});
  p.epilog(model_epilog(cmd));
  if (!p.parse(args)) return 0;
  c.command = {"talkbench", cmd};
  c.command.insert(c.command.end(), args.begin(), args.end());
  std::fputs((run_inference(c) + "\n").c_str(), stdout);
  return 0;
}

}  // namespace

int run_infer(const Args& args) { return run_model(args, false); }
int run_edit(const Args& args) { return run_model(args, true); }

}  // namespace tb
