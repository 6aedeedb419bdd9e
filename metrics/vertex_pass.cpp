#include "metrics/vertex_pass.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "core/error.h"

namespace tb {

double VertexPassResult::d_sigma() const { return std::sqrt(std::abs(s2_pred - s2_gt)); }

namespace {

void check_set(const VertexSet& set, std::int64_t vertices) { set.check_within(vertices); }

double population_variance(double sum, double sum_sq, double frames) {
  const double mean = sum / frames;
  return std::max(0.0, sum_sq / frames - mean * mean);
}

// Sum of n floats in double, over 8 independent lanes so that it vectorises.
inline double lane_sum(const float* __restrict x, std::int64_t n) {
  double lanes[8] = {0, 0, 0, 0, 0, 0, 0, 0};
  std::int64_t i = 0;
  for (; i + 8 <= n; i += 8) {
    for (int l = 0; l < 8; ++l) lanes[l] += static_cast<double>(x[i + l]);
  }
  double s = 0.0;
  for (; i < n; ++i) s += static_cast<double>(x[i]);
  for (double l : lanes) s += l;
  return s;
}

// Eight floats as one value (GCC/Clang vector extension): the fused sweep is
// written with it because the auto-vectoriser gives up on that loop.
// The helpers are always inlined into run_tile's clones, so the ABI note GCC
// gives for 32-byte vector values (up to the end of run_tile) does not apply.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpsabi"
#endif
typedef float V8 __attribute__((vector_size(32)));
[[gnu::always_inline]] inline V8 load8(const float* x) {
  V8 v;
  std::memcpy(&v, x, sizeof v);
  return v;
}
[[gnu::always_inline]] inline void store8(float* x, V8 v) { std::memcpy(x, &v, sizeof v); }

// How many frames ahead the dense sweeps prefetch the tile's rows (a tile's
// row is only 1.5 KB, so one frame ahead is too late; 4 measured best of 1,
// 2, 4, 8).
constexpr std::int64_t kPrefetchFrames = 4;

// What one tile computes over frames [f0, f1), and where its accumulators
// live (n vertices, m = 3n; accumulator pointers already offset to the tile).
struct TileJob {
  const float* pred;      // frame 0 of the tile
  const float* gt;
  const float* tmpl;      // template of the tile (fdd), else null
  const float* mask;      // region mask of the tile, else null
  std::int64_t f0, f1, stride, n;
  bool errors, map, sigma, gt_std, fdd;
  double* frame_all;      // T
  double* frame_region;   // T
  double* emap;           // n
  double* sumP;           // m
  double* sumG;           // m
  double sqP, sqG;        // sum over the pass of y^2 (P, G), all coordinates
  double* sqG_v;          // n: sum_t sum_a y^2 per vertex of G (gt_std map)
  double* fdd_acc;        // KP, sP, qP, KG, sG, qG: each |U|, `fdd_stride` apart
  std::int64_t fdd_stride;
  const std::int32_t* upper_ids;  // the upper-face set; this tile's are [upper_begin, upper_end)
  std::int64_t upper_begin, upper_end;
  float* dsq;             // m
  float* e;               // n
  float* part;            // 4 m + n: float partial sums (sigma: coordinates, squares; map)
  // Lips of this tile: ids[lip_begin, lip_end) of the lip set, written to
  // lip_d[(t - f0) * lip_count + k] (3 floats each).
  const std::int32_t* lip_ids;
  std::int64_t lip_begin, lip_end, lip_count, v0;
  std::int64_t vertices;  // V of the sequence
  float* lip_d;
  // Gathered vertices (options.gather_ids): [gather_begin, gather_end) of this
  // tile, P then G positions at gather_d[((t - f0) * gather_count + k) * 6].
  const std::int32_t* gather_ids;
  std::int64_t gather_begin, gather_end, gather_count;
  float* gather_d;
};

// The hot loop. Compiled twice (AVX2 and the x86-64 baseline) and chosen at
// run time, so the binary stays portable.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
__attribute__((target_clones("avx2", "default")))
#endif
void run_tile(TileJob& j) {
  const std::int64_t n = j.n, m = 3 * n;
  const float* __restrict p0 = j.pred;
  const float* __restrict g0 = j.gt;
  float* __restrict dsq = j.dsq;
  float* __restrict e = j.e;
  double* __restrict sumP = j.sumP;
  double* __restrict sumG = j.sumG;
  double* __restrict emap = j.emap;
  double* __restrict sqG_v = j.sqG_v;
  double* __restrict KP = j.fdd_acc;
  double* __restrict sP = KP + j.fdd_stride;
  double* __restrict qP = sP + j.fdd_stride;
  double* __restrict KG = qP + j.fdd_stride;
  double* __restrict sG = KG + j.fdd_stride;
  double* __restrict qG = sG + j.fdd_stride;
  float* __restrict fsumP = j.part;
  float* __restrict fsumG = fsumP + m;
  float* __restrict fsqP = fsumG + m;
  float* __restrict fsqG = fsqP + m;
  float* __restrict femap = fsqG + m;
  std::fill(fsumP, fsumP + 4 * m + n, 0.0f);
  std::int64_t in_block = 0, map_block = 0;
  for (std::int64_t t = j.f0; t < j.f1; ++t) {
    const float* __restrict p = j.pred + t * j.stride;
    const float* __restrict g = j.gt + t * j.stride;
    if ((j.errors || j.sigma) && t + kPrefetchFrames < j.f1) {  // the dense sweeps read every line
      for (std::int64_t i = 0; i < m; i += 16) {
        __builtin_prefetch(p + kPrefetchFrames * j.stride + i);
        __builtin_prefetch(g + kPrefetchFrames * j.stride + i);
      }
    } else if ((j.errors || j.sigma) && j.v0 + n < j.vertices) {
      // The chunk's last frames: prefetch the first rows of the next tile
      // (it starts at frame f0, right after this one in memory).
      const std::int64_t tn = j.f0 + (t + kPrefetchFrames - j.f1);
      if (tn < j.f1) {
        for (std::int64_t i = 0; i < m; i += 16) {
          __builtin_prefetch(j.pred + tn * j.stride + m + i);
          __builtin_prefetch(j.gt + tn * j.stride + m + i);
        }
      }
    }
    if (j.errors && j.sigma) {
      // Both dense sweeps in one loop: p and g are loaded once.
      std::int64_t i = 0;
      for (; i + 8 <= m; i += 8) {
        const V8 pi = load8(p + i), gi = load8(g + i);
        const V8 d = pi - gi;
        store8(dsq + i, d * d);
        const V8 yp = pi - load8(p0 + i);
        store8(fsumP + i, load8(fsumP + i) + yp);
        store8(fsqP + i, load8(fsqP + i) + yp * yp);
        const V8 yg = gi - load8(g0 + i);
        store8(fsumG + i, load8(fsumG + i) + yg);
        store8(fsqG + i, load8(fsqG + i) + yg * yg);
      }
      for (; i < m; ++i) {
        const float d = p[i] - g[i];
        dsq[i] = d * d;
        const float yp = p[i] - p0[i];
        fsumP[i] += yp;
        fsqP[i] += yp * yp;
        const float yg = g[i] - g0[i];
        fsumG[i] += yg;
        fsqG[i] += yg * yg;
      }
    } else if (j.errors) {
      for (std::int64_t i = 0; i < m; ++i) {
        const float d = p[i] - g[i];
        dsq[i] = d * d;
      }
    }
    if (j.errors) {
      for (std::int64_t k = 0; k < n; ++k) e[k] = std::sqrt(dsq[3 * k] + dsq[3 * k + 1] + dsq[3 * k + 2]);
      j.frame_all[t] += lane_sum(e, n);
      if (j.map) {
        for (std::int64_t k = 0; k < n; ++k) femap[k] += e[k];
        if (++map_block == kFloatBlock || t + 1 == j.f1) {
          map_block = 0;
          for (std::int64_t k = 0; k < n; ++k) {
            emap[k] += static_cast<double>(femap[k]);
            femap[k] = 0.0f;
          }
        }
      }
      if (j.mask != nullptr) {
        for (std::int64_t k = 0; k < n; ++k) dsq[k] = e[k] * j.mask[k];
        j.frame_region[t] += lane_sum(dsq, n);
      }
    }
    if (j.sigma) {
      // Coordinate sums and sums of squares in float over blocks of
      // kFloatBlock frames, then added to double.
      if (!j.errors) {
        for (std::int64_t i = 0; i < m; ++i) {
          const float y = p[i] - p0[i];
          fsumP[i] += y;
          fsqP[i] += y * y;
        }
        for (std::int64_t i = 0; i < m; ++i) {
          const float y = g[i] - g0[i];
          fsumG[i] += y;
          fsqG[i] += y * y;
        }
      }
      if (++in_block == kFloatBlock || t + 1 == j.f1) {
        in_block = 0;
        j.sqP += lane_sum(fsqP, m);
        j.sqG += lane_sum(fsqG, m);
        if (j.gt_std) {
          for (std::int64_t k = 0; k < n; ++k) {
            sqG_v[k] += static_cast<double>(fsqG[3 * k] + fsqG[3 * k + 1] + fsqG[3 * k + 2]);
          }
        }
        for (std::int64_t i = 0; i < m; ++i) {
          sumP[i] += static_cast<double>(fsumP[i]);
          sumG[i] += static_cast<double>(fsumG[i]);
        }
        std::fill(fsumP, fsumP + 4 * m, 0.0f);
      }
    }
    if (j.fdd) {
      // Only the upper-face vertices of the tile, k in [upper_begin, upper_end).
      const float* __restrict tm = j.tmpl;
      const std::int32_t* __restrict ids = j.upper_ids;
      for (std::int64_t k = j.upper_begin; k < j.upper_end; ++k) {
        const std::int64_t o = 3 * (ids[k] - j.v0);
        const float ax = p[o] - tm[o], ay = p[o + 1] - tm[o + 1], az = p[o + 2] - tm[o + 2];
        const float bx = g[o] - tm[o], by = g[o + 1] - tm[o + 1], bz = g[o + 2] - tm[o + 2];
        const float dp = ax * ax + ay * ay + az * az;
        const float dg = bx * bx + by * by + bz * bz;
        if (t == 0) {
          KP[k] = dp;
          KG[k] = dg;
        }
        const double yp = static_cast<double>(dp) - KP[k];
        const double yg = static_cast<double>(dg) - KG[k];
        sP[k] += yp;
        qP[k] += yp * yp;
        sG[k] += yg;
        qG[k] += yg * yg;
      }
    }
    if (j.lip_end > j.lip_begin) {
      float* out = j.lip_d + ((t - j.f0) * j.lip_count + j.lip_begin) * 3;
      for (std::int64_t k = j.lip_begin; k < j.lip_end; ++k, out += 3) {
        const std::int64_t o = 3 * (j.lip_ids[k] - j.v0);
        out[0] = p[o] - g[o];
        out[1] = p[o + 1] - g[o + 1];
        out[2] = p[o + 2] - g[o + 2];
      }
    }
    if (j.gather_end > j.gather_begin) {
      float* out = j.gather_d + ((t - j.f0) * j.gather_count + j.gather_begin) * 6;
      for (std::int64_t k = j.gather_begin; k < j.gather_end; ++k, out += 6) {
        const std::int64_t o = 3 * (j.gather_ids[k] - j.v0);
        out[0] = p[o];
        out[1] = p[o + 1];
        out[2] = p[o + 2];
        out[3] = g[o];
        out[4] = g[o + 1];
        out[5] = g[o + 2];
      }
    }
  }
}

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

}  // namespace

void VertexPassOptions::check(std::int64_t vertices) const {
  if (region != nullptr) check_set(*region, vertices);
  if (upper_face != nullptr) {
    check_set(*upper_face, vertices);
    TB_CHECK(template_v3 != nullptr, ShapeError, "fdd needs the subject's template mesh");
  }
  if (lips != nullptr) {
    TB_CHECK(!lips->empty(), ShapeError, "lip set '{}' is empty", lips->name());
    check_set(*lips, vertices);
  }
  lip_options.check();
  if (gather_ids != nullptr && !gather_ids->empty()) {
    TB_CHECK(std::is_sorted(gather_ids->begin(), gather_ids->end()) && gather_ids->front() >= 0 &&
                 gather_ids->back() < vertices,
             ShapeError, "vertex pass: gathered ids must be sorted and within {} vertices", vertices);
  }
}

namespace {

// What one pass computes and where its accumulators lie in the scratch.
struct PassPlan {
  bool errors, region, sigma, fdd, lips, gather;
  std::size_t T, V, U;  // frames, vertices, upper-face vertices
  std::int64_t L, K;    // lip and gathered vertices
  const std::vector<std::int32_t>* lip_ids;
  double *emap, *sumP, *sumG, *sqG_v, *fdd_acc;
};

// Sizes the scratch for the pass and fills the parts of the tile job that
// stay the same across tiles.
TileJob plan_pass(std::int64_t frames, std::int64_t vertices, const VertexPassOptions& options, VertexPassScratch& s,
                  PassPlan& p) {
  p.errors = options.errors || options.vertex_error_map;
  p.region = options.errors && options.region != nullptr && !options.region->empty();
  p.sigma = options.sigma || options.gt_std_map;
  p.fdd = options.upper_face != nullptr && !options.upper_face->empty();
  p.lips = options.lips != nullptr;
  p.gather = options.gather_ids != nullptr && !options.gather_ids->empty() && options.on_gathered;
  p.T = static_cast<std::size_t>(frames);
  p.V = static_cast<std::size_t>(vertices);
  p.U = p.fdd ? options.upper_face->size() : 0;
  p.lip_ids = p.lips ? &options.lips->ids() : nullptr;
  p.L = static_cast<std::int64_t>(p.lips ? p.lip_ids->size() : 0);
  p.K = static_cast<std::int64_t>(p.gather ? options.gather_ids->size() : 0);
  if (p.errors) s.frame_all.assign(p.T, 0.0);
  if (p.region) {
    s.frame_region.assign(p.T, 0.0);
    s.region_mask.assign(p.V, 0.0f);
    for (std::int32_t v : options.region->ids()) s.region_mask[v] = 1.0f;
  }
  // Per-vertex accumulators: emap (V), sumP, sumG (3V each), sqG_v (V), fdd (6 |U|).
  s.acc.assign(8 * p.V + 6 * p.U, 0.0);
  p.emap = s.acc.data();
  p.sumP = p.emap + p.V;
  p.sumG = p.sumP + 3 * p.V;
  p.sqG_v = p.sumG + 3 * p.V;
  p.fdd_acc = p.sqG_v + p.V;
  const std::int64_t tile = kVertexTile;
  s.buf.resize(static_cast<std::size_t>(17 * tile));  // dsq 3, e 1, part 13 (x tile)
  const auto chunk = static_cast<std::size_t>(std::min(frames, kFrameChunk));
  if (p.lips) s.lip_d.resize(chunk * static_cast<std::size_t>(p.L) * 3);
  if (p.gather) s.gather_d.resize(chunk * static_cast<std::size_t>(p.K) * 6);

  TileJob j{};
  j.stride = 3 * vertices;
  j.vertices = vertices;
  j.errors = p.errors;
  j.map = options.vertex_error_map;
  j.sigma = p.sigma;
  j.gt_std = options.gt_std_map;
  j.fdd = p.fdd;
  j.frame_all = s.frame_all.data();
  j.frame_region = s.frame_region.data();
  j.fdd_stride = static_cast<std::int64_t>(p.U);
  j.fdd_acc = p.fdd_acc;
  j.upper_ids = p.fdd ? options.upper_face->ids().data() : nullptr;
  j.dsq = s.buf.data();
  j.e = j.dsq + 3 * tile;
  j.part = j.e + tile;
  j.lip_ids = p.lips ? p.lip_ids->data() : nullptr;
  j.lip_count = p.L;
  j.lip_d = s.lip_d.data();
  j.gather_ids = p.gather ? options.gather_ids->data() : nullptr;
  j.gather_count = p.K;
  j.gather_d = s.gather_d.data();
  return j;
}

// Frames in chunks of kFrameChunk, each chunk tile by tile; the lips and
// gathered vertices of a chunk are handed on when its tiles are done.
void sweep(const float* pred, const float* gt, std::int64_t frames, std::int64_t vertices,
           const VertexPassOptions& options, const PassPlan& p, VertexPassScratch& s, TileJob& j,
           VertexPassResult& r) {
  const auto U = static_cast<std::int64_t>(p.U);
  for (std::int64_t f0 = 0; f0 < frames; f0 += kFrameChunk) {
    const std::int64_t f1 = std::min(frames, f0 + kFrameChunk);
    j.f0 = f0;
    j.f1 = f1;
    std::int64_t lip_k = 0, upper_k = 0, gather_k = 0;
    for (std::int64_t v0 = 0; v0 < vertices; v0 += kVertexTile) {
      const std::int64_t n = std::min(kVertexTile, vertices - v0);
      j.n = n;
      j.v0 = v0;
      j.pred = pred + 3 * v0;
      j.gt = gt + 3 * v0;
      j.tmpl = p.fdd ? options.template_v3 + 3 * v0 : nullptr;
      j.mask = p.region ? s.region_mask.data() + v0 : nullptr;
      j.emap = p.emap + v0;
      j.sumP = p.sumP + 3 * v0;
      j.sumG = p.sumG + 3 * v0;
      j.sqG_v = p.sqG_v + v0;
      j.upper_begin = upper_k;
      while (p.fdd && upper_k < U && j.upper_ids[upper_k] < v0 + n) ++upper_k;
      j.upper_end = upper_k;
      j.lip_begin = lip_k;
      while (p.lips && lip_k < p.L && (*p.lip_ids)[lip_k] < v0 + n) ++lip_k;
      j.lip_end = lip_k;
      j.gather_begin = gather_k;
      while (p.gather && gather_k < p.K && j.gather_ids[gather_k] < v0 + n) ++gather_k;
      j.gather_end = gather_k;
      run_tile(j);
    }
    if (p.gather) options.on_gathered(f0, f1, s.gather_d.data());
    if (p.lips) {
      for (std::int64_t t = f0; t < f1; ++t) {
        add_lip_frame(s.lip_d.data() + (t - f0) * p.L * 3, static_cast<std::size_t>(p.L), options.lip_options,
                      r.lips);
      }
    }
  }
}

// sum_v sum_a var_t = (sum of y^2) / T - sum_i mean_i^2 (i over the 3V coordinates).
void finish_sigma(const VertexPassOptions& options, const PassPlan& p, const TileJob& j, VertexPassResult& r) {
  const double Tn = static_cast<double>(p.T);
  double mp = 0.0, mg = 0.0;
  for (std::size_t i = 0; i < 3 * p.V; ++i) {
    const double xp = p.sumP[i] / Tn, xg = p.sumG[i] / Tn;
    mp += xp * xp;
    mg += xg * xg;
  }
  r.s2_pred = std::max(0.0, j.sqP / Tn - mp) / static_cast<double>(p.V);
  r.s2_gt = std::max(0.0, j.sqG / Tn - mg) / static_cast<double>(p.V);
  if (!options.gt_std_map) return;
  for (std::size_t v = 0; v < p.V; ++v) {
    double m2 = 0.0;
    for (int a = 0; a < 3; ++a) {
      const double x = p.sumG[3 * v + a] / Tn;
      m2 += x * x;
    }
    r.gt_std[v] = static_cast<float>(std::sqrt(std::max(0.0, p.sqG_v[v] / Tn - m2)));
  }
}

// Turns the accumulators into the result's means, variances and sequences.
void finish_pass(const VertexPassOptions& options, const PassPlan& p, const VertexPassScratch& s, const TileJob& j,
                 VertexPassResult& r) {
  const double Tn = static_cast<double>(p.T);
  if (options.vertex_error_map) {
    for (std::size_t v = 0; v < p.V; ++v) r.vertex_error[v] = static_cast<float>(p.emap[v] / Tn);
  }
  if (p.sigma) finish_sigma(options, p, j, r);
  if (p.fdd) {
    double stdP = 0.0, stdG = 0.0;
    for (std::size_t k = 0; k < p.U; ++k) {
      const double* a = p.fdd_acc + k;
      stdP += std::sqrt(population_variance(a[p.U], a[2 * p.U], Tn));
      stdG += std::sqrt(population_variance(a[4 * p.U], a[5 * p.U], Tn));
    }
    const auto u = static_cast<double>(options.upper_face->size());
    r.motion_std_pred = stdP / u;
    r.motion_std_gt = stdG / u;
  }
  if (p.errors && options.errors) {
    const double inv_v = 1.0 / static_cast<double>(p.V);
    for (std::size_t t = 0; t < p.T; ++t) r.all.add(s.frame_all[t] * inv_v);
  }
  if (p.region) {
    const double inv_r = 1.0 / static_cast<double>(options.region->size());
    for (std::size_t t = 0; t < p.T; ++t) r.region.add(s.frame_region[t] * inv_r);
  }
}

}  // namespace

VertexPassResult vertex_pass(const float* pred, const float* gt, std::int64_t frames, std::int64_t vertices,
                             const VertexPassOptions& options, VertexPassScratch& s) {
  TB_CHECK(frames >= 0 && vertices >= 0, ShapeError, "vertex pass: bad shape {} x {}", frames, vertices);
  options.check(vertices);
  VertexPassResult r;
  if (options.vertex_error_map) r.vertex_error.assign(static_cast<std::size_t>(vertices), 0.0f);
  if (options.gt_std_map) r.gt_std.assign(static_cast<std::size_t>(vertices), 0.0f);
  if (frames == 0 || vertices == 0) return r;
  PassPlan p{};
  TileJob j = plan_pass(frames, vertices, options, s, p);
  sweep(pred, gt, frames, vertices, options, p, s, j, r);
  finish_pass(options, p, s, j, r);
  return r;
}

namespace {
void check_same(const VertexSequence& pred, const VertexSequence& gt) {
  TB_CHECK(pred.frames() == gt.frames() && pred.vertices() == gt.vertices(), ShapeError,
           "prediction is {} x {}, ground truth {} x {}: align lengths first", pred.frames(), pred.vertices(),
           gt.frames(), gt.vertices());
}
}  // namespace

double mean_vertex_error(const VertexSequence& pred, const VertexSequence& gt, const VertexSet* region) {
  check_same(pred, gt);
  VertexPassOptions o;
  o.region = region;
  VertexPassScratch s;
  const VertexPassResult r = vertex_pass(pred.data(), gt.data(), pred.frames(), pred.vertices(), o, s);
  return region != nullptr ? r.region.mean() : r.all.mean();
}

double d_sigma(const VertexSequence& pred, const VertexSequence& gt) {
  check_same(pred, gt);
  VertexPassOptions o;
  o.errors = false;
  o.sigma = true;
  VertexPassScratch s;
  return vertex_pass(pred.data(), gt.data(), pred.frames(), pred.vertices(), o, s).d_sigma();
}

double fdd(const VertexSequence& pred, const VertexSequence& gt, const VertexSet& upper_face,
           const float* template_v3) {
  check_same(pred, gt);
  VertexPassOptions o;
  o.errors = false;
  o.upper_face = &upper_face;
  o.template_v3 = template_v3;
  VertexPassScratch s;
  return vertex_pass(pred.data(), gt.data(), pred.frames(), pred.vertices(), o, s).fdd();
}

}  // namespace tb
