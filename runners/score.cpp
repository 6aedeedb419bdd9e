#include <tuple>
#include <cstdio>
#include <optional>
#include <string>

#include <fmt/format.h>

#include "core/error.h"
#include "evaluation/run_lock.h"
#include "evaluation/score.h"
#include "reports/report_html.h"
#include "runners/cli.h"
#include "runners/model_predictions.h"
#include "runners/commands.h"
#include "runners/render_loader.h"

namespace tb {

int run_score(const Args& args) {
  std::string dataset, split = "all", part = "test", metrics = "all", pool, length = "min", identity = "greedy",
              samples = "first", threads;
  std::string lips, upper, landmarks, mesh, alignments, align, transcripts, scale, mm, out, seed, resamples;
  std::vector<std::string> preds;
  std::string style_audio = "self";
  bool render = false;
  ArgParser p("score", "Score methods' predictions against a dataset split; write tables and report.html into --out.");
  p.option("--dataset", "LAYOUT:DIR", "the dataset (layouts: vocaset, vocaset-original, biwi, biwi-raw; LAYOUT may be "
                                      "left out: DIR alone detects it)", &dataset, true);
  p.option("--split", "NAME|all", "split name (vocaset-faceformer, biwi-test-a, ratio:80-10-10, ...) or all (default)",
           &split);
  p.option("--part", "train|val|test", "which part of the split (default test)", &part);
  p.multi("--pred", "ADAPTER:DIR[=LABEL]", "a method's predictions (repeat for several methods); model:CKPT[=LABEL] "
          "runs a talkbench checkpoint, torchscript:FILE.pt[=LABEL] a TorchScript model, on every sequence", &preds);
  p.option("--style-audio", "self|SUBJECT:SENTENCE", "model: and torchscript: methods: the style's reference audio "
           "(default self: each sequence's own)", &style_audio);
  p.option("--metrics", "a,b,..", "metrics to compute (default all that the inputs allow)", &metrics);
  p.option("--pool", "sequences|frames", "pooling of per-frame items (default: each metric's own)", &pool);
  p.option("--length", "min|pred_to_gt", "frame alignment of prediction and ground truth (default min)", &length);
  p.option("--identity", "greedy|fixed:SUBJECT|all", "which condition subject's prediction is scored (default greedy)",
           &identity);
  p.option("--threads", "N", "sequences scored in parallel, 1 to 64 (default 2); the outputs do not depend on it",
           &threads);
  p.option("--samples", "first|K|all",
           "methods with several samples per sequence (facediffuser _1 ... _N files): the first present (default), "
           "sample K, or all of them averaged, with their spread and diversity",
           &samples);
  p.option("--lips", "SPEC", "lip vertex set (list.txt, mask.txt@0.1, FILE.pkl:KEY, A+B)", &lips);
  p.option("--upper-face", "SPEC", "upper-face vertex set for fdd (same forms as --lips)", &upper);
  p.option("--landmarks", "FILE", "68-landmark embedding (lmk face v0 v1 v2 b0 b1 b2 per line, or one id per line)",
           &landmarks);
  p.option("--mesh", "FILE", "PLY/OBJ with the faces the error maps are drawn on", &mesh);
  p.option("--alignments", "DIR", "<sequence>.TextGrid files for d_close (default DIR/alignments)", &alignments);
  p.option("--align", "given|auto",
           "given: sequences without a TextGrid take d_close's events from geometry (default); auto: align their "
           "audio and transcript first (pocketsphinx), once, kept in OUT/alignments", &align);
  p.option("--transcripts", "DIR|FILE.tsv", "--align auto: transcripts kept apart (<id>.txt, or id TAB text lines)",
           &transcripts);
  p.option("--scale", "X", "factor of the paper metrics, in (0, 1e6] (default vocaset 100, else 1)", &scale);
  p.option("--mm-per-unit", "Y", "millimetres per dataset unit, in (0, 1e9] (default vocaset 1000, else unknown)",
           &mm);
  p.option("--seed", "N", "bootstrap seed, in [0, 2^64 - 1] (default 0)", &seed);
  p.option("--bootstrap", "B", fmt::format("bootstrap resamples, in [1, {}] (default 2000)", kMaxBootstrapResamples),
           &resamples);
  p.option("--out", "DIR", "the run folder (a rerun with the same folder resumes)", &out, true);
  p.flag("--render", "also render error heatmaps, variation and mask maps and mouth plots into OUT/renders "
                     "(needs an X display: xvfb-run -a)", &render);
  p.epilog(
      "Writes metrics.csv, summary.json, tables.md, tables.tex, tables.csv, report.html, maps/ and results/\n"
      "(docs/run_dir.md). Example:\n"
      "  talkbench score --dataset vocaset:/data/vocaset --split vocaset-faceformer \\\n"
      "    --pred faceformer:/runs/ff/result=FaceFormer --pred codetalker:/runs/ct/result=CodeTalker \\\n"
      "    --lips FLAME_masks.pkl:lips --landmarks flame_lmk68.txt --out /runs/score1\n");
  if (!p.parse(args)) return 0;

  ScoreOptions o;
  std::string dataset_dir;
  std::tie(o.layout, dataset_dir) = split_dataset_spec(dataset);
  o.dataset_dir = dataset_dir;
  o.split = split;
  o.part = part;
  // Methods in the order given; a model's PredSpec is filled in once it has run.
  std::vector<std::optional<ModelPredSpec>> model_preds;
  for (const auto& v : preds) {
    model_preds.push_back(parse_model_pred(v));
    o.preds.push_back(model_preds.back() ? PredSpec{} : parse_pred_spec(v));
  }
  if (o.preds.empty()) throw UsageError("score: give at least one --pred ADAPTER:DIR[=LABEL]");
  o.metrics = metrics;
  o.pooling = pool;
  o.length = length;
  o.identity = identity;
  o.samples = samples;
  if (!threads.empty()) o.threads = static_cast<int>(p.to_int("--threads", threads, 1, 64));
  o.lips = lips;
  o.upper_face = upper;
  o.landmarks = landmarks;
  o.mesh = mesh;
  o.alignments_dir = alignments;
  if (!align.empty()) {
    if (align != "given" && align != "auto") throw UsageError(fmt::format("score: --align {}: expected given or auto", align));
    o.align = align;
  }
  o.transcripts = transcripts;
  if (!scale.empty()) o.scale = p.to_double("--scale", scale, 0.0, 1e6, /*lo_open=*/true);
  if (!mm.empty()) o.mm_per_unit = p.to_double("--mm-per-unit", mm, 0.0, 1e9, /*lo_open=*/true);
  if (!seed.empty()) o.seed = p.to_seed("--seed", seed);
  if (!resamples.empty())
    o.bootstrap_resamples = static_cast<int>(p.to_int("--bootstrap", resamples, 1, kMaxBootstrapResamples));
  o.out = out;
  o.command = {"talkbench", "score"};
  o.command.insert(o.command.end(), args.begin(), args.end());
  // Without a display the run fails now, before any scoring work, not after it.
  if (render) render_plugin::require_display();
  const RunLock lock(o.out, "score");  // held through the renders too
  o.lock_run_dir = false;
  for (std::size_t i = 0; i < model_preds.size(); ++i) {
    if (model_preds[i]) o.preds[i] = write_model_predictions(o, *model_preds[i], style_audio, o.threads);
  }
  const ScoreResult r = score_run(o);
  write_run_reports(o.out, r.summary);
  std::printf("wrote %s/{summary.json, tables.md, tables.tex, tables.csv, report.html, metrics.csv}\n", out.c_str());
  std::printf("%lld sequences scored by every method; report: %s/report.html\n",
              static_cast<long long>(r.sequences), out.c_str());
  if (render) {
    const RenderSummary rr = render_plugin::render_run(o.out, RenderRequest{});
    write_run_reports(o.out);  // report.html now shows the renders
    std::printf("render: %zu image(s) in %s/renders\n", rr.images, out.c_str());
  }
  return 0;
}

}  // namespace tb
