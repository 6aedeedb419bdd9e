#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <tuple>
#include <cstdio>
#include <optional>
#include <string>

#include <fmt/format.h>

#include "core/error.h"
#include "datasets/dataset.h"
#include "evaluation/run_dir.h"
#include "evaluation/run_lock.h"
#include "evaluation/score.h"
#include "evaluation/shard.h"
#include "reports/report_html.h"
#include "runners/cli.h"
#include "pipelines/model_predictions.h"
#include "runners/commands.h"
#include "runners/score_reports.h"
#include "reports/render/render_loader.h"
#include "pipelines/slurm.h"

namespace tb {

namespace fs = std::filesystem;

namespace {

// `score ... --emit-slurm N DIR`: the two values taken out of the command
// line (the parser knows one-valued options only); empty when not given.
struct EmitSlurm {
  int shards = 0;
  std::string dir;
  Args rest;  // the other arguments
};

EmitSlurm take_emit_slurm(const Args& args) {
  EmitSlurm e;
  for (std::size_t i = 0; i < args.size(); ++i) {
    if (args[i] != "--emit-slurm") {
      e.rest.push_back(args[i]);
      continue;
    }
    if (e.shards > 0) throw UsageError("score: --emit-slurm given twice");
    if (i + 2 >= args.size()) throw UsageError("score: --emit-slurm needs two values (N DIR)");
    const std::string& n = args[i + 1];
    char* end = nullptr;
    const long v = std::strtol(n.c_str(), &end, 10);
    if (n.empty() || *end != '\0' || v < 1 || v > kMaxShards)
      throw UsageError(fmt::format("score: --emit-slurm {}: expected a shard count in [1, {}]", n, kMaxShards));
    e.shards = static_cast<int>(v);
    e.dir = args[i + 2];
    i += 2;
  }
  return e;
}

// The words of `args` without OPTION and its value.
Args without_option(const Args& args, const std::string& option) {
  Args out;
  for (std::size_t i = 0; i < args.size(); ++i) {
    if (args[i] == option) {
      ++i;
      continue;
    }
    if (args[i].rfind(option + "=", 0) == 0) continue;
    out.push_back(args[i]);
  }
  return out;
}

// Writes DIR/slurm/{score,merge}.sbatch and submit.sh: N array tasks, each
// `score ... --shard I/N --out DIR/shards/I`, then the merge into DIR.
int emit_score_slurm(const EmitSlurm& e, const Args& score_args) {
  const fs::path dir = fs::absolute(e.dir).lexically_normal();
  SlurmPlan plan;
  plan.dir = dir / "slurm";
  plan.name = "talkbench-score";
  plan.workdir = fs::current_path();
  plan.sbatch_extra = slurm_extra_from_env();
  const std::string exe = talkbench_executable();
  SlurmJob score;
  score.name = "score";
  score.array = fmt::format("1-{}", e.shards);
  score.comment = fmt::format("One shard of {} of the split's sequences per array task, into {}/shards/<task>.",
                              e.shards, dir.string());
  score.command = {exe, "score"};
  for (const auto& a : without_option(without_option(score_args, "--out"), "--threads")) score.command.push_back(a);
  score.command.insert(score.command.end(), {"--threads", "${SLURM_CPUS_PER_TASK}", "--shard",
                                             fmt::format("${{SLURM_ARRAY_TASK_ID}}/{}", e.shards), "--out",
                                             (dir / "shards").string() + "/${SLURM_ARRAY_TASK_ID}"});
  score.cpus = 2;
  SlurmJob merge;
  merge.name = "merge";
  merge.after = {"score"};
  merge.comment = "Joins the shards into the run folder; fails naming the missing sequences when a shard failed.";
  merge.command = {exe, "merge"};
  for (int i = 1; i <= e.shards; ++i) merge.command.push_back((dir / "shards" / std::to_string(i)).string());
  merge.command.insert(merge.command.end(), {"--out", dir.string()});
  merge.time = "01:00:00";
  plan.jobs = {score, merge};
  const fs::path submit = write_slurm_plan(plan);
  std::printf("wrote %s/{score.sbatch, merge.sbatch, submit.sh}: %d shard(s) into %s/shards/, merged into %s\n",
              plan.dir.string().c_str(), e.shards, dir.string().c_str(), dir.string().c_str());
  std::printf("submit: %s   (a failed shard K: %s K)\n", submit.string().c_str(), submit.string().c_str());
  return 0;
}


}  // namespace

int run_score(const Args& args_in) {
  const EmitSlurm emit = take_emit_slurm(args_in);
  const Args& args = emit.rest;
  std::string dataset, split = "all", part = "test", metrics = "all", pool, length = "min", identity = "greedy",
              samples = "first", threads;
  std::string lips, upper, landmarks, mesh, alignments, align, transcripts, scale, mm, out, seed, resamples;
  std::string generic_fps, blendshape_basis;
  std::vector<std::string> preds;
  std::string style_audio = "self";
  bool render = false;
  std::string shard;
  ArgParser p("score", "Score methods' predictions against a dataset split; write tables and report.html into --out.");
  p.option("--dataset", "LAYOUT:DIR", "the dataset (layouts: vocaset, vocaset-original, biwi, biwi-raw; LAYOUT may be "
                                      "left out: DIR alone detects it)", &dataset, true);
  p.option("--split", "NAME|all", "split name (vocaset-faceformer, biwi-test-a, ratio:80-10-10, "
           "sentences:train=A-B:val=C-D[:test=E-F] holding out whole sentences for every subject, ...) or all (default)",
           &split);
  p.option("--part", "train|val|test", "which part of the split (default test)", &part);
  p.multi("--pred", "ADAPTER:DIR[=LABEL]", "a method's predictions (repeat for several methods); model:CKPT[=LABEL] "
          "runs a talkbench checkpoint, torchscript:FILE.pt[=LABEL] a TorchScript model, on every sequence; "
          "still[=LABEL] is the reference that does nothing: each subject's template held still for the ground "
          "truth's frame count (label still-template)", &preds);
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
  p.option("--fps", "F", "generic methods: the frame rate of their files, a whole multiple of the dataset's "
           "(default: the dataset's; their vertices are in the dataset's units)", &generic_fps);
  p.option("--blendshape-basis", "FILE.npy", "emotalk methods: 53 x V x 3 float (the template, then the 52 ARKit "
           "offsets in EmoTalk's order) that turns their weights into vertices", &blendshape_basis);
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
  p.option("--shard", "I/N", "score only part I of N of the split's sequences (balanced by frames, the same on every "
           "machine): per-sequence results and OUT/shard.json; talkbench merge joins the parts", &shard);
  p.flag("--render", "also render error heatmaps, variation and mask maps and mouth plots into OUT/renders "
                     "(needs an X display: xvfb-run -a)", &render);
  p.epilog(
      "Writes metrics.csv, summary.json, tables.md, tables.tex, tables.csv, report.html, maps/ and results/\n"
      "(docs/run_dir.md). Example:\n"
      "  talkbench score --dataset vocaset:/data/vocaset --split vocaset-faceformer \\\n"
      "    --pred faceformer:/runs/ff/result=FaceFormer --pred codetalker:/runs/ct/result=CodeTalker \\\n"
      "    --lips FLAME_masks.pkl:lips --landmarks flame_lmk68.txt --out /runs/score1\n"
      "\n"
      "On a Slurm cluster (docs/scale_out.md): --emit-slurm N DIR writes DIR/slurm/score.sbatch (an array of N\n"
      "shards into DIR/shards/<i>), merge.sbatch (afterok) and submit.sh, instead of scoring; --out is then DIR.\n");
  Args parse_args = args;
  if (emit.shards > 0 && std::find(args.begin(), args.end(), "--out") == args.end()) {
    parse_args.push_back("--out");
    parse_args.push_back(emit.dir);
  }
  if (!p.parse(parse_args)) return 0;
  if (emit.shards > 0) {
    if (fs::absolute(out).lexically_normal() != fs::absolute(emit.dir).lexically_normal())
      throw UsageError(fmt::format("score: --out {} and --emit-slurm's DIR {} differ (DIR is the run folder)", out,
                                   emit.dir));
    if (!shard.empty()) throw UsageError("score: --emit-slurm writes the shards' --shard itself; leave --shard out");
    if (render) throw UsageError("score: --render with --emit-slurm: render the merged run (talkbench render DIR)");
  }

  ScoreOptions o;
  const DatasetSpec spec = parse_dataset_spec(dataset);
  o.layout = spec.layout;
  o.dataset_dir = spec.dir;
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
  if (!generic_fps.empty()) o.generic_fps = p.to_double("--fps", generic_fps, 0.0, 1000.0, /*lo_open=*/true);
  o.blendshape_basis = blendshape_basis;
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
  if (!shard.empty()) {
    o.shard = parse_shard_spec(shard);
    if (render) throw UsageError("score: --render with --shard: render the merged run (talkbench render DIR)");
  }
  o.command = {"talkbench", "score"};
  o.command.insert(o.command.end(), args.begin(), args.end());
  if (emit.shards > 0) {
    o.check();
    TB_CHECK(fs::is_directory(o.dataset_dir), DatasetError, "{}: no such dataset folder", o.dataset_dir.string());
    check_run_folder(o.out, "score");  // DIR gets slurm/, shards/ and the merged run
    return emit_score_slurm(emit, args);
  }
  // Without a display the run fails now, before any scoring work, not after it.
  if (render) render_plugin::require_display();
  check_run_folder(o.out, "score");
  const RunLock lock(o.out, "score");  // held through the renders too
  o.lock_run_dir = false;
  for (std::size_t i = 0; i < model_preds.size(); ++i) {
    if (model_preds[i]) o.preds[i] = write_model_predictions(o, *model_preds[i], style_audio, o.threads);
  }
  const ScoreResult r = score_run(o);
  if (o.shard.active()) {
    std::printf("shard %d/%d: %zu of the split's sequences in %s/results; join the shards with: talkbench merge "
                "SHARD_DIR... --out DIR\n",
                o.shard.index, o.shard.count, r.summary["assigned"].size(), out.c_str());
    return 0;
  }
  return write_score_reports(o.out, r, render);
}


}  // namespace tb
