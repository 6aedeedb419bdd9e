#pragma once
// The styles pipeline (talkbench styles): the style vectors of a dataset
// split under one or two checkpoints of the reference model (Stage I, then
// Stage II), their t-SNE maps coloured by speaker and by emotion, and
// silhouette scores: the paper's figure of the styles evolving between the
// two stages.
//
// Per checkpoint k (1 or 2, in the order given), with n items and the style
// dimension d:
//   styles_<k>.npy        (n, d) float32, rows in styles.json's item order
// and for all of them:
//   styles_speaker.png    one t-SNE panel per checkpoint, points by speaker
//   styles_emotion.png    the same by emotion, when the corpus has emotions (ESD)
//   styles.json           provenance, the selection and what was left out, the
//                         t-SNE options and results, silhouette scores, items
// Silhouette scores (metrics/embedding.h) are given twice, clearly apart: in
// the original d-dimensional style space ("style_space": what the model
// learnt) and in the 2-D t-SNE map ("tsne": what the figure shows, which
// t-SNE's neighbourhood preservation inflates).
//
//   StylesOptions o;
//   o.checkpoints = {"s1/checkpoint.safetensors", "s2/checkpoint.safetensors"};
//   o.dataset = parse_dataset_spec("esd:ESD");
//   o.out = "styles";
//   const StylesResult r = run_styles_pipeline(o);   // r.lines: one per output

#include <cstdint>
#include <filesystem>
#include <string>
#include <optional>
#include <vector>

#include <nlohmann/json.hpp>

#include "datasets/dataset.h"
#include "datasets/split.h"
#include "metrics/embedding.h"

namespace tb {

struct StylesOptions {
  std::vector<std::filesystem::path> checkpoints;  // 1 or 2
  DatasetSpec dataset;
  std::filesystem::path out;
  std::string split;               // "": the layout's default training split
  std::optional<SplitPart> part = SplitPart::kVal;  // none: the three parts together
  int max_points = 2000;           // 2 to 5000: more items are subsampled with `seed`
  TsneOptions tsne;                // its seed is `seed`
  std::uint64_t seed = 0;
  int threads = 1;                 // 1 to 64
  std::vector<std::string> command;  // the command line, for provenance
  // Throws ConfigError naming the field: no checkpoint or more than two, a
  // count out of range, t-SNE options out of range.
  void check() const;
};

struct StylesResult {
  nlohmann::json record;           // what styles.json holds
  std::vector<std::string> lines;  // one per output: its path and what it holds
};

// Throws ConfigError / DatasetError / ModelError with one line naming what is
// wrong, Interrupted on Ctrl-C; nothing is written unless every checkpoint
// gave style vectors.
StylesResult run_styles_pipeline(const StylesOptions& options);

}  // namespace tb
