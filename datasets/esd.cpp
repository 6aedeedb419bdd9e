// ESD (Emotional Speech Dataset), English speakers 0011-0020:
// <spk>/<spk>.txt (id TAB text TAB emotion, in UTF-16 with a BOM, UTF-8 or
// latin-1) and <spk>/<Emotion>/<part>/<id>.wav, part train|evaluation|test
// (a wav directly under <Emotion>/ has part ""). The folder names the emotion.

#include <algorithm>
#include <cctype>
#include <map>
#include <optional>
#include <system_error>
#include <unordered_map>

#include <fmt/format.h>

#include "core/error.h"
#include "core/input_file.h"
#include "core/strings.h"
#include "datasets/loader_common.h"

namespace tb {

namespace fs = std::filesystem;

namespace {

// ESD's txt files name some emotions in Chinese; compare them in English.
std::string emotion_key(const std::string& e) {
  static const std::pair<const char*, const char*> kChinese[] = {
      {"\u4e2d\u7acb", "neutral"}, {"\u751f\u6c14", "angry"}, {"\u5feb\u4e50", "happy"},
      {"\u4f24\u5fc3", "sad"}, {"\u60ca\u559c", "surprise"}};
  for (const auto& [zh, en] : kChinese) {
    if (e == zh) return en;
  }
  return ascii_lower(e);
}

class Esd final : public DatasetBase {
 public:
  Esd(const fs::path& root, const DatasetOptions& options) : DatasetBase("esd", root, options) {
    fps_ = 0.0;
    std::vector<fs::path> speakers;
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(root_, ec)) {
      const std::string name = e.path().filename().string();
      if (!e.is_directory(ec) || name.size() != 4 ||
          !std::all_of(name.begin(), name.end(), [](char c) { return c >= '0' && c <= '9'; }))
        continue;
      speakers.push_back(e.path());
    }
    std::sort(speakers.begin(), speakers.end());
    bool any = false;
    for (const fs::path& dir : speakers) {
      const int number = std::stoi(dir.filename().string());
      if (number < 11 || number > 20) {
        skip(dir.string(), "not an English speaker (ESD's English speakers are 0011-0020)");
        continue;
      }
      any = true;
      add_speaker(dir);
    }
    if (!any) throw DatasetError(fmt::format("{}: no ESD English speaker folder (0011-0020) found", root_.string()));
    finish_list();
  }

  Sample load(const SampleInfo& info) const override {
    check_listed(info);
    const Entry& entry = entries_.at(info.id);
    Sample s;
    s.info = info;
    s.transcript = entry.text;
    if (options_.load_audio) s.audio = read_wav(entry.wav);
    s.alignment = read_alignment(info.id, &s.alignment_error, &s.inputs);
    return s;
  }

  // The encoding each speaker's txt was read in ("0011" -> "utf-16le").
  const std::map<std::string, std::string>& encodings() const { return encodings_; }

 private:
  struct Line {
    std::string text;
    std::string emotion;
    bool used = false;
  };
  struct Entry {
    fs::path wav;
    std::string text;
  };

  void add_speaker(const fs::path& dir) {
    const std::string spk = dir.filename().string();
    const fs::path txt = dir / (spk + ".txt");
    std::error_code ec;
    if (!fs::exists(txt, ec)) return skip(dir.string(), fmt::format("missing {}", txt.string()));
    std::optional<std::map<std::string, Line>> lines = read_lines(spk, txt);
    if (!lines) return;
    // The wavs, by emotion folder.
    std::vector<fs::path> emotions;
    for (const auto& e : fs::directory_iterator(dir, ec)) {
      if (e.is_directory(ec)) emotions.push_back(e.path());
    }
    std::sort(emotions.begin(), emotions.end());
    for (const fs::path& edir : emotions) {
      for (const auto& [wav, part] : emotion_wavs(edir)) add_wav(spk, txt, edir.filename().string(), wav, part, *lines);
    }
    for (const auto& [id, line] : *lines) {
      if (!line.used) skip(id, fmt::format("listed in {} but no wav under {}/<Emotion>/", txt.string(), dir.string()));
    }
  }

  // The speaker's txt, by id; nullopt (the skip recorded) when it cannot be decoded.
  std::optional<std::map<std::string, Line>> read_lines(const std::string& spk, const fs::path& txt) {
    std::string text;
    try {
      std::string encoding;
      text = decode_text(read_input_text(txt), txt.string(), &encoding);
      encodings_[spk] = encoding;
    } catch (const Error& e) {
      skip(txt.string(), e.what());
      return std::nullopt;
    }
    std::map<std::string, Line> lines;
    const std::vector<std::string> text_lines = split_fields(text, '\n');
    for (std::size_t k = 0; k < text_lines.size(); ++k) {
      std::string line = text_lines[k];
      if (!line.empty() && line.back() == '\r') line.pop_back();
      if (trim_space(line).empty()) continue;
      const std::vector<std::string> fields = split_fields(line, '\t');
      const std::string where = fmt::format("{}:{}", txt.string(), k + 1);
      if (fields.size() != 3) {
        skip(where, fmt::format("expected 3 tab-separated fields (id, text, emotion), got {}", fields.size()));
        continue;
      }
      const std::string id(trim_space(fields[0]));
      if (id.empty() || id.rfind(spk + "_", 0) != 0) {
        skip(where, fmt::format("id '{}' does not start with '{}_'", id, spk));
        continue;
      }
      if (lines.count(id)) {
        skip(where, fmt::format("id {} listed twice; the first line is kept", id));
        continue;
      }
      lines[id] = Line{std::string(trim_space(fields[1])), std::string(trim_space(fields[2])), false};
    }
    return lines;
  }

  // The wavs of an emotion folder, sorted, with their part folder ("" for a
  // wav directly under it).
  static std::vector<std::pair<fs::path, std::string>> emotion_wavs(const fs::path& edir) {
    std::vector<std::pair<fs::path, std::string>> wavs;
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(edir, ec)) {
      if (e.is_directory(ec)) {
        const std::string part = e.path().filename().string();
        for (const auto& w : fs::directory_iterator(e.path(), ec)) {
          if (w.path().extension() == ".wav") wavs.emplace_back(w.path(), part);
        }
      } else if (e.path().extension() == ".wav") {
        wavs.emplace_back(e.path(), "");
      }
    }
    std::sort(wavs.begin(), wavs.end());
    return wavs;
  }

  // One wav: listed when its txt line is there, unused, and the file regular.
  void add_wav(const std::string& spk, const fs::path& txt, const std::string& emotion, const fs::path& wav,
               const std::string& part, std::map<std::string, Line>& lines) {
    const std::string id = wav.stem().string();
    auto it = lines.find(id);
    if (it == lines.end()) return skip(wav.string(), fmt::format("no line for {} in {}", id, txt.string()));
    if (it->second.used) return skip(wav.string(), fmt::format("{} has another wav already", id));
    it->second.used = true;
    if (const std::string problem = regular_file_problem(wav); !problem.empty()) return skip(wav.string(), problem);
    if (emotion_key(it->second.emotion) != emotion_key(emotion)) {
      note(id, fmt::format("{} says emotion '{}', the folder says '{}' (the folder is used)", txt.string(),
                           it->second.emotion, emotion));
    }
    SampleInfo info;
    info.id = id;
    info.subject = spk;
    info.sentence = id;
    info.sentence_number = trailing_number(id).value_or(0);
    info.emotion = emotion;
    info.part = part;
    list_.push_back(std::move(info));
    entries_[id] = Entry{wav, it->second.text};
  }

  std::unordered_map<std::string, Entry> entries_;
  std::map<std::string, std::string> encodings_;
};

}  // namespace

std::unique_ptr<Dataset> make_esd(const fs::path& root, const DatasetOptions& options) {
  return std::make_unique<Esd>(root, options);
}

}  // namespace tb
