#include "speech/align_dataset.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>

#include <fmt/format.h>

#include "core/atomic_file.h"
#include "core/input_file.h"
#include "core/interrupt.h"
#include "core/json_text.h"
#include "core/progress.h"
#include "core/provenance.h"
#include "core/strings.h"
#include "datasets/dataset.h"
#include "datasets/formats/text_encoding.h"
#include "datasets/formats/textgrid.h"
#include "datasets/formats/wav.h"
#include "datasets/split.h"
#include "speech/audio.h"
#include "speech/g2p.h"

namespace tb {

std::vector<Pronunciation> pronunciations_of(const Alignment& alignment) {
  std::vector<Pronunciation> out;
  std::size_t p = 0;
  const auto& phones = alignment.phones;
  for (const Interval& w : alignment.words) {
    if (is_silence(w.label)) continue;
    Pronunciation pr;
    pr.word = w.label;
    while (p < phones.size() && phones[p].centre_s() < w.start_s) ++p;
    for (; p < phones.size() && phones[p].centre_s() <= w.end_s; ++p) {
      if (!is_silence(phones[p].label)) pr.phones.push_back(phones[p].label);
    }
    out.push_back(std::move(pr));
  }
  return out;
}

std::vector<Pronunciation> pronunciations_of_text(const std::string& text, const std::string& name) {
  return g2p_nonempty(text, name);
}

namespace {

// A text file's bytes as UTF-8: UTF-16 by its BOM (or sniffed), else UTF-8 (a
// BOM dropped). Invalid UTF-8 is refused, as `--text` refuses it: read as
// latin-1 it would become words nobody said.
std::string decode_text_file(const std::filesystem::path& path) {
  const std::string bytes = read_file(path);
  const SniffedEncoding enc = sniff_text_encoding(bytes);
  const std::string_view body = std::string_view(bytes).substr(enc.bom_bytes);
  if (enc.encoding != TextEncoding::kUtf8) {
    const Utf16Text t = utf16_to_utf8(body, enc.encoding == TextEncoding::kUtf16Be);
    if (!t.ok()) {
      throw format_error(path.string(), fmt::format("byte {}", t.problem_byte + enc.bom_bytes), "malformed UTF-16");
    }
    return t.utf8;
  }
  const std::size_t bad = invalid_utf8_at(body);
  if (bad != std::string_view::npos) {
    const std::size_t from = bad >= 12 ? bad - 12 : 0;
    std::string context = printable_utf8(body.substr(from, 24));
    std::replace_if(
        context.begin(), context.end(), [](char ch) { return ch == '\n' || ch == '\r' || ch == '\t'; }, ' ');
    throw format_error(path.string(), fmt::format("byte {}", bad + enc.bom_bytes),
                       fmt::format("invalid UTF-8 in \"{}{}\" (a transcript is UTF-8, or UTF-16 with a BOM)",
                                   from > 0 ? "..." : "", context));
  }
  return std::string(body);
}

}  // namespace

std::string read_transcript(const std::filesystem::path& path) {
  std::string text = decode_text_file(path);
  for (char& c : text) {
    if (c == '\n' || c == '\r' || c == '\t') c = ' ';
  }
  const auto b = text.find_first_not_of(' ');
  const auto e = text.find_last_not_of(' ');
  return b == std::string::npos ? std::string() : text.substr(b, e - b + 1);
}

void write_alignment(const std::filesystem::path& path, const Alignment& alignment, double duration_s) {
  write_textgrid(path, from_alignment(alignment, duration_s));
}

bool is_valid_alignment(const std::filesystem::path& path, double duration_s, std::string* why) {
  auto fail = [&](std::string reason) {
    if (why != nullptr) *why = std::move(reason);
    return false;
  };
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) return fail("absent");
  try {
    const TextGrid grid = read_textgrid(path);
    const Alignment al = to_alignment(grid, path.string());
    if (al.phones.empty()) return fail("no phones");
    if (std::abs(grid.xmax - duration_s) > 0.01) {
      return fail(fmt::format("it spans {:.3f} s, the audio {:.3f} s", grid.xmax, duration_s));
    }
  } catch (const Error& e) {
    return fail(e.what());
  }
  return true;
}

TranscriptSource::TranscriptSource(const std::filesystem::path& path) : path_(path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) {
    folder_ = true;
    return;
  }
  TB_CHECK(std::filesystem::is_regular_file(path, ec), IoError, "{}: no such transcript folder or TSV file",
           path.string());
  const std::string text = decode_text_file(path);
  std::istringstream in(text);
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    const auto tab = line.find('\t');
    if (tab == std::string::npos)
      throw format_error(path.string(), fmt::format("line {}", n), "expected \"id TAB text\"");
    const std::string id = line.substr(0, tab);
    std::string t = line.substr(tab + 1);
    if (const auto tab2 = t.find('\t'); tab2 != std::string::npos) t = t.substr(0, tab2);  // ESD-like extra columns
    if (!tsv_.emplace(id, t).second) {
      throw format_error(path.string(), fmt::format("line {}", n), fmt::format("id \"{}\" appears twice", id));
    }
  }
}

std::string TranscriptSource::find(const std::string& id) const {
  if (path_.empty()) return "";
  if (!folder_) {
    const auto it = tsv_.find(id);
    return it == tsv_.end() ? std::string() : it->second;
  }
  for (const char* ext : {".txt", ".lab"}) {
    const std::filesystem::path p = path_ / (id + ext);
    std::error_code ec;
    if (std::filesystem::is_regular_file(p, ec)) return read_transcript(p);
  }
  return "";
}

}  // namespace tb

namespace tb {

void AlignFileOptions::check() const {
  const int given =
      static_cast<int>(!text.empty()) + static_cast<int>(!transcript.empty()) + static_cast<int>(!phones_from.empty());
  TB_CHECK(!audio.empty(), ConfigError, "AlignFileOptions::audio is empty");
  TB_CHECK(given == 1, ConfigError, "AlignFileOptions: give exactly one of text, transcript and phones_from ({} given)",
           given);
}

AlignFileResult align_file(const Aligner& aligner, const AlignFileOptions& options) {
  options.check();
  const std::string name = options.audio.string();
  std::vector<Pronunciation> words;
  if (!options.phones_from.empty()) {
    words = pronunciations_of(read_textgrid_alignment(options.phones_from));
  } else {
    const std::string text = options.text.empty() ? read_transcript(options.transcript) : options.text;
    words = pronunciations_of_text(text, options.text.empty() ? options.transcript.string() : name);
  }
  require_regular_file(options.audio);  // a FIFO would block libsndfile's open, /dev/zero never end
  const SpeechAudio audio = load_speech_audio(options.audio);
  AlignFileResult r;
  r.out = options.out.empty() ? std::filesystem::path(options.audio).replace_extension(".TextGrid") : options.out;
  r.duration_s = audio.duration_s();
  const auto t0 = std::chrono::steady_clock::now();
  r.alignment = aligner.align(audio.samples, words, name);
  r.align_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  write_alignment(r.out, r.alignment, r.duration_s);
  return r;
}

void AlignDatasetOptions::check() const {
  TB_CHECK(!root.empty(), ConfigError, "AlignDatasetOptions::root is empty");
  TB_CHECK(threads >= 1 && threads <= 64, ConfigError, "AlignDatasetOptions::threads: {} is outside [1, 64]", threads);
  aligner.check();
}

nlohmann::json AlignDatasetReport::to_json() const {
  nlohmann::json f = nlohmann::json::array();
  for (const AlignFailure& x : failures) f.push_back({{"id", x.id}, {"error", x.error}});
  return {{"layout", layout},
          {"out_dir", out_dir.string()},
          {"listed", listed},
          {"aligned", aligned},
          {"kept", kept},
          {"failed", failures.size()},
          {"no_transcript", no_transcript},
          {"skipped_by_loader", skipped_by_loader},
          {"audio_s", audio_s},
          {"wall_s", wall_s},
          {"failures", f}};
}

namespace {

enum class Outcome { kAligned, kKept, kFailed, kNoTranscript };

struct Result {
  Outcome outcome = Outcome::kFailed;
  std::string error;
  double audio_s = 0.0;
};

// The wav of a sample of a mesh layout that keeps it at a known path (the
// layout's row), so that it is read without load(), which reads the vertices
// too; "" otherwise: an audio-only layout's load() reads the wav and the
// transcript.
std::filesystem::path direct_wav(const Dataset& ds, const SampleInfo& info) {
  const LayoutEntry& row = find_layout(ds.layout());
  if (ds.fps() == 0.0 || !row.wav_path) return {};
  return row.wav_path(ds.root(), info);
}

class Job {
 public:
  Job(const AlignDatasetOptions& o, const Dataset& ds, const Aligner& aligner, const TranscriptSource& transcripts,
      std::filesystem::path out_dir)
      : o_(o), ds_(ds), aligner_(aligner), transcripts_(transcripts), out_dir_(std::move(out_dir)) {
    std::error_code ec;
    synthetic_ = std::filesystem::is_regular_file(ds.root() / "synth.json", ec);
  }

  Result run(const SampleInfo& info) const {
    Result r;
    const std::filesystem::path out = out_dir_ / (info.id + ".TextGrid");
    const std::filesystem::path wav = direct_wav(ds_, info);
    std::string name = wav.empty() ? (ds_.root() / info.id).string() : wav.string();
    if (!wav.empty()) require_regular_file(wav);  // before read_wav_info opens it: a FIFO would block
    // Resume: a valid file is kept (its duration from the wav header where there is one).
    if (!o_.force && !wav.empty()) {
      const double d = read_wav_info(wav).duration_s();
      if (is_valid_alignment(out, d)) {
        r.outcome = Outcome::kKept;
        return r;
      }
    }
    SpeechAudio audio;
    std::string transcript;
    if (!wav.empty()) {
      audio = load_speech_audio(wav);
    } else {
      const Sample s = ds_.load(info);
      audio = normalise_speech_audio(s.audio, name);
      transcript = s.transcript;
      if (!o_.force && is_valid_alignment(out, audio.duration_s())) {
        r.outcome = Outcome::kKept;
        return r;
      }
    }
    std::vector<Pronunciation> words;
    if (!o_.phones_from.empty()) {
      const std::filesystem::path tg = o_.phones_from / (info.id + ".TextGrid");
      words = pronunciations_of(read_textgrid_alignment(tg));
    } else {
      if (!transcripts_.empty()) transcript = transcripts_.find(info.id);
      if (transcript.empty() && synthetic_) transcript = synthetic_text(info.id);
      if (transcript.empty()) {
        r.outcome = Outcome::kNoTranscript;
        r.error = transcripts_.empty() ? "no transcript (give --transcripts)" : "no transcript in --transcripts";
        return r;
      }
      words = pronunciations_of_text(transcript, name);
    }
    const Alignment al = aligner_.align(audio.samples, words, name);
    write_alignment(out, al, audio.duration_s());
    r.outcome = Outcome::kAligned;
    r.audio_s = audio.duration_s();
    return r;
  }

 private:
  // The synthetic corpus keeps its texts only as the words of its own TextGrids.
  std::string synthetic_text(const std::string& id) const {
    const std::filesystem::path tg = ds_.root() / "alignments" / (id + ".TextGrid");
    std::error_code ec;
    if (!std::filesystem::is_regular_file(tg, ec)) return "";
    std::string text;
    for (const Interval& w : read_textgrid_alignment(tg).words) {
      if (is_silence(w.label)) continue;
      if (!text.empty()) text += ' ';
      text += w.label;
    }
    return text;
  }

  const AlignDatasetOptions& o_;
  const Dataset& ds_;
  const Aligner& aligner_;
  const TranscriptSource& transcripts_;
  std::filesystem::path out_dir_;
  bool synthetic_ = false;
};

// The samples to align: the dataset's, within the split when one is given
// (every part of it), and only `ids` when given.
std::vector<SampleInfo> items_to_align(const AlignDatasetOptions& options, const Dataset& ds) {
  std::vector<SampleInfo> items = ds.list();
  if (!options.split.empty()) {
    const Split split = load_split(options.split);
    std::set<std::string> ids;
    for (SplitPart part : {SplitPart::kTrain, SplitPart::kVal, SplitPart::kTest}) {
      for (const SampleInfo& s : select(ds, split, part)) ids.insert(s.id);
    }
    std::erase_if(items, [&](const SampleInfo& s) { return ids.count(s.id) == 0; });
  }
  if (!options.ids.empty()) {
    const std::set<std::string> only(options.ids.begin(), options.ids.end());
    std::erase_if(items, [&](const SampleInfo& s) { return only.count(s.id) == 0; });
  }
  return items;
}

// job.run of every item on `threads` threads (an exception is the item's
// failure), with progress; stops early on Ctrl-C (throw_if_interrupted).
std::vector<Result> run_jobs(const Job& job, const std::vector<SampleInfo>& items, int threads, bool show_progress,
                             const std::string& layout) {
  std::vector<Result> results(items.size());
  std::atomic<std::size_t> next{0};
  std::mutex progress_mutex;
  Progress progress("align " + layout, static_cast<std::int64_t>(items.size()), "files",
                    show_progress ? Progress::default_mode() : Progress::Mode::kOff, stderr);
  auto worker = [&] {
    for (std::size_t i = next++; i < items.size(); i = next++) {
      if (interrupted()) return;  // Ctrl-C: what was written stays; the same command resumes
      try {
        results[i] = job.run(items[i]);
      } catch (const std::exception& e) {
        results[i].outcome = Outcome::kFailed;
        results[i].error = e.what();
      }
      std::lock_guard<std::mutex> lock(progress_mutex);
      progress.tick();
    }
  };
  const int n_threads = static_cast<int>(
      std::min<std::size_t>(static_cast<std::size_t>(threads), std::max<std::size_t>(items.size(), 1)));
  std::vector<std::thread> pool;
  for (int t = 1; t < n_threads; ++t) pool.emplace_back(worker);
  worker();
  for (std::thread& t : pool) t.join();
  progress.finish();
  throw_if_interrupted("align");
  return results;
}

// The outcomes counted into `report`, the failures named.
void tally(const std::vector<SampleInfo>& items, const std::vector<Result>& results, AlignDatasetReport& report) {
  for (std::size_t i = 0; i < items.size(); ++i) {
    const Result& r = results[i];
    switch (r.outcome) {
      case Outcome::kAligned:
        ++report.aligned;
        report.audio_s += r.audio_s;
        break;
      case Outcome::kKept:
        ++report.kept;
        break;
      case Outcome::kNoTranscript:
        ++report.no_transcript;
        report.failures.push_back({items[i].id, r.error});
        break;
      case Outcome::kFailed:
        report.failures.push_back({items[i].id, r.error});
        break;
    }
  }
}

// OUT/align_report.json: the report, what the loader skipped, the aligner's
// settings, where the phones came from, provenance.
void write_align_report(const AlignDatasetOptions& options, const Dataset& ds, const AlignDatasetReport& report) {
  nlohmann::json j = report.to_json();
  nlohmann::json skipped = nlohmann::json::array();
  for (const SkippedItem& s : ds.skipped()) skipped.push_back({{"item", s.item}, {"reason", s.reason}});
  j["skipped_by_loader_items"] = skipped;
  j["aligner"] = {{"engine", aligner_version()},
                  {"model_dir", options.aligner.model_dir.string()},
                  {"silence_prob", options.aligner.silence_prob},
                  {"beam", options.aligner.beam},
                  {"topn", options.aligner.topn},
                  {"frame_rate", options.aligner.frame_rate},
                  {"filler_prob", options.aligner.filler_prob},
                  {"max_pause_loudness", options.aligner.max_pause_loudness},
                  {"remove_noise", options.aligner.remove_noise},
                  {"boundary_offset_s", options.aligner.boundary_offset_s}};
  j["phones"] = options.phones_from.empty() ? "g2p of the transcripts" : "from " + options.phones_from.string();
  j["provenance"] = Provenance::capture(options.command, 0).to_json();
  write_file_atomic(report.out_dir / "align_report.json", dump_json(j, 2) + "\n");
}

}  // namespace

AlignDatasetReport align_dataset(const AlignDatasetOptions& options) {
  options.check();
  const auto t0 = std::chrono::steady_clock::now();
  const std::string layout = resolved_layout({options.layout, options.root});
  // Alignment reads audio only: vertex and audio lengths that disagree (a
  // corpus written at another fps) are no reason to leave a sample out.
  DatasetOptions dso;
  dso.max_length_mismatch_s = -1.0;
  const std::unique_ptr<Dataset> ds = open_dataset(layout, options.root, dso);
  const std::vector<SampleInfo> items = items_to_align(options, *ds);
  const TranscriptSource transcripts =
      options.transcripts.empty() ? TranscriptSource() : TranscriptSource(options.transcripts);
  AlignDatasetReport report;
  report.layout = layout;
  report.out_dir = options.out_dir.empty() ? options.root / "alignments" : options.out_dir;
  report.listed = static_cast<std::int64_t>(items.size());
  report.skipped_by_loader = static_cast<std::int64_t>(ds->skipped().size());
  std::filesystem::create_directories(report.out_dir);

  const Aligner aligner(options.aligner);
  const Job job(options, *ds, aligner, transcripts, report.out_dir);
  const std::vector<Result> results = run_jobs(job, items, options.threads, options.progress, layout);
  tally(items, results, report);
  report.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  write_align_report(options, *ds, report);
  return report;
}

}  // namespace tb
