#include "datasets/dataset.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <system_error>

#include <fmt/format.h>

#include "core/error.h"
#include "core/strings.h"
#include "datasets/loader_common.h"

namespace tb {

namespace fs = std::filesystem;

void DatasetOptions::check() const {
  TB_CHECK(std::isfinite(fps) && fps >= 0.0, ConfigError,
           "DatasetOptions.fps: expected 0 (the layout's default) or a positive rate, got {}", fps);
  TB_CHECK(!normalisation.empty(), ConfigError, "DatasetOptions.normalisation: must not be empty");
  TB_CHECK(!std::isnan(max_length_mismatch_s), ConfigError,
           "DatasetOptions.max_length_mismatch_s: must be a number");
}

std::string vocaset_sequence_id(const std::string& subject, int sentence) {
  TB_CHECK(sentence >= 0, ConfigError, "vocaset_sequence_id: sentence must be >= 0, got {}", sentence);
  return fmt::format("{}_sentence{:02d}", subject, sentence);
}

std::string biwi_sequence_id(const std::string& subject, int sentence) {
  TB_CHECK(sentence >= 0, ConfigError, "biwi_sequence_id: sentence must be >= 0, got {}", sentence);
  return fmt::format("{}_e{:02d}", subject, sentence);
}

std::string sequence_id(const std::string& layout, const std::string& subject, int sentence) {
  if (layout == "vocaset" || layout == "vocaset-original") return vocaset_sequence_id(subject, sentence);
  if (layout == "biwi" || layout == "biwi-raw") return biwi_sequence_id(subject, sentence);
  throw ConfigError(fmt::format("sequence_id: layout '{}' has no (subject, sentence) ids; expected "
                                "vocaset, vocaset-original, biwi or biwi-raw",
                                layout));
}

namespace {
std::optional<SequenceName> parse_id(const std::string& id, const std::string& marker,
                                     const std::string& prefix) {
  const std::size_t at = id.rfind(marker);
  if (at == std::string::npos || at == 0) return std::nullopt;
  const std::string digits = id.substr(at + marker.size());
  if (digits.empty() || digits.size() > 6) return std::nullopt;
  for (char c : digits) {
    if (!std::isdigit(static_cast<unsigned char>(c))) return std::nullopt;
  }
  SequenceName n;
  n.subject = id.substr(0, at);
  n.sentence = prefix + digits;
  n.number = std::stoi(digits);
  return n;
}
}  // namespace

std::optional<SequenceName> parse_vocaset_id(const std::string& id) {
  return parse_id(id, "_sentence", "sentence");
}

std::optional<SequenceName> parse_biwi_id(const std::string& id) { return parse_id(id, "_e", "e"); }

namespace {
// The layouts: one entry each, its name and its loader's factory, in
// detection order. A new layout is its loader file and one line here (and its
// signature in detect_layout).
struct LayoutEntry {
  const char* name;
  std::unique_ptr<Dataset> (*make)(const fs::path& root, const DatasetOptions& options);
};
const std::vector<LayoutEntry>& layout_table() {
  static const std::vector<LayoutEntry> kLayouts = {
      {"vocaset-original", make_vocaset_original}, {"vocaset", make_vocaset}, {"biwi", make_biwi},
      {"biwi-raw", make_biwi_raw},                 {"esd", make_esd},         {"ljspeech", make_ljspeech},
  };
  return kLayouts;
}
}  // namespace

const std::vector<std::string>& layout_names() {
  static const std::vector<std::string> kNames = [] {
    std::vector<std::string> names;
    for (const auto& e : layout_table()) names.push_back(e.name);
    return names;
  }();
  return kNames;
}

void check_layout_name(const std::string& layout) {
  const std::vector<std::string>& names = layout_names();
  if (std::find(names.begin(), names.end(), layout) != names.end()) return;
  const std::vector<std::string> near = closest_names(layout, names, 1);
  throw ConfigError(fmt::format("unknown layout '{}'{}; known layouts: {}", printable_utf8(layout),
                                near.empty() ? "" : fmt::format(" (did you mean {}?)", near.front()),
                                join(names, ", ")));
}

std::unique_ptr<Dataset> open_dataset(const std::string& layout, const fs::path& root,
                                      const DatasetOptions& options) {
  options.check();
  check_layout_name(layout);
  const auto& table = layout_table();
  const auto it = std::find_if(table.begin(), table.end(), [&](const LayoutEntry& e) { return layout == e.name; });
  std::error_code ec;
  if (!fs::is_directory(root, ec)) {
    throw DatasetError(fmt::format("{}: not a folder (opening it as {})", root.string(), layout));
  }
  return it->make(root, options);
}

namespace {
bool is_esd_speaker(const std::string& name) {
  return name.size() == 4 && std::all_of(name.begin(), name.end(), [](char c) { return std::isdigit(static_cast<unsigned char>(c)); });
}
}  // namespace

DatasetSpec parse_dataset_spec(const std::string& text) {
  const auto colon = text.find(':');
  if (colon != std::string::npos && colon > 0 && text.find('/') > colon) {
    DatasetSpec spec{text.substr(0, colon), text.substr(colon + 1)};
    check_layout_name(spec.layout);  // a typo is one line before any work, in every command
    return spec;
  }
  return {"", text};
}

std::string resolved_layout(const DatasetSpec& spec) {
  return spec.layout.empty() ? detect_layout(spec.dir) : spec.layout;
}

std::unique_ptr<Dataset> open_dataset(const DatasetSpec& spec, const DatasetOptions& options) {
  return open_dataset(resolved_layout(spec), spec.dir, options);
}

std::string detect_layout(const fs::path& root) {
  if (!is_dir(root)) throw DatasetError(fmt::format("{}: not a folder", root.string()));
  // Signatures by presence: a FIFO named data_verts.npy makes the folder
  // vocaset-original, whose loader then refuses it in one line.
  if (is_present(root / "data_verts.npy") && is_present(root / "subj_seq_to_idx.pkl")) return "vocaset-original";
  if (is_dir(root / "vertices_npy")) {
    int vocaset = 0;
    int biwi = 0;
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(root / "vertices_npy", ec)) {
      const std::string stem = e.path().stem().string();
      if (e.path().extension() != ".npy") continue;
      if (parse_vocaset_id(stem)) ++vocaset;
      else if (parse_biwi_id(stem)) ++biwi;
    }
    if (vocaset > 0 && vocaset >= biwi) return "vocaset";
    if (biwi > 0) return "biwi";
  }
  if (is_dir(root / "faces") && (is_dir(root / "rigid_scans") || is_dir(root / "audio"))) return "biwi-raw";
  if (is_present(root / "metadata.csv") && is_dir(root / "wavs")) return "ljspeech";
  {
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(root, ec)) {
      const std::string name = e.path().filename().string();
      if (e.is_directory(ec) && is_esd_speaker(name) && is_present(e.path() / (name + ".txt"))) return "esd";
    }
  }
  throw DatasetError(fmt::format(
      "{}: no known dataset layout; looked for data_verts.npy + subj_seq_to_idx.pkl (vocaset-original), "
      "vertices_npy/<subject>_sentenceNN.npy (vocaset), vertices_npy/<subj>_eNN.npy (biwi), "
      "faces/ + rigid_scans/ or audio/ (biwi-raw), metadata.csv + wavs/ (ljspeech), "
      "<spk>/<spk>.txt with a 4-digit speaker (esd)",
      root.string()));
}

}  // namespace tb
