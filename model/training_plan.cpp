#include "model/training_plan.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include <fmt/format.h>

#include "core/error.h"
#include "core/strings.h"
#include "metrics/aggregate.h"

namespace tb {

namespace {

using nlohmann::json;

void known(const json& j, const std::vector<std::string>& keys, const std::string& what, const std::string& prefix) {
  TB_CHECK(j.is_object(), ConfigError, "{}: {} must be a JSON object, not {}", what,
           prefix.empty() ? std::string("the training options") : prefix, j.dump().substr(0, 80));
  for (const auto& item : j.items()) {
    if (std::find(keys.begin(), keys.end(), item.key()) != keys.end()) continue;
    const auto near = closest_names(item.key(), keys, 1);
    throw ConfigError(fmt::format("{}: unknown key '{}{}'{}", what, prefix.empty() ? "" : prefix + ".", item.key(),
                                  near.empty() ? "" : fmt::format(" (did you mean '{}'?)", near.front())));
  }
}

template <typename T>
void field(const json& j, const char* key, T* out, const std::string& what, const std::string& prefix) {
  const auto it = j.find(key);
  if (it == j.end()) return;
  const std::string name = prefix.empty() ? key : prefix + "." + key;
  if constexpr (std::is_same_v<T, bool>) {
    TB_CHECK(it->is_boolean(), ConfigError, "{}: {} must be true or false, not {}", what, name, it->dump());
    *out = it->get<bool>();
  } else if constexpr (std::is_same_v<T, std::string>) {
    TB_CHECK(it->is_string(), ConfigError, "{}: {} must be a string, not {}", what, name, it->dump());
    *out = it->get<std::string>();
  } else if constexpr (std::is_floating_point_v<T>) {
    TB_CHECK(it->is_number(), ConfigError, "{}: {} must be a number, not {}", what, name, it->dump());
    *out = it->get<double>();
  } else {
    TB_CHECK(it->is_number_integer() || it->is_number_unsigned(), ConfigError, "{}: {} must be an integer, not {}",
             what, name, it->dump());
    if constexpr (std::is_unsigned_v<T>) {
      TB_CHECK(it->is_number_unsigned() || it->get<std::int64_t>() >= 0, ConfigError,
               "{}: {} must not be negative, not {}", what, name, it->dump());
      *out = it->get<T>();
    } else {
      const auto v = it->get<std::int64_t>();
      TB_CHECK(v >= -(std::int64_t{1} << 40) && v <= (std::int64_t{1} << 40), ConfigError, "{}: {}: {} is out of range",
               what, name, v);
      *out = static_cast<T>(v);
    }
  }
}

}  // namespace

double TrainOptions::peak_lr(int d_model) const {
  if (lr > 0) return lr;
  return 1.0 / std::sqrt(static_cast<double>(d_model) * static_cast<double>(warmup));
}

void TrainOptions::check() const {
  TB_CHECK(stage == 1 || stage == 2, ConfigError, "training: stage must be 1 or 2, not {}", stage);
  TB_CHECK(steps >= 1, ConfigError, "training: steps must be at least 1, not {}", steps);
  TB_CHECK(batch_size >= 1 && batch_size <= 4096, ConfigError, "training: batch_size must be in [1, 4096], not {}",
           batch_size);
  TB_CHECK(std::isfinite(lr) && lr < 10, ConfigError, "training: lr must be a finite number below 10, not {}", lr);
  TB_CHECK(warmup >= 1, ConfigError, "training: warmup must be at least 1, not {}", warmup);
  TB_CHECK(beta1 >= 0 && beta1 < 1, ConfigError, "training: beta1 must be in [0, 1), not {}", beta1);
  TB_CHECK(beta2 >= 0 && beta2 < 1, ConfigError, "training: beta2 must be in [0, 1), not {}", beta2);
  TB_CHECK(eps > 0 && eps < 1, ConfigError, "training: eps must be in (0, 1), not {}", eps);
  TB_CHECK(std::isfinite(clip) && clip >= 0, ConfigError, "training: clip must be >= 0 (0: none), not {}", clip);
  TB_CHECK(checkpoint_every >= 1, ConfigError, "training: checkpoint_every must be at least 1, not {}",
           checkpoint_every);
  TB_CHECK(eval_every >= 0, ConfigError, "training: eval_every must be >= 0 (0: every epoch), not {}", eval_every);
  TB_CHECK(std::isfinite(budget_minutes) && budget_minutes >= 0, ConfigError,
           "training: budget_minutes must be >= 0 (0: none), not {}", budget_minutes);
  TB_CHECK(loss.inner_mouth_weight > 0 && std::isfinite(loss.inner_mouth_weight), ConfigError,
           "training: loss.inner_mouth_weight must be a positive number, not {}", loss.inner_mouth_weight);
  TB_CHECK(loss.regulariser == "none" || loss.regulariser == "lap_mod" || loss.regulariser == "tikhonov", ConfigError,
           "training: loss.regulariser must be none, lap_mod or tikhonov, not '{}'", loss.regulariser);
  TB_CHECK(std::isfinite(loss.lambda) && loss.lambda >= 0, ConfigError,
           "training: loss.lambda must be a number >= 0, not {}", loss.lambda);
  TB_CHECK(loss.laplacian == "cotangent" || loss.laplacian == "uniform", ConfigError,
           "training: loss.laplacian must be cotangent or uniform, not '{}'", loss.laplacian);
}

json TrainOptions::to_json() const {
  return {{"stage", stage},
          {"steps", steps},
          {"batch_size", batch_size},
          {"lr", lr},
          {"warmup", warmup},
          {"beta1", beta1},
          {"beta2", beta2},
          {"eps", eps},
          {"clip", clip},
          {"seed", seed},
          {"checkpoint_every", checkpoint_every},
          {"eval_every", eval_every},
          {"budget_minutes", budget_minutes},
          {"loss",
           {{"vertex_mask", loss.vertex_mask},
            {"landmarks", loss.landmarks},
            {"inner_mouth_weight", loss.inner_mouth_weight},
            {"temporal", loss.temporal},
            {"regulariser", loss.regulariser},
            {"lambda", loss.lambda},
            {"laplacian", loss.laplacian}}}};
}

TrainOptions TrainOptions::from_json(const json& j, const std::string& what) {
  known(j,
        {"stage", "steps", "batch_size", "lr", "warmup", "beta1", "beta2", "eps", "clip", "seed", "checkpoint_every",
         "eval_every", "budget_minutes", "loss"},
        what, "");
  TrainOptions o;
  field(j, "stage", &o.stage, what, "");
  field(j, "steps", &o.steps, what, "");
  field(j, "batch_size", &o.batch_size, what, "");
  field(j, "lr", &o.lr, what, "");
  field(j, "warmup", &o.warmup, what, "");
  field(j, "beta1", &o.beta1, what, "");
  field(j, "beta2", &o.beta2, what, "");
  field(j, "eps", &o.eps, what, "");
  field(j, "clip", &o.clip, what, "");
  field(j, "seed", &o.seed, what, "");
  field(j, "checkpoint_every", &o.checkpoint_every, what, "");
  field(j, "eval_every", &o.eval_every, what, "");
  field(j, "budget_minutes", &o.budget_minutes, what, "");
  if (const auto it = j.find("loss"); it != j.end()) {
    known(*it, {"vertex_mask", "landmarks", "inner_mouth_weight", "temporal", "regulariser", "lambda", "laplacian"},
          what, "loss");
    field(*it, "vertex_mask", &o.loss.vertex_mask, what, "loss");
    field(*it, "landmarks", &o.loss.landmarks, what, "loss");
    field(*it, "inner_mouth_weight", &o.loss.inner_mouth_weight, what, "loss");
    field(*it, "temporal", &o.loss.temporal, what, "loss");
    field(*it, "regulariser", &o.loss.regulariser, what, "loss");
    field(*it, "lambda", &o.loss.lambda, what, "loss");
    field(*it, "laplacian", &o.loss.laplacian, what, "loss");
  }
  try {
    o.check();
  } catch (const ConfigError& e) {
    throw ConfigError(fmt::format("{}: {}", what, e.what()));
  }
  return o;
}

double noam_lr(std::int64_t step, std::int64_t warmup, double peak) {
  TB_CHECK(step >= 1 && warmup >= 1, ConfigError, "the learning-rate schedule needs step >= 1 and warmup >= 1, not {} and {}",
           step, warmup);
  const double s = static_cast<double>(step), w = static_cast<double>(warmup);
  return peak * std::min(s / w, std::sqrt(w / s));
}

std::vector<std::vector<std::int32_t>> epoch_batches(const std::vector<std::int64_t>& lengths, int batch_size,
                                                     std::uint64_t seed, std::int64_t epoch) {
  TB_CHECK(batch_size >= 1, ConfigError, "batches: batch_size must be at least 1, not {}", batch_size);
  std::vector<std::int32_t> order(lengths.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](std::int32_t a, std::int32_t b) { return lengths[a] < lengths[b]; });
  std::vector<std::vector<std::int32_t>> batches;
  for (std::size_t i = 0; i < order.size(); i += static_cast<std::size_t>(batch_size)) {
    const std::size_t end = std::min(order.size(), i + static_cast<std::size_t>(batch_size));
    batches.emplace_back(order.begin() + static_cast<std::ptrdiff_t>(i), order.begin() + static_cast<std::ptrdiff_t>(end));
  }
  SplitMix64 rng(seed * 0x9E3779B97F4A7C15ull ^ (static_cast<std::uint64_t>(epoch) + 0x632BE59BD9B4E019ull));
  for (std::size_t i = batches.size(); i > 1; --i) std::swap(batches[i - 1], batches[rng.below(i)]);
  return batches;
}

}  // namespace tb
