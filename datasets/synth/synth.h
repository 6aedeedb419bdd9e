#pragma once
// The synthetic corpus: talkbench's embedded default. A procedural head
// (head.h), speech and exact phone timings from flite (speech.h), motion from
// those timings (motion.h), written in the real dataset layouts so the loaders
// (datasets/dataset.h) and the peers' own Python loaders read it as the real
// data. Nothing licensed is needed.
//
// Layouts written under `out` (ids as the real corpora spell them):
//   vocaset           vertices_npy/<subj>_sentenceNN.npy float32 (T60, 15069) at 60 fps,
//                     wav/<subj>_sentenceNN.wav (16 kHz PCM16), templates.pkl
//                     {subj: float64 (5023, 3)}; subjects FaceTalk_19MMDD_NNNNN_TA (synthetic).
//   vocaset-original  data_verts.npy float32 (N, 5023, 3), raw_audio_fixed.pkl
//                     {subj: {sentenceNN: {'audio': int16 (S,), 'sample_rate': 16000}}},
//                     templates.pkl, subj_seq_to_idx.pkl {subj: {sentenceNN: {frame: row}}}
//                     (frames 0-based, rows in subject then sentence order).
//                     The same seed gives the same sequences as "vocaset".
//   biwi              vertices_npy/<subj>_eNN.npy float32 (T25, 70110) at 25 fps,
//                     wav/<subj>_eNN.wav, templates.pkl {subj: float64 (23370, 3)};
//                     subjects F1 M1 F2 M2 ...; vertices in the normalised scale
//                     (head.h: 4.5 units per metre), recorded in synth.json.
//   esd               <spk>/<spk>.txt (id TAB text TAB emotion; speaker 0012, 0016, ...
//                     (every 4th from the 2nd) in UTF-16LE with a BOM as some real
//                     speakers are, the others UTF-8), <spk>/<Emotion>/<part>/<id>.wav,
//                     emotions Neutral Angry Happy Sad Surprise, ids <spk>_NNNNNN numbered
//                     as ESD (Neutral from 1, Angry from 351, ...), parts: the first 20/350
//                     of each emotion's sentences evaluation, the next 30/350 test, the
//                     rest train; speakers 0011.. (at most 10: ESD's English speakers).
//                     Emotions change flite's pitch and rate.
//   ljspeech          metadata.csv (id|text|normalized text), wavs/<id>.wav at 22.05 kHz;
//                     one speaker (cmu_us_slt); --subjects counts chapters LJ001, LJ002, ...
//                     with --sentences clips each (LJ001-0001 ...).
// Every layout: alignments/<id>.TextGrid (MFA style, tiers words and phones)
// and synth.json (options, subjects with voice and style, units, fps, counts;
// no clock time, so the bytes depend on the options only). Mesh layouts also:
// head.ply (the mean head with its faces), landmarks_68.txt, regions/lips.txt
// and regions/upper_face.txt (", "-separated ids).
//
// Sentence s of every subject has the same text (the built-in list, repeating
// beyond its length), as in BIWI, so one sentence can be compared across
// subjects and styles. Each subject keeps one voice (subject i: voice i mod 3;
// BIWI: F subjects cmu_us_slt, M subjects rms and awb in turn) and its own
// pitch, rate and motion style (motion.h), and its own head shape.
//
// Deterministic: the same options give byte-identical files, whatever the
// thread count (each file depends only on its own item, written atomically).
//
// Example:
//   SynthOptions o; o.layout = "vocaset"; o.subjects = 2; o.sentences = 3; o.seed = 1;
//   SynthSummary s = write_synthetic_corpus(o, "/tmp/voca");   // s.sequences == 6
//   open_dataset("vocaset", "/tmp/voca")->list().size() == 6

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "datasets/synth/head.h"
#include "datasets/synth/motion.h"
#include "datasets/synth/speech.h"

namespace tb {

struct SynthOptions {
  std::string layout = "vocaset";  // vocaset | vocaset-original | biwi | esd | ljspeech
  int subjects = 8;                // speakers (ljspeech: chapters of its one speaker); esd at most 10
  int sentences = 40;              // per subject (esd: per emotion), at least 1
  std::uint64_t seed = 0;          // every random choice (styles, shapes, head-motion phases)
  double fps = 0.0;                // vertex frame rate; 0: the layout's rate on disk (vocaset 60, biwi 25)
  bool head_motion = false;        // small rigid head rotation (off: heads stay still, as registered data)
  int threads = 2;                 // worker threads, 1-64; the output does not depend on it
  bool progress = true;            // progress lines on stderr, one per stage
  // Throws ConfigError naming the bad field and its value (an unknown layout
  // with the closest name: "... (did you mean vocaset?)").
  void check() const;
};

// The layouts synth writes: vocaset, vocaset-original, biwi, esd, ljspeech.
// Each is a row of synth's own table (synth.cpp's synth_table(): head preset,
// subject names, voices, limits, item names and the files beyond what every
// layout gets), keyed by the name of its row in datasets' layout table
// (LayoutEntry, datasets/dataset.h), whose id scheme and wav path synth
// writes by. A layout synth should write is one more row there.
const std::vector<std::string>& synth_layout_names();

struct SynthSummary {
  std::string layout;
  std::vector<std::string> subjects;
  std::int64_t sequences = 0;
  std::int64_t frames = 0;       // vertex frames written (0 for audio-only layouts)
  double duration_s = 0.0;       // total audio
  double fps = 0.0;              // 0 for audio-only layouts
  std::int64_t vertices = 0;     // per frame (0 for audio-only layouts)
  std::string units;             // "m", "normalised", or "" for audio-only layouts
  std::uint64_t bytes = 0;       // size of every file under `out` afterwards
};

// Writes the corpus into `out` (created if needed; files already there with
// the same names are replaced). Throws ConfigError on bad options, IoError when
// `out` cannot be written, DatasetError when flite fails.
SynthSummary write_synthetic_corpus(const SynthOptions& options, const std::filesystem::path& out);

// Per-layout facts from synth's table; each throws ConfigError for a layout
// synth does not write (synth_preset: one without a head mesh).
// The subject (speaker, chapter) names of a layout, in order.
std::vector<std::string> synth_subject_names(const std::string& layout, int count);
// kVoca for the VOCAset layouts, kBiwi for biwi; throws ConfigError otherwise.
HeadPreset synth_preset(const std::string& layout);
// The layout's on-disk rate when options.fps is 0.
double synth_default_fps(const std::string& layout);
// The voice a layout gives subject i.
int synth_voice(const std::string& layout, int subject_index);

// One synthetic sequence, as the corpus writer makes it: subject i's template
// (head shape from the seed) driven by `alignment` in `style` (possibly another
// subject's: the demo's "driven with another subject's style" simulations).
VertexSequence synth_sequence(const HeadMesh& head, std::uint64_t seed, int subject_index, const Alignment& alignment,
                              const SubjectStyle& style, double fps, std::int64_t frames, bool head_motion = false);
// Subject i's neutral head (V x 3) for a preset.
std::vector<float> synth_template(HeadPreset preset, std::uint64_t seed, int subject_index);

}  // namespace tb
