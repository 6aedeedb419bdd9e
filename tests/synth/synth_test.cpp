#include <cstdio>
#include <cstdlib>
#include <map>

#include <gtest/gtest.h>

#include "core/atomic_file.h"
#include "core/error.h"
#include "core/landmarks.h"
#include "datasets/dataset.h"
#include "datasets/formats/index_list.h"
#include "datasets/formats/mesh.h"
#include "datasets/formats/npy.h"
#include "datasets/formats/pickle.h"
#include "datasets/synth/synth.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

namespace fs = std::filesystem;
using testing::TempDir;

SynthOptions small(const std::string& layout, int subjects = 2, int sentences = 2) {
  SynthOptions o;
  o.layout = layout;
  o.subjects = subjects;
  o.sentences = sentences;
  o.seed = 7;
  o.progress = false;
  return o;
}

std::map<std::string, std::string> all_files(const fs::path& root) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(root)) {
    if (e.is_regular_file()) out[fs::relative(e.path(), root).string()] = read_file(e.path());
  }
  return out;
}

TEST(SynthCorpus, OptionsAreChecked) {
  SynthOptions o = small("vocaset");
  EXPECT_NO_THROW(o.check());
  o.layout = "voca";
  EXPECT_THROW(o.check(), ConfigError);
  o = small("esd", 11);
  EXPECT_THROW(o.check(), ConfigError);
  o = small("vocaset", 0);
  EXPECT_THROW(o.check(), ConfigError);
  o = small("biwi", 1, 100);
  EXPECT_THROW(o.check(), ConfigError);
  o = small("vocaset");
  o.threads = 0;
  EXPECT_THROW(o.check(), ConfigError);
  o = small("vocaset");
  o.fps = -3;
  EXPECT_THROW(o.check(), ConfigError);
  EXPECT_EQ(synth_subject_names("biwi", 3), (std::vector<std::string>{"F1", "M1", "F2"}));
  EXPECT_EQ(synth_subject_names("esd", 2), (std::vector<std::string>{"0011", "0012"}));
  EXPECT_EQ(synth_subject_names("ljspeech", 1), (std::vector<std::string>{"LJ001"}));
  const std::string v = synth_subject_names("vocaset", 1)[0];
  EXPECT_EQ(v.rfind("FaceTalk_", 0), 0u);
  EXPECT_EQ(v.substr(v.size() - 3), "_TA");
}

// Synth's rows are keyed by the layout table's names, and the per-layout
// limits and facts come from them.
TEST(SynthCorpus, EachSynthLayoutIsARowOfTheLayoutTable) {
  EXPECT_EQ(synth_layout_names(), (std::vector<std::string>{"vocaset", "vocaset-original", "biwi", "esd", "ljspeech"}));
  for (const std::string& name : synth_layout_names()) EXPECT_NO_THROW(check_layout_name(name)) << name;
  const auto message = [](const SynthOptions& o) {
    try {
      o.check();
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(message(small("esd", 11)), "SynthOptions.subjects 11 is more than ESD's 10 English speakers (0011-0020)");
  EXPECT_EQ(message(small("biwi", 1, 100)), "SynthOptions.sentences 100 is more than BIWI's eNN allows (99)");
  EXPECT_EQ(message(small("vocaset-original", 1, 100)),
            "SynthOptions.sentences 100 is more than VOCAset's sentenceNN allows (99)");
  EXPECT_EQ(message(small("ljspeech", 1000, 100)), "no error");
  SynthOptions typo = small("vocaset");
  typo.layout = "biwii";
  EXPECT_EQ(
      message(typo),
      "SynthOptions.layout 'biwii' is not one of vocaset, vocaset-original, biwi, esd, ljspeech (did you mean biwi?)");
  EXPECT_EQ(synth_default_fps("biwi"), 25.0);
  EXPECT_EQ(synth_default_fps("vocaset-original"), 60.0);
  EXPECT_EQ(synth_default_fps("esd"), 0.0);
  EXPECT_EQ(synth_preset("biwi"), HeadPreset::kBiwi);
  EXPECT_THROW(synth_preset("ljspeech"), ConfigError);
  EXPECT_THROW(synth_subject_names("biwi-raw", 1), ConfigError);  // read, never written
  // Voices: subject i has voice i mod 3; BIWI's M subjects take rms and awb in turn; LJSpeech one voice.
  EXPECT_EQ(synth_voice("vocaset", 4), 1);
  EXPECT_EQ(synth_voice("biwi", 1), 1);
  EXPECT_EQ(synth_voice("biwi", 3), 2);
  EXPECT_EQ(synth_voice("biwi", 2), 0);
  EXPECT_EQ(synth_voice("ljspeech", 4), 0);
}

TEST(SynthCorpus, SameSeedGivesByteIdenticalFilesWhateverTheThreads) {
  for (const std::string layout : {"vocaset", "vocaset-original", "esd"}) {
    TempDir a, b;
    SynthOptions o = small(layout, 2, layout == "esd" ? 1 : 2);
    o.threads = 1;
    const SynthSummary sa = write_synthetic_corpus(o, a.path());
    o.threads = 3;
    const SynthSummary sb = write_synthetic_corpus(o, b.path());
    EXPECT_EQ(sa.bytes, sb.bytes);
    const auto fa = all_files(a.path()), fb = all_files(b.path());
    ASSERT_EQ(fa.size(), fb.size()) << layout;
    for (const auto& [name, bytes] : fa) {
      ASSERT_TRUE(fb.count(name)) << name;
      EXPECT_TRUE(bytes == fb.at(name)) << layout << ": " << name << " differs";
    }
    // Another seed changes the motion (and the voices' prosody).
    if (layout == "vocaset") {
      TempDir c;
      o.seed = 8;
      write_synthetic_corpus(o, c.path());
      const auto fc = all_files(c.path());
      const std::string npy = "vertices_npy/" + synth_subject_names("vocaset", 1)[0] + "_sentence01.npy";
      ASSERT_TRUE(fc.count(npy));
      EXPECT_NE(fc.at(npy), fa.at(npy));
    }
  }
}

TEST(SynthCorpus, VocasetReadsBackThroughTheLoader) {
  TempDir dir;
  const SynthSummary s = write_synthetic_corpus(small("vocaset"), dir.path());
  EXPECT_EQ(s.sequences, 4);
  EXPECT_EQ(s.vertices, 5023);
  EXPECT_EQ(s.units, "m");
  EXPECT_EQ(detect_layout(dir.path()), "vocaset");
  DatasetOptions opt;
  opt.fps = 60;
  const auto ds = open_dataset("vocaset", dir.path(), opt);
  ASSERT_EQ(ds->list().size(), 4u);
  EXPECT_TRUE(ds->skipped().empty());
  EXPECT_EQ(ds->vertices_per_frame(), 5023);
  const Sample smp = ds->load(ds->list()[0]);
  EXPECT_EQ(smp.info.subject, s.subjects[0]);
  EXPECT_EQ(smp.info.sentence, "sentence01");
  EXPECT_EQ(smp.vertices.vertices(), 5023);
  EXPECT_DOUBLE_EQ(smp.vertices.fps(), 60.0);
  EXPECT_EQ(smp.audio.sample_rate_hz, 16000);
  EXPECT_NEAR(smp.vertices.duration_s(), smp.audio.duration_s(), 1.0 / 60);
  ASSERT_TRUE(smp.alignment.has_value());
  EXPECT_FALSE(smp.alignment->phones.empty());
  EXPECT_EQ(smp.template_v3.size(), 5023u * 3);
  // The mesh files beside the corpus.
  const Mesh head = read_mesh(dir / "head.ply");
  EXPECT_EQ(head.num_vertices(), 5023);
  EXPECT_EQ(head.topology, make_head(HeadPreset::kVoca).topology);
  EXPECT_EQ(LandmarkEmbedding::read_text(dir / "landmarks_68.txt").size(), 68u);
  EXPECT_EQ(read_index_list(dir / "regions" / "lips.txt").size(), make_head(HeadPreset::kVoca).lips.size());
  EXPECT_FALSE(read_index_list(dir / "regions" / "upper_face.txt").empty());
  // Default 30 fps: every other frame.
  const auto ds30 = open_dataset("vocaset", dir.path());
  const Sample s30 = ds30->load(ds30->list()[0]);
  EXPECT_EQ(s30.vertices.frames(), (smp.vertices.frames() + 1) / 2);
  EXPECT_EQ(s30.vertices.at(1, 100, 1), smp.vertices.at(2, 100, 1));
}

TEST(SynthCorpus, BothVocasetLayoutsHoldTheSameSequences) {
  TempDir a, b;
  write_synthetic_corpus(small("vocaset"), a.path());
  write_synthetic_corpus(small("vocaset-original"), b.path());
  EXPECT_EQ(detect_layout(b.path()), "vocaset-original");
  DatasetOptions opt;
  opt.fps = 60;
  const auto da = open_dataset("vocaset", a.path(), opt), db = open_dataset("vocaset-original", b.path(), opt);
  ASSERT_EQ(da->list().size(), db->list().size());
  for (std::size_t i = 0; i < da->list().size(); ++i) {
    const Sample x = da->load(da->list()[i]), y = db->load(db->list()[i]);
    EXPECT_EQ(x.info.id, y.info.id);
    ASSERT_EQ(x.vertices.size(), y.vertices.size());
    EXPECT_TRUE(std::equal(x.vertices.data(), x.vertices.data() + x.vertices.size(), y.vertices.data())) << x.info.id;
    EXPECT_EQ(x.audio.samples, y.audio.samples) << x.info.id;
    EXPECT_EQ(x.template_v3, y.template_v3);
  }
}

TEST(SynthCorpus, BiwiReadsBackAt25Fps) {
  TempDir dir;
  const SynthSummary s = write_synthetic_corpus(small("biwi", 2, 1), dir.path());
  EXPECT_EQ(s.vertices, 23370);
  EXPECT_EQ(s.units, "normalised");
  EXPECT_EQ(detect_layout(dir.path()), "biwi");
  const auto ds = open_dataset("biwi", dir.path());
  ASSERT_EQ(ds->list().size(), 2u);
  EXPECT_EQ(ds->list()[0].id, "F1_e01");
  EXPECT_EQ(ds->list()[1].id, "M1_e01");
  const Sample smp = ds->load(ds->list()[1]);
  EXPECT_EQ(smp.vertices.vertices(), 23370);
  EXPECT_DOUBLE_EQ(smp.vertices.fps(), 25.0);
  EXPECT_NEAR(smp.vertices.duration_s(), smp.audio.duration_s(), 1.0 / 25);
  ASSERT_TRUE(smp.alignment.has_value());
  const NdArray raw = read_npy(dir / "vertices_npy" / "M1_e01.npy");
  EXPECT_EQ(raw.shape[1], 70110);
  EXPECT_EQ(read_mesh(dir / "head.ply").num_vertices(), 23370);
}

TEST(SynthCorpus, EsdAndLjspeechReadBack) {
  TempDir esd;
  write_synthetic_corpus(small("esd", 2, 3), esd.path());
  EXPECT_EQ(detect_layout(esd.path()), "esd");
  const auto de = open_dataset("esd", esd.path());
  ASSERT_EQ(de->list().size(), 2u * 5 * 3);
  std::map<std::string, int> parts, emotions;
  for (const auto& info : de->list()) {
    ++parts[info.part];
    ++emotions[info.emotion];
  }
  EXPECT_EQ(parts["evaluation"], 10);  // one of three per emotion and speaker
  EXPECT_EQ(parts["test"], 10);
  EXPECT_EQ(parts["train"], 10);
  EXPECT_EQ(emotions.size(), 5u);
  EXPECT_EQ(de->list()[0].id, "0011_000001");
  const Sample e = de->load(de->list().back());
  EXPECT_EQ(e.audio.sample_rate_hz, 16000);
  EXPECT_FALSE(e.transcript.empty());
  EXPECT_TRUE(e.alignment.has_value());
  EXPECT_TRUE(e.vertices.empty());
  // Speaker 0012's txt is UTF-16 with a BOM and still reads.
  const std::string txt = read_file(esd / "0012" / "0012.txt");
  EXPECT_EQ(txt.substr(0, 2), std::string("\xFF\xFE", 2));

  TempDir lj;
  write_synthetic_corpus(small("ljspeech", 1, 3), lj.path());
  EXPECT_EQ(detect_layout(lj.path()), "ljspeech");
  const auto dl = open_dataset("ljspeech", lj.path());
  ASSERT_EQ(dl->list().size(), 3u);
  EXPECT_EQ(dl->list()[0].id, "LJ001-0001");
  const Sample l = dl->load(dl->list()[0]);
  EXPECT_EQ(l.audio.sample_rate_hz, 22050);
  EXPECT_EQ(l.transcript, "Gregory and tom chose to watch cartoons in the afternoon.");
  EXPECT_TRUE(l.alignment.has_value());
}

bool python_with_numpy() { return std::system("/usr/bin/python3 -c 'import numpy' >/dev/null 2>&1") == 0; }

std::string run_python(const std::string& script_path, const std::string& arg) {
  const auto r = tb::testing::run_command("/usr/bin/python3 " + script_path + " " + arg);
  return r.exit_code == 0 ? r.out : r.out + "\nexit " + std::to_string(r.exit_code);
}

// The peers' own loaders use numpy and pickle: load every file the way they do.
TEST(SynthCorpus, PythonReadsTheNpyAndPickleFiles) {
  if (!python_with_numpy()) GTEST_SKIP() << "/usr/bin/python3 with numpy absent";
  TempDir voca, orig, biwi, script;
  write_synthetic_corpus(small("vocaset", 2, 1), voca.path());
  write_synthetic_corpus(small("vocaset-original", 2, 2), orig.path());
  write_synthetic_corpus(small("biwi", 1, 1), biwi.path());
  write_file_atomic(script / "check.py", R"PY(
import os, pickle, sys
import numpy as np
voca, orig, biwi = sys.argv[1:4]
# FaceFormer: vertices_npy (T60, 15069) float32, templates.pkl subject -> (5023, 3)
with open(os.path.join(voca, "templates.pkl"), "rb") as f:
    t = pickle.load(f, encoding="latin1")
assert len(t) == 2, t.keys()
for k, v in t.items():
    assert v.shape == (5023, 3) and v.dtype == np.float64, (k, v.shape, v.dtype)
for name in sorted(os.listdir(os.path.join(voca, "vertices_npy"))):
    a = np.load(os.path.join(voca, "vertices_npy", name))
    assert a.dtype == np.float32 and a.ndim == 2 and a.shape[1] == 15069, (name, a.shape, a.dtype)
    subj = name[: name.index("_sentence")]
    d = a.reshape(a.shape[0], 5023, 3) - t[subj][None]
    assert np.abs(d).max() < 0.03, np.abs(d).max()
# VOCA original
v = np.load(os.path.join(orig, "data_verts.npy"), mmap_mode="r")
assert v.dtype == np.float32 and v.ndim == 3 and v.shape[1:] == (5023, 3), v.shape
with open(os.path.join(orig, "raw_audio_fixed.pkl"), "rb") as f:
    audio = pickle.load(f, encoding="latin1")
with open(os.path.join(orig, "subj_seq_to_idx.pkl"), "rb") as f:
    idx = pickle.load(f, encoding="latin1")
rows = 0
for subj, seqs in idx.items():
    for seq, frames in seqs.items():
        e = audio[subj][seq]
        assert e["audio"].dtype == np.int16 and e["sample_rate"] == 16000, (e["audio"].dtype, e["sample_rate"])
        ks = sorted(frames)
        assert ks == list(range(len(ks)))
        n = len(e["audio"]) / 16000.0 * 60
        assert abs(len(ks) - n) <= 1, (len(ks), n)
        rows += len(ks)
assert rows == v.shape[0], (rows, v.shape)
# BIWI: (T, 70110)
with open(os.path.join(biwi, "templates.pkl"), "rb") as f:
    bt = pickle.load(f)
assert bt["F1"].shape == (23370, 3)
b = np.load(os.path.join(biwi, "vertices_npy", "F1_e01.npy"))
assert b.shape[1] == 70110 and b.dtype == np.float32
print("ok")
)PY");
  const std::string out = run_python((script / "check.py").string(),
                                     voca.path().string() + " " + orig.path().string() + " " + biwi.path().string());
  EXPECT_EQ(out, "ok\n");
}

}  // namespace
}  // namespace tb
