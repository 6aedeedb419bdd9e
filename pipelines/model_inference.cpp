#include "pipelines/model_inference.h"

#include <cctype>
#include <chrono>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "core/atomic_file.h"
#include "core/digest.h"
#include "core/error.h"
#include "core/json_text.h"
#include "datasets/formats/mesh.h"
#include "datasets/formats/npy.h"
#include "datasets/formats/textgrid.h"
#include "model/content.h"
#include "model/model_run.h"
#include "speech/align_dataset.h"
#include "speech/aligner.h"

namespace tb {

namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;

// The file name part of a condition label: letters, digits and . _ + - kept.
std::string label_of(const std::string& s) {
  std::string out;
  for (unsigned char c : s) out += (std::isalnum(c) || c == '.' || c == '_' || c == '+' || c == '-') ? char(c) : '-';
  return out.empty() ? std::string("style") : out;
}

double seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

// The alignment of the driving audio (read, or aligned from the text) and its record.
Alignment content_of(const InferCommand& c, const SpeechAudio& driving, nlohmann::json& record) {
  if (!c.alignment.empty()) {
    FileDigest d;
    Alignment a = read_textgrid_alignment(c.alignment, &d);
    record = {{"alignment", c.alignment.string()}, {"xxh3", d.hex()}};
    return a;
  }
  const Aligner aligner;
  Alignment a = aligner.align(driving.samples, pronunciations_of_text(c.text, "--text"), c.audio.string());
  record = {{"text", c.text}, {"aligner", aligner_version()}};
  return a;
}

// Every frame of `v` as OUT/frames/<stem>_NNNNN.ply (faces from the mesh when given).
std::int64_t write_ply_frames(const InferCommand& c, const FloatArray& v, std::int64_t vertices,
                              const std::string& stem) {
  Topology topo;
  if (!c.mesh.empty()) {
    const Mesh m = read_mesh(c.mesh);
    TB_CHECK(m.num_vertices() == vertices, ShapeError, "{}: has {} vertices; the checkpoint animates {}",
             c.mesh.string(), m.num_vertices(), vertices);
    topo = m.topology;
  }
  const fs::path dir = c.out / "frames";
  fs::create_directories(dir);
  const std::size_t n = static_cast<std::size_t>(v.shape[1]);
  std::int64_t frames = 0;
  for (std::int64_t t = 0; t < v.shape[0]; ++t) {
    std::vector<float> frame(v.values.begin() + t * n, v.values.begin() + (t + 1) * n);
    write_ply(dir / fmt::format("{}_{:05d}.ply", stem, t), frame, topo);
    ++frames;
  }
  return frames;
}

}  // namespace

std::string run_inference(const InferCommand& c) {
  const std::string cmd = c.edit ? "edit" : "infer";
  if (c.text.empty() == c.alignment.empty())
    throw UsageError(fmt::format("{}: give the content as exactly one of --text or --alignment", cmd));
  if (c.edit && c.replaces.empty() && c.mutes.empty())
    throw UsageError("edit: give at least one --replace \"WORDS=NEW WORDS\" or --mute \"WORDS\"");
  const auto t0 = Clock::now();

  const SpeechAudio driving = load_speech_audio(c.audio);
  const SpeechAudio style = c.style_audio.empty() ? driving : load_speech_audio(c.style_audio);
  nlohmann::json content;
  Alignment alignment = content_of(c, driving, content);
  const std::string source = (c.alignment.empty() ? c.audio : c.alignment).string();
  nlohmann::json edits = nlohmann::json::array();
  if (c.edit) {
    std::vector<ContentEdit> list;
    for (const auto& r : c.replaces) list.push_back(parse_replace(r));
    for (const auto& m : c.mutes) list.push_back(parse_mute(m));
    EditResult er = apply_edits(alignment, list, source);
    alignment = std::move(er.alignment);
    for (const auto& s : er.spans)
      edits.push_back({{"start_s", s.start_s}, {"end_s", s.end_s}, {"edit", s.description}});
  }

  ModelSession model = ModelSession::open(c.checkpoint, c.threads);
  const ModelConfig& config = model.config();
  InferInputs in = prepare_inputs(driving, alignment, style, config.fps, source);
  const std::string ck = c.checkpoint.string();
  if (config.displacement()) {
    TB_CHECK(!c.template_spec.empty(), ConfigError,
             "{}: {} animates the motion around the subject's neutral template (output.mode displacement): give "
             "--template FILE.npy|FILE.ply|FILE.obj|FILE.pkl:SUBJECT",
             cmd, ck);
    in.template_v3 = read_template_spec(c.template_spec, config.vertices, "--template");
  } else {
    TB_CHECK(c.template_spec.empty(), ConfigError,
             "{} --template {}: {} outputs whole meshes (output.mode absolute) and takes no template", cmd,
             c.template_spec, ck);
  }
  const auto t1 = Clock::now();
  const auto outputs = model.infer(in);
  const auto t2 = Clock::now();
  const FloatArray& v = outputs.at("vertices");
  const FloatArray& s = outputs.at("style");

  fs::create_directories(c.out);
  const std::string stem = c.audio.stem().string();
  const std::string cond =
      label_of(c.condition.empty() ? (c.style_audio.empty() ? stem : c.style_audio.stem().string()) : c.condition);
  const fs::path vfile = c.out / fmt::format("{}_condition_{}.npy", stem, cond);
  write_npy(vfile, v.values.data(), v.shape);
  write_npy(c.out / (stem + "_style.npy"), s.values.data(), s.shape);
  write_alignment(c.out / (stem + ".TextGrid"), alignment, driving.duration_s());
  const std::int64_t ply_frames = c.ply ? write_ply_frames(c, v, config.vertices, stem) : 0;
  nlohmann::json record = {
      {"command", c.command},
      {"checkpoint", {{"file", ck}, {"xxh3", digest_file(c.checkpoint).hex()}, {"config", config.name}}},
      {"audio", driving.to_json()},
      {"style_audio", style.to_json()},
      {"template", c.template_spec.empty() ? nlohmann::json() : nlohmann::json(c.template_spec)},
      {"content", content},
      {"phones", in.track.ids.size()},
      {"mel_frames", in.track.total_frames},
      {"frames", v.shape[0]},
      {"fps", config.fps},
      {"vertices_file", vfile.filename().string()},
      {"model_s", seconds(t2 - t1)},
      {"total_s", seconds(Clock::now() - t0)},
      {"threads", c.threads}};
  if (c.edit) record["edits"] = edits;
  write_file_atomic(c.out / fmt::format("{}_{}.json", stem, cmd), dump_json(record, 2) + "\n");
  std::string line = fmt::format(
      "{}: {} frames at {:g} fps ({} vertices) from {:.2f} s of audio, {} phones; model {:.0f} ms", vfile.string(),
      v.shape[0], config.fps, v.shape[1] / 3, driving.duration_s(), in.track.ids.size(), 1000.0 * seconds(t2 - t1));
  if (c.edit) line += fmt::format("; {} edit{}", edits.size(), edits.size() == 1 ? "" : "s");
  if (c.ply) line += fmt::format("; {} PLY frames", ply_frames);
  return line;
}

}  // namespace tb
