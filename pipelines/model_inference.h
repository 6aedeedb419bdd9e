#pragma once
// `talkbench infer` and `talkbench edit` as one call: the driving audio's
// content (its transcript aligned here, or a TextGrid), the edits of `edit`
// (words replaced or muted, model/content.h), the checkpoint run through the
// model plugin (model/model_run.h) in the style of a reference audio, and the
// outputs in FaceFormer's layout so that `score --pred faceformer:DIR` reads
// them:
//   <audio>_condition_<style>.npy   vertices (T, 3 N_v) float32 at the checkpoint's fps
//   <audio>_style.npy               the style vector
//   <audio>.TextGrid                the alignment used (after the edits)
//   <audio>_<infer|edit>.json       what was run: checkpoint, inputs and digests, spans, timing
//   frames/<audio>_NNNNN.ply        with ply
//
//   InferCommand c;  c.checkpoint = "ck.safetensors";  c.audio = "s.wav";  c.text = "we watch cartoons";
//   c.out = "out";  puts(run_inference(c).c_str());

#include <filesystem>
#include <string>
#include <vector>

namespace tb {

struct InferCommand {
  bool edit = false;  // edit: replaces and mutes apply
  std::filesystem::path checkpoint;
  std::filesystem::path audio;        // the driving audio
  std::string text;                   // its transcript, or
  std::filesystem::path alignment;    //   its MFA-style TextGrid (exactly one of the two)
  std::filesystem::path style_audio;  // "": the driving audio
  std::string template_spec;          // FILE.npy|FILE.ply|FILE.obj|FILE.pkl:SUBJECT (displacement checkpoints)
  std::vector<std::string> replaces;  // edit: "WORDS=NEW WORDS"
  std::vector<std::string> mutes;     // edit: "WORDS"
  std::filesystem::path out;          // the output folder
  std::string condition;              // "": the style audio's name
  bool ply = false;                   // every frame as a PLY too
  std::filesystem::path mesh;         // faces for the PLYs ("": none)
  int threads = 2;                    // libtorch threads, 1 to 64
  std::vector<std::string> command;   // the command line, for the record
};

// Throws UsageError when the content is not exactly one of text and
// alignment, or edit has no edit; ConfigError, ModelError, FormatError from
// the steps. Returns the line that says what was written.
std::string run_inference(const InferCommand& command);

}  // namespace tb
