#include "datasets/inspect_dir.h"

#include <set>
#include <system_error>

#include "core/error.h"
#include "datasets/dataset.h"
#include "datasets/loader_common.h"

namespace tb {

namespace fs = std::filesystem;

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
  const auto& wav_path = find_layout(layout).wav_path;  // an audio-only sample's wav, read for its duration
  for (const SampleInfo& info : ds->list()) {
    subjects.insert(info.subject);
    if (!audio_only) {
      frames += info.frames;
      duration_s += info.duration_s;
      continue;
    }
    if (!wav_path) continue;
    const fs::path wav = wav_path(ds->root(), info);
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
