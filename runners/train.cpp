// talkbench train: Stage I or Stage II training of the reference model
// (pipelines/train_command.h).

#include <cstdio>
#include <string>

#include "pipelines/train_command.h"
#include "runners/cli.h"
#include "runners/commands.h"

namespace tb {

namespace {

constexpr double kMaxSteps = 100000000;

const char* const kTrainEpilog =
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
    "  RANK=1 WORLD_SIZE=2 talkbench train --dataset vocaset:voca --out s2 --rendezvous file:///tmp/rdv\n";

}  // namespace

int run_train(const Args& args) {
  TrainCommand c;
  TrainOptions& o = c.options;
  StageTwoLoss& l = o.loss;
  ArgParser p("train", "Train the reference model: Stage I (Mel, ESD / LJSpeech) or Stage II (vertices, VOCAset / BIWI).");
  p.option("--stage", "1|2", "1: Mel reconstruction; 2: vertices", &o.stage, Range{1, 2});
  p.option("--dataset", "[LAYOUT:]DIR", "the corpus (esd, ljspeech for Stage I; vocaset, biwi for Stage II)",
           &c.dataset, true);
  p.option("--out", "DIR", "the run folder (a rerun with the same options resumes it)", &c.out, true);
  p.option("--config", "small|paper|FILE.json", "the model configuration", &c.config);
  p.option("--init", "FILE", "Stage II: the Stage I checkpoint to start from (default: from scratch)", &c.init);
  p.option("--split", "NAME", "default: esd-default, ljspeech-2k, vocaset-paper-80-10-10 (VOCAset's subjects; other subjects ratio:80-10-10), ratio:80-10-10 (BIWI); sentences:train=A-B:val=C-D holds out whole sentences for every subject", &c.data.split);
  p.option("--options", "FILE.json", "training options as JSON (model/training_plan.h); flags override them",
           &c.options_file);
  p.option("--steps", "N", "optimiser steps", &o.steps, Range{1, kMaxSteps});
  p.option("--batch-size", "N", "items per batch, length-bucketed", &o.batch_size, Range{1, 4096});
  p.option("--schedule", "cosine|noam|paper",
           "the learning rate: cosine (Stage II default: linear warm-up, cosine decay to 0), noam (Stage I's), "
           "paper (the paper's Stage II: noam, lr 0.01, warm-up 1600)", &c.schedule, schedule_preset_names());
  p.option("--lr", "X", "the schedule's peak (Stage II default {}; Stage I (d_model * warmup)^-0.5)", &o.lr,
           Range::left_open(0, 10));
  p.option("--warmup", "N", "warm-up steps (Stage II default {}; Stage I 4000)", &o.warmup, Range{1, kMaxSteps});
  p.option("--style-reference", "other|own",
           "the audio the style encoder hears for a training item: another utterance of its subject "
           "(default) or its own", &o.style_reference, style_reference_names());
  p.option("--clip", "X", "gradient-norm clip (default {}; 0: none)", &o.clip, Range{0, 1e9});
  p.seed("--seed", "N", "initialisation, data order and dropout", &o.seed);
  p.option("--checkpoint-every", "N", "steps between resume points", &o.checkpoint_every, Range{1, kMaxSteps});
  p.option("--eval-every", "N", "steps between validation passes (default: every epoch)", &o.eval_every,
           Range{0, kMaxSteps});
  p.option("--budget-minutes", "M", "stop cleanly after M minutes of training, recorded (default: none)",
           &o.budget_minutes, Range::left_open(0, 1e7));
  p.option("--threads", "N", "libtorch threads (default {}; results are identical for one thread count and seed)",
           &c.threads, Range{1, 64});
  p.option("--loss", "ver_only|wei_ver|wei_ver_lmk|lap_mod", "Stage II loss preset (default lap_mod: the paper's)",
           &c.loss, loss_preset_names());
  p.option("--regulariser", "none|lap_mod|tikhonov", "override the preset's regulariser", &c.regulariser,
           regulariser_names());
  p.option("--lambda", "X", "the regulariser's weight", &l.lambda, Range{0, 1e9});
  p.option("--laplacian", "cotangent|uniform", "Lap-Mod's mesh Laplacian", &l.laplacian, laplacian_names());
  p.option("--inner-mouth-weight", "X", "landmark weight of the inner lips 60-67", &l.inner_mouth_weight,
           Range::left_open(0, 1e6));
  p.flag("--no-mask", "unweighted vertex loss", &l.vertex_mask, false);
  p.flag("--no-landmarks", "no landmark loss", &l.landmarks, false);
  p.flag("--no-temporal", "no first-difference losses", &l.temporal, false);
  p.option("--landmarks", "FILE", "the 68-landmark embedding (default DIR/landmarks_68.txt)", &c.data.landmarks);
  p.option("--mesh", "FILE", "the topology's mesh for the Laplacian (default DIR/head.ply)", &c.data.mesh);
  p.option("--alignments", "DIR", "the TextGrids (default DIR/alignments; 'talkbench align' makes them)",
           &c.data.alignments_dir);
  p.option("--max-items", "N", "train on at most N items (default all)", &c.data.max_items, Range{1, kMaxSteps});
  p.option("--rendezvous", "file://PATH|tcp://HOST:PORT",
           "data-parallel: where the ranks meet (default tcp://MASTER_ADDR:MASTER_PORT; see below)", &c.rendezvous);
  p.option("--rendezvous-timeout", "S",
           "data-parallel: seconds to wait for the other ranks, at the start and at every step (default {})",
           &c.rendezvous_timeout_s, Range::left_open(0, 1e6));
  p.epilog(kTrainEpilog);
  if (!p.parse(args)) return 0;
  // The options file and the stage's and presets' defaults, then the flags over them.
  o = train_base_options(c);
  p.reapply();
  c.command = {"talkbench", "train"};
  c.command.insert(c.command.end(), args.begin(), args.end());
  const TrainCommandResult r = run_train_command(c);
  std::fputs((train_result_line(r, c) + "\n").c_str(), stdout);
  return 0;
}

}  // namespace tb
