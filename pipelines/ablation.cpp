#include "runners/ablation.h"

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
#include "runners/ablation_analysis.h"
#include "runners/cli.h"
#include "runners/model_predictions.h"
#include "runners/render_loader.h"
#include "runners/training_data.h"
#include "runners/training_run.h"

namespace tb {

namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

namespace {

const std::vector<std::string> kMetrics = {"d_ver", "d_lmk", "d_close_3"};


StageTwoLoss loss_of(bool mask, bool landmarks, const std::string& reg, double lambda) {
  StageTwoLoss l;
  l.vertex_mask = mask;
  l.landmarks = landmarks;
  l.regulariser = reg;
  l.lambda = lambda;
  return l;
}

AblationVariant variant(const std::string& name, bool stage1, const StageTwoLoss& loss) { return {name, stage1, loss}; }

json loss_json(const StageTwoLoss& l) {
  TrainOptions o;
  o.loss = l;
  return o.to_json()["loss"];
}

std::string row_variant(const std::string& row) { return row.substr(0, row.find('=')); }

// Steps between validation passes for at least kCurvePoints of them.
constexpr std::int64_t kCurvePoints = 12;
std::int64_t eval_every_for(std::int64_t steps) { return std::max<std::int64_t>(1, steps / kCurvePoints); }

// The paper's training settings, scaled to the budget of this machine; a
// validation pass every steps / 12 steps, so each curve has 12 points.
void budgets(AblationConfig& c, std::int64_t s1_steps, std::int64_t s2_steps, int batch) {
  c.stage1.stage = 1;
  c.stage1.steps = s1_steps;
  c.stage1.eval_every = eval_every_for(s1_steps);
  c.stage2.eval_every = eval_every_for(s2_steps);
  c.stage1.batch_size = 8;
  // Stage I: the paper's noam (warm-up 4000) peaks at (d_model warmup)^-0.5,
  // about 1e-3 for d_model 256; scaling its warm-up down to this budget would
  // raise that peak (0.0125 at warm-up 100 for the small model, whose
  // validation Mel loss then never settles). So the same peak, 1e-3, with
  // cosine decay to 0 (docs/model.md "The ablation's Stage I").
  c.stage1.schedule = "cosine";
  c.stage1.lr = 1e-3;
  c.stage1.warmup = std::clamp<std::int64_t>(s1_steps / 10, 1, 100);
  c.stage1.checkpoint_every = 25;
  c.stage2.stage = 2;
  c.stage2.steps = s2_steps;
  c.stage2.batch_size = batch;
  // train's Stage II defaults: the cosine schedule at peak 1e-3 (the paper's
  // noam at 0.01 needs the paper's budget; docs/model.md "The schedule").
  c.stage2.schedule = "cosine";
  c.stage2.lr = 1e-3;
  c.stage2.warmup = std::clamp<std::int64_t>(s2_steps / 10, 1, 100);
  c.stage2.checkpoint_every = 20;
}

}  // namespace

std::string default_ablation_split(int sentences) {
  TB_CHECK(sentences >= 2, ConfigError, "the default ablation split needs at least 2 sentences per subject, not {}",
           sentences);
  const int held = (sentences + 3) / 4;
  const int last_train = sentences - held;
  return fmt::format("sentences:train=1-{}:val={}-{}", last_train, last_train + 1, sentences);
}

const std::vector<std::string>& AblationConfig::builtin_names() {
  static const std::vector<std::string> names = {"paper", "paper-losses", "paper-regularisation", "paper-from-scratch",
                                                 "quick"};
  return names;
}

AblationConfig AblationConfig::builtin(const std::string& name) {
  AblationConfig c;
  c.name = name;
  budgets(c, 400, 200, 8);
  const auto ver_only = variant("ver_only", true, loss_of(false, false, "none", 0));
  const auto wei_ver = variant("wei_ver", true, loss_of(true, false, "none", 0));
  const auto wei_ver_lmk = variant("wei_ver_lmk", true, loss_of(true, true, "none", 0));
  const auto lap_mod = variant("Lap-Mod", true, loss_of(true, true, "lap_mod", 1.0));
  const auto tik1 = variant("Tik1.0", true, loss_of(true, true, "tikhonov", 1.0));
  const auto tik10 = variant("Tik10.0", true, loss_of(true, true, "tikhonov", 10.0));
  const auto scratch = variant("from_scratch", false, loss_of(true, true, "lap_mod", 1.0));
  const AblationTableSpec losses{"losses", "Ablations over the loss terms (tab:loss)", "ablation_losses_vocaset",
                                 {"ver_only", "wei_ver", "wei_ver_lmk", "Lap-Mod"}};
  const AblationTableSpec reg{"regularisation", "Lap-Mod against no regularisation and Tikhonov (the regularisation figure)",
                              "", {"wei_ver_lmk=w/o", "Tik1.0", "Tik10.0", "Lap-Mod"}};
  const AblationTableSpec scratch_t{"from_scratch", "Stage II from scratch against Stage I pre-training",
                                    "ablation_stage2_from_scratch", {"Lap-Mod", "from_scratch=Stage II from scratch"}};
  if (name == "paper-losses") {
    c.description = "the loss-term ablation (tab:loss)";
    c.variants = {ver_only, wei_ver, wei_ver_lmk, lap_mod};
    c.tables = {losses};
  } else if (name == "paper-regularisation") {
    c.description = "Lap-Mod against no regularisation and Tikhonov at 1.0 and 10.0";
    c.variants = {wei_ver_lmk, tik1, tik10, lap_mod};
    c.tables = {reg};
  } else if (name == "paper-from-scratch") {
    c.description = "Lap-Mod with and without Stage I pre-training";
    c.variants = {lap_mod, scratch};
    c.tables = {scratch_t};
  } else if (name == "paper") {
    c.description = "all three ablations of the paper, sharing one Stage I run";
    c.variants = {ver_only, wei_ver, wei_ver_lmk, lap_mod, tik1, tik10, scratch};
    c.tables = {losses, reg, scratch_t};
  } else if (name == "quick") {
    c.description = "a smoke test of the pipeline (few steps, one seed): the claims are not expected to hold";
    c.synth = {"vocaset", 3, 4, 0};
    c.stage1_synth = {"esd", 2, 1, 0};
    budgets(c, 6, 6, 2);
    c.stage1.checkpoint_every = 2;
    c.stage2.checkpoint_every = 2;
    c.seeds = {0};
    c.variants = {ver_only, lap_mod, scratch};
    c.tables = {{"losses", "Loss terms (quick)", "ablation_losses_vocaset", {"ver_only", "Lap-Mod"}},
                {"from_scratch", "From scratch (quick)", "ablation_stage2_from_scratch",
                 {"Lap-Mod", "from_scratch=Stage II from scratch"}}};
  } else {
    const auto near = closest_names(name, builtin_names(), 1);
    throw ConfigError(fmt::format("no built-in ablation named '{}'{}; the built-ins are {} (or give a JSON file)", name,
                                  near.empty() ? "" : fmt::format(" (did you mean '{}'?)", near.front()),
                                  join(builtin_names(), ", ")));
  }
  c.check();
  return c;
}

json AblationConfig::to_json() const {
  json vs = json::array();
  for (const auto& v : variants) vs.push_back({{"name", v.name}, {"stage1", v.stage1}, {"loss", loss_json(v.loss)}});
  json ts = json::array();
  for (const auto& t : tables) ts.push_back({{"id", t.id}, {"title", t.title}, {"paper_table", t.paper_table}, {"rows", t.rows}});
  auto sj = [](const SynthCorpusSpec& s) {
    return json{{"layout", s.layout}, {"subjects", s.subjects}, {"sentences", s.sentences}, {"seed", s.seed}};
  };
  json s2 = stage2.to_json();
  s2.erase("loss");
  return {{"name", name},          {"description", description}, {"dataset", dataset},   {"synth", sj(synth)},
          {"stage1_dataset", stage1_dataset}, {"stage1_synth", sj(stage1_synth)},  {"split", split},
          {"model", model},        {"stage1", stage1.to_json()},  {"stage2", s2},         {"seeds", seeds},
          {"variants", vs},        {"tables", ts}};
}

MetricValues read_metrics_csv(const fs::path& csv) {
  const std::string what = csv.string();
  const auto records = csv_records(read_input_text(csv), what);
  TB_CHECK(!records.empty(), FormatError, "{}: empty (no header)", what);
  const std::vector<std::string>& header = records.front();
  auto column = [&](const char* name) {
    const auto it = std::find(header.begin(), header.end(), name);
    TB_CHECK(it != header.end(), FormatError, "{}: the header has no column '{}'", what, name);
    return static_cast<std::size_t>(it - header.begin());
  };
  const std::size_t method = column("method"), sequence = column("sequence"), condition = column("condition"),
                    metric = column("metric"), value = column("value");
  MetricValues out;
  for (std::size_t r = 1; r < records.size(); ++r) {
    const auto& f = records[r];
    TB_CHECK(f.size() == header.size(), FormatError, "{}: record {} has {} fields, the header {}", what, r, f.size(),
             header.size());
    if (f[value].empty()) continue;  // undefined on that sequence
    char* end = nullptr;
    const double v = std::strtod(f[value].c_str(), &end);
    TB_CHECK(end == f[value].c_str() + f[value].size(), FormatError, "{}: record {}: value '{}' is not a number", what,
             r, printable_utf8(f[value]));
    if (std::isfinite(v)) out[f[method]][f[metric]][f[sequence] + "=" + f[condition]] = v;
  }
  return out;
}

namespace {

// "synth", or LAYOUT:DIR / DIR naming a folder (of a layout with vertices
// for Stage II). `where` names the value ("cfg.json: dataset", "--dataset").
void check_dataset_spec(const std::string& spec, const std::string& where, bool vertices) {
  if (spec == "synth") return;
  TB_CHECK(!spec.empty(), ConfigError, "{}: give \"synth\" or LAYOUT:DIR", where);
  const auto [layout, dir] = split_dataset_spec(spec);
  if (!layout.empty()) {
    const auto& names = layout_names();
    if (std::find(names.begin(), names.end(), layout) == names.end()) {
      const auto near = closest_names(layout, names, 1);
      throw ConfigError(fmt::format("{}: '{}' is not a layout{}; the layouts are {}", where, layout,
                                    near.empty() ? "" : fmt::format(" (did you mean '{}'?)", near.front()),
                                    join(names, ", ")));
    }
    TB_CHECK(!vertices || family_of_layout(layout) != nullptr, ConfigError,
             "{}: {} is a {} corpus; the ablations train Stage II on vertices (vocaset or biwi)", where, spec, layout);
  }
  TB_CHECK(fs::is_directory(dir), ConfigError, "{}: {} is not a folder (give \"synth\" or LAYOUT:DIR)", where,
           dir);
}

SynthCorpusSpec read_synth(const ConfigFields& top, const char* key, SynthCorpusSpec s,
                           const std::vector<std::string>& layouts) {
  if (!top.has(key)) return s;
  const ConfigFields f = top.object(key, {"layout", "subjects", "sentences", "seed"});
  // The ranges of talkbench synth's options.
  f.get("layout", &s.layout, layouts);
  f.get("subjects", &s.subjects, 1, 1000);
  f.get("sentences", &s.sentences, 1, 9999);
  f.get_seed("seed", &s.seed);
  return s;
}

// One of the config's training options: stage1 or stage2, whose "stage" is
// implied (given, it must be that one); stage2 has no "loss" (each variant's).
TrainOptions read_stage(const ConfigFields& top, const char* key, int stage, TrainOptions o) {
  o.stage = stage;
  if (!top.has(key)) return o;
  TB_CHECK(stage == 1 || !top.at(key).is_object() || !top.at(key).contains("loss"), ConfigError,
           "{}.loss: each variant gives Stage II's loss (variants[i].loss); leave it out here", top.where(key));
  const ConfigFields f = top.object(key, TrainOptions::keys(stage == 2 ? std::vector<std::string>{"loss"}
                                                                       : std::vector<std::string>{}));
  if (f.has("stage")) {
    TB_CHECK(f.at("stage") == stage, ConfigError, "{}: {}, but these are Stage {}'s options (leave it out)",
             f.where("stage"), f.at("stage").dump(), stage == 1 ? "I" : "II");
  }
  o.read(f);
  return o;
}

}  // namespace

AblationConfig AblationConfig::from_json(const json& j, const std::string& what) {
  const ConfigFields f(j, what, "",
                       {"name", "description", "dataset", "synth", "stage1_dataset", "stage1_synth", "split", "model",
                        "stage1", "stage2", "seeds", "variants", "tables"});
  AblationConfig c;
  f.get("name", &c.name);
  f.get("description", &c.description);
  f.get("dataset", &c.dataset);
  check_dataset_spec(c.dataset, f.where("dataset"), true);
  c.synth = read_synth(f, "synth", c.synth, {"vocaset", "biwi"});
  f.get("stage1_dataset", &c.stage1_dataset);
  check_dataset_spec(c.stage1_dataset, f.where("stage1_dataset"), false);
  c.stage1_synth = read_synth(f, "stage1_synth", c.stage1_synth, {"esd"});
  f.get("split", &c.split);
  if (!c.split.empty()) {
    try {
      load_split(c.split);
    } catch (const Error& e) {
      throw ConfigError(fmt::format("{}: {}", f.where("split"), e.what()));
    }
  }
  f.get("model", &c.model);
  try {
    ModelConfig::from_spec(c.model);
  } catch (const Error& e) {
    throw ConfigError(fmt::format("{}: {}", f.where("model"), e.what()));
  }
  c.stage1 = read_stage(f, "stage1", 1, c.stage1);
  c.stage2 = read_stage(f, "stage2", 2, c.stage2);
  if (f.has("seeds")) {
    const json& seeds = f.array("seeds");
    TB_CHECK(!seeds.empty() && seeds.size() <= 100, ConfigError, "{}: give 1 to 100 seeds, not {}", f.where("seeds"),
             seeds.size());
    c.seeds.clear();
    for (std::size_t i = 0; i < seeds.size(); ++i) {
      c.seeds.push_back(ConfigFields::seed(seeds[i], fmt::format("{}[{}]", f.where("seeds"), i)));
    }
  }
  const json& variants = f.array("variants");
  for (std::size_t i = 0; i < variants.size(); ++i) {
    const ConfigFields v(variants[i], what, fmt::format("variants[{}]", i), {"name", "stage1", "loss"});
    AblationVariant av;
    TB_CHECK(v.has("name"), ConfigError, "{}: give the variant's name", v.where());
    v.get("name", &av.name);
    TB_CHECK(is_valid_label(av.name), ConfigError, "{}: the variant name {}", v.where("name"),
             label_problem(av.name));
    v.get("stage1", &av.stage1);
    av.loss.read(v.object("loss", StageTwoLoss::keys()));
    c.variants.push_back(av);
  }
  std::vector<std::string> paper_ids;
  for (const auto& t : paper_tables()["tables"]) paper_ids.push_back(t.value("id", ""));
  const json& tables = f.array("tables");
  for (std::size_t i = 0; i < tables.size(); ++i) {
    const ConfigFields t(tables[i], what, fmt::format("tables[{}]", i), {"id", "title", "paper_table", "rows"});
    AblationTableSpec spec;
    TB_CHECK(t.has("id") && t.has("rows"), ConfigError, "{}: give the table's id and rows", t.where());
    t.get("id", &spec.id);
    t.get("title", &spec.title);
    if (t.has("paper_table") && t.at("paper_table") != "") {
      t.get("paper_table", &spec.paper_table, paper_ids);
    }
    const json& rows = t.array("rows");
    for (std::size_t r = 0; r < rows.size(); ++r) {
      spec.rows.push_back(ConfigFields::string(rows[r], fmt::format("{}[{}]", t.where("rows"), r)));
    }
    c.tables.push_back(spec);
  }
  try {
    c.check();
  } catch (const ConfigError& e) {
    throw ConfigError(fmt::format("{}: {}", what, e.what()));
  }
  return c;
}

AblationConfig AblationConfig::from_spec(const std::string& spec) {
  const auto& names = builtin_names();
  if (std::find(names.begin(), names.end(), spec) != names.end()) return builtin(spec);
  if (!fs::exists(spec)) return builtin(spec);  // the built-in error names the closest
  return from_json(parse_json(read_input_text(spec), spec), spec);
}

void AblationConfig::check() const {
  TB_CHECK(!variants.empty(), ConfigError, "ablation {}: no variant", name);
  TB_CHECK(!seeds.empty(), ConfigError, "ablation {}: no seed", name);
  std::set<std::string> seen;
  for (const auto& v : variants) {
    TB_CHECK(is_valid_label(v.name), ConfigError, "ablation {}: the variant name {}", name, label_problem(v.name));
    TB_CHECK(seen.insert(v.name).second, ConfigError, "ablation {}: variant '{}' is given twice", name, v.name);
  }
  for (const auto& t : tables) {
    for (const auto& r : t.rows) {
      TB_CHECK(seen.count(row_variant(r)) != 0, ConfigError, "ablation {}: table {} names '{}', which is no variant",
               name, t.id, row_variant(r));
    }
  }
  std::set<std::uint64_t> s(seeds.begin(), seeds.end());
  TB_CHECK(s.size() == seeds.size(), ConfigError, "ablation {}: a seed is given twice", name);
  if (dataset == "synth" && split.empty()) {
    TB_CHECK(synth.sentences >= 2, ConfigError,
             "ablation {}: synth.sentences {}: the default split holds whole sentences out for validation, so give at "
             "least 2 (or a split)",
             name, synth.sentences);
  }
  stage1.check();
  stage2.check();
}

namespace {

std::vector<float> read_map(const fs::path& p) {
  const NdArray a = read_npy(p);
  return a.to_vector<float>();
}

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
  const auto [layout, dir] = split_dataset_spec(spec);
  const std::string abs = fs::absolute(dir).lexically_normal().string();
  return layout.empty() ? abs : layout + ":" + abs;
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

// One ablation in one process: its tasks and its report.
class Ablation {
 public:
  Ablation(const AblationConfig& effective, const AblateOptions& options)
      : config_(effective), options_(options), tasks_(ablation_tasks(effective)), digest_(config_digest(effective)) {
    TB_CHECK(!options.out.empty(), ConfigError, "ablate: give --out");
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
      json stage1_summary;
      if (need_stage1_) {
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
        stage1_summary = {{"status", r.summary["status"]},        {"step", r.summary["step"]},
                          {"elapsed_s", r.summary["elapsed_s"]}, {"train_items", r.summary["train_items"]},
                          {"final_loss", r.summary["history"]["train"].back()[1]}};
      }
      timing["stage1_s"] = seconds_since(t);
      json rec = {{"format", kTaskFormat},
                  {"task", 0},
                  {"label", t0.label},
                  {"config_digest", digest_},
                  {"stage1", stage1_summary},
                  {"timing_s", timing},
                  {"wall_s", seconds_since(t_start)},
                  {"threads", options_.threads},
                  {"host", provenance_.value("host", "")},
                  {"command", options_.command},
                  {"finished_utc", utc_now_iso8601()}};
      fs::create_directories(options_.out / t0.dir);
      write_file_atomic(task_record_path(options_.out, t0), rec.dump(2) + "\n");
      stage1_record_ = rec;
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

  // The report: scoring, analysis, claims, renders, ablation.json. `measured`
  // false: the tasks ran in other processes; their times come from their records.
  json report(bool measured);

 private:
  std::pair<std::string, fs::path> corpus_of(const std::string& dataset, const SynthCorpusSpec& s, bool make) {
    if (dataset != "synth") {
      const auto [given, dir] = split_dataset_spec(dataset);
      return {given.empty() ? detect_layout(dir) : given, dir};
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
    const std::string key = loss.laplacian;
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
    so.part = "val";
    so.metrics = join(kMetrics, ",");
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
  std::map<std::string, PreparedTraining> data_by_laplacian_;
};

json Ablation::report(bool measured) {
  const auto t_all = Clock::now();
  // Every task finished, of this config, before anything is read.
  check_config_record(config_, options_.out, false);
  std::vector<std::string> unfinished;
  json tasks_json = json::array();
  std::vector<json> records;
  for (const auto& task : tasks_) {
    json rec = finished_record(options_.out, task, digest_);
    if (rec.is_null()) unfinished.push_back(fmt::format("{} {}", task.id, task.label));
    records.push_back(rec);
  }
  if (!unfinished.empty()) {
    const std::size_t shown = std::min<std::size_t>(unfinished.size(), 12);
    std::vector<std::string> list(unfinished.begin(), unfinished.begin() + static_cast<std::ptrdiff_t>(shown));
    throw ConfigError(fmt::format(
        "ablate --task report: {} of {} tasks are not finished in {}: {}{}; run them first (--task K, or "
        "slurm/submit.sh K)",
        unfinished.size(), tasks_.size(), options_.out.string(), join(list, ", "),
        shown < unfinished.size() ? fmt::format(" and {} more", unfinished.size() - shown) : std::string()));
  }
  prepare(false, 0);
  json timing = json::object();
  if (measured) {
    timing = timing_;
  } else {
    for (const json& rec : records) {
      for (const auto& [k, v] : rec["timing_s"].items()) timing[k] = timing.value(k, 0.0) + v.get<double>();
      tasks_json.push_back({{"task", rec["task"]}, {"label", rec["label"]}, {"host", rec["host"]},
                            {"wall_s", rec["wall_s"]}, {"threads", rec["threads"]},
                            {"finished_utc", rec["finished_utc"]}});
    }
  }

  // What the report needs under the names the steps below use.
  AblationConfig config = config_;
  // The paper's numbers of the dataset's family: BIWI has its own loss table
  // (tab:lossbiwi) and none for the other two ablations.
  if (family_->name == "biwi") {
    for (auto& tb : config.tables) {
      tb.paper_table = tb.paper_table == "ablation_losses_vocaset" ? "ablation_losses_biwi" : "";
    }
  }
  const AblateOptions& options = options_;
  const std::string& layout = layout_;
  const fs::path& dataset_dir = dataset_dir_;
  const DatasetFamily* family = family_;
  const bool synthetic = synthetic_;
  const std::string& split = split_;
  const ModelConfig& model = model_;
  const json& provenance = provenance_;
  const json stage1_summary = stage1_record_.value("stage1", json());
  struct RunRef {
    std::string variant, label;
    std::uint64_t seed = 0;
    fs::path dir, checkpoint;
    json train;
  };
  std::vector<RunRef> runs;
  for (const auto& task : tasks_) {
    if (task.id == 0) continue;
    RunRef ref;
    ref.variant = task.variant;
    ref.seed = task.seed;
    ref.label = task.label;
    ref.dir = options.out / task.dir;
    ref.checkpoint = ref.dir / "checkpoint.safetensors";
    ref.train = read_json_file(ref.dir / "train.json");
    TB_CHECK(ref.train.is_object() && ref.train.contains("history"), DatasetError,
             "{}: the finished task {} has no readable train.json; remove {} to run it again",
             (ref.dir / "train.json").string(), task.label, task_record_path(options.out, task).string());
    runs.push_back(ref);
  }

  // 4. Scoring on the validation part (the tasks made the predictions: they
  // are checked against their checkpoints and reused), the still template beside.
  auto t = Clock::now();
  ScoreOptions so = score_options();
  so.preds.push_back(parse_pred_spec(kStillAdapter));
  const std::string still_label = so.preds.back().label;
  for (const auto& r : runs) {
    ModelPredSpec m{"model", r.checkpoint, r.label};
    so.preds.push_back(write_model_predictions(so, m, "self", options.threads));
  }
  const ScoreResult scored = score_run(so);
  write_run_reports(so.out, scored.summary);
  timing["score_s"] = seconds_since(t);

  // 5. Per (seed, sequence): the metrics, the Laplacian energy ratio and the
  // outliers, from the predictions and the ground truth; per run the
  // validation curve.
  t = Clock::now();
  const auto by_method = read_metrics_csv(so.out / "metrics.csv");
  DatasetOptions dopt;
  dopt.fps = model.fps;
  dopt.load_audio = false;
  const auto ds = open_dataset(layout, dataset_dir, dopt);
  const std::vector<SampleInfo> val = select(*ds, load_split(split), SplitPart::kVal);
  const std::vector<SampleInfo> train_part = select(*ds, load_split(split), SplitPart::kTrain);
  std::map<std::string, std::size_t> seq_index;  // validation sequence id -> column
  for (std::size_t i = 0; i < val.size(); ++i) seq_index[val[i].id] = i;
  std::map<std::uint64_t, std::size_t> seed_index;
  for (std::size_t k = 0; k < config.seeds.size(); ++k) seed_index[config.seeds[k]] = k;
  auto empty_grid = [&](std::int64_t seeds) {
    SeedGrid g;
    g.seeds = seeds;
    g.sequences = static_cast<std::int64_t>(val.size());
    g.values.assign(static_cast<std::size_t>(g.seeds * g.sequences), NAN);
    return g;
  };
  // metrics.csv's "sequence=condition" keys -> the sequence's column.
  auto column_of = [&](const std::string& key) -> std::optional<std::size_t> {
    for (std::size_t cut = key.find('='); cut != std::string::npos; cut = key.find('=', cut + 1)) {
      const auto it = seq_index.find(key.substr(0, cut));
      if (it != seq_index.end()) return it->second;
    }
    return std::nullopt;
  };
  AblationEvidence evidence;
  evidence.seeds = config.seeds;
  evidence.sequences = static_cast<std::int64_t>(val.size());
  evidence.aggregate.seed = 0;
  for (const auto& v : config.variants) {
    VariantEvidence& ve = evidence.variants[v.name];
    for (const char* q : {"d_ver", "d_lmk", "d_close_3", "lap_energy_ratio", "p999_vertex_error"})
      ve.grids[q] = empty_grid(static_cast<std::int64_t>(config.seeds.size()));
    ve.curves.resize(config.seeds.size());
  }
  for (const auto& r : runs) {
    const auto it = by_method.find(r.label);
    if (it == by_method.end()) continue;
    VariantEvidence& ve = evidence.variants[r.variant];
    const std::size_t s = seed_index.at(r.seed);
    for (const auto& m : kMetrics) {
      const auto mit = it->second.find(m);
      if (mit == it->second.end()) continue;
      for (const auto& [key, value] : mit->second) {
        if (const auto i = column_of(key)) ve.grids[m].values[s * val.size() + *i] = value;
      }
    }
  }
  {
    SeedGrid still = empty_grid(static_cast<std::int64_t>(config.seeds.size()));
    const auto it = by_method.find(still_label);
    if (it != by_method.end() && it->second.count("d_ver")) {
      for (const auto& [key, value] : it->second.at("d_ver")) {
        if (const auto i = column_of(key))
          for (std::size_t s = 0; s < config.seeds.size(); ++s) still.values[s * val.size() + *i] = value;
      }
      evidence.still_dver = still;
    }
  }
  // Validation curves (d_ver against the epoch) and the spacing of their points.
  std::vector<double> intervals;
  for (const auto& r : runs) {
    std::vector<double> x, y;
    for (const auto& e : r.train["history"]["val"]) {
      if (!e.contains("val_dver") || !e["val_dver"].is_number()) continue;
      x.push_back(e["epoch"].get<double>());
      y.push_back(e["val_dver"].get<double>());
    }
    for (std::size_t i = 1; i < x.size(); ++i) intervals.push_back(x[i] - x[i - 1]);
    evidence.variants[r.variant].curves[seed_index.at(r.seed)] = assess_curve(x, y);
  }
  evidence.eval_interval_epochs = intervals.empty() ? 0.0 : median_of(intervals);

  const fs::path mesh_path = dataset_dir / "head.ply";
  std::optional<Eigen::SparseMatrix<double>> lap;
  std::optional<Mesh> mesh;
  if (fs::exists(mesh_path)) {
    mesh = read_mesh(mesh_path);
    lap = mesh->topology.uniform_laplacian();
  }
  const double scale = family->scale;
  std::map<std::string, std::vector<double>> energy_map;  // variant -> per-vertex, summed over its seeds
  std::vector<double> gt_energy_map;
  std::int64_t gt_frames = 0;
  if (lap) {
    for (std::size_t i = 0; i < val.size(); ++i) {
      throw_if_interrupted("ablate: the Laplacian energy");
      const Sample s = ds->load(val[i]);
      const std::int64_t v = s.vertices.vertices();
      const double gt_e = laplacian_energy(*lap, s.vertices.data(), s.vertices.frames(), v, s.template_v3, scale,
                                           &gt_energy_map) /
                          static_cast<double>(std::max<std::int64_t>(1, s.vertices.frames()));
      gt_frames += s.vertices.frames();
      for (const auto& r : runs) {
        const fs::path p =
            so.out / "predictions" / r.label / fmt::format("{}_condition_{}.npy", val[i].id, val[i].subject);
        if (!fs::exists(p)) continue;
        const std::vector<float> x = read_npy(p).to_vector<float>();
        const std::int64_t frames = static_cast<std::int64_t>(x.size()) / (3 * v);
        const double e = laplacian_energy(*lap, x.data(), frames, v, s.template_v3, scale, &energy_map[r.variant]) /
                         static_cast<double>(std::max<std::int64_t>(1, frames));
        if (gt_e > 0)
          evidence.variants[r.variant].grids["lap_energy_ratio"].values[seed_index.at(r.seed) * val.size() + i] =
              e / gt_e;
      }
    }
  }
  // The 99.9th percentile over vertices of each sequence's per-vertex mean error.
  for (const auto& r : runs) {
    for (std::size_t i = 0; i < val.size(); ++i) {
      const fs::path m = RunDir(so.out).sequence_map(r.label, val[i].id);
      if (!fs::exists(m)) continue;
      std::vector<double> err;
      for (float x : read_map(m)) err.push_back(x);
      evidence.variants[r.variant].grids["p999_vertex_error"].values[seed_index.at(r.seed) * val.size() + i] =
          quantile_of(err, 0.999);
    }
  }
  timing["analysis_s"] = seconds_since(t);

  // 6. Per variant: mean and cluster-bootstrap CI (sequences resampled, seeds
  // nested), whether it learned, its curves.
  const json learned = learning_check(evidence);
  json variants_json = json::object();
  auto aggregate_json = [&](const SeedGrid& g) {
    const ClusterAggregate a = cluster_aggregate(g, evidence.aggregate);
    json per_seed = json::object();
    for (std::size_t s = 0; s < config.seeds.size(); ++s) {
      std::vector<double> row;
      for (std::size_t i = 0; i < val.size(); ++i) {
        const double x = g.values[s * val.size() + i];
        if (std::isfinite(x)) row.push_back(x);
      }
      per_seed[std::to_string(config.seeds[s])] = row.empty() ? json() : json(mean_of(row));
    }
    return json{{"mean", std::isfinite(a.mean) ? json(a.mean) : json()},
                {"ci_low", std::isfinite(a.ci_low) ? json(a.ci_low) : json()},
                {"ci_high", std::isfinite(a.ci_high) ? json(a.ci_high) : json()},
                {"n", a.n_sequences},
                {"n_seeds", a.n_seeds},
                {"items", a.items},
                {"per_seed", per_seed}};
  };
  for (const auto& v : config.variants) {
    const VariantEvidence& ve = evidence.variants.at(v.name);
    json vj = {{"stage1", v.stage1}, {"loss", loss_json(v.loss)}, {"metrics", json::object()}, {"seeds", json::object()}};
    for (const auto& m : kMetrics) vj["metrics"][m] = aggregate_json(ve.grids.at(m));
    for (const char* q : {"lap_energy_ratio", "p999_vertex_error"}) {
      const json a = aggregate_json(ve.grids.at(q));
      vj[q] = a["mean"];
      vj[std::string(q) + "_ci"] = {a["ci_low"], a["ci_high"]};
    }
    vj["learned"] = learned.at(v.name);
    std::vector<double> epochs;
    int flattened = 0;
    for (const auto& r : runs) {
      if (r.variant != v.name) continue;
      const CurveAssessment& c = ve.curves[seed_index.at(r.seed)];
      if (c.flattened) {
        ++flattened;
        epochs.push_back(c.converged_at);
      }
      vj["seeds"][std::to_string(r.seed)] = {{"label", r.label},
                                             {"validation_curve", c.to_json()},
                                             {"convergence_epoch", c.flattened ? json(c.converged_at) : json()},
                                             {"train_status", r.train["status"]},
                                             {"train_s", r.train["elapsed_s"]},
                                             {"final_loss", r.train["history"]["train"].back()[1]}};
    }
    vj["curves_flattened"] = flattened;
    vj["convergence_epoch"] = epochs.empty() ? json() : json(mean_of(epochs));
    variants_json[v.name] = vj;
  }
  json reference = json::object();
  {
    json rj = {{"label", still_label}, {"description", kStillDescription}, {"metrics", json::object()}};
    const auto it = by_method.find(still_label);
    for (const auto& m : kMetrics) {
      SeedGrid g = empty_grid(1);
      if (it != by_method.end() && it->second.count(m)) {
        for (const auto& [key, value] : it->second.at(m))
          if (const auto i = column_of(key)) g.values[*i] = value;
      }
      rj["metrics"][m] = aggregate_json(g);
      rj["metrics"][m].erase("per_seed");
    }
    reference[still_label] = rj;
  }

  // 7. Claims (runners/ablation_analysis.h).
  const json claims = ablation_claims(evidence);

  // Stage I: its Mel loss curve (validation when its corpus has a validation
  // part, else the training loss in 12 windows) and whether it flattened.
  json stage1_curve;
  if (need_stage1_) {
    const json s1 = read_json_file(options.out / "stage1" / "train.json");
    std::vector<double> x, y;
    std::string source;
    if (s1.is_object() && s1.contains("history")) {
      for (const auto& e : s1["history"]["val"]) {
        if (!e.contains("val_loss") || !e["val_loss"].is_number()) continue;
        x.push_back(e["step"].get<double>());
        y.push_back(e["val_loss"].get<double>());
      }
      source = "validation Mel MAE";
      if (x.size() < kMinCurvePoints) {
        x.clear();
        y.clear();
        source = "training Mel MAE, mean per window of steps (the Stage I corpus has no validation part)";
        const json& tr = s1["history"]["train"];
        const std::size_t n = tr.size();
        const std::size_t windows = std::min<std::size_t>(n, static_cast<std::size_t>(kCurvePoints));
        for (std::size_t w = 0; w < windows; ++w) {
          const std::size_t b = w * n / windows, e = (w + 1) * n / windows;
          double sum = 0;
          for (std::size_t k = b; k < e; ++k) sum += tr[k][1].get<double>();
          x.push_back(tr[e - 1][0].get<double>());
          y.push_back(sum / static_cast<double>(e - b));
        }
      }
    }
    const CurveAssessment a = assess_curve(x, y);
    json points = json::array();
    for (std::size_t i = 0; i < x.size(); ++i) points.push_back({x[i], y[i]});
    stage1_curve = {{"source", source}, {"x", "step"}, {"points", points}, {"assessment", a.to_json()}};
  }

  // 8. Renders of the Laplacian energy (a render-ready folder) and of the errors.
  t = Clock::now();
  json renders = json::array();
  std::string render_note;
  if (options.render && lap && mesh && !gt_energy_map.empty()) {
    const fs::path ldir = options.out / "laplacian";
    fs::create_directories(ldir / "maps");
    json meta = {{"layout", layout}, {"units", "Laplacian energy"}, {"scale", 1.0}, {"mm_per_unit", 0.0},
                 {"error_unit", family->name == "vocaset" ? "cm^2" : "units^2"}, {"map_quantity", "Laplacian energy"},
                 {"map_description", "Laplacian energy of the displacements per vertex, mean over frames and seeds"},
                 {"methods", json::array()},
                 {"sequences", json::array()}, {"fps", model.fps}};
    std::vector<float> g(gt_energy_map.size());
    for (std::size_t i = 0; i < g.size(); ++i) g[i] = static_cast<float>(gt_energy_map[i] / std::max<std::int64_t>(1, gt_frames));
    write_npy(ldir / "maps" / "gt_variation.npy", g.data(), {static_cast<std::int64_t>(g.size())});
    for (const auto& v : config.variants) {
      if (energy_map[v.name].empty()) continue;
      std::vector<float> m(energy_map[v.name].size());
      const double frames = static_cast<double>(gt_frames) * static_cast<double>(config.seeds.size());
      for (std::size_t i = 0; i < m.size(); ++i) m[i] = static_cast<float>(energy_map[v.name][i] / frames);
      write_npy(RunDir(ldir).method_map(v.name), m.data(), {static_cast<std::int64_t>(m.size())});
      meta["methods"].push_back(v.name);
    }
    fs::copy_file(so.out / "maps" / "template.ply", ldir / "maps" / "template.ply", fs::copy_options::overwrite_existing);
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
      const RenderSummary es = render_plugin::render_run(so.out, er);
      renders.push_back({{"what", "per-vertex mean error of every checkpoint"},
                         {"index", (es.out_dir / "index.json").string()},
                         {"images", es.images}});
    } catch (const Error& e) {
      render_note = fmt::format("renders skipped: {}", e.what());
    }
  } else if (options.render) {
    render_note = "renders skipped: no mesh (head.ply) to draw on";
  }
  timing["render_s"] = seconds_since(t);
  if (measured) {
    timing["total_s"] = seconds_since(started_);
  } else {
    double tasks_s = 0;
    for (const json& rec : records) tasks_s += rec.value("wall_s", 0.0);
    timing["total_s"] = tasks_s + seconds_since(t_all);  // every task's wall time and the report's
  }

  // What the validation part is: its size, and whether any of its sentences
  // (by number: one text for every subject in the synthetic corpus and BIWI)
  // is also spoken in training.
  json dataset_json = {{"layout", layout}, {"dir", dataset_dir.string()}, {"synthetic", synthetic}, {"split", split},
                       {"part", "val"}, {"sequences", val.size()}, {"train_sequences", train_part.size()},
                       {"scale", scale}};
  {
    std::set<int> train_sentences, val_sentences, shared;
    std::set<std::string> val_subjects;
    for (const auto& i : train_part) train_sentences.insert(i.sentence_number);
    for (const auto& i : val) {
      val_sentences.insert(i.sentence_number);
      val_subjects.insert(i.subject);
      if (train_sentences.count(i.sentence_number)) shared.insert(i.sentence_number);
    }
    dataset_json["val_sentences"] = val_sentences;
    dataset_json["val_subjects"] = val_subjects.size();
    dataset_json["val_sentences_in_training"] = shared;
    std::vector<std::string> notes;
    if (!shared.empty())
      notes.push_back(fmt::format("{} of the {} validation sentence numbers are also spoken in training (by other "
                                  "subjects): the validation part does not hold out whole sentences",
                                  shared.size(), val_sentences.size()));
    if (synthetic && config.synth.sentences > static_cast<int>(synth_sentences().size()))
      notes.push_back(fmt::format("the synthetic corpus has {} texts and they repeat beyond them: sentence n and "
                                  "n + {} have one text",
                                  synth_sentences().size(), synth_sentences().size()));
    if (val.size() < 24)
      notes.push_back(fmt::format("only {} validation sequences: the CIs are wide (24 or more is the default)",
                                  val.size()));
    dataset_json["notes"] = notes;
  }

  json result = {{"format", "talkbench-ablation-2"},
                 {"config", config.to_json()},
                 {"dataset", dataset_json},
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
                 {"provenance", provenance},
                 {"score_run", so.out.string()}};
  if (!measured) result["tasks"] = tasks_json;  // where and when each task ran
  write_file_atomic(options.out / "ablation.json", result.dump(2) + "\n");
  return result;
}

}  // namespace

AblationConfig effective_ablation_config(const AblationConfig& config_in, const AblateOptions& options) {
  AblationConfig config = config_in;
  if (!options.dataset.empty()) {
    check_dataset_spec(options.dataset, "ablate --dataset", true);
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
