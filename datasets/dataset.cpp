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
bool is_esd_speaker(const std::string& name) {
  return name.size() == 4 &&
         std::all_of(name.begin(), name.end(), [](char c) { return std::isdigit(static_cast<unsigned char>(c)); });
}

// Signatures by presence: a FIFO named data_verts.npy makes the folder
// vocaset-original, whose loader then refuses it in one line.
bool holds_vocaset_original(const fs::path& root) {
  return is_present(root / "data_verts.npy") && is_present(root / "subj_seq_to_idx.pkl");
}

// vertices_npy/*.npy named as VOCAset ids and as BIWI ids: the folder is the
// layout with more of them (VOCAset on a tie).
struct ProcessedIds {
  int vocaset = 0;
  int biwi = 0;
};
ProcessedIds processed_ids(const fs::path& root) {
  ProcessedIds n;
  if (!is_dir(root / "vertices_npy")) return n;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(root / "vertices_npy", ec)) {
    const std::string stem = e.path().stem().string();
    if (e.path().extension() != ".npy") continue;
    if (parse_vocaset_id(stem))
      ++n.vocaset;
    else if (parse_biwi_id(stem))
      ++n.biwi;
  }
  return n;
}
bool holds_vocaset(const fs::path& root) {
  const ProcessedIds n = processed_ids(root);
  return n.vocaset > 0 && n.vocaset >= n.biwi;
}
bool holds_biwi(const fs::path& root) {
  const ProcessedIds n = processed_ids(root);
  return n.biwi > n.vocaset;
}
bool holds_biwi_raw(const fs::path& root) {
  return is_dir(root / "faces") && (is_dir(root / "rigid_scans") || is_dir(root / "audio"));
}
bool holds_esd(const fs::path& root) {
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(root, ec)) {
    const std::string name = e.path().filename().string();
    if (e.is_directory(ec) && is_esd_speaker(name) && is_present(e.path() / (name + ".txt"))) return true;
  }
  return false;
}
bool holds_ljspeech(const fs::path& root) { return is_present(root / "metadata.csv") && is_dir(root / "wavs"); }

fs::path processed_wav(const fs::path& root, const SampleInfo& info) { return root / "wav" / (info.id + ".wav"); }
fs::path esd_wav(const fs::path& root, const SampleInfo& info) {
  fs::path p = root / info.subject / info.emotion;
  if (!info.part.empty()) p /= info.part;
  return p / (info.id + ".wav");
}
fs::path ljspeech_wav(const fs::path& root, const SampleInfo& info) { return root / "wavs" / (info.id + ".wav"); }

// The built-in rows, in detection order: name, loader, detect, signature, ids,
// default split, wav_path.
std::vector<LayoutEntry> builtin_layouts() {
  const std::string paper = "vocaset-paper-80-10-10";
  return {
      {"vocaset-original", make_vocaset_original, holds_vocaset_original, "data_verts.npy + subj_seq_to_idx.pkl",
       vocaset_sequence_id, parse_vocaset_id, paper, true, nullptr},
      {"vocaset", make_vocaset, holds_vocaset, "vertices_npy/<subject>_sentenceNN.npy", vocaset_sequence_id,
       parse_vocaset_id, paper, true, processed_wav},
      {"biwi", make_biwi, holds_biwi, "vertices_npy/<subj>_eNN.npy", biwi_sequence_id, parse_biwi_id, "", false,
       processed_wav},
      {"biwi-raw", make_biwi_raw, holds_biwi_raw, "faces/ + rigid_scans/ or audio/", biwi_sequence_id, parse_biwi_id,
       "", false, nullptr},
      {"esd", make_esd, holds_esd, "<spk>/<spk>.txt with a 4-digit speaker", nullptr, nullptr, "esd-default", false,
       esd_wav},
      {"ljspeech", make_ljspeech, holds_ljspeech, "metadata.csv + wavs/", nullptr, nullptr, "ljspeech-2k", false,
       ljspeech_wav},
  };
}

std::vector<std::string> names_of(const std::vector<LayoutEntry>& table) {
  std::vector<std::string> names;
  for (const auto& e : table) names.push_back(e.name);
  return names;
}
std::vector<LayoutEntry>& mutable_table() {
  static std::vector<LayoutEntry> kTable = builtin_layouts();
  return kTable;
}
std::vector<std::string>& mutable_names() {
  static std::vector<std::string> kNames = names_of(mutable_table());
  return kNames;
}
const LayoutEntry* row_of(const std::string& layout) {
  for (const LayoutEntry& e : mutable_table()) {
    if (e.name == layout) return &e;
  }
  return nullptr;
}
}  // namespace

std::string sequence_id(const std::string& layout, const std::string& subject, int sentence) {
  const LayoutEntry* row = row_of(layout);
  if (row != nullptr && row->sequence_id) return row->sequence_id(subject, sentence);
  std::vector<std::string> with_ids;
  for (const LayoutEntry& e : layout_table()) {
    if (e.sequence_id) with_ids.push_back(e.name);
  }
  const std::string last = with_ids.empty() ? "" : with_ids.back();
  if (!with_ids.empty()) with_ids.pop_back();
  throw ConfigError(fmt::format("sequence_id: layout '{}' has no (subject, sentence) ids; expected {}{}{}", layout,
                                join(with_ids, ", "), with_ids.empty() ? "" : " or ", last));
}

const std::vector<LayoutEntry>& layout_table() { return mutable_table(); }

const std::vector<std::string>& layout_names() { return mutable_names(); }

const LayoutEntry& find_layout(const std::string& layout) {
  check_layout_name(layout);
  return *row_of(layout);
}

void register_layout(LayoutEntry entry) {
  TB_CHECK(!entry.name.empty(), ConfigError, "register_layout: the layout needs a name");
  TB_CHECK(row_of(entry.name) == nullptr, ConfigError, "register_layout: layout '{}' is already in the table",
           entry.name);
  TB_CHECK(entry.make && entry.detect, ConfigError, "register_layout: layout '{}' needs make and detect", entry.name);
  mutable_table().push_back(std::move(entry));
  mutable_names() = names_of(mutable_table());
}

void unregister_layout(const std::string& name) {
  std::vector<LayoutEntry>& table = mutable_table();
  table.erase(std::remove_if(table.begin(), table.end(), [&](const LayoutEntry& e) { return e.name == name; }),
              table.end());
  mutable_names() = names_of(table);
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
  const LayoutEntry& row = find_layout(layout);
  std::error_code ec;
  if (!fs::is_directory(root, ec)) {
    throw DatasetError(fmt::format("{}: not a folder (opening it as {})", root.string(), layout));
  }
  return row.make(root, options);
}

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
  std::vector<std::string> looked_for;
  for (const LayoutEntry& e : layout_table()) {
    if (e.detect(root)) return e.name;
    looked_for.push_back(fmt::format("{} ({})", e.signature, e.name));
  }
  throw DatasetError(fmt::format("{}: no known dataset layout; looked for {}", root.string(), join(looked_for, ", ")));
}

}  // namespace tb
