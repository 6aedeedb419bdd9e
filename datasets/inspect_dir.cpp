#include "datasets/inspect_dir.h"

#include <set>
#include <system_error>

#include "core/error.h"
#include "datasets/dataset.h"
#include "datasets/loader_common.h"

namespace tb {

namespace fs = std::filesystem;

namespace {
// The wav of an audio-only sample, found without loading it.
fs::path audio_path(const Dataset& ds, const SampleInfo& info) {
  if (ds.layout() == "ljspeech") return ds.root() / "wavs" / (info.id + ".wav");
  // ESD: <spk>/<Emotion>/<part>/<id>.wav
  fs::path p = ds.root() / info.subject / info.emotion;
  if (!info.part.empty()) p /= info.part;
  return p / (info.id + ".wav");
}
}  // namespace

nlohmann::json inspect_dataset(const fs::path& root) {
  const std::string layout = detect_layout(root);
  // Audio is required, so the report lists what a full load would skip;
  // list() reads headers only, never the samples.
  DatasetOptions options;
  const std::unique_ptr<Dataset> ds = open_dataset(layout, root, options);
  std::set<std::string> subjects;
  std::int64_t frames = 0;
  double duration_s = 0.0;
  nlohmann::json skipped = nlohmann::json::array();
  for (const SkippedItem& s : ds->skipped()) skipped.push_back({{"item", s.item}, {"reason", s.reason}});
  const bool audio_only = ds->fps() == 0.0;
  for (const SampleInfo& info : ds->list()) {
    subjects.insert(info.subject);
    if (!audio_only) {
      frames += info.frames;
      duration_s += info.duration_s;
      continue;
    }
    const fs::path wav = audio_path(*ds, info);
    try {
      duration_s += read_wav_info(wav).duration_s();
    } catch (const Error& e) {
      skipped.push_back({{"item", info.id}, {"reason", std::string("unreadable wav header: ") + e.what()}});
    }
  }
  return {{"layout", layout},
          {"subjects", subjects.size()},
          {"sequences", ds->list().size()},
          {"frames", frames},
          {"duration_s", duration_s},
          {"skipped", skipped}};
}

}  // namespace tb
