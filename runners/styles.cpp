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

int run_styles(const Args& args) {
  std::vector<std::string> checkpoints;
  std::string dataset, out, split_name, part_name = "val", max_points_text, perplexity_text, seed_text,
                                        threads_text;
  ArgParser p("styles",
              "Style vectors of a dataset split under one or two checkpoints (e.g. Stage I, then Stage II):\n"
              "t-SNE maps by speaker and by emotion, and silhouette scores.");
  p.multi("--checkpoint", "FILE", "a model checkpoint; give it twice to compare two (panels in that order)",
          &checkpoints);
  p.option("--dataset", "[LAYOUT:]DIR", "the corpus (any layout with audio: esd, ljspeech, vocaset, biwi)", &dataset,
           true);
  p.option("--out", "DIR", "where the outputs go", &out, true);
  p.option("--split", "NAME", "the split (default: esd-default, ljspeech-2k, vocaset-paper-80-10-10 for VOCAset's subjects, else ratio:80-10-10)",
           &split_name);
  p.option("--part", "train|val|test|all", "the split's part (default val; all: the three together)", &part_name);
  p.option("--max-points", "N", "at most N items (2 to 5000, default 2000): more are subsampled with --seed",
           &max_points_text);
  p.option("--perplexity", "P", "t-SNE perplexity (default 30; clamped to (n - 1) / 3 for small n)",
           &perplexity_text);
  p.option("--seed", "N", "seed of the subsample and of t-SNE's initial positions (default 0)", &seed_text);
  p.option("--threads", "N", "libtorch threads, 1 to 64 (default 1: a second thread is slower on this 2-core machine)", &threads_text);
  p.epilog(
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
      "    --dataset esd:ESD --part test --out styles/\n");
  if (!p.parse(args)) return 0;
  if (checkpoints.empty()) throw UsageError("styles: give --checkpoint FILE (once, or twice to compare two)");
  StylesOptions o;
  o.checkpoints.assign(checkpoints.begin(), checkpoints.end());
  o.out = out;
  o.check();  // the count of checkpoints, before any file is looked at
  for (const auto& c : checkpoints) {
    TB_CHECK(fs::exists(c), IoError, "--checkpoint {}: no such file", c);
    require_regular_file(c);  // a FIFO: one line, never a blocked open
  }
  const int max_points =
      max_points_text.empty() ? 2000 : static_cast<int>(p.to_int("--max-points", max_points_text, 2, 5000));
  TsneOptions& tsne_options = o.tsne;
  if (!perplexity_text.empty()) tsne_options.perplexity = p.to_double("--perplexity", perplexity_text, 1.0, 1e6);
  const std::uint64_t seed = seed_text.empty() ? 0 : p.to_seed("--seed", seed_text);
  tsne_options.seed = seed;
  // sklearn's "auto" step, max(n / 12 / 4, 50): the default 200 oscillates for small n (metrics/embedding.h).
  tsne_options.learning_rate = 0.0;
  tsne_options.max_points = std::max(tsne_options.max_points, max_points);
  tsne_options.check();
  const int threads = threads_text.empty() ? 1 : static_cast<int>(p.to_int("--threads", threads_text, 1, 64));
  const bool all_parts = part_name == "all";
  SplitPart part = SplitPart::kVal;
  if (!all_parts) {
    try {
      part = parse_split_part(part_name);
    } catch (const ConfigError&) {
      throw UsageError(fmt::format("styles: --part {}: expected train, val, test or all", part_name));
    }
  }

  o.dataset = parse_dataset_spec(dataset);
  o.split = split_name;
  o.all_parts = all_parts;
  o.part = part;
  o.max_points = max_points;
  o.seed = seed;
  o.threads = threads;
  o.command = {"talkbench", "styles"};
  o.command.insert(o.command.end(), args.begin(), args.end());
  const StylesResult r = run_styles_pipeline(o);
  for (const auto& l : r.lines) std::fputs((l + "\n").c_str(), stdout);
  return 0;
}

}  // namespace tb
