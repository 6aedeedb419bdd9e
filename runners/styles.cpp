// talkbench styles: the options of the styles pipeline (pipelines/styles.h),
// which maps the style vectors of a dataset split under one or two
// checkpoints (Stage I, then Stage II) with t-SNE, by speaker and by emotion.

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "core/error.h"
#include "core/input_file.h"
#include "datasets/dataset.h"
#include "datasets/split.h"
#include "pipelines/styles.h"
#include "runners/cli.h"
#include "runners/commands.h"

namespace tb {

namespace fs = std::filesystem;

namespace {

const char* const kStylesEpilog =
      "Outputs in DIR:\n"
      "  styles_speaker.png   one t-SNE panel per checkpoint, points coloured by speaker\n"
      "  styles_emotion.png   the same coloured by emotion (corpora with emotions: ESD)\n"
      "  styles_<k>.npy       checkpoint k's style vectors (n, style_dim) float32, rows as in styles.json\n"
      "  styles.json          provenance, the selection, items left out and why, the t-SNE options, perplexity\n"
      "                       and KL used, per item its id, speaker, emotion, style vector and map position,\n"
      "                       and the silhouette scores by speaker and by emotion, each in the original style\n"
      "                       space (\"style_space\") and in the 2-D map (\"tsne\"); null with the reason where\n"
      "                       undefined (one speaker, no emotion labels)\n"
      "Each checkpoint's vectors are embedded separately (exact t-SNE, metrics/embedding.h, 1000 steps,\n"
      "sklearn's automatic step size; the colours agree between panels). Items whose\n"
      "audio is shorter than a style encoder's receptive field are left out and listed.\n"
      "Example (the styles before and after Stage II):\n"
      "  talkbench styles --checkpoint s1/checkpoint.safetensors --checkpoint s2/checkpoint.safetensors \\\n"
      "    --dataset esd:ESD --part test --out styles/\n";

// --part: a part of the split, or all (none: the three together).
std::optional<SplitPart> parse_part(const std::string& v) {
  if (v == "all") return std::nullopt;
  if (const auto part = split_part_names().find(v)) return part;
  throw ConfigError("expected train, val, test or all");
}
std::string part_name(const std::optional<SplitPart>& part) { return part ? split_part_name(*part) : "all"; }

}  // namespace

int run_styles(const Args& args) {
  StylesOptions o;
  std::string dataset;
  ArgParser p("styles",
              "Style vectors of a dataset split under one or two checkpoints (e.g. Stage I, then Stage II):\n"
              "t-SNE maps by speaker and by emotion, and silhouette scores.");
  p.multi("--checkpoint", "FILE", "a model checkpoint; give it twice to compare two (panels in that order)",
          &o.checkpoints);
  p.option("--dataset", "[LAYOUT:]DIR", "the corpus (any layout with audio: esd, ljspeech, vocaset, biwi)", &dataset,
           true);
  p.option("--out", "DIR", "where the outputs go", &o.out, true);
  p.option("--split", "NAME", "the split (default: esd-default, ljspeech-2k, vocaset-paper-80-10-10 for VOCAset's subjects, else ratio:80-10-10)",
           &o.split);
  p.option<std::optional<SplitPart>>("--part", "train|val|test|all",
                                     "the split's part (default {}; all: the three together)", &o.part, parse_part,
                                     part_name);
  p.option("--max-points", "N", "at most N items (2 to 5000, default {}): more are subsampled with --seed",
           &o.max_points, Range{2, 5000});
  p.option("--perplexity", "P", "t-SNE perplexity (default {}; clamped to (n - 1) / 3 for small n)",
           &o.tsne.perplexity, Range{1, 1e6});
  p.seed("--seed", "N", "seed of the subsample and of t-SNE's initial positions", &o.seed);
  p.option("--threads", "N", "libtorch threads, 1 to 64 (default {}: a second thread is slower on this 2-core machine)",
           &o.threads, Range{1, 64});
  p.epilog(kStylesEpilog);
  if (!p.parse(args)) return 0;
  if (o.checkpoints.empty()) throw UsageError("styles: give --checkpoint FILE (once, or twice to compare two)");
  o.check();  // the count of checkpoints, before any file is looked at
  for (const auto& c : o.checkpoints) {
    TB_CHECK(fs::exists(c), IoError, "--checkpoint {}: no such file", c.string());
    require_regular_file(c);  // a FIFO: one line, never a blocked open
  }
  o.tsne.seed = o.seed;
  // sklearn's "auto" step, max(n / 12 / 4, 50): the default 200 oscillates for small n (metrics/embedding.h).
  o.tsne.learning_rate = 0.0;
  o.tsne.max_points = std::max(o.tsne.max_points, o.max_points);
  o.tsne.check();
  o.dataset = parse_dataset_spec(dataset);
  o.command = {"talkbench", "styles"};
  o.command.insert(o.command.end(), args.begin(), args.end());
  const StylesResult r = run_styles_pipeline(o);
  for (const auto& l : r.lines) std::fputs((l + "\n").c_str(), stdout);
  return 0;
}

}  // namespace tb
