// talkbench train: Stage I or Stage II training of the reference model
// (pipelines/training_run.h, model/training.h).

#include <cstdio>
#include <cstdlib>

#include <fmt/format.h>

#include "core/atomic_file.h"
#include "core/error.h"
#include "core/input_file.h"
#include "core/json_text.h"
#include "core/provenance.h"
#include "core/strings.h"
#include "datasets/dataset.h"
#include "datasets/family.h"
#include "runners/cli.h"
#include "runners/commands.h"
#include "pipelines/training_data.h"
#include "pipelines/training_run.h"

namespace tb {

namespace {

// The Stage II loss presets of the paper's ablation (tab:loss and the
// regularisation figure): the loss switches of each.
StageTwoLoss loss_preset(const std::string& name) {
  StageTwoLoss l;
  if (name == "ver_only") {
    l.vertex_mask = false;
    l.landmarks = false;
    l.regulariser = "none";
  } else if (name == "wei_ver") {
    l.landmarks = false;
    l.regulariser = "none";
  } else if (name == "wei_ver_lmk") {
    l.regulariser = "none";
  } else if (name == "lap_mod") {
    l.regulariser = "lap_mod";
    l.lambda = 1.0;
  } else {
    const std::vector<std::string> names = {"ver_only", "wei_ver", "wei_ver_lmk", "lap_mod"};
    const auto near = closest_names(name, names, 1);
    throw ConfigError(fmt::format("--loss {}: not a loss preset{}; the presets are {}", name,
                                  near.empty() ? "" : fmt::format(" (did you mean '{}'?)", near.front()),
                                  join(names, ", ")));
  }
  return l;
}

}  // namespace

int run_train(const Args& args) {
  std::string stage_text = "2", dataset, out, config = "small", init, split, steps, batch, lr, warmup, seed, every,
              eval_every, budget, threads = "1", schedule, style_ref, loss, regulariser, lambda, laplacian, inner, options_file,
              landmarks, mesh, alignments, max_items, clip, rendezvous, rendezvous_timeout;
  bool no_mask = false, no_landmarks = false, no_temporal = false;
  ArgParser p("train", "Train the reference model: Stage I (Mel, ESD / LJSpeech) or Stage II (vertices, VOCAset / BIWI).");
  p.option("--stage", "1|2", "1: Mel reconstruction; 2: vertices (default 2)", &stage_text);
  p.option("--dataset", "[LAYOUT:]DIR", "the corpus (esd, ljspeech for Stage I; vocaset, biwi for Stage II)", &dataset,
           true);
  p.option("--out", "DIR", "the run folder (a rerun with the same options resumes it)", &out, true);
  p.option("--config", "small|paper|FILE.json", "the model configuration (default small)", &config);
  p.option("--init", "FILE", "Stage II: the Stage I checkpoint to start from (default: from scratch)", &init);
  p.option("--split", "NAME", "default: esd-default, ljspeech-2k, vocaset-paper-80-10-10 (VOCAset's subjects; other subjects ratio:80-10-10), ratio:80-10-10 (BIWI); sentences:train=A-B:val=C-D holds out whole sentences for every subject", &split);
  p.option("--options", "FILE.json", "training options as JSON (model/training_plan.h); flags override them",
           &options_file);
  p.option("--steps", "N", "optimiser steps (default 1000)", &steps);
  p.option("--batch-size", "N", "items per batch, length-bucketed (default 8)", &batch);
  p.option("--schedule", "cosine|noam|paper",
           "the learning rate: cosine (Stage II default: linear warm-up, cosine decay to 0), noam (Stage I's), "
           "paper (the paper's Stage II: noam, lr 0.01, warm-up 1600)", &schedule);
  p.option("--lr", "X", "the schedule's peak (Stage II default 0.001; Stage I (d_model * warmup)^-0.5)", &lr);
  p.option("--warmup", "N", "warm-up steps (Stage II default 100; Stage I 4000)", &warmup);
  p.option("--style-reference", "other|own",
           "the audio the style encoder hears for a training item: another utterance of its subject "
           "(default) or its own", &style_ref);
  p.option("--clip", "X", "gradient-norm clip (default 1.0; 0: none)", &clip);
  p.option("--seed", "N", "initialisation, data order and dropout (default 0)", &seed);
  p.option("--checkpoint-every", "N", "steps between resume points (default 100)", &every);
  p.option("--eval-every", "N", "steps between validation passes (default: every epoch)", &eval_every);
  p.option("--budget-minutes", "M", "stop cleanly after M minutes of training, recorded (default: none)", &budget);
  p.option("--threads", "N", "libtorch threads (default 1; results are identical for one thread count and seed)",
           &threads);
  p.option("--loss", "ver_only|wei_ver|wei_ver_lmk|lap_mod", "Stage II loss preset (default lap_mod: the paper's)", &loss);
  p.option("--regulariser", "none|lap_mod|tikhonov", "override the preset's regulariser", &regulariser);
  p.option("--lambda", "X", "the regulariser's weight (default 1.0)", &lambda);
  p.option("--laplacian", "cotangent|uniform", "Lap-Mod's mesh Laplacian (default cotangent)", &laplacian);
  p.option("--inner-mouth-weight", "X", "landmark weight of the inner lips 60-67 (default 2)", &inner);
  p.flag("--no-mask", "unweighted vertex loss", &no_mask);
  p.flag("--no-landmarks", "no landmark loss", &no_landmarks);
  p.flag("--no-temporal", "no first-difference losses", &no_temporal);
  p.option("--landmarks", "FILE", "the 68-landmark embedding (default DIR/landmarks_68.txt)", &landmarks);
  p.option("--mesh", "FILE", "the topology's mesh for the Laplacian (default DIR/head.ply)", &mesh);
  p.option("--alignments", "DIR", "the TextGrids (default DIR/alignments; 'talkbench align' makes them)", &alignments);
  p.option("--max-items", "N", "train on at most N items (default all)", &max_items);
  p.option("--rendezvous", "file://PATH|tcp://HOST:PORT",
           "data-parallel: where the ranks meet (default tcp://MASTER_ADDR:MASTER_PORT; see below)", &rendezvous);
  p.option("--rendezvous-timeout", "S",
           "data-parallel: seconds to wait for the other ranks, at the start and at every step (default 300)",
           &rendezvous_timeout);
  p.epilog(
      "Writes OUT/checkpoint.safetensors (the weights of the best validation pass: Stage II the lowest\n"
      "validation d_ver), OUT/last.safetensors (the last weights, when there was a validation pass),\n"
      "OUT/state.safetensors (the resume point), OUT/train.json and OUT/loss_curve.png (with validation\n"
      "d_ver beside the still template's: each subject's template held still, doing nothing). Killed or interrupted, the same command continues from the last resume point\n"
      "and ends with the same checkpoint, bit for bit, as an uninterrupted run of the same command (same\n"
      "--threads; the checkpoint's provenance is the first start's command, without times). A rerun of a\n"
      "finished run trains nothing and leaves the checkpoint as it was.\n"
      "Data-parallel training (docs/model.md): started as W processes, each is one rank of a c10d Gloo group;\n"
      "each rank trains on its part of every global batch (--batch-size is the global batch) and the\n"
      "gradients are summed, so W ranks end with one process's weights (up to float rounding, with dropout\n"
      "0). Rank and world size come from RANK and WORLD_SIZE (torchrun), else SLURM_PROCID and SLURM_NTASKS\n"
      "(in an srun step); the rendezvous from --rendezvous, else tcp://MASTER_ADDR:MASTER_PORT, else (Slurm\n"
      "alone) file://OUT/.rendezvous-JOB.STEP on the shared run folder. Only rank 0 writes OUT; a resume hands\n"
      "rank 0's state to every rank. A rank that does not meet the others within --rendezvous-timeout fails\n"
      "with one line naming the rendezvous and the rank.\n"
      "Examples:\n"
      "  talkbench synth --layout esd --out esd && talkbench train --stage 1 --dataset esd:esd --out s1 --steps 400\n"
      "  talkbench synth --layout vocaset --out voca\n"
      "  talkbench train --dataset vocaset:voca --init s1/checkpoint.safetensors --out s2 --steps 400 --warmup 100\n"
      "  torchrun --standalone --nproc_per_node 2 --no_python talkbench train --dataset vocaset:voca --out s2\n"
      "  RANK=0 WORLD_SIZE=2 talkbench train --dataset vocaset:voca --out s2 --rendezvous file:///tmp/rdv &\n"
      "  RANK=1 WORLD_SIZE=2 talkbench train --dataset vocaset:voca --out s2 --rendezvous file:///tmp/rdv\n");
  if (!p.parse(args)) return 0;

  TrainOptions o;
  if (!options_file.empty()) o = TrainOptions::from_json(parse_json(read_input_text(options_file), options_file), options_file);
  o.stage = static_cast<int>(p.to_int("--stage", stage_text, 1, 2));
  if (o.stage == 1 && options_file.empty()) {
    o.schedule = "noam";
    o.lr = 0;  // the Noam peak for the decoder's width
    o.warmup = 4000;
  }
  if (schedule == "paper") {
    o.schedule = "noam";
    o.lr = 0.01;
    o.warmup = 1600;
  } else if (!schedule.empty()) {
    TB_CHECK(schedule == "cosine" || schedule == "noam", ConfigError,
             "train --schedule {}: not cosine, noam or paper", schedule);
    o.schedule = schedule;
  }
  if (!style_ref.empty()) {
    TB_CHECK(style_ref == "other" || style_ref == "own", ConfigError, "train --style-reference {}: not other or own",
             style_ref);
    o.style_reference = style_ref;
  }
  if (!steps.empty()) o.steps = p.to_int("--steps", steps, 1, 100000000);
  if (!batch.empty()) o.batch_size = static_cast<int>(p.to_int("--batch-size", batch, 1, 4096));
  if (!lr.empty()) o.lr = p.to_double("--lr", lr, 0.0, 10.0, true);
  if (!warmup.empty()) o.warmup = p.to_int("--warmup", warmup, 1, 100000000);
  if (!clip.empty()) o.clip = p.to_double("--clip", clip, 0.0, 1e9);
  if (!seed.empty()) o.seed = p.to_seed("--seed", seed);
  if (!every.empty()) o.checkpoint_every = p.to_int("--checkpoint-every", every, 1, 100000000);
  if (!eval_every.empty()) o.eval_every = p.to_int("--eval-every", eval_every, 0, 100000000);
  if (!budget.empty()) o.budget_minutes = p.to_double("--budget-minutes", budget, 0.0, 1e7, true);
  if (o.stage == 2) {
    if (options_file.empty() || !loss.empty()) {
      const StageTwoLoss preset = loss_preset(loss.empty() ? "lap_mod" : loss);
      o.loss.vertex_mask = preset.vertex_mask;
      o.loss.landmarks = preset.landmarks;
      o.loss.regulariser = preset.regulariser;
      o.loss.lambda = preset.lambda;
    }
    if (!regulariser.empty()) o.loss.regulariser = regulariser;
    if (!lambda.empty()) o.loss.lambda = p.to_double("--lambda", lambda, 0.0, 1e9);
    if (!laplacian.empty()) o.loss.laplacian = laplacian;
    if (!inner.empty()) o.loss.inner_mouth_weight = p.to_double("--inner-mouth-weight", inner, 0.0, 1e6, true);
    if (no_mask) o.loss.vertex_mask = false;
    if (no_landmarks) o.loss.landmarks = false;
    if (no_temporal) o.loss.temporal = false;
  } else {
    TB_CHECK(init.empty(), ConfigError, "train: --init is for Stage II (it names the Stage I checkpoint)");
  }
  o.check();
  // This process's rank (one line on a bad variable, before any data is read).
  const double timeout_s =
      rendezvous_timeout.empty() ? 300.0 : p.to_double("--rendezvous-timeout", rendezvous_timeout, 0.0, 1e6, true);
  const TrainDistribution dist =
      resolve_distribution(rendezvous, timeout_s, out, [](const char* name) { return std::getenv(name); });

  const DatasetSpec dataset_spec = parse_dataset_spec(dataset);
  const std::string& layout = dataset_spec.layout;
  const std::string dir = dataset_spec.dir.string();
  TrainingDataOptions d;
  d.stage = o.stage;
  d.layout = layout;
  d.dataset_dir = dir;
  d.split = split;
  d.alignments_dir = alignments;
  d.landmarks = landmarks;
  d.mesh = mesh;
  d.laplacian = o.loss.laplacian;
  d.need_landmarks = o.stage == 2 && o.loss.landmarks;
  d.need_laplacian = o.stage == 2 && o.loss.regulariser == "lap_mod";
  if (!max_items.empty()) d.max_items = static_cast<int>(p.to_int("--max-items", max_items, 1, 100000000));

  TrainRunSpec spec;
  spec.options = o;
  spec.config = ModelConfig::from_spec(config);
  spec.init = init;
  spec.out_dir = out;
  spec.threads = static_cast<int>(p.to_int("--threads", threads, 1, 64));
  spec.label = fmt::format("train stage {}", o.stage);
  spec.distributed = dist;
  // Stage II: the head of the data (its topology and rate).
  const std::string resolved = resolved_layout(dataset_spec);
  if (o.stage == 2) {
    if (const DatasetFamily* f = family_of_layout(resolved)) {
      spec.config.fps = f->fps;
      if (!init.empty()) {
        // The Stage I checkpoint's configuration, with this data's head.
        spec.config = checkpoint_config(init);
        spec.config.fps = f->fps;
      }
    }
  }
  d.layout = resolved;
  // The vertex count from the data itself (a layout without vertices is
  // refused by prepare_training_data, naming the stage it is for).
  if (o.stage == 2 && family_of_layout(resolved) != nullptr) {
    spec.config.vertices = static_cast<int>(dataset_vertex_count(resolved, dir, spec.config.fps));
  }
  spec.config.check("train: the model configuration");
  std::vector<std::string> command = {"talkbench", "train"};
  command.insert(command.end(), args.begin(), args.end());
  spec.provenance = Provenance::capture(command, o.seed).to_json();

  const PreparedTraining data = prepare_training_data(d, spec.config);
  const std::string who =
      dist.enabled() ? fmt::format("train (rank {} of {}, {})", dist.rank, dist.world_size, dist.rendezvous) : "train";
  std::fprintf(stderr, "%s: %lld training and %lld validation items of %s (%s split), %zu left out\n", who.c_str(),
               static_cast<long long>(data.train_items), static_cast<long long>(data.val_items), resolved.c_str(),
               data.split.c_str(), data.left_out.size());
  const TrainRunResult r = run_training(data, spec);
  const auto& s = r.summary;
  std::string status = s.value("status", "");
  if (dist.rank != 0) {
    std::fputs(fmt::format("rank {} of {}: trained to step {}/{} ({}); rank 0 writes {}\n", dist.rank,
                           dist.world_size, s.value("step", 0), s.value("steps", 0), status, out)
                   .c_str(),
               stdout);
    return 0;
  }
  std::string line = fmt::format("{}: {} step {}/{} ({}), final loss {:.5g}", r.checkpoint.string(),
                                 status == "budget" ? "stopped by the budget at" : "trained to", s.value("step", 0),
                                 s.value("steps", 0), status, s["history"]["train"].empty() ? NAN : s["history"]["train"].back()[1].get<double>());
  if (!s["history"]["val"].empty()) {
    const auto& v = s["history"]["val"].back();
    line += fmt::format(", validation loss {:.5g}", v.value("val_loss", NAN));
    if (v.contains("val_dver")) line += fmt::format(", validation d_ver {:.5g}", v["val_dver"].get<double>());
    if (v.contains("val_dver_still")) {
      line += fmt::format(" (the still template's {:.5g})", v["val_dver_still"].get<double>());
    }
  }
  if (s.contains("best") && s["best"].is_object()) {
    const auto& b = s["best"];
    line += fmt::format("; the checkpoint holds the best validation pass, step {} ({} {:.5g}), {}/last.safetensors "
                        "the last",
                        b.value("step", 0), b.value("by", ""), b.value("score", NAN), out);
  }
  line += fmt::format("; {}/train.json, {}/loss_curve.png", out, out);
  std::fputs((line + "\n").c_str(), stdout);
  return 0;
}

}  // namespace tb
