#include "pipelines/ablation.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <tuple>

#include <fmt/format.h>

#include "core/atomic_file.h"
#include "core/digest.h"
#include "core/error.h"
#include "core/input_file.h"
#include "core/json_text.h"
#include "core/interrupt.h"
#include "core/progress.h"
#include "core/provenance.h"
#include "core/strings.h"
#include "core/topology.h"
#include "datasets/dataset.h"
#include "datasets/family.h"
#include "datasets/formats/mesh.h"
#include "datasets/formats/npy.h"
#include "datasets/split.h"
#include "datasets/synth/speech.h"
#include "datasets/synth/synth.h"
#include "evaluation/inputs.h"
#include "evaluation/run_dir.h"
#include "evaluation/run_lock.h"
#include "evaluation/score.h"
#include "evaluation/shard.h"
#include "baselines/still.h"
#include "metrics/aggregate.h"
#include "reports/paper_tables.h"
#include "reports/report_html.h"
#include "reports/tables.h"
#include "pipelines/ablation_analysis.h"
#include "pipelines/ablation_evidence.h"
#include "pipelines/ablation_report.h"
#include "pipelines/model_predictions.h"
#include "reports/render/render_loader.h"
#include "pipelines/training_data.h"
#include "pipelines/training_run.h"

namespace tb {

namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;


namespace {

std::string config_digest(const AblationConfig& c) {
  const std::string text = c.to_json().dump();
  return fmt::format("{:016x}", xxh3_64(text.data(), text.size()));
}

json read_json_file(const fs::path& p) {
  if (!fs::is_regular_file(p)) return json();
  try {
    return parse_json(read_input_text(p), p.string());
  } catch (const std::exception&) {
    return json();  // damaged: treated as absent
  }
}

// LAYOUT:DIR with DIR absolute; "synth" as it is.
std::string absolute_dataset(const std::string& spec) {
  if (spec == "synth" || spec.empty()) return spec;
  const DatasetSpec parsed = parse_dataset_spec(spec);
  const std::string abs = fs::absolute(parsed.dir).lexically_normal().string();
  return parsed.layout.empty() ? abs : parsed.layout + ":" + abs;
}

constexpr const char* kTaskFormat = "talkbench-ablation-task-1";
constexpr const char* kConfigFormat = "talkbench-ablation-config-1";

fs::path task_record_path(const fs::path& out, const AblationTask& t) { return out / t.dir / "ablation_task.json"; }

// The finished task's record, or null.
json finished_record(const fs::path& out, const AblationTask& t, const std::string& digest) {
  json r = read_json_file(task_record_path(out, t));
  if (!r.is_object() || r.value("format", "") != kTaskFormat || r.value("config_digest", "") != digest ||
      r.value("label", "") != t.label)
    return json();
  if (t.id > 0 && !fs::is_regular_file(out / t.dir / "checkpoint.safetensors")) return json();
  return r;
}

// The check, and the record when `write` and there is none, of the config.
void check_config_record(const AblationConfig& config, const fs::path& out, bool write) {
  const fs::path path = out / "ablation_config.json";
  const json here = config.to_json();
  const json rec = read_json_file(path);
  if (rec.is_object() && rec.contains("config")) {
    const std::string d = first_json_difference(rec["config"], here);
    TB_CHECK(d.empty(), ConfigError,
             "{}: this ablation folder holds another config (there vs here, {}); give the same config and "
             "--seeds / --dataset / --layout, or another --out",
             path.string(), d);
    return;
  }
  if (!write) return;
  const json r = {{"format", kConfigFormat},
                  {"digest", config_digest(config)},
                  {"tasks", ablation_tasks(config).size()},
                  {"written_utc", utc_now_iso8601()},
                  {"config", here}};
  write_file_atomic(path, r.dump(2) + "\n");
}

// The Laplacian energy per vertex of every variant as a render-ready folder
// (OUT/laplacian), rendered, and the score run's error maps; `note` says why
// when they were skipped.
json render_ablation(const AblateOptions& options, const LaplacianEnergyMaps& energy, const AblationConfig& config,
                     const std::string& layout, const DatasetFamily* family, double fps, const fs::path& score_out,
                     std::string& render_note) {
  json renders = json::array();
  if (options.render && energy.mesh && !energy.ground_truth.empty()) {
    const fs::path ldir = options.out / "laplacian";
    fs::create_directories(ldir / "maps");
    json meta = {{"layout", layout}, {"units", "Laplacian energy"}, {"scale", 1.0}, {"mm_per_unit", 0.0},
                 {"error_unit", family->name == "vocaset" ? "cm^2" : "units^2"}, {"map_quantity", "Laplacian energy"},
                 {"map_description", "Laplacian energy of the displacements per vertex, mean over frames and seeds"},
                 {"methods", json::array()},
                 {"sequences", json::array()}, {"fps", fps}};
    std::vector<float> g(energy.ground_truth.size());
    for (std::size_t i = 0; i < g.size(); ++i) g[i] = static_cast<float>(energy.ground_truth[i] / std::max<std::int64_t>(1, energy.gt_frames));
    write_npy(ldir / "maps" / "gt_variation.npy", g.data(), {static_cast<std::int64_t>(g.size())});
    for (const auto& v : config.variants) {
      const auto it = energy.variants.find(v.name);
      if (it == energy.variants.end() || it->second.empty()) continue;
      std::vector<float> m(it->second.size());
      const double frames = static_cast<double>(energy.gt_frames) * static_cast<double>(config.seeds.size());
      for (std::size_t i = 0; i < m.size(); ++i) m[i] = static_cast<float>(it->second[i] / frames);
      write_npy(RunDir(ldir).method_map(v.name), m.data(), {static_cast<std::int64_t>(m.size())});
      meta["methods"].push_back(v.name);
    }
    fs::copy_file(score_out / "maps" / "template.ply", ldir / "maps" / "template.ply", fs::copy_options::overwrite_existing);
    write_file_atomic(ldir / "maps" / "meta.json", meta.dump(2) + "\n");
    try {
      render_plugin::require_display();
      RenderRequest rq;
      rq.size_px = 480;
      const RenderSummary rs = render_plugin::render_run(ldir, rq);
      renders.push_back({{"what", "Laplacian energy per vertex (mean over validation frames and seeds), per variant; "
                                  "the 'variation' picture is the ground truth's"},
                         {"index", (rs.out_dir / "index.json").string()},
                         {"images", rs.images}});
      RenderRequest er;
      er.size_px = 480;
      const RenderSummary es = render_plugin::render_run(score_out, er);
      renders.push_back({{"what", "per-vertex mean error of every checkpoint"},
                         {"index", (es.out_dir / "index.json").string()},
                         {"images", es.images}});
    } catch (const Error& e) {
      render_note = fmt::format("renders skipped: {}", e.what());
    }
  } else if (options.render) {
    render_note = "renders skipped: no mesh (head.ply) to draw on";
  }
  return renders;
}

// One ablation in one process: its tasks and its report.
class Ablation {
 public:
  Ablation(const AblationConfig& effective, const AblateOptions& options)
      : config_(effective), options_(options), tasks_(ablation_tasks(effective)), digest_(config_digest(effective)) {
    options.check();
    options_.out = fs::absolute(options.out).lexically_normal();
  }

  const std::vector<AblationTask>& tasks() const { return tasks_; }

  // "ablate task 3/12 full@s1"
  std::string name_of(int k) const {
    return fmt::format("ablate task {}/{} {}", k, tasks_.size() - 1, tasks_[static_cast<std::size_t>(k)].label);
  }

  // Task 0: the config record, the corpora, Stage I, each made once (under
  // OUT/stage1.lock); then what the other tasks share. `build` false (the
  // report): nothing is made, the finished task 0 is read.
  json prepare(bool build, int for_task) {
    if (prepared_) return stage1_record_;
    check_config_record(config_, options_.out, false);  // a different config fails before any wait
    std::optional<WaitingLock> lock;
    if (build) {
      fs::create_directories(options_.out);
      lock.emplace(options_.out / "stage1.lock", name_of(for_task),
                   fmt::format("{}: waiting for the corpora and Stage I", name_of(for_task)));
      check_config_record(config_, options_.out, true);
    }
    const AblationTask& t0 = tasks_.front();
    stage1_record_ = finished_record(options_.out, t0, digest_);
    const bool make = build && stage1_record_.is_null();
    const auto t_start = Clock::now();
    json timing = json::object();

    // 1. The corpora.
    auto t = Clock::now();
    const std::pair<std::string, fs::path> s1_corpus = open_corpora(make);
    timing["corpus_s"] = seconds_since(t);

    model_ = ModelConfig::from_spec(config_.model);
    model_.fps = family_->fps;
    model_.vertices = static_cast<int>(dataset_vertex_count(layout_, dataset_dir_, model_.fps));
    provenance_ = Provenance::capture(options_.command, config_.seeds.front()).to_json();
    stage1_ckpt_ = options_.out / "stage1" / "checkpoint.safetensors";
    fs::create_directories(options_.out / "score" / "predictions");  // the variant tasks write their labels' folders

    // 2. Stage I, shared.
    if (make) {
      t = Clock::now();
      const json stage1_summary = need_stage1_ ? train_stage1(s1_corpus) : json();
      timing["stage1_s"] = seconds_since(t);
      write_task0_record(stage1_summary, timing, seconds_since(t_start));
      add_timing(timing);
    } else if (build) {
      add_timing(timing);
    }
    if (need_stage1_ && !stage1_record_.is_null()) {
      TB_CHECK(fs::is_regular_file(stage1_ckpt_), DatasetError,
               "{}: Stage I is recorded as finished but its checkpoint is gone; remove {} to train it again",
               stage1_ckpt_.string(), task_record_path(options_.out, t0).string());
    }
    prepared_ = true;
    return stage1_record_;
  }

  // Task k >= 1: Stage II of one (variant, seed), then its predictions.
  json run_variant(int k) {
    const AblationTask& task = tasks_.at(static_cast<std::size_t>(k));
    prepare(true, k);
    const fs::path dir = options_.out / task.dir;
    const RunLock lock(dir, name_of(k));  // the same task twice at once: the second is refused
    if (json rec = finished_record(options_.out, task, digest_); !rec.is_null()) {
      std::fprintf(stderr, "%s: finished already (%s)\n", name_of(k).c_str(), dir.c_str());
      return rec;
    }
    throw_if_interrupted("ablate");
    const auto t_start = Clock::now();
    const AblationVariant& v =
        *std::find_if(config_.variants.begin(), config_.variants.end(), [&](const AblationVariant& x) {
          return x.name == task.variant;
        });
    TrainRunSpec spec;
    spec.options = config_.stage2;
    spec.options.loss = v.loss;
    spec.options.seed = task.seed;
    spec.config = model_;
    spec.init = v.stage1 ? stage1_ckpt_ : fs::path();
    spec.out_dir = dir;
    spec.threads = options_.threads;
    spec.label = name_of(k);
    spec.title = fmt::format("ablation {}: {}, seed {}", config_.name, v.name, task.seed);
    spec.provenance = provenance_;
    const TrainRunResult r = run_training(data_for(v.loss), spec);
    const double train_s = seconds_since(t_start);
    // Its predictions on the validation part, into its own label's folder.
    auto t = Clock::now();
    write_model_predictions(score_options(), ModelPredSpec{"model", r.checkpoint, task.label}, "self", options_.threads);
    const double predict_s = seconds_since(t);
    json rec = {{"format", kTaskFormat},
                {"task", k},
                {"label", task.label},
                {"variant", task.variant},
                {"seed", task.seed},
                {"config_digest", digest_},
                {"train_status", r.summary.value("status", "")},
                {"timing_s", {{"stage2_s", train_s}, {"predict_s", predict_s}}},
                {"wall_s", seconds_since(t_start)},
                {"threads", options_.threads},
                {"host", provenance_.value("host", "")},
                {"command", options_.command},
                {"finished_utc", utc_now_iso8601()}};
    write_file_atomic(task_record_path(options_.out, task), rec.dump(2) + "\n");
    add_timing(rec["timing_s"]);
    return rec;
  }

  // Every task's record, when all have finished with this config; else a
  // ConfigError naming the unfinished ones.
  std::vector<json> finished_records() const {
    check_config_record(config_, options_.out, false);
    std::vector<std::string> unfinished;
    std::vector<json> records;
    for (const auto& task : tasks_) {
      json rec = finished_record(options_.out, task, digest_);
      if (rec.is_null()) unfinished.push_back(fmt::format("{} {}", task.id, task.label));
      records.push_back(rec);
    }
    if (unfinished.empty()) return records;
    const std::size_t shown = std::min<std::size_t>(unfinished.size(), 12);
    std::vector<std::string> list(unfinished.begin(), unfinished.begin() + static_cast<std::ptrdiff_t>(shown));
    throw ConfigError(fmt::format(
        "ablate --task report: {} of {} tasks are not finished in {}: {}{}; run them first (--task K, or "
        "slurm/submit.sh K)",
        unfinished.size(), tasks_.size(), options_.out.string(), join(list, ", "),
        shown < unfinished.size() ? fmt::format(" and {} more", unfinished.size() - shown) : std::string()));
  }

  // The Stage II runs of the finished tasks, each with its train.json.
  std::vector<AblationRun> finished_runs() const {
    std::vector<AblationRun> runs;
    for (const auto& task : tasks_) {
      if (task.id == 0) continue;
      AblationRun ref;
      ref.variant = task.variant;
      ref.seed = task.seed;
      ref.label = task.label;
      ref.dir = options_.out / task.dir;
      ref.checkpoint = ref.dir / "checkpoint.safetensors";
      ref.train = read_json_file(ref.dir / "train.json");
      TB_CHECK(ref.train.is_object() && ref.train.contains("history"), DatasetError,
               "{}: the finished task {} has no readable train.json; remove {} to run it again",
               (ref.dir / "train.json").string(), task.label, task_record_path(options_.out, task).string());
      runs.push_back(ref);
    }
    return runs;
  }

  // The tasks' times summed from their records (they ran in other
  // processes), and where and when each ran, into `tasks_json`.
  static json task_timing(const std::vector<json>& records, json& tasks_json) {
    json timing = json::object();
    for (const json& rec : records) {
      for (const auto& [k, v] : rec["timing_s"].items()) timing[k] = timing.value(k, 0.0) + v.get<double>();
      tasks_json.push_back({{"task", rec["task"]}, {"label", rec["label"]}, {"host", rec["host"]},
                            {"wall_s", rec["wall_s"]}, {"threads", rec["threads"]},
                            {"finished_utc", rec["finished_utc"]}});
    }
    return timing;
  }

  // The report: scoring, analysis, claims, renders, ablation.json. `measured`
  // false: the tasks ran in other processes; their times come from their records.
  json report(bool measured);

 private:
  // The corpus (made when `make` and missing), its layout and family, the
  // split, whether Stage I is needed; returns Stage I's corpus (layout,
  // folder), empty when it is not. Throws ConfigError for a corpus without vertices.
  std::pair<std::string, fs::path> open_corpora(bool make) {
    std::tie(layout_, dataset_dir_) = corpus_of(config_.dataset, config_.synth, make);
    family_ = family_of_layout(layout_);
    TB_CHECK(family_ != nullptr, ConfigError,
             "ablate: {} is a {} corpus; the ablations train on vertices (vocaset or biwi)", dataset_dir_.string(),
             layout_);
    synthetic_ = config_.dataset == "synth";
    if (!config_.split.empty()) {
      split_ = config_.split;
    } else if (synthetic_) {
      split_ = default_ablation_split(config_.synth.sentences);
    } else {  // a VOCAset-layout folder of other subjects than VOCAset's gets a ratio split
      split_ = default_training_split(layout_, open_dataset(layout_, dataset_dir_).get());
    }
    need_stage1_ = std::any_of(config_.variants.begin(), config_.variants.end(),
                               [](const AblationVariant& v) { return v.stage1; });
    std::pair<std::string, fs::path> s1_corpus;
    if (need_stage1_) s1_corpus = corpus_of(config_.stage1_dataset, config_.stage1_synth, make);
    return s1_corpus;
  }

  // Stage I on its corpus (layout, folder) into OUT/stage1; what task 0's
  // record keeps of its summary.
  json train_stage1(const std::pair<std::string, fs::path>& s1_corpus) {
    TrainingDataOptions d;
    d.stage = 1;
    d.layout = s1_corpus.first;
    d.dataset_dir = s1_corpus.second;
    if (config_.stage1_dataset == "synth") d.split = "esd-default";
    const PreparedTraining data = prepare_training_data(d, model_);
    TrainRunSpec spec;
    spec.options = config_.stage1;
    spec.options.seed = config_.seeds.front();
    spec.config = model_;
    spec.out_dir = options_.out / "stage1";
    spec.threads = options_.threads;
    spec.label = name_of(0);
    spec.title = fmt::format("ablation {}: the shared Stage I", config_.name);
    spec.provenance = provenance_;
    const TrainRunResult r = run_training(data, spec);
    return {{"status", r.summary["status"]},
            {"step", r.summary["step"]},
            {"elapsed_s", r.summary["elapsed_s"]},
            {"train_items", r.summary["train_items"]},
            {"final_loss", r.summary["history"]["train"].back()[1]}};
  }

  // Task 0's record (OUT/<its dir>/task.json), kept as stage1_record_.
  void write_task0_record(const json& stage1_summary, const json& timing, double wall_s) {
    const AblationTask& t0 = tasks_.front();
    json rec = {{"format", kTaskFormat},
                {"task", 0},
                {"label", t0.label},
                {"config_digest", digest_},
                {"stage1", stage1_summary},
                {"timing_s", timing},
                {"wall_s", wall_s},
                {"threads", options_.threads},
                {"host", provenance_.value("host", "")},
                {"command", options_.command},
                {"finished_utc", utc_now_iso8601()}};
    fs::create_directories(options_.out / t0.dir);
    write_file_atomic(task_record_path(options_.out, t0), rec.dump(2) + "\n");
    stage1_record_ = rec;
  }

  // The config as the report reads it: the paper's numbers of the dataset's
  // family (BIWI has its own loss table, tab:lossbiwi, and none for the other
  // two ablations).
  AblationConfig report_config() const {
    AblationConfig config = config_;
    if (family_->name == "biwi") {
      for (auto& tb : config.tables) {
        tb.paper_table = tb.paper_table == "ablation_losses_vocaset" ? "ablation_losses_biwi" : "";
      }
    }
    return config;
  }

  // Scoring on the validation part into `so.out` (the tasks made the
  // predictions: they are checked against their checkpoints and reused), the
  // still template beside (its label into `still_label`); its reports written.
  ScoreResult score_runs(const std::vector<AblationRun>& runs, ScoreOptions& so, std::string& still_label) {
    so.preds.push_back(parse_pred_spec(kStillAdapter));
    still_label = so.preds.back().label;
    for (const auto& r : runs) {
      ModelPredSpec m{"model", r.checkpoint, r.label};
      so.preds.push_back(write_model_predictions(so, m, "self", options_.threads));
    }
    ScoreResult scored = score_run(so);
    write_run_reports(so.out, scored.summary);
    return scored;
  }

  // What the analysis found: the validation and training parts, the
  // evidence per (seed, sequence) and run, the Laplacian energy maps.
  struct Analysis {
    std::vector<SampleInfo> val, train_part;
    AblationEvidence evidence;
    LaplacianEnergyMaps energy;
  };

  // Per (seed, sequence): the metrics, the Laplacian energy ratio and the
  // outliers, from the score run's values, the predictions (in `score_out`)
  // and the ground truth; per run the validation curve (pipelines/ablation_evidence.h).
  Analysis analyse(const AblationConfig& config, const std::vector<AblationRun>& runs, const ScoreResult& scored,
                   const std::string& still_label, const fs::path& score_out) const {
    Analysis an;
    DatasetOptions dopt;
    dopt.fps = model_.fps;
    dopt.load_audio = false;
    const auto ds = open_dataset(layout_, dataset_dir_, dopt);
    an.val = select(*ds, load_split(split_), SplitPart::kVal);
    an.train_part = select(*ds, load_split(split_), SplitPart::kTrain);
    an.evidence = collect_ablation_evidence(config, runs, scored.values, still_label, an.val);
    an.energy = add_laplacian_evidence(an.evidence, *ds, an.val, runs, score_out, config.seeds, family_->scale,
                                       dataset_dir_ / "head.ply");
    add_outlier_evidence(an.evidence, an.val, runs, score_out, config.seeds);
    return an;
  }

  std::pair<std::string, fs::path> corpus_of(const std::string& dataset, const SynthCorpusSpec& s, bool make) {
    if (dataset != "synth") {
      const DatasetSpec spec = parse_dataset_spec(dataset);
      return {resolved_layout(spec), spec.dir};
    }
    const fs::path dir = options_.out / "corpus" / s.layout;
    const json want = {{"layout", s.layout}, {"subjects", s.subjects}, {"sentences", s.sentences}, {"seed", s.seed}};
    const fs::path marker = dir / "ablation_corpus.json";
    if (make && read_json_file(marker) != want) {
      SynthOptions so;
      so.layout = s.layout;
      so.subjects = s.subjects;
      so.sentences = s.sentences;
      so.seed = s.seed;
      write_synthetic_corpus(so, dir);
      write_file_atomic(marker, want.dump() + "\n");
    }
    return {s.layout, dir};
  }

  const PreparedTraining& data_for(const StageTwoLoss& loss) {
    const LaplacianKind key = loss.laplacian;
    auto it = data_by_laplacian_.find(key);
    if (it != data_by_laplacian_.end()) return it->second;
    TrainingDataOptions d;
    d.stage = 2;
    d.layout = layout_;
    d.dataset_dir = dataset_dir_;
    d.split = split_;
    d.laplacian = loss.laplacian;
    return data_by_laplacian_.emplace(key, prepare_training_data(d, model_)).first->second;
  }

  ScoreOptions score_options() const {
    ScoreOptions so;
    so.layout = layout_;
    so.dataset_dir = dataset_dir_;
    so.split = split_;
    so.part = SplitPart::kVal;
    so.metrics = join(ablation_metrics(), ",");
    so.out = options_.out / "score";
    so.synthetic_hint = synthetic_;
    so.command = options_.command;
    so.threads = 2;
    so.quiet = true;
    return so;
  }

  void add_timing(const json& t) {
    for (const auto& [k, v] : t.items()) timing_[k] = timing_.value(k, 0.0) + v.get<double>();
  }

  AblationConfig config_;
  AblateOptions options_;
  std::vector<AblationTask> tasks_;
  std::string digest_;
  bool prepared_ = false;
  json stage1_record_;
  std::string layout_, split_;
  fs::path dataset_dir_, stage1_ckpt_;
  const DatasetFamily* family_ = nullptr;
  bool synthetic_ = false, need_stage1_ = false;
  ModelConfig model_;
  json provenance_;
  json timing_ = json::object();  // seconds of what this process did
  Clock::time_point started_ = Clock::now();
  std::map<LaplacianKind, PreparedTraining> data_by_laplacian_;
};

json Ablation::report(bool measured) {
  const auto t_all = Clock::now();
  const std::vector<json> records = finished_records();
  prepare(false, 0);
  json tasks_json = json::array();
  json timing = measured ? timing_ : task_timing(records, tasks_json);

  // What the report needs under the names the steps below use.
  const AblationConfig config = report_config();
  const AblateOptions& options = options_;
  const std::string& layout = layout_;
  const fs::path& dataset_dir = dataset_dir_;
  const DatasetFamily* family = family_;
  const ModelConfig& model = model_;
  const json stage1_summary = stage1_record_.value("stage1", json());
  const std::vector<AblationRun> runs = finished_runs();

  // 4. Scoring on the validation part, the still template beside.
  auto t = Clock::now();
  ScoreOptions so = score_options();
  std::string still_label;
  const ScoreResult scored = score_runs(runs, so, still_label);
  timing["score_s"] = seconds_since(t);

  // 5. The evidence per (seed, sequence) and run.
  t = Clock::now();
  const Analysis an = analyse(config, runs, scored, still_label, so.out);
  const AblationEvidence& evidence = an.evidence;
  const double scale = family->scale;
  timing["analysis_s"] = seconds_since(t);

  // 6. Per variant: mean and cluster-bootstrap CI (sequences resampled, seeds
  // nested), whether it learned, its curves; 7. the claims
  // (pipelines/ablation_analysis.h); Stage I's Mel loss curve.
  const json variants_json = ablation_variants_json(config, evidence, runs, learning_check(evidence));
  const json reference = ablation_reference_json(still_label, scored.values, an.val, evidence.aggregate);
  const json claims = ablation_claims(evidence);
  const json stage1_curve = need_stage1_ ? stage1_curve_json(read_json_file(options.out / "stage1" / "train.json")) : json();

  // 8. Renders of the Laplacian energy (a render-ready folder) and of the errors.
  t = Clock::now();
  std::string render_note;
  const json renders = render_ablation(options, an.energy, config, layout, family, model.fps, so.out, render_note);
  timing["render_s"] = seconds_since(t);
  if (measured) {
    timing["total_s"] = seconds_since(started_);
  } else {
    double tasks_s = 0;
    for (const json& rec : records) tasks_s += rec.value("wall_s", 0.0);
    timing["total_s"] = tasks_s + seconds_since(t_all);  // every task's wall time and the report's
  }

  json result = {{"format", "talkbench-ablation-2"},
                 {"config", config.to_json()},
                 {"dataset", ablation_dataset_json(config, layout, dataset_dir, synthetic_, split_, an.val, an.train_part, scale)},
                 {"model", model.to_json()},
                 {"stage1", stage1_summary},
                 {"stage1_curve", stage1_curve},
                 {"statistics", {{"ci", "95% cluster bootstrap: the validation sequences resampled with replacement, "
                                        "the seeds nested in them and resampled once per resample as shared runs"},
                                 {"resamples", evidence.aggregate.bootstrap_resamples},
                                 {"equivalence_margin", evidence.margin},
                                 {"flat_tolerance", kFlatTolerance},
                                 {"eval_interval_epochs", evidence.eval_interval_epochs}}},
                 {"reference", reference},
                 {"variants", variants_json},
                 {"claims", claims},
                 {"renders", renders},
                 {"render_note", render_note},
                 {"timing_s", timing},
                 {"threads", options.threads},
                 {"provenance", provenance_},
                 {"score_run", so.out.string()}};
  if (!measured) result["tasks"] = tasks_json;  // where and when each task ran
  write_file_atomic(options.out / "ablation.json", result.dump(2) + "\n");
  return result;
}

}  // namespace

void AblateOptions::check() const {
  TB_CHECK(!out.empty(), ConfigError, "ablate: give --out");
  TB_CHECK(layout.empty() || is_family_name(layout), ConfigError, "ablate: layout {}: {}", layout,
           family_names_or());
  TB_CHECK(seeds >= 0 && seeds <= 100, ConfigError, "ablate: seeds {} is outside [0, 100] (0: the config's)", seeds);
  TB_CHECK(threads >= 1 && threads <= 64, ConfigError, "ablate: threads {} is outside [1, 64]", threads);
}

AblationConfig effective_ablation_config(const AblationConfig& config_in, const AblateOptions& options) {
  AblationConfig config = config_in;
  if (!options.dataset.empty()) {
    check_ablation_dataset_spec(options.dataset, "ablate --dataset", true);
    config.dataset = options.dataset;
  }
  if (!options.layout.empty()) config.synth.layout = options.layout;
  if (options.seeds > 0) {
    config.seeds.clear();
    for (int i = 0; i < options.seeds; ++i) config.seeds.push_back(static_cast<std::uint64_t>(i));
  }
  config.dataset = absolute_dataset(config.dataset);
  config.stage1_dataset = absolute_dataset(config.stage1_dataset);
  // A model file (ModelConfig::from_spec: a name with '/' or '.'), not a preset.
  if (config.model.find_first_of("/.") != std::string::npos && fs::is_regular_file(config.model)) {
    config.model = fs::absolute(config.model).lexically_normal().string();
  }
  config.check();
  return config;
}

std::vector<AblationTask> ablation_tasks(const AblationConfig& config) {
  std::vector<AblationTask> tasks;
  tasks.push_back({0, "stage1", "", 0, "stage1"});
  for (const auto& v : config.variants) {
    for (const auto seed : config.seeds) {
      const int id = static_cast<int>(tasks.size());
      tasks.push_back({id, fmt::format("{}@s{}", v.name, seed), v.name, seed,
                       fs::path("runs") / v.name / fmt::format("seed{}", seed)});
    }
  }
  return tasks;
}

int find_ablation_task(const std::vector<AblationTask>& tasks, const std::string& spec) {
  if (spec == "prepare") return 0;
  if (!spec.empty() && std::all_of(spec.begin(), spec.end(), [](char c) { return c >= '0' && c <= '9'; })) {
    const std::size_t id = spec.size() > 9 ? tasks.size() : std::stoul(spec);
    TB_CHECK(id < tasks.size(), ConfigError, "ablate --task {}: the tasks are 0 to {} (--list-tasks lists them)", spec,
             tasks.size() - 1);
    return static_cast<int>(id);
  }
  std::vector<std::string> labels;
  for (const auto& t : tasks) {
    if (t.label == spec) return t.id;
    labels.push_back(t.label);
  }
  labels.push_back("report");
  const auto near = closest_names(spec, labels, 1);
  throw ConfigError(fmt::format("ablate --task {}: no such task{}; give 0 to {}, a label (stage1, {}), or report "
                                "(--list-tasks lists them)",
                                spec, near.empty() ? "" : fmt::format(" (did you mean '{}'?)", near.front()),
                                tasks.size() - 1, tasks.size() > 1 ? tasks[1].label : "..."));
}

bool ablation_task_finished(const AblationConfig& effective, const fs::path& out, const AblationTask& task) {
  return !finished_record(out, task, config_digest(effective)).is_null();
}

void record_ablation_config(const AblationConfig& config, const AblateOptions& options) {
  const AblationConfig c = effective_ablation_config(config, options);
  TB_CHECK(!options.out.empty(), ConfigError, "ablate: give --out");
  fs::create_directories(options.out);
  const WaitingLock lock(options.out / "stage1.lock", "ablate --emit-slurm", "ablate: waiting to record the config");
  check_config_record(c, options.out, true);
}

json run_ablation(const AblationConfig& config, const AblateOptions& options) {
  Ablation a(effective_ablation_config(config, options), options);
  fs::create_directories(options.out);
  const RunLock lock(options.out, "ablate");  // one report writer at a time
  a.prepare(true, 0);
  for (std::size_t k = 1; k < a.tasks().size(); ++k) a.run_variant(static_cast<int>(k));
  return a.report(true);
}

json run_ablation_task(const AblationConfig& config, const AblateOptions& options, int task) {
  Ablation a(effective_ablation_config(config, options), options);
  TB_CHECK(task >= 0 && static_cast<std::size_t>(task) < a.tasks().size(), ConfigError,
           "ablate --task {}: the tasks are 0 to {}", task, a.tasks().size() - 1);
  if (task == 0) return a.prepare(true, 0);
  return a.run_variant(task);
}

json run_ablation_report(const AblationConfig& config, const AblateOptions& options) {
  Ablation a(effective_ablation_config(config, options), options);
  TB_CHECK(!options.out.empty(), ConfigError, "ablate: give --out");
  fs::create_directories(options.out);
  const RunLock lock(options.out, "ablate --task report");
  return a.report(false);
}

}  // namespace tb
