#include "datasets/synth/synth.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <exception>
#include <functional>
#include <mutex>
#include <optional>
#include <thread>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "core/atomic_file.h"
#include "core/error.h"
#include "core/json_text.h"
#include "core/progress.h"
#include "core/strings.h"
#include "datasets/dataset.h"
#include "datasets/formats/index_list.h"
#include "datasets/formats/mesh.h"
#include "datasets/formats/npy.h"
#include "datasets/formats/pickle.h"
#include "datasets/formats/textgrid.h"
#include "datasets/formats/wav.h"
#include "datasets/synth/random.h"

namespace tb {

namespace fs = std::filesystem;

namespace {

constexpr const char* kEmotions[] = {"Neutral", "Angry", "Happy", "Sad", "Surprise"};
// Prosody of each emotion: f0_shift and duration_stretch factors.
constexpr double kEmotionF0[] = {1.0, 1.08, 1.15, 0.9, 1.2};
constexpr double kEmotionRate[] = {1.0, 0.9, 0.95, 1.15, 1.0};

struct Item {
  int subject = 0;
  int sentence = 0;  // 0-based index into the subject's sentences
  std::string subject_name;
  std::string id;
  std::string sentence_name;  // "sentence01", "e01", ...
  std::string text;
  int emotion = -1;  // esd
  std::string part;  // esd
  // Filled by the speech stage.
  Speech speech;
  std::int64_t frames = 0;
  std::int64_t first_row = 0;  // vocaset-original: row in data_verts.npy
};

// Runs fn(i) for i in [0, n) on `threads` threads; rethrows the first error.
void parallel_for(std::size_t n, int threads, const std::function<void(std::size_t)>& fn) {
  std::atomic<std::size_t> next{0};
  std::exception_ptr error;
  std::mutex error_mutex;
  std::atomic<bool> failed{false};
  auto work = [&] {
    while (!failed.load()) {
      const std::size_t i = next.fetch_add(1);
      if (i >= n) return;
      try {
        fn(i);
      } catch (...) {
        std::lock_guard<std::mutex> lock(error_mutex);
        if (!error) error = std::current_exception();
        failed = true;
      }
    }
  };
  const int t = std::max(1, std::min<int>(threads, static_cast<int>(std::max<std::size_t>(n, 1))));
  std::vector<std::thread> pool;
  for (int k = 1; k < t; ++k) pool.emplace_back(work);
  work();
  for (auto& th : pool) th.join();
  if (error) std::rethrow_exception(error);
}

std::uint64_t file_size_or_zero(const fs::path& p) {
  std::error_code ec;
  const auto s = fs::file_size(p, ec);
  return ec ? 0 : static_cast<std::uint64_t>(s);
}

PyValue py(std::string s) {
  PyValue v;
  v.v = std::move(s);
  return v;
}
PyValue py(std::int64_t i) {
  PyValue v;
  v.v = i;
  return v;
}
PyValue py(NdArray a) {
  PyValue v;
  v.v = std::move(a);
  return v;
}
PyValue py(PyDict d) {
  PyValue v;
  v.v = std::move(d);
  return v;
}

NdArray template_array(const std::vector<float>& positions) {
  std::vector<double> d(positions.begin(), positions.end());
  return NdArray::from_vector<double>(d, {static_cast<std::int64_t>(positions.size() / 3), 3});
}

// data_verts.npy written in place: the header first, then each item's block at
// its own offset (pwrite), so threads may finish in any order; renamed when complete.
class BlockNpyWriter {
 public:
  BlockNpyWriter(fs::path path, std::int64_t rows, std::int64_t vertices) : path_(std::move(path)), temp_(path_) {
    temp_ += ".synth-tmp";
    const std::string dict = fmt::format("{{'descr': '<f4', 'fortran_order': False, 'shape': ({}, {}, 3), }}", rows, vertices);
    std::string header = dict;
    const std::size_t total = 10 + header.size() + 1;
    header.append((64 - total % 64) % 64, ' ');
    header += '\n';
    TB_CHECK(header.size() < 65536, IoError, "{}: npy header too long", path_.string());
    std::string prefix("\x93NUMPY\x01\x00", 8);
    prefix += static_cast<char>(header.size() & 0xFF);
    prefix += static_cast<char>((header.size() >> 8) & 0xFF);
    prefix += header;
    data_offset_ = prefix.size();
    row_bytes_ = static_cast<std::size_t>(vertices) * 3 * sizeof(float);
    fd_ = ::open(temp_.c_str(), O_CREAT | O_TRUNC | O_WRONLY, 0644);
    if (fd_ < 0) throw IoError(fmt::format("{}: cannot create: {}", temp_.string(), std::strerror(errno)));
    const auto size = static_cast<off_t>(data_offset_ + row_bytes_ * static_cast<std::size_t>(rows));
    if (::ftruncate(fd_, size) != 0) fail("cannot size");
    write_at(prefix.data(), prefix.size(), 0);
  }
  ~BlockNpyWriter() {
    if (fd_ >= 0) ::close(fd_);
    if (!committed_) {
      std::error_code ec;
      fs::remove(temp_, ec);
    }
  }
  void write_rows(std::int64_t first_row, const float* data, std::int64_t rows) {
    write_at(data, row_bytes_ * static_cast<std::size_t>(rows),
             data_offset_ + row_bytes_ * static_cast<std::size_t>(first_row));
  }
  void commit() {
    if (::fsync(fd_) != 0) fail("cannot fsync");
    ::close(fd_);
    fd_ = -1;
    std::error_code ec;
    fs::rename(temp_, path_, ec);
    if (ec) throw IoError(fmt::format("{}: cannot rename into place: {}", path_.string(), ec.message()));
    committed_ = true;
  }

 private:
  void write_at(const void* data, std::size_t n, std::size_t offset) {
    const char* p = static_cast<const char*>(data);
    while (n > 0) {
      const ssize_t w = ::pwrite(fd_, p, n, static_cast<off_t>(offset));
      if (w < 0 && errno == EINTR) continue;
      if (w <= 0) fail("cannot write");
      p += w;
      n -= static_cast<std::size_t>(w);
      offset += static_cast<std::size_t>(w);
    }
  }
  [[noreturn]] void fail(const char* what) {
    throw IoError(fmt::format("{}: {}: {}", temp_.string(), what, std::strerror(errno)));
  }
  fs::path path_, temp_;
  int fd_ = -1;
  std::size_t data_offset_ = 0, row_bytes_ = 0;
  bool committed_ = false;
};

std::string utf16le_with_bom(const std::string& ascii_or_utf8) {
  // The corpus text is ASCII; each byte becomes one UTF-16 code unit.
  std::string out("\xFF\xFE", 2);
  for (char c : ascii_or_utf8) {
    out += c;
    out += '\0';
  }
  return out;
}

std::string capitalised(std::string s) {
  if (!s.empty()) s[0] = static_cast<char>(std::toupper(static_cast<unsigned char>(s[0])));
  return s;
}

// What the writer knows of the corpus being written: every stage reads it.
struct SynthLayout;
struct Corpus {
  Corpus(const SynthOptions& o, const SynthLayout& r, const fs::path& dir, SynthSummary& s)
      : options(o), row(r), out(dir), summary(s) {}
  const SynthOptions& options;
  const SynthLayout& row;
  const fs::path& out;
  SynthSummary& summary;
  double fps = 0.0;  // 0 for audio-only layouts
  std::vector<SubjectStyle> styles;
  std::vector<Item> items;
  std::unique_ptr<HeadMesh> head;             // mesh layouts
  std::vector<std::vector<float>> templates;  // per subject, mesh layouts
};

// How synth writes one layout: its row in the table below, keyed by the name
// of its row in datasets' layout table (datasets/dataset.h), whose id scheme
// and wav path it writes by.
struct SynthLayout {
  const char* name;
  std::optional<HeadPreset> preset;  // mesh layouts; nullopt: audio only
  double native_fps = 0.0;           // the vertex rate on disk when SynthOptions::fps is 0
  int max_subjects = 0;              // 0: SynthOptions' own limit only
  const char* subjects_limit = "";   // what max_subjects is, for the message
  int max_sentences = 0;             // 0: SynthOptions' own limit only
  const char* sentences_limit = "";  // what allows max_sentences, for the message
  std::string (*subject_name)(int subject);
  int (*voice)(int subject);
  int emotions = 1;  // items per (subject, sentence); esd 5
  // Subjects are chapters of one speaker: one style, and the texts go on
  // through the list instead of restarting with each subject.
  bool chapters = false;
  // The item's id, sentence name (and part), from its subject, sentence and emotion.
  void (*name_item)(const SynthLayout& row, Item& it, int sentences);
  // Every sequence in one data_verts.npy (rows in subject then sentence order,
  // so the motion waits for every length); else one npy per sequence.
  bool one_vertex_file = false;
  int sample_rate_hz = kSynthSampleRateHz;  // of the wav files (resampled from flite's)
  const char* normalisation = "";           // synth.json's
  // Files written once every item is: transcripts, pickles; nullptr for none.
  void (*finish)(const Corpus& corpus);
};

std::string voca_subject(int i) { return fmt::format("FaceTalk_19{:04d}_{:05d}_TA", 101 + i, 10017 + 137 * i); }
std::string biwi_subject(int i) { return fmt::format("{}{}", i % 2 == 0 ? 'F' : 'M', i / 2 + 1); }
std::string esd_subject(int i) { return fmt::format("{:04d}", 11 + i); }
std::string lj_chapter(int i) { return fmt::format("LJ{:03d}", i + 1); }

int three_voices(int i) { return i % 3; }
// BIWI: F subjects cmu_us_slt, M subjects rms and awb in turn.
int biwi_voice(int i) { return i % 2 == 0 ? 0 : 1 + (i / 2) % 2; }
int one_voice(int) { return 0; }

// Ids of the layout's own scheme (LayoutEntry::sequence_id): "<subj>_sentence01", "<subj>_e01".
void name_by_layout_ids(const SynthLayout& row, Item& it, int) {
  const LayoutEntry& layout = find_layout(row.name);
  it.id = layout.sequence_id(it.subject_name, it.sentence + 1);
  it.sentence_name = layout.parse_id(it.id)->sentence;
}
// ESD: "<spk>_NNNNNN" numbered as ESD (Neutral from 1, Angry from 351, ...);
// the first 20/350 of each emotion's sentences evaluation, the next 30/350 test.
void name_esd_item(const SynthLayout&, Item& it, int sentences) {
  const int stride = std::max(350, sentences);
  it.id = fmt::format("{}_{:06d}", it.subject_name, it.emotion * stride + it.sentence + 1);
  it.sentence_name = it.id;
  const int m = sentences;
  const int n_eval = m >= 3 ? std::max(1, static_cast<int>(std::lround(m * 20.0 / 350.0))) : 0;
  const int n_test = m >= 3 ? std::max(1, static_cast<int>(std::lround(m * 30.0 / 350.0))) : 0;
  const int k = it.sentence;
  it.part = k < n_eval ? "evaluation" : (k < n_eval + n_test ? "test" : "train");
}
void name_lj_clip(const SynthLayout&, Item& it, int) {
  it.id = fmt::format("{}-{:04d}", it.subject_name, it.sentence + 1);
  it.sentence_name = it.id;
}

// vocaset-original: raw_audio_fixed.pkl and subj_seq_to_idx.pkl.
void write_original_pickles(const Corpus& c) {
  PyDict audio, index;
  for (int s = 0; s < c.options.subjects; ++s) {
    PyDict a_subj, i_subj;
    for (const auto& it : c.items) {
      if (it.subject != s) continue;
      PyDict entry;
      entry.emplace_back(
          py(std::string("audio")),
          py(NdArray::from_vector<std::int16_t>(it.speech.pcm16, {static_cast<std::int64_t>(it.speech.pcm16.size())})));
      entry.emplace_back(py(std::string("sample_rate")), py(std::int64_t{it.speech.sample_rate_hz}));
      a_subj.emplace_back(py(it.sentence_name), py(std::move(entry)));
      PyDict frames;
      for (std::int64_t f = 0; f < it.frames; ++f) frames.emplace_back(py(f), py(it.first_row + f));
      i_subj.emplace_back(py(it.sentence_name), py(std::move(frames)));
    }
    audio.emplace_back(py(c.summary.subjects[static_cast<std::size_t>(s)]), py(std::move(a_subj)));
    index.emplace_back(py(c.summary.subjects[static_cast<std::size_t>(s)]), py(std::move(i_subj)));
  }
  write_pickle(c.out / "raw_audio_fixed.pkl", py(std::move(audio)));
  write_pickle(c.out / "subj_seq_to_idx.pkl", py(std::move(index)));
}

// ESD: <spk>/<spk>.txt, every 4th speaker from the 2nd in UTF-16LE with a BOM.
void write_esd_transcripts(const Corpus& c) {
  for (int s = 0; s < c.options.subjects; ++s) {
    const std::string& name = c.summary.subjects[static_cast<std::size_t>(s)];
    std::string txt;
    for (const auto& it : c.items) {
      if (it.subject == s) txt += fmt::format("{}\t{}\t{}\n", it.id, capitalised(it.text) + ".", kEmotions[it.emotion]);
    }
    write_file_atomic(c.out / name / (name + ".txt"), s % 4 == 1 ? utf16le_with_bom(txt) : txt);
  }
}

void write_lj_metadata(const Corpus& c) {
  std::string csv;
  for (const auto& it : c.items)
    csv += fmt::format("{}|{}|{}\n", it.id, capitalised(it.text) + ".", capitalised(it.text) + ".");
  write_file_atomic(c.out / "metadata.csv", csv);
}

// The layouts synth writes, in synth_layout_names() order.
const std::vector<SynthLayout>& synth_table() {
  static const std::vector<SynthLayout> kTable = {
      {"vocaset", HeadPreset::kVoca, 60.0, 0, "", 99, "VOCAset's sentenceNN", voca_subject, three_voices, 1, false,
       name_by_layout_ids, false, kSynthSampleRateHz, "", nullptr},
      {"vocaset-original", HeadPreset::kVoca, 60.0, 0, "", 99, "VOCAset's sentenceNN", voca_subject, three_voices, 1,
       false, name_by_layout_ids, true, kSynthSampleRateHz, "", write_original_pickles},
      {"biwi", HeadPreset::kBiwi, 25.0, 0, "", 99, "BIWI's eNN", biwi_subject, biwi_voice, 1, false, name_by_layout_ids,
       false, kSynthSampleRateHz, "synthetic-normalised", nullptr},
      {"esd", std::nullopt, 0.0, 10, "ESD's 10 English speakers (0011-0020)", 0, "", esd_subject, three_voices, 5,
       false, name_esd_item, false, kSynthSampleRateHz, "", write_esd_transcripts},
      {"ljspeech", std::nullopt, 0.0, 0, "", 0, "", lj_chapter, one_voice, 1, true, name_lj_clip, false, 22050, "",
       write_lj_metadata},
  };
  return kTable;
}

const SynthLayout* find_synth_row(const std::string& layout) {
  for (const SynthLayout& r : synth_table()) {
    if (layout == r.name) return &r;
  }
  return nullptr;
}

// The row of a layout synth writes; throws ConfigError naming the closest otherwise.
const SynthLayout& synth_row(const std::string& layout, const char* what) {
  if (const SynthLayout* r = find_synth_row(layout)) return *r;
  const std::vector<std::string> near = closest_names(layout, synth_layout_names(), 1);
  throw ConfigError(fmt::format("{} '{}' is not one of {}{}", what, printable_utf8(layout),
                                join(synth_layout_names(), ", "),
                                near.empty() ? "" : fmt::format(" (did you mean {}?)", near.front())));
}

}  // namespace

const std::vector<std::string>& synth_layout_names() {
  static const std::vector<std::string> kNames = [] {
    std::vector<std::string> names;
    for (const SynthLayout& r : synth_table()) names.push_back(r.name);
    return names;
  }();
  return kNames;
}

void SynthOptions::check() const {
  const SynthLayout& row = synth_row(layout, "SynthOptions.layout");
  TB_CHECK(subjects >= 1 && subjects <= 1000, ConfigError, "SynthOptions.subjects {} is outside [1, 1000]", subjects);
  TB_CHECK(row.max_subjects == 0 || subjects <= row.max_subjects, ConfigError,
           "SynthOptions.subjects {} is more than {}", subjects, row.subjects_limit);
  TB_CHECK(sentences >= 1 && sentences <= 9999, ConfigError, "SynthOptions.sentences {} is outside [1, 9999]", sentences);
  TB_CHECK(row.max_sentences == 0 || sentences <= row.max_sentences, ConfigError,
           "SynthOptions.sentences {} is more than {} allows ({})", sentences, row.sentences_limit, row.max_sentences);
  TB_CHECK(fps == 0.0 || (fps >= 1.0 && fps <= 240.0), ConfigError, "SynthOptions.fps {} is outside [1, 240] (or 0)", fps);
  TB_CHECK(threads >= 1 && threads <= 64, ConfigError, "SynthOptions.threads {} is outside [1, 64]", threads);
}

std::vector<std::string> synth_subject_names(const std::string& layout, int count) {
  const SynthLayout& row = synth_row(layout, "synth: layout");
  std::vector<std::string> names;
  for (int i = 0; i < count; ++i) names.push_back(row.subject_name(i));
  return names;
}

HeadPreset synth_preset(const std::string& layout) {
  const SynthLayout* row = find_synth_row(layout);
  if (row == nullptr || !row->preset) throw ConfigError(fmt::format("layout '{}' has no head mesh", layout));
  return *row->preset;
}

double synth_default_fps(const std::string& layout) { return synth_row(layout, "synth: layout").native_fps; }

int synth_voice(const std::string& layout, int subject_index) {
  return synth_row(layout, "synth: layout").voice(subject_index);
}

std::vector<float> synth_template(HeadPreset preset, std::uint64_t seed, int subject_index) {
  return make_head(preset, HeadShape::from_seed(synth_detail::mix(seed, 0x1000ull + static_cast<std::uint64_t>(subject_index))))
      .positions;
}

VertexSequence synth_sequence(const HeadMesh& head, std::uint64_t seed, int subject_index, const Alignment& alignment,
                              const SubjectStyle& style, double fps, std::int64_t frames, bool head_motion) {
  const MotionCurves curves = motion_curves(alignment, style, fps, frames);
  AnimateOptions ao;
  ao.head_motion = head_motion;
  ao.seed = synth_detail::mix(seed, 0x2000ull + static_cast<std::uint64_t>(subject_index));
  return animate(head, synth_template(head.preset, seed, subject_index), curves, style, ao);
}

namespace {

// Items, in the stable order (subject, then emotion, then sentence).
std::vector<Item> make_items(const Corpus& c) {
  const auto& sentences = synth_sentences();
  const int n = c.options.sentences;
  std::vector<Item> items;
  for (int s = 0; s < c.options.subjects; ++s) {
    for (int e = 0; e < c.row.emotions; ++e) {
      for (int k = 0; k < n; ++k) {
        Item it;
        it.subject = s;
        it.sentence = k;
        it.subject_name = c.summary.subjects[static_cast<std::size_t>(s)];
        if (c.row.emotions > 1) it.emotion = e;
        const int text_index = c.row.chapters ? s * n + k : k;
        it.text = sentences[static_cast<std::size_t>(text_index) % sentences.size()];
        c.row.name_item(c.row, it, n);
        items.push_back(std::move(it));
      }
    }
  }
  return items;
}

// The motion of one item: its subject's template driven by its alignment.
VertexSequence motion_of(const Corpus& c, const Item& it) {
  const SubjectStyle& st = c.styles[static_cast<std::size_t>(it.subject)];
  const MotionCurves curves = motion_curves(it.speech.alignment, st, c.fps, it.frames);
  AnimateOptions ao;
  ao.head_motion = c.options.head_motion;
  ao.seed = synth_detail::mix(c.options.seed, 0x2000ull + static_cast<std::uint64_t>(it.subject));
  return animate(*c.head, c.templates[static_cast<std::size_t>(it.subject)], curves, st, ao);
}

// The wav of an item where the layout's loader reads it (LayoutEntry::wav_path);
// nothing for a layout whose audio is in a pickle (kept in the item instead).
void write_item_audio(const Corpus& c, const Item& it) {
  const LayoutEntry& layout = find_layout(c.row.name);
  if (!layout.wav_path) return;
  SampleInfo info;
  info.id = it.id;
  info.subject = it.subject_name;
  if (it.emotion >= 0) info.emotion = kEmotions[it.emotion];
  info.part = it.part;
  const Audio audio = it.speech.audio();
  write_wav(layout.wav_path(c.out, info),
            c.row.sample_rate_hz == it.speech.sample_rate_hz ? audio : resample(audio, c.row.sample_rate_hz));
}

Progress::Mode progress_mode(const SynthOptions& o) {
  return o.progress ? Progress::default_mode() : Progress::Mode::kOff;
}

// Stage 1: speech, and (but for a one-file layout, whose data_verts.npy needs
// every length first) the motion, item by item: while one thread is inside
// flite (serialised), the others animate and write.
void speak_and_animate(Corpus& c) {
  const bool motion_here = c.head && !c.row.one_vertex_file;
  const bool keep_pcm = !find_layout(c.row.name).wav_path;
  Progress progress(fmt::format("synth {} {}", c.row.name, motion_here ? "speech+motion" : "speech"),
                    static_cast<std::int64_t>(c.items.size()), motion_here ? "seq" : "utt", progress_mode(c.options),
                    stderr);
  std::mutex progress_mutex;
  parallel_for(c.items.size(), c.options.threads, [&](std::size_t i) {
    Item& it = c.items[i];
    const SubjectStyle& st = c.styles[static_cast<std::size_t>(it.subject)];
    double f0 = st.f0_shift, rate = st.duration_stretch;
    if (it.emotion >= 0) {
      f0 *= kEmotionF0[it.emotion];
      rate *= kEmotionRate[it.emotion];
    }
    it.speech = synthesize_speech(it.text, st.voice, f0, rate);
    write_textgrid(c.out / "alignments" / (it.id + ".TextGrid"), it.speech.textgrid());
    write_item_audio(c, it);
    if (c.head) it.frames = frames_for(it.speech.duration_s(), c.fps);
    if (motion_here) {
      const VertexSequence seq = motion_of(c, it);
      write_npy(c.out / "vertices_npy" / (it.id + ".npy"), seq.data(), {seq.frames(), seq.vertices() * 3});
    }
    if (!keep_pcm) {
      it.speech.pcm16.clear();
      it.speech.pcm16.shrink_to_fit();
    }
    std::lock_guard<std::mutex> lock(progress_mutex);
    progress.tick();
  });
  progress.finish();
}

// Stage 2 (one-file layouts): the motion into data_verts.npy, each item at its rows.
void write_data_verts(const Corpus& c, std::int64_t rows) {
  BlockNpyWriter verts(c.out / "data_verts.npy", rows, c.head->num_vertices());
  Progress progress(fmt::format("synth {} motion", c.row.name), static_cast<std::int64_t>(c.items.size()), "seq",
                    progress_mode(c.options), stderr);
  std::mutex progress_mutex;
  parallel_for(c.items.size(), c.options.threads, [&](std::size_t i) {
    const VertexSequence seq = motion_of(c, c.items[i]);
    verts.write_rows(c.items[i].first_row, seq.data(), seq.frames());
    std::lock_guard<std::mutex> lock(progress_mutex);
    progress.tick();
  });
  progress.finish();
  verts.commit();
}

// Mesh layouts: templates, mesh, landmarks, regions.
void write_mesh_files(const Corpus& c) {
  std::vector<std::pair<std::string, NdArray>> tmpl;
  for (int s = 0; s < c.options.subjects; ++s) {
    tmpl.emplace_back(c.summary.subjects[static_cast<std::size_t>(s)],
                      template_array(c.templates[static_cast<std::size_t>(s)]));
  }
  write_pickle_arrays(c.out / "templates.pkl", tmpl);
  write_ply(c.out / "head.ply", c.head->positions, c.head->topology);
  write_file_atomic(c.out / "landmarks_68.txt", landmarks_text(*c.head));
  write_index_list(c.out / "regions" / "lips.txt", c.head->lips.ids());
  write_index_list(c.out / "regions" / "upper_face.txt", c.head->upper_face.ids());
  // The outer lips' centres (iBUG 51 and 57), for mtm.
  std::vector<std::int32_t> pair = {c.head->landmark_vertices[51], c.head->landmark_vertices[57]};
  std::sort(pair.begin(), pair.end());
  write_index_list(c.out / "regions" / "lip_pair.txt", pair);
}

// synth.json: what was made and how (no clock time: bytes depend on the options only).
void write_manifest(const Corpus& c) {
  nlohmann::json subjects = nlohmann::json::array();
  for (int s = 0; s < c.options.subjects; ++s) {
    const SubjectStyle& st = c.styles[static_cast<std::size_t>(s)];
    subjects.push_back({{"name", c.summary.subjects[static_cast<std::size_t>(s)]},
                        {"voice", voice_name(st.voice)},
                        {"f0_shift", st.f0_shift},
                        {"duration_stretch", st.duration_stretch},
                        {"style",
                         {{"jaw_gain", st.jaw_gain},
                          {"jaw_bias", st.jaw_bias},
                          {"lip_gain", st.lip_gain},
                          {"round_gain", st.round_gain},
                          {"spread_gain", st.spread_gain},
                          {"coarticulation", st.coarticulation},
                          {"lag_s", st.lag_s},
                          {"brow_gain", st.brow_gain}}}});
  }
  const SynthSummary& summary = c.summary;
  nlohmann::json manifest = {
      {"generator", "talkbench synth"},
      {"layout", summary.layout},
      {"seed", c.options.seed},
      {"subjects", subjects},
      {"sentences_per_subject", c.options.sentences},
      {"sequences", summary.sequences},
      {"sample_rate_hz", c.row.sample_rate_hz},
      {"fps", c.fps},
      {"frames", summary.frames},
      {"vertices", summary.vertices},
      {"units", summary.units},
      {"units_per_metre", c.head ? c.head->units_per_metre : 0.0},
      {"normalisation", c.row.normalisation},
      {"head_motion", c.options.head_motion},
      {"alignments", "alignments/<id>.TextGrid (flite segments)"},
  };
  if (c.head) {
    manifest["mesh"] = {{"faces", "head.ply"},
                        {"landmarks", "landmarks_68.txt"},
                        {"lips", "regions/lips.txt"},
                        {"upper_face", "regions/upper_face.txt"},
                        {"lip_pair", "regions/lip_pair.txt"}};
  }
  write_file_atomic(c.out / "synth.json", dump_json(manifest, 2) + "\n");
}

// Bytes on disk of everything under `out`.
std::uint64_t bytes_under(const fs::path& out) {
  std::uint64_t bytes = 0;
  std::error_code ec;
  for (const auto& e : fs::recursive_directory_iterator(out, ec)) {
    if (e.is_regular_file(ec)) bytes += file_size_or_zero(e.path());
  }
  return bytes;
}

}  // namespace

SynthSummary write_synthetic_corpus(const SynthOptions& options, const fs::path& out) {
  options.check();
  const SynthLayout& row = synth_row(options.layout, "SynthOptions.layout");
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec) throw IoError(fmt::format("{}: cannot create the output folder: {}", out.string(), ec.message()));

  SynthSummary summary;
  Corpus c(options, row, out, summary);
  c.fps = row.preset ? (options.fps > 0 ? options.fps : row.native_fps) : 0.0;
  summary.layout = options.layout;
  summary.subjects = synth_subject_names(options.layout, options.subjects);
  summary.fps = c.fps;
  for (int i = 0; i < options.subjects; ++i) c.styles.push_back(subject_style(options.seed, i, row.voice(i)));
  if (row.chapters) {
    for (auto& s : c.styles) s = c.styles.front();  // one speaker
  }
  c.items = make_items(c);
  summary.sequences = static_cast<std::int64_t>(c.items.size());
  if (row.preset) {
    c.head = std::make_unique<HeadMesh>(make_head(*row.preset));
    summary.vertices = c.head->num_vertices();
    summary.units = c.head->units;
    for (int s = 0; s < options.subjects; ++s) c.templates.push_back(synth_template(*row.preset, options.seed, s));
  }

  speak_and_animate(c);
  for (const auto& it : c.items) summary.duration_s += it.speech.alignment.duration_s();
  std::int64_t rows = 0;
  for (auto& it : c.items) {
    it.first_row = rows;
    rows += it.frames;
  }
  summary.frames = rows;
  if (row.one_vertex_file) write_data_verts(c, rows);
  if (c.head) write_mesh_files(c);
  if (row.finish) row.finish(c);
  write_manifest(c);
  summary.bytes = bytes_under(out);
  return summary;
}

}  // namespace tb
