// The commands that run the reference model (model/, through the plugin):
//   talkbench checkpoint  an untrained checkpoint of a configuration (optionally with Wav2Vec2 weights)
//   talkbench infer       vertices for driving audio + its content + a style's reference audio
//   talkbench edit        the same with words of the content replaced or muted

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <string>

#include <fmt/format.h>

#include "core/atomic_file.h"
#include "core/digest.h"
#include "core/error.h"
#include "core/json_text.h"
#include "core/provenance.h"
#include "core/strings.h"
#include "datasets/formats/mesh.h"
#include "datasets/formats/npy.h"
#include "datasets/formats/textgrid.h"
#include "model/content.h"
#include "model/phones.h"
#include "runners/cli.h"
#include "runners/commands.h"
#include "model/model_run.h"
#include "speech/align_dataset.h"
#include "speech/aligner.h"

namespace tb {

namespace fs = std::filesystem;

namespace {

// The file name part of a condition label: letters, digits and . _ + - kept.
std::string label_of(const std::string& s) {
  std::string out;
  for (unsigned char c : s) out += (std::isalnum(c) || c == '.' || c == '_' || c == '+' || c == '-') ? char(c) : '-';
  return out.empty() ? std::string("style") : out;
}

int threads_of(const ArgParser& p, const std::string& v) {
  return v.empty() ? 2 : static_cast<int>(p.to_int("--threads", v, 1, 64));
}

}  // namespace

int run_checkpoint(const Args& args) {
  std::string config = "small", out, spk, emo, seed_text, vertices, fps;
  ArgParser p("checkpoint", "Write an untrained checkpoint of a model configuration (the start of training).");
  p.option("--config", "paper|small|FILE.json", "the configuration (model/config.h; default small)", &config);
  p.option("--out", "FILE.safetensors", "the checkpoint to write", &out, /*required=*/true);
  p.option("--speaker-weights", "FILE", "Hugging Face Wav2Vec2 weights for the speaker network (model.safetensors "
           "or pytorch_model.bin)", &spk);
  p.option("--emotion-weights", "FILE", "the same for the emotion network", &emo);
  p.option("--vertices", "N", "N_v of the head topology (default the configuration's; 5023 VOCAset, 23370 BIWI)",
           &vertices);
  p.option("--fps", "F", "the dataset's frame rate (default the configuration's; 30 VOCAset, 25 BIWI)", &fps);
  p.option("--seed", "N", "the parameters' random seed (default 0)", &seed_text);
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
           "checkpoint --out {}: is a folder; give the checkpoint's file name (e.g. {})", out,
           (fs::path(out) / "untrained.safetensors").string());
  ModelConfig c = ModelConfig::from_spec(config);
  if (!vertices.empty()) c.vertices = static_cast<int>(p.to_int("--vertices", vertices, 1, 10000000));
  if (!fps.empty()) c.fps = p.to_double("--fps", fps, 0.0, 1000.0, /*lo_open=*/true);
  c.check(config);
  const std::uint64_t seed = seed_text.empty() ? 0 : p.to_seed("--seed", seed_text);
  std::vector<std::string> command = {"talkbench", "checkpoint"};
  command.insert(command.end(), args.begin(), args.end());
  const nlohmann::json prov = Provenance::capture(command, seed).to_json();
  const nlohmann::json rep = create_checkpoint(c, seed, spk, emo, out, prov);
  std::string line = fmt::format("{}: untrained '{}' checkpoint, {} parameters, {} vertices at {:g} fps", out, c.name,
                                 rep.value("parameters", 0LL), c.vertices, c.fps);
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

int run_model(const Args& args, bool edit) {
  const std::string cmd = edit ? "edit" : "infer";
  std::string checkpoint, audio_path, text, alignment_path, style_path, out, threads_text, condition, mesh_path,
      template_spec;
  std::vector<std::string> replaces, mutes;
  bool ply = false;
  ArgParser p(cmd, edit ? "Animate audio with words of its content replaced or muted (optionally in another style)."
                        : "Animate driving audio: its content (aligned phones) in the style of a reference audio.");
  p.option("--checkpoint", "FILE", "a model checkpoint (talkbench checkpoint, or training)", &checkpoint, true);
  p.option("--audio", "FILE", "the driving audio (any file libsndfile reads)", &audio_path, true);
  p.option("--text", "\"...\"", "its transcript: aligned to the audio here (speech/aligner.h)", &text);
  p.option("--alignment", "FILE.TextGrid", "its MFA-style alignment (instead of --text)", &alignment_path);
  p.option("--style-audio", "FILE", "the style's reference audio (default: the driving audio itself)", &style_path);
  p.option("--template", "FILE.npy|FILE.ply|FILE.obj|FILE.pkl:SUBJECT",
           "the animated subject's neutral template (needed by a displacement checkpoint: the default)", &template_spec);
  if (edit) {
    p.multi("--replace", "\"WORDS=NEW WORDS\"", "replace words of the content", &replaces);
    p.multi("--mute", "\"WORDS\"", "turn words of the content into silence", &mutes);
  }
  p.option("--out", "DIR", "where the outputs go", &out, true);
  p.option("--condition", "NAME", "the condition part of the output's name (default: the style audio's name)",
           &condition);
  p.flag("--ply", "also write every frame as a PLY (faces from --mesh when given)", &ply);
  p.option("--mesh", "FILE", "a PLY/OBJ of the head topology, for --ply faces", &mesh_path);
  p.option("--threads", "N", "libtorch threads, 1 to 64 (default 2)", &threads_text);
  p.epilog(
      "Outputs in DIR (FaceFormer's layout, so 'score --pred faceformer:DIR' reads them):\n"
      "  <audio>_condition_<style>.npy   vertices (T, 3 N_v) float32 at the checkpoint's fps\n"
      "  <audio>_style.npy               the style vector\n"
      "  <audio>.TextGrid                the alignment used (after the edits for 'edit')\n"
      "  <audio>_" + cmd + ".json          what was run: checkpoint, inputs and their digests, spans, timing\n"
      "  frames/<audio>_NNNNN.ply        with --ply\n"
      "A checkpoint of output.mode displacement (the default) animates the motion around the neutral\n"
      "template of the subject: give it with --template (a templates.pkl entry as VOCAset and BIWI ship\n"
      "them, a mesh, or a (V, 3) npy); an absolute checkpoint (output.mode absolute) takes none.\n"
      "Examples:\n" +
      (edit ? std::string("  talkbench edit --checkpoint ck.safetensors --audio s.wav --alignment s.TextGrid \\\n"
                          "    --replace \"watch cartoons=read books\" --style-audio other.wav --out edited/\n")
            : std::string("  talkbench infer --checkpoint ck.safetensors --audio s.wav --text \"we watch cartoons\" "
                          "--out out/\n")));
  if (!p.parse(args)) return 0;
  if (text.empty() == alignment_path.empty())
    throw UsageError(fmt::format("{}: give the content as exactly one of --text or --alignment", cmd));
  if (edit && replaces.empty() && mutes.empty())
    throw UsageError("edit: give at least one --replace \"WORDS=NEW WORDS\" or --mute \"WORDS\"");
  const int threads = threads_of(p, threads_text);
  const auto t0 = std::chrono::steady_clock::now();

  const SpeechAudio driving = load_speech_audio(audio_path);
  const SpeechAudio style = style_path.empty() ? driving : load_speech_audio(style_path);
  Alignment alignment;
  nlohmann::json content;
  if (!alignment_path.empty()) {
    FileDigest d;
    alignment = read_textgrid_alignment(alignment_path, &d);
    content = {{"alignment", alignment_path}, {"xxh3", d.hex()}};
  } else {
    const Aligner aligner;
    alignment = aligner.align(driving.samples, pronunciations_of_text(text, "--text"), audio_path);
    content = {{"text", text}, {"aligner", aligner_version()}};
  }
  nlohmann::json edits = nlohmann::json::array();
  if (edit) {
    std::vector<ContentEdit> list;
    for (const auto& r : replaces) list.push_back(parse_replace(r));
    for (const auto& m : mutes) list.push_back(parse_mute(m));
    const std::string src = alignment_path.empty() ? audio_path : alignment_path;
    EditResult er = apply_edits(alignment, list, src);
    alignment = std::move(er.alignment);
    for (const auto& s : er.spans) edits.push_back({{"start_s", s.start_s}, {"end_s", s.end_s}, {"edit", s.description}});
  }

  ModelSession model = ModelSession::open(checkpoint, threads);
  const ModelConfig& c = model.config();
  InferInputs in = prepare_inputs(driving, alignment, style, c.fps,
                                  alignment_path.empty() ? audio_path : alignment_path);
  if (c.displacement()) {
    TB_CHECK(!template_spec.empty(), ConfigError,
             "{}: {} animates the motion around the subject's neutral template (output.mode displacement): give "
             "--template FILE.npy|FILE.ply|FILE.obj|FILE.pkl:SUBJECT",
             cmd, checkpoint);
    in.template_v3 = read_template_spec(template_spec, c.vertices, "--template");
  } else {
    TB_CHECK(template_spec.empty(), ConfigError,
             "{} --template {}: {} outputs whole meshes (output.mode absolute) and takes no template", cmd,
             template_spec, checkpoint);
  }
  const auto t1 = std::chrono::steady_clock::now();
  const auto outputs = model.infer(in);
  const auto t2 = std::chrono::steady_clock::now();
  const FloatArray& v = outputs.at("vertices");
  const FloatArray& s = outputs.at("style");

  fs::create_directories(out);
  const std::string stem = fs::path(audio_path).stem().string();
  const std::string cond = label_of(condition.empty() ? (style_path.empty() ? stem : fs::path(style_path).stem().string())
                                                      : condition);
  const fs::path vfile = fs::path(out) / fmt::format("{}_condition_{}.npy", stem, cond);
  write_npy(vfile, v.values.data(), v.shape);
  write_npy(fs::path(out) / (stem + "_style.npy"), s.values.data(), s.shape);
  write_alignment(fs::path(out) / (stem + ".TextGrid"), alignment, driving.duration_s());
  std::int64_t ply_frames = 0;
  if (ply) {
    Topology topo;
    if (!mesh_path.empty()) {
      const Mesh m = read_mesh(mesh_path);
      TB_CHECK(m.num_vertices() == c.vertices, ShapeError, "{}: has {} vertices; the checkpoint animates {}", mesh_path,
               m.num_vertices(), c.vertices);
      topo = m.topology;
    }
    const fs::path dir = fs::path(out) / "frames";
    fs::create_directories(dir);
    const std::size_t n = static_cast<std::size_t>(v.shape[1]);
    for (std::int64_t t = 0; t < v.shape[0]; ++t) {
      std::vector<float> frame(v.values.begin() + t * n, v.values.begin() + (t + 1) * n);
      write_ply(dir / fmt::format("{}_{:05d}.ply", stem, t), frame, topo);
      ++ply_frames;
    }
  }
  std::vector<std::string> command = {"talkbench", cmd};
  command.insert(command.end(), args.begin(), args.end());
  nlohmann::json record = {
      {"command", command},
      {"checkpoint", {{"file", checkpoint}, {"xxh3", digest_file(checkpoint).hex()}, {"config", c.name}}},
      {"audio", driving.to_json()},
      {"style_audio", style.to_json()},
      {"template", template_spec.empty() ? nlohmann::json() : nlohmann::json(template_spec)},
      {"content", content},
      {"phones", in.track.ids.size()},
      {"mel_frames", in.track.total_frames},
      {"frames", v.shape[0]},
      {"fps", c.fps},
      {"vertices_file", vfile.filename().string()},
      {"model_s", std::chrono::duration<double>(t2 - t1).count()},
      {"total_s", std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count()},
      {"threads", threads}};
  if (edit) record["edits"] = edits;
  write_file_atomic(fs::path(out) / fmt::format("{}_{}.json", stem, cmd), dump_json(record, 2) + "\n");
  std::string line = fmt::format("{}: {} frames at {:g} fps ({} vertices) from {:.2f} s of audio, {} phones; model {:.0f} ms",
                                 vfile.string(), v.shape[0], c.fps, v.shape[1] / 3, driving.duration_s(),
                                 in.track.ids.size(), 1000.0 * std::chrono::duration<double>(t2 - t1).count());
  if (edit) line += fmt::format("; {} edit{}", edits.size(), edits.size() == 1 ? "" : "s");
  if (ply) line += fmt::format("; {} PLY frames", ply_frames);
  std::fputs((line + "\n").c_str(), stdout);
  return 0;
}

}  // namespace

int run_infer(const Args& args) { return run_model(args, false); }
int run_edit(const Args& args) { return run_model(args, true); }

}  // namespace tb
