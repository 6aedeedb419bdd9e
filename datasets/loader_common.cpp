#include "datasets/loader_common.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <set>
#include <system_error>

#include <fmt/format.h>

#include "core/atomic_file.h"
#include "core/error.h"
#include "datasets/formats/pickle.h"
#include "datasets/formats/textgrid.h"

namespace tb {

namespace fs = std::filesystem;

bool is_dir(const fs::path& p) {
  std::error_code ec;
  return fs::is_directory(p, ec);
}
bool is_file(const fs::path& p) {
  std::error_code ec;
  return fs::is_regular_file(p, ec);
}

namespace {
std::uint32_t get_u32(const unsigned char* p, bool big) {
  return big ? (std::uint32_t(p[0]) << 24) | (std::uint32_t(p[1]) << 16) | (std::uint32_t(p[2]) << 8) | p[3]
             : (std::uint32_t(p[3]) << 24) | (std::uint32_t(p[2]) << 16) | (std::uint32_t(p[1]) << 8) | p[0];
}
std::uint16_t get_u16(const unsigned char* p, bool big) {
  return big ? static_cast<std::uint16_t>((p[0] << 8) | p[1]) : static_cast<std::uint16_t>((p[1] << 8) | p[0]);
}
}  // namespace

WavInfo read_wav_info(const fs::path& path) {
  const std::string file = path.string();
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(fmt::format("{}: cannot open for reading", file));
  std::error_code ec;
  const auto file_size = static_cast<std::int64_t>(fs::file_size(path, ec));
  if (ec) throw IoError(fmt::format("{}: cannot stat: {}", file, ec.message()));
  unsigned char head[12];
  in.read(reinterpret_cast<char*>(head), 12);
  if (in.gcount() != 12) throw format_error(file, "byte 0", "expected a 12-byte RIFF header, the file is shorter");
  bool big = false;
  if (std::memcmp(head, "RIFX", 4) == 0) big = true;
  else if (std::memcmp(head, "RIFF", 4) != 0)
    throw format_error(file, "byte 0", "expected 'RIFF' or 'RIFX'");
  if (std::memcmp(head + 8, "WAVE", 4) != 0) throw format_error(file, "byte 8", "expected 'WAVE'");
  WavInfo info;
  bool have_fmt = false;
  std::int64_t offset = 12;
  int block_align = 0;
  for (int chunks = 0; chunks < 10000 && offset + 8 <= file_size; ++chunks) {
    unsigned char ch[8];
    in.seekg(offset);
    in.read(reinterpret_cast<char*>(ch), 8);
    if (in.gcount() != 8) break;
    const std::int64_t size = get_u32(ch + 4, big);
    const std::string where = fmt::format("byte {}", offset);
    if (std::memcmp(ch, "fmt ", 4) == 0) {
      if (size < 16) throw format_error(file, where, fmt::format("expected a fmt chunk of >= 16 bytes, got {}", size));
      unsigned char f[16];
      in.read(reinterpret_cast<char*>(f), 16);
      if (in.gcount() != 16) throw format_error(file, where, "fmt chunk truncated");
      info.channels = get_u16(f + 2, big);
      info.sample_rate_hz = static_cast<int>(get_u32(f + 4, big));
      block_align = get_u16(f + 12, big);
      info.bits_per_sample = get_u16(f + 14, big);
      if (info.channels <= 0 || info.sample_rate_hz <= 0 || block_align <= 0)
        throw format_error(file, where,
                           fmt::format("expected positive channels, rate and block size, got {}, {}, {}",
                                       info.channels, info.sample_rate_hz, block_align));
      have_fmt = true;
    } else if (std::memcmp(ch, "data", 4) == 0) {
      if (!have_fmt) throw format_error(file, where, "data chunk before the fmt chunk");
      const std::int64_t available = file_size - (offset + 8);
      const std::int64_t bytes = std::min<std::int64_t>(size, available);
      info.frames = bytes / block_align;
      return info;
    }
    offset += 8 + size + (size & 1);
  }
  throw format_error(file, "", have_fmt ? "expected a 'data' chunk, found none" : "expected a 'fmt ' chunk, found none");
}

namespace {
// UTF-16 after a BOM of `base` bytes to UTF-8; a problem is named by its byte in the file.
std::string decode_utf16(std::string_view b, bool big, const std::string& name, std::size_t base) {
  Utf16Text t = utf16_to_utf8(b, big);
  if (t.ok()) return std::move(t.utf8);
  const char* what = t.problem == Utf16Problem::kOddLength     ? "UTF-16 text of odd length"
                     : t.problem == Utf16Problem::kUnpairedHigh ? "UTF-16 high surrogate without its pair"
                                                                : "UTF-16 low surrogate without its pair";
  throw format_error(name, fmt::format("byte {}", base + t.problem_byte), what);
}
}  // namespace

std::string decode_text(std::string_view bytes, const std::string& name, std::string* encoding) {
  auto set = [&](const char* e) {
    if (encoding) *encoding = e;
  };
  if (bytes.size() >= 2 && static_cast<unsigned char>(bytes[0]) == 0xFF && static_cast<unsigned char>(bytes[1]) == 0xFE) {
    set("utf-16le");
    return decode_utf16(bytes.substr(2), false, name, 2);
  }
  if (bytes.size() >= 2 && static_cast<unsigned char>(bytes[0]) == 0xFE && static_cast<unsigned char>(bytes[1]) == 0xFF) {
    set("utf-16be");
    return decode_utf16(bytes.substr(2), true, name, 2);
  }
  if (bytes.size() >= 3 && bytes.substr(0, 3) == "\xEF\xBB\xBF") bytes.remove_prefix(3);
  if (is_valid_utf8(bytes)) {
    set("utf-8");
    return std::string(bytes);
  }
  set("latin-1");
  return latin1_to_utf8(bytes);
}

std::optional<int> trailing_number(std::string_view s) {
  std::size_t i = s.size();
  while (i > 0 && s[i - 1] >= '0' && s[i - 1] <= '9') --i;
  if (i == s.size() || s.size() - i > 9) return std::nullopt;
  int v = 0;
  for (std::size_t k = i; k < s.size(); ++k) v = v * 10 + (s[k] - '0');
  return v;
}

// Per-vertex count of an array shaped (T, 3V) or (T, V, 3); -1 otherwise.
std::int64_t vertices_of_shape(const std::vector<std::int64_t>& shape) {
  if (shape.size() == 2 && shape[1] % 3 == 0) return shape[1] / 3;
  if (shape.size() == 3 && shape[2] == 3) return shape[1];
  return -1;
}

// templates.pkl: {subject: (V, 3) array}; subjects whose entry is not a
// (V, 3) array are recorded as skipped.
std::map<std::string, std::vector<float>> read_templates(const fs::path& path, std::int64_t vertices,
                                                         std::vector<SkippedItem>& skipped, FileDigest* digest) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw DatasetError(fmt::format("{}: missing (the subjects' templates)", path.string()));
  const Pickle p = read_pickle(path, digest);
  std::map<std::string, std::vector<float>> out;
  for (const auto& [key, value] : p.value.dict()) {
    const std::string subject = key.key_string();
    if (!value.is_array()) {
      skipped.push_back({path.string() + ":" + subject, fmt::format("template is a {}, expected an array", value.type_name())});
      continue;
    }
    const NdArray& a = value.array();
    if (a.element_count() != vertices * 3) {
      skipped.push_back({path.string() + ":" + subject,
                         fmt::format("template has {} values, expected {} x 3", a.element_count(), vertices)});
      continue;
    }
    out[subject] = a.to_vector<float>();
  }
  return out;
}

DatasetBase::DatasetBase(std::string layout, fs::path root, DatasetOptions options)
    : layout_(std::move(layout)), root_(std::move(root)), options_(std::move(options)) {
  options_.check();
  if (options_.alignments_dir.empty()) options_.alignments_dir = root_ / "alignments";
}

void DatasetBase::set_rates(double native_fps, double default_fps) {
  const double want = options_.fps == 0.0 ? default_fps : options_.fps;
  if (want == native_fps) {
    step_ = 1;
    fps_ = native_fps;
    return;
  }
  const double ratio = native_fps / want;
  const double rounded = std::round(ratio);
  TB_CHECK(want < native_fps && std::abs(ratio - rounded) < 1e-9, ConfigError,
           "DatasetOptions.fps: {} is not {} fps divided by a whole number (layout {})", want, native_fps, layout_);
  step_ = static_cast<std::int64_t>(rounded);
  fps_ = native_fps / static_cast<double>(step_);
}

void DatasetBase::finish_list() {
  std::sort(list_.begin(), list_.end(), [](const SampleInfo& a, const SampleInfo& b) {
    if (a.subject != b.subject) return a.subject < b.subject;
    if (a.sentence_number != b.sentence_number) return a.sentence_number < b.sentence_number;
    if (a.sentence != b.sentence) return a.sentence < b.sentence;
    return a.id < b.id;
  });
  std::vector<SampleInfo> unique;
  unique.reserve(list_.size());
  std::set<std::string> seen;
  for (auto& info : list_) {
    if (!seen.insert(info.id).second) {
      skip(info.id, "duplicate sample id; the first one is kept");
      continue;
    }
    unique.push_back(std::move(info));
  }
  list_ = std::move(unique);
  index_.clear();
  for (std::size_t i = 0; i < list_.size(); ++i) index_[list_[i].id] = i;
}

std::string DatasetBase::duration_problem(double vertices_s, double audio_s) const {
  if (options_.max_length_mismatch_s < 0) return "";
  if (std::abs(vertices_s - audio_s) <= options_.max_length_mismatch_s) return "";
  return fmt::format("length mismatch: vertices {:.3f} s, audio {:.3f} s (tolerance {} s)", vertices_s, audio_s,
                     options_.max_length_mismatch_s);
}

std::string DatasetBase::wav_problem(const fs::path& wav, const std::string& looked_for, double vertices_s) const {
  if (wav.empty() || !is_file(wav)) return fmt::format("missing wav {}", wav.empty() ? looked_for : wav.string());
  WavInfo w;
  try {
    w = read_wav_info(wav);
  } catch (const Error& e) {
    return fmt::format("unreadable wav: {}", e.what());
  }
  return duration_problem(vertices_s, w.duration_s());
}

bool DatasetBase::keep_despite_audio(const std::string& id, const std::string& item, const std::string& problem,
                                     bool wav_missing) {
  if (problem.empty()) return true;
  if (options_.load_audio) {
    skip(item, problem, id);
    return false;
  }
  if (!wav_missing) note(item, problem + " (kept: the audio is not read)");
  return true;
}

std::optional<Alignment> DatasetBase::read_alignment(const std::string& id, std::string* error,
                                                    FileDigests* inputs) const {
  const fs::path p = options_.alignments_dir / (id + ".TextGrid");
  std::error_code ec;
  if (!fs::is_regular_file(p, ec)) return std::nullopt;
  try {
    FileDigest d;
    const std::string bytes = read_file(p, &d);
    if (inputs) inputs->push_back(d);
    return to_alignment(parse_textgrid(bytes, p.string()), p.string());
  } catch (const Error& e) {
    if (error) *error = e.what();
    return std::nullopt;
  }
}

void DatasetBase::check_listed(const SampleInfo& info) const {
  if (index_.count(info.id)) return;
  for (const SkippedItem& s : skipped_) {
    if (s.item == info.id || s.item.find(info.id) != std::string::npos) {
      throw DatasetError(fmt::format("{}: sample '{}' was skipped: {}", root_.string(), info.id, s.reason));
    }
  }
  throw DatasetError(fmt::format("{}: sample '{}' is not in this {} dataset", root_.string(), info.id, layout_));
}

}  // namespace tb
