#include "pipelines/training_run.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <system_error>

#include <fmt/format.h>

#include "core/atomic_file.h"
#include "core/error.h"
#include "core/input_file.h"
#include "core/json_text.h"
#include "core/progress.h"
#include "reports/plot.h"
#include "model/model_run.h"

namespace tb {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

json read_json_or_empty(const fs::path& p) {
  if (!fs::exists(p)) return json::object();
  try {
    return parse_json(read_input_text(p), p.string());
  } catch (const std::exception&) {
    return json::object();  // a damaged report is rewritten; the resume point is the state file
  }
}

// What the checkpoint records of the provenance: what made it (the command,
// the seed, the versions), not when or where (train.json keeps those); with
// the training keeping its first start's (model/training.h), two runs of one
// command end with the same bytes.
json checkpoint_provenance(json p) {
  if (p.is_object()) {
    p.erase("started_utc");
    p.erase("host");
  }
  return p;
}

// A whole number from the environment ("RANK='x' is not a whole number").
int whole_number(const char* name, const std::string& value) {
  TB_CHECK(!value.empty() && value.size() <= 9 && value.find_first_not_of("0123456789") == std::string::npos,
           ConfigError, "data-parallel training: {}='{}' is not a whole number", name, value);
  return std::stoi(value);
}

bool starts_with(const std::string& s, const char* p) { return s.rfind(p, 0) == 0; }

}  // namespace

json TrainDistribution::to_json() const {
  json j = {{"rank", rank}, {"world_size", world_size}, {"rendezvous", rendezvous}, {"timeout_s", timeout_s}};
  if (!agent_store_prefix.empty()) j["agent_store_prefix"] = agent_store_prefix;
  return j;
}

TrainDistribution resolve_distribution(const std::string& rendezvous, double timeout_s, const fs::path& out_dir,
                                       const EnvLookup& env) {
  auto get = [&](const char* name) -> std::string {
    const char* v = env(name);
    return v == nullptr ? "" : v;
  };
  TrainDistribution d;
  TB_CHECK(std::isfinite(timeout_s) && timeout_s > 0, ConfigError,
           "--rendezvous-timeout {}: the timeout must be a positive number of seconds", timeout_s);
  d.timeout_s = timeout_s;
  const std::string rank = get("RANK"), world = get("WORLD_SIZE");
  // Slurm's task variables count only inside an srun step (SLURM_STEP_ID):
  // the batch script itself (SLURM_PROCID 0 of SLURM_NTASKS) is one process.
  const std::string procid = get("SLURM_PROCID"), ntasks = get("SLURM_NTASKS"), slurm_step = get("SLURM_STEP_ID");
  bool slurm = false;
  if (!rank.empty() || !world.empty()) {
    TB_CHECK(!rank.empty() && !world.empty(), ConfigError,
             "data-parallel training needs both RANK and WORLD_SIZE; only {} is set",
             rank.empty() ? fmt::format("WORLD_SIZE={}", world) : fmt::format("RANK={}", rank));
    d.rank = whole_number("RANK", rank);
    d.world_size = whole_number("WORLD_SIZE", world);
    d.source = "RANK, WORLD_SIZE";
  } else if (!procid.empty() && !ntasks.empty() && !slurm_step.empty()) {
    d.rank = whole_number("SLURM_PROCID", procid);
    d.world_size = whole_number("SLURM_NTASKS", ntasks);
    d.source = "SLURM_PROCID, SLURM_NTASKS";
    slurm = true;
  }
  TB_CHECK(d.world_size >= 1, ConfigError, "data-parallel training: the world size ({}) is {}, not at least 1",
           d.source, d.world_size);
  TB_CHECK(d.rank < d.world_size, ConfigError,
           "data-parallel training: rank {} is outside [0, {}) (the world size; from {})", d.rank, d.world_size,
           d.source);
  if (d.world_size == 1) {
    TB_CHECK(rendezvous.empty() || !d.source.empty(), ConfigError,
             "--rendezvous {}: no world size; start each rank with RANK and WORLD_SIZE set (or under srun)",
             rendezvous);
    d.rendezvous.clear();
    return d;
  }
  const std::string addr = get("MASTER_ADDR"), port = get("MASTER_PORT");
  if (!rendezvous.empty()) {
    d.rendezvous = rendezvous;
  } else if (!addr.empty() || !port.empty()) {
    TB_CHECK(!addr.empty() && !port.empty(), ConfigError,
             "data-parallel training needs both MASTER_ADDR and MASTER_PORT; only {} is set",
             addr.empty() ? fmt::format("MASTER_PORT={}", port) : fmt::format("MASTER_ADDR={}", addr));
    const int p = whole_number("MASTER_PORT", port);
    TB_CHECK(p >= 1 && p <= 65535, ConfigError, "data-parallel training: MASTER_PORT={} is outside [1, 65535]", p);
    d.rendezvous = fmt::format("tcp://{}:{}", addr.find(':') != std::string::npos ? "[" + addr + "]" : addr, p);
    if (get("TORCHELASTIC_USE_AGENT_STORE") == "True") {
      const std::string restart = get("TORCHELASTIC_RESTART_COUNT");
      d.agent_store_prefix = "/worker/attempt_" + (restart.empty() ? std::string("0") : restart);
    }
  } else if (slurm) {
    const std::string job = get("SLURM_JOB_ID");
    const fs::path file =
        fs::absolute(out_dir) / fmt::format(".rendezvous-{}.{}", job.empty() ? "job" : job, slurm_step);
    d.rendezvous = "file://" + file.string();
  } else {
    throw ConfigError(fmt::format(
        "data-parallel training: {} ranks ({}) but no rendezvous; give --rendezvous file://PATH or "
        "tcp://HOST:PORT, or set MASTER_ADDR and MASTER_PORT",
        d.world_size, d.source));
  }
  TB_CHECK((starts_with(d.rendezvous, "file://") && d.rendezvous.size() > 7) || starts_with(d.rendezvous, "tcp://"),
           ConfigError, "--rendezvous {}: not file://PATH or tcp://HOST:PORT", d.rendezvous);
  return d;
}

void write_loss_curve(const json& summary, const std::string& title, const fs::path& png) {
  LineChart chart;
  chart.title = title;
  chart.x_label = "step";
  chart.y_label = "loss";
  chart.log_y = true;
  const json& h = summary.contains("history") ? summary["history"] : json::object();
  LineSeries train{"training (smoothed)", {}, {}, false};
  if (h.contains("train")) {
    const auto& t = h["train"];
    const std::size_t n = t.size();
    const std::size_t w = std::max<std::size_t>(1, n / 100);
    double acc = 0;
    for (std::size_t i = 0; i < n; ++i) {
      acc += t[i][1].is_number() ? t[i][1].get<double>() : NAN;
      if (i >= w) acc -= t[i - w][1].is_number() ? t[i - w][1].get<double>() : NAN;
      const double k = static_cast<double>(std::min(i + 1, w));
      train.x.push_back(t[i][0].get<double>());
      train.y.push_back(acc / k);
    }
  }
  LineSeries val{"validation", {}, {}, true};
  if (h.contains("val")) {
    for (const auto& e : h["val"]) {
      val.x.push_back(e["step"].get<double>());
      val.y.push_back(e["val_loss"].is_number() ? e["val_loss"].get<double>() : NAN);
    }
  }
  chart.series = {train, val};
  RgbImage image = draw_line_chart(chart);
  // Stage II: validation d_ver beside doing nothing (the still template), below.
  LineSeries dver{"validation d_ver", {}, {}, false}, still{"still template (doing nothing)", {}, {}, true};
  if (h.contains("val")) {
    for (const auto& e : h["val"]) {
      if (e.contains("val_dver") && e["val_dver"].is_number()) {
        dver.x.push_back(e["step"].get<double>());
        dver.y.push_back(e["val_dver"].get<double>());
      }
      if (e.contains("val_dver_still") && e["val_dver_still"].is_number()) {
        still.x.push_back(e["step"].get<double>());
        still.y.push_back(e["val_dver_still"].get<double>());
      }
    }
  }
  if (!dver.x.empty()) {
    LineChart lower;
    lower.title = "validation d_ver (the targets' scaled units)";
    lower.x_label = "step";
    lower.y_label = "d_ver";
    lower.series = {dver};
    if (!still.x.empty()) lower.series.push_back(still);
    const RgbImage below = draw_line_chart(lower);
    if (below.width == image.width) {
      image.rgb.insert(image.rgb.end(), below.rgb.begin(), below.rgb.end());
      image.height += below.height;
    }
  }
  write_png(png, image);
}

namespace {

// What the model plugin is asked to train (model/training.h's request).
json train_request(const PreparedTraining& data, const TrainRunSpec& spec) {
  json request = {{"options", spec.options.to_json()},
                  {"config", spec.config.to_json()},
                  {"init", spec.init.string()},
                  {"out_dir", spec.out_dir.string()},
                  {"target_scale", spec.options.stage == 2 ? data.scale : 1.0},
                  {"provenance", checkpoint_provenance(spec.provenance)},
                  {"threads", spec.threads}};
  if (spec.distributed.enabled()) request["distributed"] = spec.distributed.to_json();
  return request;
}

// train_model with progress on stderr (steps done, the last loss and
// validation loss; on rank 0 only); its summary, the wall time in `wall_s`.
json train_with_progress(const json& request, const PreparedTraining& data, const TrainRunSpec& spec, bool writer,
                         double& wall_s) {
  set_model_threads(spec.threads);
  Progress progress(spec.label, spec.options.steps, "step", writer ? Progress::default_mode() : Progress::Mode::kOff,
                    stderr);
  bool first = true;
  std::int64_t start_step = 0;
  double last_val = NAN, last_loss = NAN;
  const auto t0 = std::chrono::steady_clock::now();
  const json summary = train_model(request, data.data, [&](const json& e) {
    if (e.contains("val_loss")) {
      last_val = e["val_loss"].is_number() ? e["val_loss"].get<double>() : NAN;
    } else if (e.contains("loss")) {
      const std::int64_t step = e["step"].get<std::int64_t>();
      if (first) {
        start_step = step - 1;
        if (start_step > 0) progress.tick(start_step);
        first = false;
      }
      last_loss = e["loss"].is_number() ? e["loss"].get<double>() : NAN;
      progress.tick();
    }
    std::string note = fmt::format("loss {:.4g}", last_loss);
    if (std::isfinite(last_val)) note += fmt::format("  val {:.4g}", last_val);
    progress.set_note(note);
  });
  wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (first) progress.tick(summary.value("step", 0));
  progress.finish();
  return summary;
}

// train.json: the plugin's summary with the run's options, config, data,
// left-out items, units and provenance, and `runs` (every start of this run
// folder) with this one appended.
json train_report(const json& summary, const PreparedTraining& data, const TrainRunSpec& spec, json runs,
                  double wall_s) {
  json report = summary;
  report["format"] = "talkbench-train-1";
  report["options"] = spec.options.to_json();
  report["config"] = spec.config.to_json();
  report["init"] = spec.init.string();
  report["data"] = data.info;
  report["left_out"] = json::array();
  for (const auto& s : data.left_out) report["left_out"].push_back({{"item", s.item}, {"reason", s.reason}});
  report["threads"] = spec.threads;
  report["target_scale"] = spec.options.stage == 2 ? data.scale : 1.0;
  report["units"] = data.units;
  report["provenance"] = spec.provenance;
  runs.push_back({{"resumed_from", summary.value("resumed_from", -1)},
                  {"stopped_at", summary.value("step", 0)},
                  {"status", summary.value("status", "")},
                  {"wall_s", wall_s}});
  if (spec.distributed.enabled()) {
    report["distributed"] = {{"world_size", spec.distributed.world_size},
                             {"rendezvous", spec.distributed.rendezvous},
                             {"from", spec.distributed.source}};
  }
  report["runs"] = runs;
  return report;
}

}  // namespace

TrainRunResult run_training(const PreparedTraining& data, const TrainRunSpec& spec) {
  spec.options.check();
  const bool writer = spec.distributed.rank == 0;  // only rank 0 writes OUT
  if (writer) fs::create_directories(spec.out_dir);
  const fs::path report_path = spec.out_dir / "train.json";
  json previous = writer ? read_json_or_empty(report_path) : json::object();
  json runs = previous.contains("runs") && previous["runs"].is_array() ? previous["runs"] : json::array();

  // A rerun of a finished run trains nothing and ends with the same bytes:
  // the plugin writes the checkpoint with the first start's provenance (kept
  // in the resume point, model/training.h), so `score --pred model:` (keyed on
  // the file's digest) keeps its predictions.
  double wall_s = 0;
  const json summary = train_with_progress(train_request(data, spec), data, spec, writer, wall_s);
  // No step trained now (a rerun of a finished run): the plugin wrote
  // nothing, and train.json, when it reports this very end, stays too.
  const bool trained_nothing = summary.value("resumed_from", -1) == summary.value("step", -2);

  const json report = train_report(summary, data, spec, runs, wall_s);
  const bool reported = trained_nothing && previous.value("format", "") == "talkbench-train-1" &&
                        previous.value("status", "") == summary.value("status", "") &&
                        previous.value("step", -1) == summary.value("step", -2) &&
                        previous.value("request_digest", "") == summary.value("request_digest", "");
  const fs::path curve = spec.out_dir / "loss_curve.png";
  if (writer && !reported) write_file_atomic(report_path, report.dump(2) + "\n");
  if (writer && (!reported || !fs::exists(curve))) {
    const std::string title = spec.title.empty() ? spec.label : spec.title;
    write_loss_curve(report,
                     title.find("stage") != std::string::npos ? title
                                                               : fmt::format("{} (stage {})", title, spec.options.stage),
                     curve);
  }
  TrainRunResult r;
  r.summary = reported ? previous : report;
  r.checkpoint = spec.out_dir / "checkpoint.safetensors";
  r.already_done = trained_nothing;
  return r;
}

}  // namespace tb
