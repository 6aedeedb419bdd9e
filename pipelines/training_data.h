#pragma once
// The items of a training run, read from a dataset folder (DESIGN.md section
// 7): what `talkbench train` and `ablate` hand the model plugin.
//
// Stage I (esd, ljspeech; any layout with audio): per utterance of the split's
//   train and val parts, the phone track of alignments/<id>.TextGrid over its
//   Mel frames (model/content.h), the 80-bin log-Mel spectrum as the target
//   (speech/mel.h), and its own audio as the style reference.
// Stage II (vocaset, biwi): per sequence, the same phones and style audio,
//   and the ground-truth vertices times the family's scale (VOCAset 100, the
//   paper's; datasets/family.h) as the target: for a displacement output
//   (model/config.h output.mode, the default) the frames minus the subject's
//   neutral template (a sequence whose subject has none is left out), for an
//   absolute one the frames; the template (scaled) beside it; then
//   - the weighting mask (metrics/weight_masks.h) from the per-vertex temporal
//     variation of the TRAIN part (sqrt of the summed per-axis variance over
//     time, metrics/vertex_pass.h's gt_std, averaged over the sequences), the
//     levels by layout (VOCAset [0.5, 1.5], BIWI [0.5, 1, 2, 4]): the rule
//     the renders use;
//   - the 68-landmark embedding (landmarks option, else DIR/landmarks_68.txt);
//   - the mesh Laplacian ("uniform" or "cotangent") of the mesh's faces
//     (mesh option, else DIR/head.ply) at the train subjects' mean template.
// Items without an alignment, or whose audio is shorter than the style
// encoder's receptive field, are left out and listed with the reason.
// `digest` hashes every array handed over, so a training state of other data
// is refused (model/training.h).
//
//   TrainingDataOptions o;  o.dataset_dir = "corpus";  o.stage = 2;
//   PreparedTraining p = prepare_training_data(o, ModelConfig::preset("small"));

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/skipped_item.h"
#include "model/config.h"
#include "model/training_plan.h"

namespace tb {

struct TrainingDataOptions {
  int stage = 2;                          // 1: Mel targets; 2: vertex targets
  std::string layout;                     // "": detected
  std::filesystem::path dataset_dir;
  std::string split;                      // "": esd-default, ljspeech-2k, vocaset-paper-80-10-10, ratio:80-10-10 (biwi)
  std::filesystem::path alignments_dir;   // "": DIR/alignments
  std::filesystem::path landmarks;        // "": DIR/landmarks_68.txt when present
  std::filesystem::path mesh;             // "": DIR/head.ply when present
  std::vector<double> mask_levels;        // empty: by layout
  LaplacianKind laplacian = LaplacianKind::kCotangent;  // uniform | cotangent
  bool need_landmarks = true;             // false: a missing embedding is not an error
  bool need_laplacian = true;             // false: a missing mesh is not an error
  int max_items = 0;                      // > 0: at most this many train items (the first by id)
  // Throws ConfigError naming the field.
  void check() const;
};

struct PreparedTraining {
  TrainData data;
  std::string layout, split;
  double scale = 1.0;                     // the targets' factor (Stage II)
  std::string units;                      // the dataset's vertex units
  std::int64_t train_items = 0, val_items = 0;
  std::vector<SkippedItem> left_out;
  nlohmann::json info = nlohmann::json::object();  // what was used: files, mask thresholds and counts
};

// Throws DatasetError (no usable item, a missing landmark file or mesh when
// needed), ConfigError (a layout without vertices for Stage II), FormatError
// from the readers.
PreparedTraining prepare_training_data(const TrainingDataOptions& options, const ModelConfig& config);

// The configuration in a checkpoint's metadata (no libtorch needed). Throws
// FormatError when the file is not a talkbench checkpoint.
ModelConfig checkpoint_config(const std::filesystem::path& checkpoint);
// Vertices per frame of a dataset's sequences (the first sequence's when the
// headers do not tell). Throws DatasetError for an empty or audio-only dataset.
std::int64_t dataset_vertex_count(const std::string& layout, const std::filesystem::path& dir, double fps);

class Dataset;
// The default split of a layout (see TrainingDataOptions::split). With the
// dataset open, a VOCAset-layout corpus that holds none of VOCAset's 12
// subjects (the synthetic corpus, another speaker's data) gets
// ratio:80-10-10, as BIWI does: the paper's split would select nothing.
// The layout table's default_split (datasets/split.h) decides.
std::string default_training_split(const std::string& layout, const Dataset* dataset = nullptr);

}  // namespace tb
