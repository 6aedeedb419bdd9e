#include "pipelines/styles.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <memory>
#include <optional>

#include <fmt/format.h>

#include "core/atomic_file.h"
#include "core/digest.h"
#include "core/error.h"
#include "core/interrupt.h"
#include "core/json_text.h"
#include "core/progress.h"
#include "core/provenance.h"
#include "datasets/formats/npy.h"
#include "model/model_run.h"
#include "pipelines/training_data.h"
#include "reports/plot.h"
#include "speech/audio.h"

namespace tb {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr int kMaxCheckpoints = 2;
constexpr int kPanelPx = 600;
// Characters of a title that fit one 600 px panel at the default text scale
// (48) less room between the titles of two panels side by side.
constexpr std::size_t kPanelTitleChars = 42;
// Panel titles are padded to this length at least, too long for the larger scale.
constexpr std::size_t kPanelTitleMinChars = 33;

// One checkpoint's session and the style vectors it gave.
struct CheckpointStyles {
  fs::path path;
  std::string label;                 // the panel title: file name and stage
  json stage;                        // 1, 2 or null (untrained, or not recorded)
  ModelSession session;
  std::vector<float> values;         // rows x style_dim, row-major
  std::vector<std::size_t> rows;     // per row: the index into the selection
  std::vector<SkippedItem> left_out; // items the plugin refused (audio too short, ...)
};

// A float as the shortest decimal that reads back as the same float, held as
// a double, so the JSON carries "0.12345679" rather than 17 digits.
double short_float(float x) { return std::strtod(fmt::format("{}", x).c_str(), nullptr); }

std::string stage_name(const json& stage) {
  if (!stage.is_number_integer()) return "";
  const int s = stage.get<int>();
  return s == 1 ? "Stage I" : s == 2 ? "Stage II" : fmt::format("stage {}", s);
}

// The panel label: the file name without .safetensors (with its folder when
// two checkpoints share a name, as two runs' checkpoint.safetensors do) and the
// training stage: "s1/checkpoint (Stage I)", "ck (untrained)".
std::string checkpoint_label(const fs::path& path, bool name_shared, const ModelSession& s) {
  const fs::path file = path.extension() == ".safetensors" ? path.stem() : path.filename();
  std::string name = file.string();
  if (name_shared && !path.parent_path().filename().empty()) name = (path.parent_path().filename() / file).string();
  const std::string stage = stage_name(s.training().value("stage", json()));
  const std::string suffix = s.training().empty() ? " (untrained)" : stage.empty() ? "" : " (" + stage + ")";
  if (name.size() + suffix.size() > kPanelTitleChars) {
    const std::size_t keep = kPanelTitleChars > suffix.size() + 3 ? kPanelTitleChars - suffix.size() - 3 : 1;
    name = "..." + name.substr(name.size() > keep ? name.size() - keep : 0);
  }
  return name + suffix;
}

// Category indices of `names` (sorted distinct values) and the index of each value.
struct Categories {
  std::vector<std::string> names;
  std::vector<int> index;  // per value
};
Categories categories_of(const std::vector<std::string>& values) {
  Categories c;
  std::map<std::string, int> ids;
  for (const auto& v : values) ids.emplace(v, 0);
  for (auto& [name, id] : ids) {
    id = static_cast<int>(c.names.size());
    c.names.push_back(name);
  }
  for (const auto& v : values) c.index.push_back(ids.at(v));
  return c;
}

// Panel titles that read alike side by side: "<label>  s = <silhouette>" when
// every one fits, else every label alone; then padded with spaces on both
// sides to one length, so that the plot draws them all at one text scale: the
// default one, below the image's title (plot.h enlarges a title that fits at
// the next scale: 32 characters or fewer in 600 px). Returns whether the
// scores are shown.
bool even_titles(std::vector<ScatterPanel>& panels, const std::vector<CheckpointStyles>& cks) {
  std::size_t longest = 0;
  for (const auto& p : panels) longest = std::max(longest, p.title.size());
  const bool scores = longest <= kPanelTitleChars;
  if (!scores)
    for (std::size_t k = 0; k < panels.size(); ++k) panels[k].title = cks[k].label;
  longest = kPanelTitleMinChars;
  for (const auto& p : panels) longest = std::max(longest, p.title.size());
  for (auto& p : panels) {
    const std::size_t pad = longest - p.title.size();
    p.title = std::string(pad / 2, ' ') + p.title + std::string(pad - pad / 2, ' ');
  }
  return scores;
}

// {"style_space": s, "tsne": t, "labels": k} or nulls with the reason.
json silhouette_entry(const std::vector<double>& style, int d, const std::vector<double>& xy,
                      const std::vector<int>& labels, const std::string& what, const std::string& absent_reason) {
  json e = {{"style_space", nullptr}, {"tsne", nullptr}};
  if (!absent_reason.empty()) {
    e["reason"] = absent_reason;
    return e;
  }
  const int n = static_cast<int>(labels.size());
  std::vector<int> distinct = labels;
  std::sort(distinct.begin(), distinct.end());
  distinct.erase(std::unique(distinct.begin(), distinct.end()), distinct.end());
  e["labels"] = distinct.size();
  const std::optional<double> s = silhouette_score(style, n, d, labels);
  const std::optional<double> t = silhouette_score(xy, n, 2, labels);
  if (s) e["style_space"] = *s;
  if (t) e["tsne"] = *t;
  if (!s || !t) e["reason"] = fmt::format("fewer than 2 {}s among the {} items", what, n);
  return e;
}

// The record as JSON text, indented one space a level, with "checkpoints"
// last, each checkpoint's "items" after its summary and every item on one line
// of its own (a style vector of 256 values would otherwise take 256 lines).
// JSON strings hold no raw newline, so indenting by replacing "\n" is safe.
std::string styles_json_text(json record) {
  json cks = std::move(record["checkpoints"]);
  record.erase("checkpoints");
  std::string text = dump_json(record, 1);  // "{\n \"a\": ...\n}"
  text.erase(text.size() - 2);
  text += ",\n \"checkpoints\": [";
  for (std::size_t k = 0; k < cks.size(); ++k) {
    json items = std::move(cks[k]["items"]);
    cks[k].erase("items");
    std::string c = dump_json(cks[k], 1);
    c.erase(c.size() - 2);
    c += ",\n \"items\": [";
    for (std::size_t i = 0; i < items.size(); ++i) c += (i == 0 ? "\n  " : ",\n  ") + dump_json(items[i]);
    c += items.empty() ? "]\n}" : "\n ]\n}";
    std::string indented;
    for (char ch : c) indented += ch == '\n' ? std::string("\n  ") : std::string(1, ch);
    text += (k == 0 ? "\n  " : ",\n  ") + indented;
  }
  text += cks.empty() ? "]\n}\n" : "\n ]\n}\n";
  return text;
}

std::string format_score(const json& v, int decimals = 3) {
  return v.is_number() ? fmt::format("{:.{}f}", v.get<double>(), decimals) : "n/a";
}

// The items to map: the split's part (or all three), subsampled past max_points.
struct Selection {
  std::unique_ptr<Dataset> ds;
  std::string layout, dir, split_name, part_text;
  std::vector<SampleInfo> items;
  std::size_t selected = 0;  // before the subsample
  json subsample = nullptr;
};

std::string no_item_reason(const Dataset& ds, const std::string& layout) {
  if (!ds.list().empty())
    return fmt::format(" of the {} items listed (try --part all, or another --split)", ds.list().size());
  if (ds.skipped().empty()) return fmt::format("; the {} folder lists no item with audio", layout);
  return fmt::format("; the loader skipped {} item(s), first: {}: {}", ds.skipped().size(), ds.skipped().front().item,
                     ds.skipped().front().reason);
}

Selection select_items(const StylesOptions& o) {
  Selection s;
  s.dir = o.dataset.dir.string();
  TB_CHECK(fs::is_directory(s.dir), DatasetError, "{}: no such dataset folder", s.dir);
  s.layout = resolved_layout(o.dataset);
  s.ds = open_dataset(s.layout, s.dir);  // audio is loaded and required
  s.split_name = o.split.empty() ? default_training_split(s.layout, s.ds.get()) : o.split;
  const Split split = load_split(s.split_name);
  if (!o.part) {
    std::map<std::string, bool> chosen;
    for (SplitPart q : {SplitPart::kTrain, SplitPart::kVal, SplitPart::kTest})
      for (const auto& item : select(*s.ds, split, q)) chosen[item.id] = true;
    for (const auto& item : s.ds->list())
      if (chosen.count(item.id) != 0) s.items.push_back(item);
  } else {
    s.items = select(*s.ds, split, *o.part);
  }
  s.part_text = o.part ? split_part_name(*o.part) : "all";
  if (s.items.empty())
    throw DatasetError(fmt::format("{}: the {} split selects no item for part '{}'{}", s.dir, s.split_name,
                                   s.part_text, no_item_reason(*s.ds, s.layout)));
  s.selected = s.items.size();
  if (static_cast<int>(s.items.size()) > o.max_points) {
    std::vector<std::size_t> order(s.items.size());
    for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
    seeded_shuffle(order, o.seed);
    order.resize(static_cast<std::size_t>(o.max_points));
    std::sort(order.begin(), order.end());
    std::vector<SampleInfo> kept;
    for (std::size_t i : order) kept.push_back(s.items[i]);
    s.items = std::move(kept);
    s.subsample = {{"from", s.selected},
                   {"kept", s.items.size()},
                   {"seed", o.seed},
                   {"rule", "datasets/split.h seeded_shuffle of the selection, the first --max-points kept"}};
  }
  return s;
}

// The checkpoints, opened before the long work so that a bad one fails at once.
std::vector<CheckpointStyles> open_checkpoints(const StylesOptions& o) {
  std::vector<CheckpointStyles> cks;
  cks.reserve(o.checkpoints.size());
  for (std::size_t k = 0; k < o.checkpoints.size(); ++k) {
    const fs::path& path = o.checkpoints[k];
    bool shared = false;
    for (std::size_t j = 0; j < o.checkpoints.size(); ++j)
      shared = shared || (j != k && o.checkpoints[j].filename() == path.filename());
    CheckpointStyles c{path, "", nullptr, ModelSession::open(path, o.threads), {}, {}, {}};
    c.label = checkpoint_label(path, shared, c.session);
    c.stage = c.session.training().value("stage", json());
    cks.push_back(std::move(c));
  }
  return cks;
}

// One item's style vector under one checkpoint, or the reason it has none.
void add_style_vector(CheckpointStyles& c, const SpeechAudio& audio, const SampleInfo& info, std::size_t row) {
  std::vector<float> v;
  try {
    v = c.session.style_vector(audio.samples);
  } catch (const ModelError& e) {
    c.left_out.push_back({info.id, e.what()});
    return;
  }
  TB_CHECK(static_cast<int>(v.size()) == c.session.config().style_dim, InternalError,
           "{}: a style vector of {} values; the configuration's style_dim is {}", c.path.string(), v.size(),
           c.session.config().style_dim);
  if (!std::all_of(v.begin(), v.end(), [](float x) { return std::isfinite(x); })) {
    c.left_out.push_back({info.id, "the style vector is not finite"});
    return;
  }
  c.values.insert(c.values.end(), v.begin(), v.end());
  c.rows.push_back(row);
}

// The style vectors: each item is read once and given to every checkpoint.
// Returns the items whose audio could not be read.
std::vector<SkippedItem> style_vectors(const Selection& sel, std::vector<CheckpointStyles>& cks) {
  std::vector<SkippedItem> unreadable;
  Progress progress("styles", static_cast<std::int64_t>(sel.items.size()), "item");
  for (std::size_t i = 0; i < sel.items.size(); ++i) {
    throw_if_interrupted("styles");
    const SampleInfo& info = sel.items[i];
    SpeechAudio audio;
    try {
      const Sample s = sel.ds->load(info);
      TB_CHECK(!s.audio.samples.empty(), DatasetError, "{}: no audio", info.id);
      audio = normalise_speech_audio(s.audio, info.id);
    } catch (const Interrupted&) {
      throw;
    } catch (const Error& e) {
      unreadable.push_back({info.id, e.what()});
      progress.tick();
      continue;
    }
    for (auto& c : cks) add_style_vector(c, audio, info, i);
    progress.tick();
  }
  progress.finish();
  // Nothing is written unless every checkpoint has vectors to map.
  for (const auto& c : cks) {
    if (!c.rows.empty()) continue;
    const SkippedItem& first = unreadable.empty() ? c.left_out.front() : unreadable.front();
    throw DatasetError(fmt::format("{}: no item of the selection gave a style vector ({} of {} left out; first: {}: {})",
                                   c.path.string(), unreadable.size() + c.left_out.size(), sel.items.size(),
                                   first.item, first.reason));
  }
  return unreadable;
}

// Labels over the whole selection, so that colours agree between panels.
struct Labels {
  Categories speakers, emotions;
  bool has_emotion = false;
};
Labels labels_of(const std::vector<SampleInfo>& items) {
  std::vector<std::string> subjects, emotions;
  Labels l;
  for (const auto& s : items) {
    subjects.push_back(s.subject);
    emotions.push_back(s.emotion.empty() ? "(none)" : s.emotion);
    l.has_emotion = l.has_emotion || !s.emotion.empty();
  }
  l.speakers = categories_of(subjects);
  l.emotions = categories_of(emotions);
  return l;
}

// Per item: its id, subject, emotion, map position and style vector.
json items_json(const CheckpointStyles& c, const Selection& sel, const TsneResult& map, int d) {
  json items = json::array();
  for (std::size_t r = 0; r < c.rows.size(); ++r) {
    const SampleInfo& info = sel.items[c.rows[r]];
    json style = json::array();
    for (int j = 0; j < d; ++j) style.push_back(short_float(c.values[r * d + j]));
    json item = {{"id", info.id}, {"subject", info.subject}};
    if (!info.emotion.empty()) item["emotion"] = info.emotion;
    item["tsne"] = {map.xy[2 * r], map.xy[2 * r + 1]};
    item["style"] = std::move(style);
    items.push_back(std::move(item));
  }
  return items;
}

// The panels of every checkpoint, by speaker and by emotion.
struct Panels {
  std::vector<ScatterPanel> speaker, emotion;
};

void add_panels(Panels& panels, const CheckpointStyles& c, const TsneResult& map, const json& silhouette,
                const Labels& labels, const std::vector<int>& spk, const std::vector<int>& emo) {
  ScatterPanel panel;
  for (std::size_t r = 0; r < c.rows.size(); ++r) {
    panel.x.push_back(map.xy[2 * r]);
    panel.y.push_back(map.xy[2 * r + 1]);
  }
  panel.title = fmt::format("{}  s = {}", c.label, format_score(silhouette["speaker"]["style_space"], 2));
  panel.category = spk;
  panel.category_names = labels.speakers.names;
  panels.speaker.push_back(panel);
  panel.title = fmt::format("{}  s = {}", c.label, format_score(silhouette["emotion"]["style_space"], 2));
  panel.category = emo;
  panel.category_names = labels.emotions.names;
  panels.emotion.push_back(std::move(panel));
}

// Checkpoint k's t-SNE map, silhouettes and vectors file (styles_<k>.npy);
// its panels added; returns its record for styles.json.
json map_checkpoint(std::size_t k, const CheckpointStyles& c, const Selection& sel, const Labels& labels,
                    const StylesOptions& o, Panels& panels, std::vector<std::string>& lines) {
  const int d = c.session.config().style_dim;
  const int n = static_cast<int>(c.rows.size());
  throw_if_interrupted("styles");
  std::fprintf(stderr, "styles: t-SNE of %d style vectors of %s\n", n, c.label.c_str());
  const std::vector<double> points(c.values.begin(), c.values.end());
  const TsneResult map = tsne(points, n, d, o.tsne);
  std::vector<int> spk, emo;
  for (std::size_t r : c.rows) {
    spk.push_back(labels.speakers.index[r]);
    emo.push_back(labels.emotions.index[r]);
  }
  const json silhouette = {
      {"speaker", silhouette_entry(points, d, map.xy, spk, "speaker", "")},
      {"emotion", silhouette_entry(points, d, map.xy, emo, "emotion",
                                   labels.has_emotion ? "" : fmt::format("the {} corpus has no emotion labels", sel.layout))}};
  const std::string npy = fmt::format("styles_{}.npy", k + 1);
  write_npy(o.out / npy, c.values.data(), {n, d});
  lines.push_back(fmt::format("{}: {} style vectors of {} values, {}", (o.out / npy).string(), n, d, c.path.string()));
  json left_out = json::array();
  for (const auto& s : c.left_out) left_out.push_back({{"id", s.item}, {"reason", s.reason}});
  const json& training = c.session.training();
  json record = {{"checkpoint", c.path.string()},
                 {"xxh3", digest_file(c.path).hex()},
                 {"label", c.label},
                 {"stage", c.stage},
                 {"training", training.empty() ? json(nullptr)
                                               : json{{"status", training.value("status", "")},
                                                      {"step", training.value("step", 0)}}},
                 {"config", c.session.config().name},
                 {"style_dim", d},
                 {"count", n},
                 {"vectors_file", npy},
                 {"left_out", left_out},
                 {"tsne",
                  {{"perplexity_used", map.perplexity_used},
                   {"learning_rate_used", map.learning_rate_used},
                   {"kl_divergence", map.kl_divergence},
                   {"iterations", map.iterations},
                   {"uncalibrated_rows", map.uncalibrated_rows}}},
                 {"silhouette", silhouette},
                 {"items", items_json(c, sel, map, d)}};
  add_panels(panels, c, map, silhouette, labels, spk, emo);
  return record;
}

// The image's title: the longest of these that fits its width (text advance
// 12 px at the default scale). With the panels' scores, the note that s is the
// silhouette in the style space.
std::string image_title(const std::string& by, bool scores, const std::string& what, std::size_t panels) {
  const std::string base = "t-SNE of style vectors by " + by;
  const std::string note = "s: silhouette in style space";
  const std::size_t fits = (static_cast<std::size_t>(kPanelPx) * panels - 24) / 12;
  const std::vector<std::string> titles =
      scores ? std::vector<std::string>{fmt::format("{} ({}; {})", base, what, note),
                                        fmt::format("{} ({})", base, note), fmt::format("t-SNE by {}; {}", by, note)}
             : std::vector<std::string>{fmt::format("{} ({})", base, what)};
  for (const std::string& t : titles)
    if (t.size() <= fits) return t;
  return base;
}

// styles_speaker.png and (with emotions) styles_emotion.png; returns the outputs' names.
json write_images(Panels& panels, const std::vector<CheckpointStyles>& cks, const Labels& labels,
                  const std::string& what, const fs::path& out, std::vector<std::string>& lines) {
  const bool speaker_scores = even_titles(panels.speaker, cks);
  const bool emotion_scores = even_titles(panels.emotion, cks);
  const fs::path speaker_png = out / "styles_speaker.png";
  write_png(speaker_png, draw_scatter_panels(panels.speaker, kPanelPx, image_title("speaker", speaker_scores, what, cks.size())));
  lines.push_back(
      fmt::format("{}: {} panel(s), {} speakers", speaker_png.string(), cks.size(), labels.speakers.names.size()));
  json outputs = json::array({speaker_png.filename().string()});
  if (labels.has_emotion) {
    const fs::path emotion_png = out / "styles_emotion.png";
    write_png(emotion_png,
              draw_scatter_panels(panels.emotion, kPanelPx, image_title("emotion", emotion_scores, what, cks.size())));
    lines.push_back(
        fmt::format("{}: {} panel(s), {} emotions", emotion_png.string(), cks.size(), labels.emotions.names.size()));
    outputs.push_back(emotion_png.filename().string());
  }
  for (std::size_t k = 0; k < cks.size(); ++k) outputs.push_back(fmt::format("styles_{}.npy", k + 1));
  return outputs;
}

json tsne_options_json(const TsneOptions& t) {
  return {{"method", "exact t-SNE (metrics/embedding.h)"},
          {"perplexity", t.perplexity},
          {"iterations", t.iterations},
          {"learning_rate", "auto: max(n / early_exaggeration / 4, 50), as sklearn"},
          {"early_exaggeration", t.early_exaggeration},
          {"exaggeration_iterations", t.exaggeration_iterations},
          {"seed", t.seed}};
}

}  // namespace

void StylesOptions::check() const {
  TB_CHECK(!checkpoints.empty(), ConfigError, "styles: give a checkpoint (once, or twice to compare two)");
  TB_CHECK(static_cast<int>(checkpoints.size()) <= kMaxCheckpoints, ConfigError,
           "styles: {} checkpoints given; styles compares at most {} (e.g. Stage I, then Stage II)",
           checkpoints.size(), kMaxCheckpoints);
  TB_CHECK(max_points >= 2 && max_points <= 5000, ConfigError, "styles: max_points {} is outside [2, 5000]",
           max_points);
  TB_CHECK(threads >= 1 && threads <= 64, ConfigError, "styles: threads {} is outside [1, 64]", threads);
  TB_CHECK(!out.empty(), ConfigError, "styles: no output folder");
  tsne.check();
}

StylesResult run_styles_pipeline(const StylesOptions& o) {
  o.check();
  const Selection sel = select_items(o);
  std::vector<CheckpointStyles> cks = open_checkpoints(o);
  const std::vector<SkippedItem> unreadable = style_vectors(sel, cks);
  const Labels labels = labels_of(sel.items);

  StylesResult result;
  fs::create_directories(o.out);
  Panels panels;
  json ck_records = json::array();
  for (std::size_t k = 0; k < cks.size(); ++k)
    ck_records.push_back(map_checkpoint(k, cks[k], sel, labels, o, panels, result.lines));
  const std::string what = !o.part ? fmt::format("all parts of {}", sel.split_name)
                                       : fmt::format("{} part of {}", sel.part_text, sel.split_name);
  const json outputs = write_images(panels, cks, labels, what, o.out, result.lines);

  json unreadable_json = json::array();
  for (const auto& s : unreadable) unreadable_json.push_back({{"id", s.item}, {"reason", s.reason}});
  result.record = {
      {"format", "talkbench-styles-1"},
      {"provenance", Provenance::capture(o.command, o.seed).to_json()},
      {"dataset",
       {{"dir", sel.dir}, {"layout", sel.layout}, {"listed", sel.ds->list().size()},
        {"skipped_by_loader", sel.ds->skipped().size()}}},
      {"split", sel.split_name},
      {"part", sel.part_text},
      {"counts", {{"selected", sel.selected}, {"used", sel.items.size()}, {"unreadable", unreadable.size()}}},
      {"subsampled", sel.subsample},
      {"left_out", unreadable_json},
      {"speakers", labels.speakers.names},
      {"emotions", labels.has_emotion ? json(labels.emotions.names) : json::array()},
      {"tsne_options", tsne_options_json(o.tsne)},
      {"silhouette_note",
       "silhouette scores (Rousseeuw 1987, Euclidean): style_space in the checkpoint's style_dim space, tsne in its "
       "2-D map"},
      {"threads", o.threads},
      {"outputs", outputs},
      {"checkpoints", ck_records}};
  const fs::path json_path = o.out / "styles.json";
  write_file_atomic(json_path, styles_json_text(result.record));
  std::string summary;
  for (const auto& c : ck_records)
    summary += fmt::format("; {}: silhouette by speaker {} (style space) / {} (t-SNE)", c["label"].get<std::string>(),
                           format_score(c["silhouette"]["speaker"]["style_space"]),
                           format_score(c["silhouette"]["speaker"]["tsne"]));
  result.lines.push_back(fmt::format("{}: {} items ({}; {} unreadable){}", json_path.string(), sel.items.size(), what,
                                     unreadable.size(), summary));
  return result;
}

}  // namespace tb
