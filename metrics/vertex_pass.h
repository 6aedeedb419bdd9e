#pragma once
// The fused per-vertex pass: every metric that touches all vertices (or the
// upper face) of a sequence, computed in one sweep over the vertex data.
//
// The sweep walks chunks of kFrameChunk frames; within a chunk, tiles of
// kVertexTile vertices; within a tile, every frame of the chunk. Per-tile
// accumulators stay in cache and each float of pred and gt is read from
// memory once. The lip differences are gathered on the way (lip.h computes
// the lip items from them).
//
// With e_tv = |P_tv - G_tv| (L2 over x, y, z), T frames, V vertices:
//   all.item_t     = (1 / V) sum_v e_tv                    -> mve, d_ver
//   region.item_t  = (1 / |R|) sum_{v in R} e_tv           -> d_ver over a region
//   vertex_error_v = (1 / T) sum_t e_tv
//   s2(X)          = (1 / V) sum_v sum_a var_t(X_tva)  (population variance)
//                    -> d_sigma = sqrt(|s2(P) - s2(G)|)
//   gt_std_v       = sqrt(sum_a var_t(G_tva))
//   fdd (CodeTalker's code): D_tv(X) = |X_tv - template_v|^2, for v in the
//     upper face U: sigma_v(X) = population std over t of D_tv(X);
//     motion_std(X) = (1 / |U|) sum_{v in U} sigma_v(X);
//     fdd = motion_std(G) - motion_std(P).
// Variances are computed from sums of values shifted by frame 0 (or, for
// fdd, by D_0v), so no precision is lost to large offsets. The fdd sums are
// in double; the d_sigma sums run in float over blocks of kFloatBlock frames
// and are then accumulated in double (tested against double loops to 1e-6).
//
// pred, gt: T x V x 3 floats, row-major, same shape, dataset units.
// Throws ShapeError when a region, upper-face or lip id is >= V, the lip set
// is empty, or fdd is asked for without a template.
//
// Example: one vertex, two frames, P = (0,0,0), (3,4,0) and G = 0: the items
// are 0 and 5 (mve 2.5); s2(P) = var(0,3) + var(0,4) = 2.25 + 4 = 6.25, s2(G)
// = 0, so d_sigma = 2.5.

#include <cstdint>
#include <functional>
#include <vector>

#include "core/vertex_sequence.h"
#include "core/vertex_set.h"
#include "metrics/lip.h"
#include "metrics/metric.h"

namespace tb {

inline constexpr std::int64_t kVertexTile = 128;
// Frames per chunk: the pass walks chunks of frames, and tiles within each
// chunk, so its lip buffer is bounded (kFrameChunk x |lips| x 3 floats).
inline constexpr std::int64_t kFrameChunk = 128;
// Frames whose coordinate sums (d_sigma) run in float before they are added
// to the double accumulators.
inline constexpr std::int64_t kFloatBlock = 8;

struct VertexPassOptions {
  bool errors = true;            // all / region items (mve, d_ver)
  const VertexSet* region = nullptr;  // region items (null: no region)
  bool vertex_error_map = false; // fill vertex_error
  bool sigma = false;            // s2_pred, s2_gt
  bool gt_std_map = false;       // fill gt_std
  const VertexSet* upper_face = nullptr;  // fdd (null: no fdd)
  const float* template_v3 = nullptr;     // V x 3, needed with upper_face
  const VertexSet* lips = nullptr;        // lip items (lip.h), fused into this pass
  LipPassOptions lip_options;             // which lip items
  // Vertices to hand over per chunk (sorted ids < V, e.g. those of the
  // landmarks): on_gathered(f0, f1, d) gets, for frames [f0, f1), d[((t - f0)
  // * K + k) * 6 + 0..5] = P then G position of gather_ids[k].
  const std::vector<std::int32_t>* gather_ids = nullptr;
  std::function<void(std::int64_t, std::int64_t, const float*)> on_gathered;
  // Against a mesh of `vertices` vertices (vertex_pass calls it): every set
  // within it, upper_face with its template_v3, lips not empty, gather_ids
  // sorted and within it. Throws ShapeError naming what.
  void check(std::int64_t vertices) const;
};

struct VertexPassResult {
  ItemStats all;        // per-frame mean error over every vertex
  ItemStats region;     // per-frame mean error over the region
  std::vector<float> vertex_error;  // V (when asked)
  double s2_pred = 0.0;
  double s2_gt = 0.0;
  std::vector<float> gt_std;        // V (when asked)
  double motion_std_pred = 0.0;     // fdd: mean over U of sigma_v(P)
  double motion_std_gt = 0.0;
  LipPassResult lips;               // when options.lips is set
  double d_sigma() const;
  double fdd() const { return motion_std_gt - motion_std_pred; }
};

// Reusable buffers (one per thread).
struct VertexPassScratch {
  std::vector<double> acc;   // per-vertex accumulators
  std::vector<float> buf;    // per-tile per-frame temporaries
  std::vector<float> lip_d;  // kFrameChunk x |lips| x 3 lip differences
  std::vector<float> gather_d;  // kFrameChunk x K x 6 gathered positions
  std::vector<double> frame_all, frame_region;
  std::vector<float> region_mask;
};

VertexPassResult vertex_pass(const float* pred, const float* gt, std::int64_t frames, std::int64_t vertices,
                             const VertexPassOptions& options, VertexPassScratch& scratch);

// Convenience forms on whole sequences (same shape; ShapeError otherwise),
// all in dataset units.
// d_ver / mve: mean over frames and vertices (of the region, when given) of e_tv.
double mean_vertex_error(const VertexSequence& pred, const VertexSequence& gt,
                         const VertexSet* region = nullptr);
// sqrt(|s2(P) - s2(G)|).
double d_sigma(const VertexSequence& pred, const VertexSequence& gt);
// motion_std(G) - motion_std(P); template_v3: V x 3 floats.
double fdd(const VertexSequence& pred, const VertexSequence& gt, const VertexSet& upper_face,
           const float* template_v3);

}  // namespace tb
