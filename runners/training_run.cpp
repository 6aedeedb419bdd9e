#include "runners/training_run.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <system_error>

#include <fmt/format.h>

#include "core/atomic_file.h"
#include "core/error.h"
#include "core/progress.h"
#include "reports/plot.h"
#include "runners/model_run.h"

namespace tb {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

json read_json_or_empty(const fs::path& p) {
  if (!fs::exists(p)) return json::object();
  try {
    return json::parse(read_file(p));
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

}  // namespace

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
  write_png(png, draw_line_chart(chart));
}

TrainRunResult run_training(const PreparedTraining& data, const TrainRunSpec& spec) {
  spec.options.check();
  fs::create_directories(spec.out_dir);
  const fs::path report_path = spec.out_dir / "train.json";
  json previous = read_json_or_empty(report_path);
  json runs = previous.contains("runs") && previous["runs"].is_array() ? previous["runs"] : json::array();

  json request = {{"options", spec.options.to_json()},
                  {"config", spec.config.to_json()},
                  {"init", spec.init.string()},
                  {"out_dir", spec.out_dir.string()},
                  {"target_scale", spec.options.stage == 2 ? data.scale : 1.0},
                  {"provenance", checkpoint_provenance(spec.provenance)}};
  // A rerun of a finished run trains nothing and ends with the same bytes:
  // the plugin writes the checkpoint with the first start's provenance (kept
  // in the resume point, model/training.h), so `score --pred model:` (keyed on
  // the file's digest) keeps its predictions.
  set_model_threads(spec.threads);
  Progress progress(spec.label, spec.options.steps, "step");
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
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const bool already_done = summary.value("resumed_from", -1) == summary.value("steps", -2);
  if (first) progress.tick(summary.value("step", 0));
  progress.finish();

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
  report["runs"] = runs;
  write_file_atomic(report_path, report.dump(2) + "\n");
  write_loss_curve(report, fmt::format("{} (stage {})", spec.title.empty() ? spec.label : spec.title, spec.options.stage),
                   spec.out_dir / "loss_curve.png");
  TrainRunResult r;
  r.summary = report;
  r.checkpoint = spec.out_dir / "checkpoint.safetensors";
  r.already_done = already_done;
  return r;
}

}  // namespace tb
