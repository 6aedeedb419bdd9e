#pragma once
// The analysis of an ablation (pipelines/ablation.h), pure functions over
// numbers the pipeline has gathered: no file is read here, so every rule is
// tested with hand values (tests/pipelines/ablation_analysis_test.cpp).
//
// 1. Numbers. Every per-variant number is a seeds x sequences grid
//    (metrics/aggregate.h SeedGrid), aggregated by the cluster bootstrap: the
//    sequences are resampled as clusters, the seeds nested in them and
//    resampled once per resample as shared runs (SeedResampling::kShared),
//    never the (seed, sequence) pairs as independent items.
//
// 2. Did the model learn? A variant learned when its d_ver is below the still
//    template's (baselines/still.h: each subject's template held still):
//    the paired cluster CI of d_ver(variant) - d_ver(still) lies wholly below
//    0. A claim that involves a variant that did not learn is "not testable
//    here (the model did not learn)", whatever its numbers say.
//
// 3. Directions. A paired comparison A - B on one quantity, with its CI of
//    the relative change A / B - 1, is
//      unchanged    the relative CI lies inside the equivalence margin
//                   [-m, +m] (m = kEquivalenceMargin = 2% of B's mean, unless
//                   the claim names another)
//      lower        otherwise, the CI lies wholly below 0
//      higher       otherwise, the CI lies wholly above 0
//      cannot tell  otherwise (the CI holds 0 but reaches past the margin):
//                   a CI that contains 0 never makes "unchanged"
//    Example: [-1.5%, +1.0%] unchanged; [-9%, -3%] lower; [-3%, +1%] cannot tell.
//
// 4. Verdicts. A claim states a direction (lower, higher, unchanged) and,
//    where the paper gives one, a magnitude; the verdict judges the direction
//    only, the paper's magnitude is shown beside the measured one:
//      claimed lower (higher):  measured lower (higher): "supported";
//                               measured higher (lower) or unchanged: "contradicted";
//                               cannot tell: "cannot tell"
//      claimed unchanged:       measured unchanged: "supported"; the CI
//                               wholly outside the margin: "contradicted";
//                               else "cannot tell"
//    Several tests in one claim: "not testable here (the model did not
//    learn)" if any is; else "contradicted" if any is; else "supported" if
//    all are; else "cannot tell".
//
// 5. Validation curves (val d_ver against the epoch, one per seed; Stage I's
//    Mel loss): assess_curve says whether a curve has flattened: the least-
//    squares line through its tail (the last third of the points, at least
//    3) changes by at most `tolerance` (2%) of the tail's mean across the
//    tail, and by at most kTailShareOfDrop (25%) of how far the curve came
//    (its first point less the tail's mean), which itself must exceed
//    `tolerance`: a curve that never left its first point's level is "flat
//    from its first point" (moved false), not converged. It needs
//    kMinCurvePoints (5) points; fewer: "too few points". A flattened curve
//    converged at the first epoch from which every later point stays within
//    `tolerance` of the tail's mean.
//
// 6. Laplacian energy of a sequence's displacements from its template:
//      E = sum over frames t of sum_v sum_c (scale * (L (X_t - T))_vc)^2
//    L the V x V mesh Laplacian (the uniform graph Laplacian of head.ply in
//    the pipeline). Per sequence the ratio (E(P) / T_P) / (E(G) / T_G): a
//    prediction's energy per frame over the ground truth's.

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/SparseCore>
#include <nlohmann/json.hpp>

#include "metrics/aggregate.h"

namespace tb {

inline constexpr double kEquivalenceMargin = 0.02;  // +-2% relative
inline constexpr double kFlatTolerance = 0.02;      // a flattened curve's tail changes by at most 2%
inline constexpr std::size_t kMinCurvePoints = 5;
inline constexpr double kTailShareOfDrop = 0.25;    // ... and by at most a quarter of the curve's whole drop

enum class Measured { kLower, kHigher, kUnchanged, kCannotTell };
// "lower", "higher", "unchanged", "cannot tell".
const char* direction_name(Measured d);
// From the relative change's CI [lo, hi] and the margin m > 0 (section 3).
// A NaN bound gives kCannotTell.
Measured direction_of(double lo, double hi, double margin);

enum class Claimed { kLower, kHigher, kUnchanged };
const char* claimed_name(Claimed c);  // "lower", "higher", "unchanged"

inline constexpr const char* kSupported = "supported";
inline constexpr const char* kContradicted = "contradicted";
inline constexpr const char* kCannotTell = "cannot tell";
inline constexpr const char* kNotTestable = "not testable here (the model did not learn)";

// Section 4, one test: the claim's direction against the measured CI.
std::string claim_verdict(Claimed claimed, double lo, double hi, double margin);
// Section 4, several tests of one claim.
std::string combine_verdicts(const std::vector<std::string>& verdicts);

// Section 5.
struct CurveAssessment {
  std::size_t points = 0;
  bool enough = false;       // points >= kMinCurvePoints
  bool flattened = false;
  bool moved = false;        // the curve came further than `tolerance` from its first point
  double tail_change = 0.0;  // the fitted change across the tail, relative to its mean (NaN: too few points)
  double plateau = 0.0;      // the tail's mean (NaN: no point)
  double converged_at = 0.0; // epoch (x) of convergence; NaN unless flattened
  std::string text;          // "flattened (tail of 4 points: -0.3% fitted change, within 2%)"
  nlohmann::json to_json() const;
};
// x ascending (epochs or steps), y the curve; same length (ShapeError otherwise).
CurveAssessment assess_curve(const std::vector<double>& x, const std::vector<double>& y,
                             double tolerance = kFlatTolerance);

// Section 6. x: frames x V x 3 floats; tmpl: V x 3 (empty: no template
// subtracted); L: V x V. Returns the sum over frames; adds each vertex's
// energy (summed over frames) to *per_vertex when given (sized V on first use).
// Throws ShapeError when L or the template does not match V.
// Example: the path 0-1-2 with L = [[1,-1,0],[-0.5,1,-0.5],[0,-1,1]], one frame
// whose middle vertex is 1 up in z from the template: L d = (-1, 1, -1) in z, E = 3.
double laplacian_energy(const Eigen::SparseMatrix<double>& L, const float* x, std::int64_t frames, std::int64_t v,
                        const std::vector<float>& tmpl, double scale, std::vector<double>* per_vertex = nullptr);

// Sections 2-4 over an ablation's numbers.
struct VariantEvidence {
  // "d_ver", "d_lmk", "d_close_3", "lap_energy_ratio", "p999_vertex_error":
  // seeds x sequences, the seeds and sequences of AblationEvidence.
  std::map<std::string, SeedGrid> grids;
  std::vector<CurveAssessment> curves;  // validation d_ver, one per seed (in seed order)
};

struct AblationEvidence {
  std::vector<std::uint64_t> seeds;
  std::int64_t sequences = 0;
  std::map<std::string, VariantEvidence> variants;
  std::optional<SeedGrid> still_dver;  // the still template's d_ver (each seed's row the same); none: not scored
  AggregateOptions aggregate;          // B, seed and level of every CI
  double margin = kEquivalenceMargin;
  double eval_interval_epochs = 0.0;   // between validation passes: the convergence epoch's resolution
};

// Per variant: {"learned": true|false|null, "d_ver" and "still_d_ver" means,
// "difference", "ci_low", "ci_high", "text"} (section 2); null learned when
// there is no still template to compare with.
nlohmann::json learning_check(const AblationEvidence& e);

// The paper's claims whose variants are all in `e`, each:
//   {"id", "says", "verdict", "rule", "tests": [{"a", "b", "quantity", "claimed",
//    "direction", "relative", "relative_low", "relative_high", "difference",
//    "ci_low", "ci_high", "mean_a", "mean_b", "n_sequences", "n_seeds",
//    "margin", "paper", "paper_relative", "verdict", "note"}]}
// The claims: the weighting mask lowers d_close_3 and d_lmk (wei_ver against
// ver_only) and halves the epochs to convergence; the landmark loss cuts
// d_close_3 by about 35% (wei_ver_lmk against wei_ver); Lap-Mod leaves d_ver,
// d_lmk, d_close_3 unchanged and lowers the Laplacian energy (against
// wei_ver_lmk); both Tikhonov levels leave outliers (p99.9 of the per-vertex
// error higher than Lap-Mod's); Stage I halves d_close_3 (Lap-Mod against
// from_scratch).
nlohmann::json ablation_claims(const AblationEvidence& e);

}  // namespace tb
