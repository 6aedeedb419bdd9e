#include "baselines/still.h"

#include <algorithm>
#include <cstring>
#include <map>

#include <fmt/format.h>

#include "core/error.h"

namespace tb {

namespace fs = std::filesystem;

namespace {

class StillAdapter final : public Adapter {
 public:
  StillAdapter(const Dataset& ds, const std::vector<SampleInfo>& samples) : ds_(ds) {
    TB_CHECK(ds.fps() > 0, DatasetError, "{}: the still template needs vertex sequences; the {} layout has none",
             ds.root().string(), ds.layout());
    for (const SampleInfo& info : samples) {
      if (!info_.emplace(info.id, info).second) continue;
      PredictionKey k;
      k.sequence = info.id;
      k.path = ds.root();
      keys_.push_back(k);
    }
    std::sort(keys_.begin(), keys_.end(),
              [](const PredictionKey& a, const PredictionKey& b) { return a.sequence < b.sequence; });
  }

  std::string name() const override { return kStillAdapter; }
  const fs::path& dir() const override { return ds_.root(); }
  std::string pattern() const override { return "the subject's template (from the dataset), held still"; }
  const std::vector<PredictionKey>& list() const override { return keys_; }
  const std::vector<SkippedItem>& skipped() const override { return skipped_; }
  double fps() const override { return ds_.fps(); }
  std::string units() const override { return ds_.units(); }
  std::vector<fs::path> files_of(const PredictionKey& key) const override {
    info_of(key);
    return {};
  }

  VertexSequence load(const PredictionKey& key, FileDigests* /*digests*/) const override {
    const Sample s = ds_.load(info_of(key));
    const std::int64_t frames = s.vertices.frames();
    const std::int64_t v = s.vertices.vertices();
    TB_CHECK(!s.template_v3.empty(), DatasetError, "{}: the dataset gives no template for subject {}", key.sequence,
             s.info.subject);
    TB_CHECK(static_cast<std::int64_t>(s.template_v3.size()) == v * 3, DatasetError,
             "{}: the template of {} has {} values, the ground truth {} vertices", key.sequence, s.info.subject,
             s.template_v3.size(), v);
    VertexSequence out(frames, v, s.vertices.fps(), s.vertices.units());
    float* p = out.mutable_data();
    const std::size_t bytes = s.template_v3.size() * sizeof(float);
    for (std::int64_t t = 0; t < frames; ++t) std::memcpy(p + t * v * 3, s.template_v3.data(), bytes);
    return out;
  }

 private:
  const SampleInfo& info_of(const PredictionKey& key) const {
    const auto it = info_.find(key.sequence);
    TB_CHECK(it != info_.end(), DatasetError, "still template: no sequence '{}' in {}", key.sequence,
             ds_.root().string());
    return it->second;
  }

  const Dataset& ds_;
  std::map<std::string, SampleInfo> info_;
  std::vector<PredictionKey> keys_;
  std::vector<SkippedItem> skipped_;
};

}  // namespace

std::unique_ptr<Adapter> open_still_adapter(const Dataset& dataset, const std::vector<SampleInfo>& samples) {
  return std::make_unique<StillAdapter>(dataset, samples);
}

}  // namespace tb
