#pragma once
// Lip errors: per frame, the largest lip-vertex error, then the mean over
// frames (the items are the frames).
//
//   d_tv = P_tv - G_tv for v in the lip set L
//   max_l2_t      = max_v |d_tv|                      -> lip_max_mm (Imitator's code, MeshTalk)
//   max_sq_t      = max_v |d_tv|^2                    -> lve_sq (CodeTalker's LVE)
//   max_centred_t = max_v |d_tv - mean_{u in L} d_tu| -> lip_max_centred_mm (MeshTalk's
//                   definition: lip vertices of P and G mean-centred per frame)
// All in dataset units (the registry applies mm_per_unit).
//
// pred, gt: T x V x 3 floats, same shape. Throws ShapeError when a lip id is
// >= V. An empty lip set throws ShapeError.
//
// Example: one lip vertex off by 1 in frame 0 and by 3 in frame 1: max_l2
// items 1, 3 (mean 2); max_sq items 1, 9 (mean 5); centred items 0, 0.

#include <cstdint>
#include <vector>

#include "core/vertex_sequence.h"
#include "core/vertex_set.h"
#include "metrics/metric.h"

namespace tb {

struct LipPassResult {
  ItemStats max_l2;
  ItemStats max_sq;
  ItemStats max_centred;
};

struct LipPassOptions {
  bool plain = true;    // max_l2 and max_sq
  bool centred = true;  // max_centred
  // Nothing to refuse: two switches, every combination meaningful (neither:
  // no lip item). There for the rule that every options struct has one.
  void check() const {}
};

// Adds one frame's items from its lip differences d = P - G (L x 3 floats,
// in the lip set's order). lip_pass() and the fused vertex pass both use it.
void add_lip_frame(const float* d_l3, std::size_t lips, const LipPassOptions& options, LipPassResult& result);

LipPassResult lip_pass(const float* pred, const float* gt, std::int64_t frames, std::int64_t vertices,
                       const VertexSet& lips, const LipPassOptions& options, std::vector<float>& scratch);

// Convenience forms (means over frames, dataset units).
double lip_max(const VertexSequence& pred, const VertexSequence& gt, const VertexSet& lips);
double lip_max_centred(const VertexSequence& pred, const VertexSequence& gt, const VertexSet& lips);
double lve_sq(const VertexSequence& pred, const VertexSequence& gt, const VertexSet& lips);

}  // namespace tb
