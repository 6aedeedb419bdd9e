#pragma once
// The "doing nothing" reference (DESIGN.md section 7): every sequence of a
// dataset predicted as its subject's neutral template (the dataset's own:
// VOCAset's templates.pkl, BIWI's templates.pkl or rigid_scans/<subj>.obj)
// held still for the ground truth's frame count, at the dataset's fps and in
// its units. It reads no prediction folder: `score --pred still[=LABEL]`.
// A model that does not beat it has not learned to animate.
//
//   auto ds = open_dataset("vocaset", "/data/vocaset", opt);
//   auto still = open_still_adapter(*ds, select(*ds, split, SplitPart::kTest));
//   VertexSequence p = still->load(still->list().front());   // T_gt frames, each the template
//
// The keys: one per sample given, condition "" (it is conditioned on nothing),
// sample 0, path the dataset folder. load() reads the sample through the
// dataset (Dataset::load, so exactly the frames and the template the ground
// truth has) and throws what it throws (DatasetError naming the item), or
// DatasetError when the sample has no template; files_of() is empty: the
// template's file is among the ground truth's inputs (Sample::inputs), so a
// cached result follows it there.
//
// What the metrics give on it, P_t = T for every frame t (the ground truth
// G_t = T + D_t with the displacement D_t from the template):
//   d_ver      = mean over t, v of |D_tv|                       (times the scale)
//   lip_max_mm = mean over t of max over lip vertices of |D_tv|  (in mm)
//   d_close_k  = the template's own inner-mouth distance, at every event
// Example (tests/baselines/still_test.cpp): a 2-vertex template, ground truth
// the template plus (0, 0, 1) then (0, 0, 3) on vertex 0 only: d_ver = (1 + 3) / 4 = 1.
//
// The dataset must outlive the adapter. load() may be called from several
// threads at once (Dataset::load is).

#include <memory>
#include <vector>

#include "baselines/adapter.h"
#include "datasets/dataset.h"

namespace tb {

// The name a --pred value gives it, and its default label.
inline constexpr const char* kStillAdapter = "still";
inline constexpr const char* kStillLabel = "still-template";
// What the report says it is.
inline constexpr const char* kStillDescription =
    "each sequence's subject template held still for the ground truth's frame count (doing nothing): a "
    "reference, not a model";

// Throws DatasetError for a dataset without vertex sequences (an audio-only layout).
std::unique_ptr<Adapter> open_still_adapter(const Dataset& dataset, const std::vector<SampleInfo>& samples);

}  // namespace tb
