#pragma once
// Training of the reference network, Stage I and Stage II (DESIGN.md section
// 7; the paper's sections "Our Method" and "Results"), internal to
// libtb_model.so (includes libtorch). The plugin (model/plugin.h, train)
// hands it the items the runners prepared; talkbench train and ablate call it.
//
// Stage I: Mel reconstruction. Every parameter but F_s2 is trained; the loss
//   is the MAE of F_s1's Mel frames against the item's log-Mel spectrum over
//   its valid frames. In both stages the style encoder hears another training
//   utterance of the item's subject (TrainOptions::style_reference).
// Stage II: vertices (the motion around the subject's template, or whole
//   meshes: ModelConfig::output_mode; the runners make the targets). The
//   network starts from a Stage I checkpoint (every tensor but F_s2, which
//   starts from the seed) or from the seed alone. From a Stage I checkpoint
//   the phoneme encoder (encoder.*, with the phone embedding) and F_s1 are
//   frozen (and the encoder runs without dropout); from scratch only F_s1 is.
//   The style encoder hears another training utterance of the item's subject
//   (TrainOptions::style_reference). The trained modules learn model/losses.h's terms:
//     L = vertex_mae(w) [+ temporal_mae(w)] [+ landmark_mae(lw) (+ its temporal term)]
//         + lambda * (lap_mod(W) | tikhonov(W) | 0)
//   w the weighting mask (all ones without vertex_mask), lw the landmark weights.
// Before the first step, the output layer's bias (F_s1's, or F_s2's last) is
// set to the training items' mean target frame, and F_s2's last weights to 0.
// The optimiser is Adam written out here (so its state is plain tensors that
// a resume point holds exactly):
//   m = b1 m + (1 - b1) g;  v = b2 v + (1 - b2) g^2;
//   p -= lr_t * (m / (1 - b1^t)) / (sqrt(v / (1 - b2^t)) + eps)
// after the gradients' total L2 norm is clipped to `clip`; lr_t the schedule
// of model/training_plan.h.
// Validation (every eval_every steps, or every epoch, and after the last
// step) records val_loss, and for Stage II val_dver (the mean vertex
// distance, in the targets' scaled units) and val_dver_still (the same of
// doing nothing: each subject's template held still).
//
// Files in out_dir:
//   state.safetensors      the resume point: parameters, "adam.m.<name>",
//                          "adam.v.<name>", and metadata "talkbench.train_state"
//                          (step, epoch position, the dropout generator's state,
//                          the history, elapsed seconds, the request's digest);
//                          written atomically every checkpoint_every steps and
//                          when the run stops; and the thread count
//   checkpoint.safetensors the trained network (model/checkpoint.h): the
//                          weights of the best validation pass (Stage II: the
//                          lowest val_dver; Stage I: val_loss), written at
//                          the end with metadata "talkbench.training" = the
//                          run's summary, "weights": "best", "best": {"step",
//                          "score", "by"}; the last weights when the split has
//                          no validation item ("weights": "last")
//   last.safetensors       the last weights ("weights": "last"), beside a best
//                          checkpoint
//   best.safetensors       during the run: the best weights so far (written at
//                          each improvement, metadata "talkbench.best"), so an
//                          interrupted run keeps them; removed at the end
// A run that trains no step (a rerun of a finished one) writes nothing: the
// state is as it was, and the checkpoint too when its metadata is the run's
// (a missing or damaged one is written again).
// A run whose out_dir holds a state of the same request continues from it;
// the result is bit-identical to an uninterrupted run with the same thread
// count (libtorch's CPU kernels split their sums by thread count, so results
// differ across thread counts).
//
// Data-parallel training (request.distributed.world_size W > 1): this process
// is rank r of a c10d Gloo group (model/distributed.h). Every rank holds every
// item and draws the same global batches (epoch_batches of the seed); rank r
// runs the forward and backward passes of its contiguous part of each batch,
// items [r c, (r + 1) c) with c = ceil(B / W) (a part may be empty). Each loss
// term is scaled by its local count over the global batch's (valid frames; for
// the first-difference terms, valid frame pairs), so the sum over ranks is the
// term of the whole batch as one process computes it; the parameter-only
// regulariser (Lap-Mod, Tikhonov) is added on rank 0 alone. The gradients
// (and the loss values) are summed with one all-reduce per step, then
// clipping and Adam run on every rank on the same sums, so every rank holds
// the same parameters (checked at every resume point). Validation is split
// the same way. The stop request (any rank's) and the budget (rank 0's clock)
// are agreed on by an all-reduce before every step.
// Only rank 0 reads and writes out_dir: the other ranks receive the
// parameters, the Adam moments and the state's metadata from rank 0 at the
// start (a broadcast), so a resume needs no shared file system, and send their
// dropout generators' states to rank 0 for each resume point (rank r > 0 seeds
// its dropout with seed ^ (0x9E3779B97F4A7C15 r)). The world size is part of
// the request (a state of another world size is refused); ranks that run
// different requests (options, data) are refused before the first step.
// With dropout 0, W ranks give one process's network up to float32 rounding
// (the sums are split differently), not bit for bit; Adam lets the rounding
// move parameters whose gradient is 0 in exact arithmetic (the attention key
// biases) by up to lr per step, without changing any output. The tolerances
// of tests/model/training_test.cpp (docs/model.md "Data-parallel training"):
// parameters but the key biases within 2e-4, predicted vertices within 1e-3.
// W ranks are bit-for-bit reproducible for the same W, seed and threads,
// resumed or not.

#include <cstdint>
#include <functional>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <torch/torch.h>

#include "model/config.h"
#include "model/distributed.h"
#include "model/training_plan.h"

namespace tb {

struct TrainRequest {
  TrainOptions options;
  ModelConfig config;                    // the network (Stage II: vertices and fps of the data)
  std::filesystem::path init;            // Stage II: a Stage I checkpoint, or "" for from scratch
  std::filesystem::path out_dir;
  // Stage II: the factor the targets were multiplied by (VOCAset 100); the
  // checkpoint records it and inference divides by it (model/model_run.h).
  double target_scale = 1.0;
  // Stored in the checkpoint; a resumed run keeps the one of its first start
  // (kept in the state), so the checkpoint does not depend on the resumption.
  nlohmann::json provenance = nlohmann::json::object();
  // The digest of what determines the result (options, config, init's
  // digest, data digest): a state of another request is refused.
  std::string digest;
  // Data-parallel training (see "Data-parallel training" above); world_size
  // 1 (the default) is the single-process run.
  DistributedOptions distributed;
  // libtorch's CPU threads the run uses (0: not said). Recorded in the
  // resume point; a state of another thread count with steps left is refused
  // (ConfigError naming both), since the sums, and so the result, depend on
  // it. Not part of `digest`: a finished run reran with other threads is
  // accepted (it trains nothing).
  int threads = 0;
};

struct TrainEvents {
  // After every step: {"step", "steps", "loss", "lr", "epoch"}; and after a
  // validation pass: {"step", "val_loss", ...}.
  std::function<void(const nlohmann::json&)> on_event;
  // Polled before every step; true stops the run (a resume point is written).
  std::function<bool()> should_stop;
};

// Runs (or continues) the training. Returns the summary: {"status":
// "completed" | "budget" | "interrupted", "step", "steps", "resumed_from",
// "history": {"train": [[step, loss], ...], "val": [{"step", "epoch",
// "val_loss", "val_dver"?, "val_dver_still"?}, ...]}, "best", "elapsed_s", "parameters", "trained_parameters",
// "init": {...}}. Throws ConfigError (no training items, a state of another
// request), ModelError (a Stage I checkpoint that does not fit).
nlohmann::json train_network(const TrainRequest& request, const TrainData& data, const TrainEvents& events);

}  // namespace tb
