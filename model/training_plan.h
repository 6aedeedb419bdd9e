#pragma once
// What a training run does, without libtorch (DESIGN.md section 7; the
// paper's section "Results", first paragraphs): the options of Stage I and
// Stage II, the learning-rate schedule, and the order in which batches are
// drawn. The training loop (model/training.h) runs them; the runners check
// and record them. Everything here is pure and deterministic.
//
// Two schedules, s = 1, 2, ... the step about to run:
//   "cosine" (Stage II's default): a linear warm-up, then a cosine decay to 0
//     one step after the last:
//       lr(s) = peak * s / warmup                                       s <= warmup
//       lr(s) = peak * (1 + cos(pi (s - warmup) / (steps - warmup + 1))) / 2   after
//     with peak 1e-3 and 100 warm-up steps. A short budget needs it: at the
//     paper's 0.01 one Adam step moves every output coordinate by about the
//     size of the motion itself (docs/model.md "The schedule").
//   "noam" (Vaswani et al., "Attention is all you need", eq. 3; the paper's,
//     and Stage I's default), written with its peak value:
//       lr(s) = peak * min(s / warmup, sqrt(warmup / s))
//     which is d_model^-0.5 * min(s^-0.5, s * warmup^-1.5) for peak =
//     (d_model * warmup)^-0.5. Stage I's default peak is that value for the
//     decoder's width; the paper's Stage II is 0.01 with 1600 warm-up steps
//     (train --schedule paper).
//
// Batches (length-bucketed): the items are sorted by length (ties by index)
// and cut into consecutive batches of batch_size (the last one may be
// smaller), so a batch holds items of similar length and pads little; each
// epoch draws the batches in a new order, a Fisher-Yates shuffle with
// SplitMix64 seeded by (seed, epoch). Step s (0-based) is batch s % B of
// epoch s / B, B the batches per epoch: the whole data order follows from
// the seed, so a resumed run draws exactly what an uninterrupted one would.
//
// Example: lengths {5, 1, 4, 2}, batch_size 2 -> buckets {1, 3} (lengths 1, 2)
// and {2, 0} (4, 5), in an order that depends on the epoch.

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/enum_names.h"

namespace tb {

// The names of the options below, as train's flags, a JSON options file and
// train.json spell them.
enum class LrSchedule { kCosine, kNoam };
const EnumNames<LrSchedule>& lr_schedule_names();            // cosine | noam
enum class StyleReference { kOther, kOwn };
const EnumNames<StyleReference>& style_reference_names();    // other | own
enum class Regulariser { kNone, kLapMod, kTikhonov };
const EnumNames<Regulariser>& regulariser_names();           // none | lap_mod | tikhonov
enum class LaplacianKind { kCotangent, kUniform };
const EnumNames<LaplacianKind>& laplacian_names();           // cotangent | uniform

// One JSON object of a configuration file, read key by key with the checks
// the command line makes of the same values (runners/cli.h ArgParser): an
// integer must be a JSON integer (1.5, 1e30 and a seed of -1 are refused,
// never rounded or wrapped), every number lies in its range, a name among
// its choices, and a key the object does not know is refused with the
// closest known one. Every message names the source and the key's path:
//   "cfg.json: variants[1].loss.lambda: -2 is outside [0, 1e+09]"
//   "cfg.json: synth: unknown key 'subject' (did you mean 'subjects'?)"
//   "cfg.json: seeds[0]: expects an integer in [0, 18446744073709551615], got 1.5"
// A key that is absent leaves the value as it was. Throws ConfigError.
//
//   const ConfigFields f(j, "cfg.json", "", {"name", "steps"});
//   f.get("steps", &o.steps, 1, 100000000);
//   const ConfigFields loss = f.object("loss", {"lambda"});   // path "loss"
class ConfigFields {
 public:
  // `j` must be an object whose keys are all in `keys`. source: the file (or
  // "--options"); path: where `j` lies in it ("" the top, "variants[1]").
  ConfigFields(const nlohmann::json& j, std::string source, std::string path, std::vector<std::string> keys);

  bool has(const char* key) const { return j_->contains(key); }
  const nlohmann::json& at(const char* key) const { return j_->at(key); }
  // "cfg.json: variants[1].loss": where a message about the key or the object starts.
  std::string where(const char* key = nullptr) const;
  // The key's path in the file: "variants[1].loss.lambda".
  std::string path_of(const char* key) const;

  void get(const char* key, bool* out) const;
  void get(const char* key, std::string* out) const;
  // A string among `choices` (did you mean, and the list, otherwise).
  void get(const char* key, std::string* out, const std::vector<std::string>& choices) const;
  // One of an enum's names, the same way.
  template <class E>
  void get(const char* key, E* out, const EnumNames<E>& names) const {
    std::string v;
    get(key, &v, names.names());
    if (!v.empty()) *out = *names.find(v);
  }
  void get(const char* key, int* out, long long lo, long long hi) const;
  void get(const char* key, std::int64_t* out, long long lo, long long hi) const;
  // A number in [lo, hi]; lo_open / hi_open leave the bound out.
  void get(const char* key, double* out, double lo, double hi, bool lo_open = false, bool hi_open = false) const;
  // A seed: an integer in [0, 2^64 - 1].
  void get_seed(const char* key, std::uint64_t* out) const;
  // The key's object (its own keys checked), or an empty one when absent.
  ConfigFields object(const char* key, std::vector<std::string> keys) const;
  // The key's array (an empty one when absent); throws when it is not an array.
  const nlohmann::json& array(const char* key) const;

  // The checks on one value, `where` naming it ("cfg.json: seeds[1]").
  static long long integer(const nlohmann::json& v, const std::string& where, long long lo, long long hi);
  static std::uint64_t seed(const nlohmann::json& v, const std::string& where);
  static double number(const nlohmann::json& v, const std::string& where, double lo, double hi, bool lo_open = false,
                       bool hi_open = false);
  static std::string string(const nlohmann::json& v, const std::string& where);

 private:
  const nlohmann::json* j_;
  std::string source_, path_;
};

// Stage II's loss (the paper's equation s2loss) and its ablation switches.
struct StageTwoLoss {
  bool vertex_mask = true;        // weighted vertex MAE (false: every vertex weight 1, ver_only)
  bool landmarks = true;          // + the 68-landmark MAE (and its first differences when temporal)
  double inner_mouth_weight = 2.0;  // landmark weight of the inner lips 60-67 (the others: 1)
  bool temporal = true;           // + MAEs of the first differences of vertices (and landmarks)
  Regulariser regulariser = Regulariser::kLapMod;  // none | lap_mod (L W's columns) | tikhonov (|W|^2)
  double lambda = 1.0;            // the regulariser's weight (the paper: 1.0; Tik10.0: 10)
  // The mesh Laplacian of Lap-Mod: cotangent (of the training split's mean
  // template) or uniform (graph). Default cotangent: it measures curvature
  // of the surface itself, so an irregular but smooth triangulation is not
  // penalised, which the uniform one does where triangle sizes vary.
  LaplacianKind laplacian = LaplacianKind::kCotangent;
  bool operator==(const StageTwoLoss&) const = default;

  // The keys of TrainOptions::to_json()'s "loss", each checked as
  // ConfigFields does (the ranges of train's --lambda and
  // --inner-mouth-weight); absent keys keep their values here.
  void read(const ConfigFields& f);
  static const std::vector<std::string>& keys();
};

struct TrainOptions {
  int stage = 2;                  // 1: Mel reconstruction (F_s1); 2: vertices (F_s2)
  std::int64_t steps = 1000;      // optimiser steps in all, >= 1
  int batch_size = 8;             // items per batch, >= 1
  LrSchedule schedule = LrSchedule::kCosine;  // cosine | noam (see the file comment)
  double lr = 1e-3;               // the schedule's peak; <= 0: Stage I's (d_model * warmup)^-0.5
  std::int64_t warmup = 100;      // warm-up steps, >= 1
  // Both stages: the audio the style encoder hears for a training item. kOther:
  // another training utterance of the item's subject, drawn anew at every step
  // (seeded by the seed and the step, so a resumed run draws the same), so the
  // style vector can describe the speaker but not name the sequence (with its
  // own audio the network memorises the training sequences through it); an
  // item whose subject has no other training utterance hears its own. kOwn:
  // its own audio. Validation items always hear their own, as inference does.
  StyleReference style_reference = StyleReference::kOther;
  double beta1 = 0.9, beta2 = 0.98, eps = 1e-9;  // Adam
  double clip = 1.0;              // gradient-norm clip (total L2 norm); 0: none
  std::uint64_t seed = 0;         // parameter initialisation, data order, dropout
  std::int64_t checkpoint_every = 100;  // steps between resume points, >= 1
  std::int64_t eval_every = 0;    // steps between validation passes; 0: at the end of every epoch
  double budget_minutes = 0;      // > 0: stop cleanly after this much training time (recorded)
  StageTwoLoss loss;              // Stage II only
  bool operator==(const TrainOptions&) const = default;

  // The schedule's peak for a decoder of width d_model (lr, or Stage I's default).
  double peak_lr(int d_model) const;
  // Throws ConfigError naming the field and its value.
  void check() const;
  // {"stage":..., "steps":..., ..., "loss": {...}}; from_json reads the same
  // keys (any subset: the others keep their defaults; unknown keys are a
  // ConfigError with the closest name) and calls check(). `what` names the source.
  nlohmann::json to_json() const;
  static TrainOptions from_json(const nlohmann::json& j, const std::string& what);
  // The same from one object of a larger file (an ablation config's
  // "stage1"): the keys of to_json() less `except`, each in the range of the
  // train option of the same name (steps [1, 1e8], batch_size [1, 4096], lr
  // [0, 10] (0: Stage I's default), ...), absent keys keeping their values here;
  // then check().
  void read(const ConfigFields& f);
  static std::vector<std::string> keys(const std::vector<std::string>& except = {});
};

// The items of a run, as the runners prepare them (pipelines/training_data.h)
// and the plugin trains on them (model/training.h).
struct TrainItem {
  std::string id, subject;
  std::vector<std::int64_t> phone_ids, durations;  // model/phones.h ids; 16 ms frames (sum: the Mel frames)
  std::vector<float> style_audio;                  // 16 kHz, peak 1
  std::vector<float> target;                       // Stage I: Mel [T, mel_bins]; Stage II: vertices [F, 3V] (scaled)
  std::int64_t target_frames = 0;
  bool validation = false;
  // Stage II: the subject's neutral template (scaled as the target, [3V]) when
  // the dataset has one; with a displacement output the target is the motion
  // (the frames minus it), and the still template's error is reported beside
  // the validation error.
  std::vector<float> template_v3;
};

struct TrainData {
  std::vector<TrainItem> items;
  double fps = 0;                        // Stage II: the vertices' rate
  std::int64_t vertices = 0;             // Stage II: V
  std::vector<float> vertex_weights;     // [V] the weighting mask
  std::vector<std::int32_t> landmark_vertices;  // [L, 3]
  std::vector<float> landmark_bary;             // [L, 3]
  std::vector<std::int32_t> lap_rows, lap_cols;  // the V x V mesh Laplacian, COO
  std::vector<float> lap_values;
  std::string digest;                    // of everything above (the runners compute it)
};

// The schedules above. step >= 1, warmup >= 1 (cosine: steps >= 1; a step
// past `steps` has lr 0).
double noam_lr(std::int64_t step, std::int64_t warmup, double peak);
double cosine_lr(std::int64_t step, std::int64_t warmup, std::int64_t steps, double peak);
// The options' schedule at `step` for a decoder of width d_model.
double scheduled_lr(const TrainOptions& o, std::int64_t step, int d_model);

// The batches of one epoch: item indices into `lengths`. Throws ConfigError
// when batch_size < 1; an empty `lengths` gives no batch.
std::vector<std::vector<std::int32_t>> epoch_batches(const std::vector<std::int64_t>& lengths, int batch_size,
                                                     std::uint64_t seed, std::int64_t epoch);

}  // namespace tb
