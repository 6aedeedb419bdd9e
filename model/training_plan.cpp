#include "model/training_plan.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include <fmt/format.h>

#include "core/error.h"
#include "core/strings.h"
#include "metrics/aggregate.h"

namespace tb {

using nlohmann::json;

namespace {

// A value as a message shows it: JSON text, at most 80 bytes.
std::string shown(const json& v) {
  const std::string t = v.dump(-1, ' ', false, json::error_handler_t::replace);
  return t.size() <= 80 ? t : t.substr(0, 77) + "...";
}

std::string range_text(double lo, double hi, bool lo_open, bool hi_open) {
  return fmt::format("{}{}, {}{}", lo_open ? "(" : "[", lo, hi, hi_open ? ")" : "]");
}

}  // namespace

ConfigFields::ConfigFields(const json& j, std::string source, std::string path, std::vector<std::string> keys)
    : j_(&j), source_(std::move(source)), path_(std::move(path)) {
  TB_CHECK(j.is_object(), ConfigError, "{}: expects a JSON object, got {}", where(), shown(j));
  for (const auto& item : j.items()) {
    if (std::find(keys.begin(), keys.end(), item.key()) != keys.end()) continue;
    const auto near = closest_names(item.key(), keys, 1);
    throw ConfigError(fmt::format("{}: unknown key '{}'{}", where(), printable_utf8(item.key()),
                                  near.empty() ? fmt::format(" (the keys are {})", join(keys, ", "))
                                               : fmt::format(" (did you mean '{}'?)", near.front())));
  }
}

std::string ConfigFields::path_of(const char* key) const { return path_.empty() ? key : path_ + "." + key; }

std::string ConfigFields::where(const char* key) const {
  const std::string p = key == nullptr ? path_ : path_of(key);
  return p.empty() ? source_ : source_ + ": " + p;
}

long long ConfigFields::integer(const json& v, const std::string& where, long long lo, long long hi) {
  const bool whole = v.is_number_integer() || v.is_number_unsigned();
  TB_CHECK(whole, ConfigError, "{}: expects an integer in [{}, {}], got {}", where, lo, hi, shown(v));
  const bool inside = v.is_number_unsigned() ? v.get<std::uint64_t>() <= static_cast<std::uint64_t>(hi) &&
                                                   (lo <= 0 || v.get<std::uint64_t>() >= static_cast<std::uint64_t>(lo))
                                             : v.get<std::int64_t>() >= lo && v.get<std::int64_t>() <= hi;
  TB_CHECK(inside, ConfigError, "{}: {} is outside [{}, {}]", where, shown(v), lo, hi);
  return v.get<long long>();
}

std::uint64_t ConfigFields::seed(const json& v, const std::string& where) {
  const bool ok = v.is_number_unsigned() || (v.is_number_integer() && v.get<std::int64_t>() >= 0);
  TB_CHECK(ok, ConfigError, "{}: expects an integer in [0, 18446744073709551615], got {}", where, shown(v));
  return v.get<std::uint64_t>();
}

double ConfigFields::number(const json& v, const std::string& where, double lo, double hi, bool lo_open,
                            bool hi_open) {
  const std::string range = range_text(lo, hi, lo_open, hi_open);
  TB_CHECK(v.is_number(), ConfigError, "{}: expects a number in {}, got {}", where, range, shown(v));
  const double x = v.get<double>();
  const bool inside = std::isfinite(x) && (lo_open ? x > lo : x >= lo) && (hi_open ? x < hi : x <= hi);
  TB_CHECK(inside, ConfigError, "{}: {} is outside {}", where, shown(v), range);
  return x;
}

std::string ConfigFields::string(const json& v, const std::string& where) {
  TB_CHECK(v.is_string(), ConfigError, "{}: expects a string, got {}", where, shown(v));
  return v.get<std::string>();
}

void ConfigFields::get(const char* key, bool* out) const {
  if (!has(key)) return;
  const json& v = at(key);
  TB_CHECK(v.is_boolean(), ConfigError, "{}: expects true or false, got {}", where(key), shown(v));
  *out = v.get<bool>();
}

void ConfigFields::get(const char* key, std::string* out) const {
  if (has(key)) *out = string(at(key), where(key));
}

void ConfigFields::get(const char* key, std::string* out, const std::vector<std::string>& choices) const {
  if (!has(key)) return;
  const std::string v = string(at(key), where(key));
  if (std::find(choices.begin(), choices.end(), v) == choices.end()) {
    const auto near = closest_names(v, choices, 1);
    throw ConfigError(fmt::format("{}: '{}' is not one of {}{}", where(key), printable_utf8(v), join(choices, ", "),
                                  near.empty() ? "" : fmt::format(" (did you mean '{}'?)", near.front())));
  }
  *out = v;
}

void ConfigFields::get(const char* key, int* out, long long lo, long long hi) const {
  if (has(key)) *out = static_cast<int>(integer(at(key), where(key), lo, hi));
}

void ConfigFields::get(const char* key, std::int64_t* out, long long lo, long long hi) const {
  if (has(key)) *out = static_cast<std::int64_t>(integer(at(key), where(key), lo, hi));
}

void ConfigFields::get(const char* key, double* out, double lo, double hi, bool lo_open, bool hi_open) const {
  if (has(key)) *out = number(at(key), where(key), lo, hi, lo_open, hi_open);
}

void ConfigFields::get_seed(const char* key, std::uint64_t* out) const {
  if (has(key)) *out = seed(at(key), where(key));
}

ConfigFields ConfigFields::object(const char* key, std::vector<std::string> keys) const {
  static const json kEmpty = json::object();
  return ConfigFields(has(key) ? at(key) : kEmpty, source_, path_of(key), std::move(keys));
}

const json& ConfigFields::array(const char* key) const {
  static const json kEmpty = json::array();
  if (!has(key)) return kEmpty;
  const json& v = at(key);
  TB_CHECK(v.is_array(), ConfigError, "{}: expects an array, got {}", where(key), shown(v));
  return v;
}

const EnumNames<LrSchedule>& lr_schedule_names() {
  static const EnumNames<LrSchedule> names = {{"cosine", LrSchedule::kCosine}, {"noam", LrSchedule::kNoam}};
  return names;
}

const EnumNames<StyleReference>& style_reference_names() {
  static const EnumNames<StyleReference> names = {{"other", StyleReference::kOther}, {"own", StyleReference::kOwn}};
  return names;
}

const EnumNames<Regulariser>& regulariser_names() {
  static const EnumNames<Regulariser> names = {
      {"none", Regulariser::kNone}, {"lap_mod", Regulariser::kLapMod}, {"tikhonov", Regulariser::kTikhonov}};
  return names;
}

const EnumNames<LaplacianKind>& laplacian_names() {
  static const EnumNames<LaplacianKind> names = {{"cotangent", LaplacianKind::kCotangent},
                                                 {"uniform", LaplacianKind::kUniform}};
  return names;
}

const std::vector<std::string>& StageTwoLoss::keys() {
  static const std::vector<std::string> k = {"vertex_mask", "landmarks", "inner_mouth_weight", "temporal",
                                             "regulariser", "lambda",    "laplacian"};
  return k;
}

void StageTwoLoss::read(const ConfigFields& f) {
  f.get("vertex_mask", &vertex_mask);
  f.get("landmarks", &landmarks);
  f.get("inner_mouth_weight", &inner_mouth_weight, 0.0, 1e6, /*lo_open=*/true);
  f.get("temporal", &temporal);
  f.get("regulariser", &regulariser, regulariser_names());
  f.get("lambda", &lambda, 0.0, 1e9);
  f.get("laplacian", &laplacian, laplacian_names());
}

std::vector<std::string> TrainOptions::keys(const std::vector<std::string>& except) {
  std::vector<std::string> k;
  for (const char* name : {"stage", "steps", "batch_size", "schedule", "lr", "warmup", "style_reference", "beta1", "beta2", "eps", "clip", "seed",
                           "checkpoint_every", "eval_every", "budget_minutes", "loss"}) {
    if (std::find(except.begin(), except.end(), name) == except.end()) k.push_back(name);
  }
  return k;
}

void TrainOptions::read(const ConfigFields& f) {
  // The ranges of train's options of the same names (runners/train.cpp).
  constexpr long long kMaxSteps = 100000000;
  f.get("stage", &stage, 1, 2);
  f.get("steps", &steps, 1, kMaxSteps);
  f.get("batch_size", &batch_size, 1, 4096);
  f.get("schedule", &schedule, lr_schedule_names());
  f.get("lr", &lr, 0.0, 10.0);
  f.get("warmup", &warmup, 1, kMaxSteps);
  f.get("style_reference", &style_reference, style_reference_names());
  f.get("beta1", &beta1, 0.0, 1.0, false, /*hi_open=*/true);
  f.get("beta2", &beta2, 0.0, 1.0, false, /*hi_open=*/true);
  f.get("eps", &eps, 0.0, 1.0, /*lo_open=*/true, /*hi_open=*/true);
  f.get("clip", &clip, 0.0, 1e9);
  f.get_seed("seed", &seed);
  f.get("checkpoint_every", &checkpoint_every, 1, kMaxSteps);
  f.get("eval_every", &eval_every, 0, kMaxSteps);
  f.get("budget_minutes", &budget_minutes, 0.0, 1e7);
  if (f.has("loss")) loss.read(f.object("loss", StageTwoLoss::keys()));
  try {
    check();
  } catch (const ConfigError& e) {
    throw ConfigError(fmt::format("{}: {}", f.where(), e.what()));
  }
}

double TrainOptions::peak_lr(int d_model) const {
  if (lr > 0) return lr;
  return 1.0 / std::sqrt(static_cast<double>(d_model) * static_cast<double>(warmup));
}

void TrainOptions::check() const {
  TB_CHECK(stage == 1 || stage == 2, ConfigError, "training: stage must be 1 or 2, not {}", stage);
  TB_CHECK(steps >= 1, ConfigError, "training: steps must be at least 1, not {}", steps);
  TB_CHECK(batch_size >= 1 && batch_size <= 4096, ConfigError, "training: batch_size must be in [1, 4096], not {}",
           batch_size);
  TB_CHECK(std::isfinite(lr) && lr <= 10, ConfigError, "training: lr must be a finite number up to 10, not {}", lr);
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
  TB_CHECK(std::isfinite(loss.lambda) && loss.lambda >= 0, ConfigError,
           "training: loss.lambda must be a number >= 0, not {}", loss.lambda);
}

json TrainOptions::to_json() const {
  return {{"stage", stage},
          {"steps", steps},
          {"batch_size", batch_size},
          {"schedule", lr_schedule_names().name(schedule)},
          {"lr", lr},
          {"warmup", warmup},
          {"style_reference", style_reference_names().name(style_reference)},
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
            {"regulariser", regulariser_names().name(loss.regulariser)},
            {"lambda", loss.lambda},
            {"laplacian", laplacian_names().name(loss.laplacian)}}}};
}

TrainOptions TrainOptions::from_json(const json& j, const std::string& what) {
  TrainOptions o;
  o.read(ConfigFields(j, what, "", keys()));
  return o;
}

double noam_lr(std::int64_t step, std::int64_t warmup, double peak) {
  TB_CHECK(step >= 1 && warmup >= 1, ConfigError, "the learning-rate schedule needs step >= 1 and warmup >= 1, not {} and {}",
           step, warmup);
  const double s = static_cast<double>(step), w = static_cast<double>(warmup);
  return peak * std::min(s / w, std::sqrt(w / s));
}

double cosine_lr(std::int64_t step, std::int64_t warmup, std::int64_t steps, double peak) {
  TB_CHECK(step >= 1 && warmup >= 1 && steps >= 1, ConfigError,
           "the learning-rate schedule needs step, warmup and steps >= 1, not {}, {} and {}", step, warmup, steps);
  if (step <= warmup) return peak * static_cast<double>(step) / static_cast<double>(warmup);
  if (step > steps) return 0.0;
  const double x = static_cast<double>(step - warmup) / static_cast<double>(steps - warmup + 1);
  return peak * 0.5 * (1.0 + std::cos(std::acos(-1.0) * x));
}

double scheduled_lr(const TrainOptions& o, std::int64_t step, int d_model) {
  const double peak = o.peak_lr(d_model);
  return o.schedule == LrSchedule::kNoam ? noam_lr(step, o.warmup, peak) : cosine_lr(step, o.warmup, o.steps, peak);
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
