#pragma once
// `score --pred model:CKPT[=LABEL]` and `--pred torchscript:FILE.pt[=LABEL]`:
// the model is run on every sequence of the split (its audio and aligned
// phones, the style from `--style-audio`), its outputs are written into
// OUT/predictions/<label>/ in FaceFormer's layout
// (<seq>_condition_<style subject>.npy), and that folder is then scored as a
// faceformer method beside the others. A rerun reuses every prediction whose
// model file, style source and inputs (audio samples, phones) are unchanged,
// recorded in OUT/predictions/<label>.json.
//
//   ModelPredSpec m = parse_model_pred("model:ck.safetensors=Ours").value();
//   PredSpec p = write_model_predictions(options, m, "self", 2);  // p.adapter == "faceformer"

#include <filesystem>
#include <optional>
#include <string>

#include "evaluation/inputs.h"

namespace tb {

struct ModelPredSpec {
  std::string kind;            // "model" (a talkbench checkpoint) or "torchscript"
  std::filesystem::path file;  // the checkpoint or the TorchScript file
  std::string label;           // default: "model" / the file's stem
};

// "model:FILE[=LABEL]" or "torchscript:FILE[=LABEL]"; std::nullopt for any
// other adapter. Throws ConfigError when the file does not exist or the label
// has characters other than letters, digits and . _ + - @.
std::optional<ModelPredSpec> parse_model_pred(const std::string& value);

// Runs the model on the sequences `options` selects (dataset, split, part,
// alignments_dir) and returns the faceformer PredSpec of its outputs.
// style: "self" (each sequence's own audio) or "SUBJECT:SENTENCE" (one
// sequence's audio for all; its subject is the condition). A sequence without
// a usable alignment is run without phones by a TorchScript model and left
// out (listed in <label>.json and counted on stderr) by a checkpoint. Throws
// ConfigError when the checkpoint's fps or vertex count is not the dataset's,
// ModelError / FormatError from the model, Interrupted on Ctrl-C (what was
// written is kept and reused by a rerun).
PredSpec write_model_predictions(const ScoreOptions& options, const ModelPredSpec& spec, const std::string& style,
                                 int threads);

}  // namespace tb
