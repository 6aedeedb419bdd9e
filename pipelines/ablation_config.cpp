// The ablation's config (pipelines/ablation_config.h): the built-ins, the
// JSON form, its checks.

#include "pipelines/ablation_config.h"

#include <algorithm>
#include <filesystem>
#include <set>

#include <fmt/format.h>

#include "core/error.h"
#include "core/input_file.h"
#include "core/json_text.h"
#include "core/strings.h"
#include "datasets/dataset.h"
#include "datasets/family.h"
#include "datasets/split.h"
#include "evaluation/inputs.h"
#include "model/config.h"
#include "reports/paper_tables.h"

namespace tb {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {


StageTwoLoss loss_of(bool mask, bool landmarks, Regulariser reg, double lambda) {
  StageTwoLoss l;
  l.vertex_mask = mask;
  l.landmarks = landmarks;
  l.regulariser = reg;
  l.lambda = lambda;
  return l;
}

AblationVariant variant(const std::string& name, bool stage1, const StageTwoLoss& loss) { return {name, stage1, loss}; }

}  // namespace

json ablation_loss_json(const StageTwoLoss& l) {
  TrainOptions o;
  o.loss = l;
  return o.to_json()["loss"];
}

namespace {

std::string row_variant(const std::string& row) { return row.substr(0, row.find('=')); }

// Steps between validation passes for at least kCurvePoints of them.
std::int64_t eval_every_for(std::int64_t steps) { return std::max<std::int64_t>(1, steps / kAblationCurvePoints); }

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
  c.stage1.schedule = LrSchedule::kCosine;
  c.stage1.lr = 1e-3;
  c.stage1.warmup = std::clamp<std::int64_t>(s1_steps / 10, 1, 100);
  c.stage1.checkpoint_every = 25;
  c.stage2.stage = 2;
  c.stage2.steps = s2_steps;
  c.stage2.batch_size = batch;
  // train's Stage II defaults: the cosine schedule at peak 1e-3 (the paper's
  // noam at 0.01 needs the paper's budget; docs/model.md "The schedule").
  c.stage2.schedule = LrSchedule::kCosine;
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
  const auto ver_only = variant("ver_only", true, loss_of(false, false, Regulariser::kNone, 0));
  const auto wei_ver = variant("wei_ver", true, loss_of(true, false, Regulariser::kNone, 0));
  const auto wei_ver_lmk = variant("wei_ver_lmk", true, loss_of(true, true, Regulariser::kNone, 0));
  const auto lap_mod = variant("Lap-Mod", true, loss_of(true, true, Regulariser::kLapMod, 1.0));
  const auto tik1 = variant("Tik1.0", true, loss_of(true, true, Regulariser::kTikhonov, 1.0));
  const auto tik10 = variant("Tik10.0", true, loss_of(true, true, Regulariser::kTikhonov, 10.0));
  const auto scratch = variant("from_scratch", false, loss_of(true, true, Regulariser::kLapMod, 1.0));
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
  for (const auto& v : variants) vs.push_back({{"name", v.name}, {"stage1", v.stage1}, {"loss", ablation_loss_json(v.loss)}});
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

void check_ablation_dataset_spec(const std::string& spec, const std::string& where, bool vertices) {
  if (spec == "synth") return;
  TB_CHECK(!spec.empty(), ConfigError, "{}: give \"synth\" or LAYOUT:DIR", where);
  const DatasetSpec parsed = parse_dataset_spec(spec);
  const std::string& layout = parsed.layout;
  const std::string dir = parsed.dir.string();
  // (parse_dataset_spec has named an unknown layout, with the closest.)
  TB_CHECK(layout.empty() || !vertices || family_of_layout(layout) != nullptr, ConfigError,
           "{}: {} is a {} corpus; the ablations train Stage II on vertices (vocaset or biwi)", where, spec, layout);
  TB_CHECK(fs::is_directory(dir), ConfigError, "{}: {} is not a folder (give \"synth\" or LAYOUT:DIR)", where,
           dir);
}

namespace {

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
  check_ablation_dataset_spec(c.dataset, f.where("dataset"), true);
  c.synth = read_synth(f, "synth", c.synth, {"vocaset", "biwi"});
  f.get("stage1_dataset", &c.stage1_dataset);
  check_ablation_dataset_spec(c.stage1_dataset, f.where("stage1_dataset"), false);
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

}  // namespace tb
