// The ablation's analysis (pipelines/ablation_analysis.h) on hand values:
// directions and verdicts, the learning check against the still template,
// validation curves, the Laplacian energy. Constructed inputs only: nothing
// is trained.

#include "pipelines/ablation_analysis.h"

#include <cmath>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.h"

namespace tb {
namespace {

using nlohmann::json;

TEST(AblationAnalysis, DirectionsNeedTheCiAndTheMargin) {
  const double m = 0.02;
  EXPECT_EQ(direction_of(-0.015, 0.010, m), Measured::kUnchanged);
  EXPECT_EQ(direction_of(-0.019, -0.001, m), Measured::kUnchanged);  // below 0, but inside the margin
  EXPECT_EQ(direction_of(-0.09, -0.03, m), Measured::kLower);
  EXPECT_EQ(direction_of(-0.09, -0.001, m), Measured::kLower);
  EXPECT_EQ(direction_of(0.01, 0.05, m), Measured::kHigher);
  // A CI holding 0 that reaches past the margin: never "unchanged".
  EXPECT_EQ(direction_of(-0.03, 0.01, m), Measured::kCannotTell);
  EXPECT_EQ(direction_of(-0.5, 0.5, m), Measured::kCannotTell);
  EXPECT_EQ(direction_of(std::nan(""), 0.01, m), Measured::kCannotTell);
  EXPECT_STREQ(direction_name(Measured::kCannotTell), "cannot tell");
  EXPECT_STREQ(direction_name(Measured::kUnchanged), "unchanged");
}

TEST(AblationAnalysis, VerdictsJudgeTheDirectionOnly) {
  const double m = 0.02;
  // Claimed lower: the measured direction decides, whatever the size.
  EXPECT_EQ(claim_verdict(Claimed::kLower, -0.10, -0.05, m), kSupported);  // -7.5%, though the paper says -35%
  EXPECT_EQ(claim_verdict(Claimed::kLower, 0.03, 0.08, m), kContradicted);
  EXPECT_EQ(claim_verdict(Claimed::kLower, -0.01, 0.01, m), kContradicted);  // unchanged within 2%
  EXPECT_EQ(claim_verdict(Claimed::kLower, -0.10, 0.05, m), kCannotTell);
  EXPECT_EQ(claim_verdict(Claimed::kHigher, 0.03, 0.08, m), kSupported);
  EXPECT_EQ(claim_verdict(Claimed::kHigher, -0.08, -0.03, m), kContradicted);
  // Claimed unchanged: inside the margin supports it, wholly outside
  // contradicts it, a CI that merely holds 0 tells nothing.
  EXPECT_EQ(claim_verdict(Claimed::kUnchanged, -0.01, 0.015, m), kSupported);
  EXPECT_EQ(claim_verdict(Claimed::kUnchanged, 0.03, 0.05, m), kContradicted);
  EXPECT_EQ(claim_verdict(Claimed::kUnchanged, -0.06, -0.025, m), kContradicted);
  EXPECT_EQ(claim_verdict(Claimed::kUnchanged, -0.05, 0.05, m), kCannotTell);
  EXPECT_EQ(claim_verdict(Claimed::kUnchanged, 0.01, 0.05, m), kCannotTell);
  EXPECT_EQ(claim_verdict(Claimed::kUnchanged, std::nan(""), 0.0, m), kCannotTell);

  EXPECT_EQ(combine_verdicts({kSupported, kSupported}), kSupported);
  EXPECT_EQ(combine_verdicts({kSupported, kCannotTell}), kCannotTell);
  EXPECT_EQ(combine_verdicts({kCannotTell, kContradicted}), kContradicted);
  EXPECT_EQ(combine_verdicts({kContradicted, kNotTestable}), kNotTestable);
  EXPECT_EQ(combine_verdicts({}), kCannotTell);
}

TEST(AblationAnalysis, ValidationCurves) {
  // y = 10 - x at x = 0..9: the tail (the last 4 points, x 6..9) falls by 3
  // from a mean of 2.5: -120%, not flattened.
  std::vector<double> x, y;
  for (int i = 0; i < 10; ++i) {
    x.push_back(i);
    y.push_back(10 - i);
  }
  CurveAssessment a = assess_curve(x, y);
  EXPECT_EQ(a.points, 10u);
  EXPECT_TRUE(a.enough);
  EXPECT_FALSE(a.flattened);
  EXPECT_DOUBLE_EQ(a.plateau, 2.5);
  EXPECT_DOUBLE_EQ(a.tail_change, -1.2);
  EXPECT_TRUE(std::isnan(a.converged_at));
  EXPECT_NE(a.text.find("still falling"), std::string::npos) << a.text;

  // y = 1 + exp(-x) at x = 0..11: the tail (x 8..11) is flat; the points stay
  // within 2% of its mean (about 1.0002) from x = 4 on (exp(-4) = 0.018,
  // exp(-3) = 0.050).
  x.clear();
  y.clear();
  for (int i = 0; i < 12; ++i) {
    x.push_back(i);
    y.push_back(1 + std::exp(-i));
  }
  a = assess_curve(x, y);
  EXPECT_TRUE(a.flattened) << a.text;
  EXPECT_DOUBLE_EQ(a.converged_at, 4.0);
  EXPECT_LT(std::abs(a.tail_change), 0.001);
  EXPECT_NE(a.text.find("flattened"), std::string::npos) << a.text;

  // Noise around one level from the first point on: it never moved, so it
  // tells nothing of convergence.
  a = assess_curve({0, 1, 2, 3, 4, 5}, {1.00, 1.01, 1.00, 1.01, 1.00, 1.01});
  EXPECT_FALSE(a.moved);
  EXPECT_FALSE(a.flattened) << a.text;
  EXPECT_NE(a.text.find("flat from its first point"), std::string::npos) << a.text;
  // A slow steady decline of 5% in all: its tail changes by 1.4% of its level
  // (within 2%) but by a third of the whole drop (more than 25%): still moving.
  x.clear();
  y.clear();
  for (int i = 0; i < 12; ++i) {
    x.push_back(i);
    y.push_back(1.05 - 0.05 * i / 11.0);
  }
  a = assess_curve(x, y);
  EXPECT_TRUE(a.moved);
  EXPECT_LT(std::abs(a.tail_change), 0.02);
  EXPECT_FALSE(a.flattened) << a.text;
  EXPECT_NE(a.text.find("still moving"), std::string::npos) << a.text;
  // A rising tail is not flat; 4 points are too few.
  a = assess_curve({0, 1, 2, 3, 4, 5}, {1.0, 0.9, 0.8, 0.8, 0.9, 1.0});
  EXPECT_FALSE(a.flattened);
  EXPECT_NE(a.text.find("rising"), std::string::npos) << a.text;
  a = assess_curve({0, 1, 2, 3}, {1, 1, 1, 1});
  EXPECT_FALSE(a.enough);
  EXPECT_FALSE(a.flattened);
  EXPECT_NE(a.text.find("too few points"), std::string::npos) << a.text;
  EXPECT_EQ(assess_curve({}, {}).points, 0u);
  EXPECT_THROW(assess_curve({0, 1}, {1}), ShapeError);
}

TEST(AblationAnalysis, LaplacianEnergyByHand) {
  // The path 0-1-2, its uniform Laplacian I - D^-1 A.
  Eigen::SparseMatrix<double> L(3, 3);
  std::vector<Eigen::Triplet<double>> t = {{0, 0, 1}, {0, 1, -1}, {1, 0, -0.5}, {1, 1, 1}, {1, 2, -0.5},
                                           {2, 1, -1}, {2, 2, 1}};
  L.setFromTriplets(t.begin(), t.end());
  const std::vector<float> tmpl = {0, 0, 5, 1, 0, 5, 2, 0, 5};
  // Frame 0: the template (no energy); frame 1: vertex 1 up by 1 in z.
  std::vector<float> x = tmpl;
  x.insert(x.end(), tmpl.begin(), tmpl.end());
  x[3 * 3 + 3 + 2] += 1.0f;
  std::vector<double> per_vertex;
  // L d = (-1, 1, -1) in z: E = 3; with scale 100, 3e4; per vertex 1e4 each.
  EXPECT_DOUBLE_EQ(laplacian_energy(L, x.data(), 2, 3, tmpl, 1.0), 3.0);
  EXPECT_DOUBLE_EQ(laplacian_energy(L, x.data(), 2, 3, tmpl, 100.0, &per_vertex), 3e4);
  ASSERT_EQ(per_vertex.size(), 3u);
  for (double e : per_vertex) EXPECT_DOUBLE_EQ(e, 1e4);
  EXPECT_DOUBLE_EQ(laplacian_energy(L, tmpl.data(), 1, 3, tmpl, 1.0), 0.0);
  // A rigid translation has no energy (L's rows sum to 0); without the
  // template subtracted, the face's own shape has some.
  std::vector<float> moved = tmpl;
  for (std::size_t k = 0; k < moved.size(); k += 3) moved[k] += 0.3f;
  EXPECT_NEAR(laplacian_energy(L, moved.data(), 1, 3, tmpl, 1.0), 0.0, 1e-12);
  EXPECT_GT(laplacian_energy(L, std::vector<float>{0, 0, 0, 1, 0, 1, 2, 0, 0}.data(), 1, 3, {}, 1.0), 0.0);
  EXPECT_THROW(laplacian_energy(L, x.data(), 1, 2, {}, 1.0), ShapeError);
  EXPECT_THROW(laplacian_energy(L, x.data(), 1, 3, {1, 2}, 1.0), ShapeError);
}

// A seeds x sequences grid: base_i * factor + seed jitter (s - 1) * jitter.
SeedGrid grid(double factor, double jitter = 0.001, int seeds = 3, int sequences = 24) {
  SeedGrid g;
  g.seeds = seeds;
  g.sequences = sequences;
  for (int s = 0; s < seeds; ++s)
    for (int i = 0; i < sequences; ++i) g.values.push_back((1.0 + 0.05 * i) * factor + (s - 1) * jitter);
  return g;
}

std::vector<CurveAssessment> curves(const std::vector<double>& converged) {
  std::vector<CurveAssessment> out;
  for (double c : converged) {
    CurveAssessment a;
    a.points = 12;
    a.enough = true;
    a.flattened = std::isfinite(c);
    a.converged_at = c;
    out.push_back(a);
  }
  return out;
}

// The loss ablation on constructed numbers: a mask that lowers d_close_3 by
// 30% and leaves d_lmk alone, a landmark loss whose effect is lost in noise,
// Lap-Mod identical but for a lower Laplacian energy.
AblationEvidence loss_ablation(double still_factor) {
  AblationEvidence e;
  e.seeds = {0, 1, 2};
  e.sequences = 24;
  e.aggregate.bootstrap_resamples = 1000;
  e.eval_interval_epochs = 0.5;
  auto variant = [&](double dver, double lmk, double close, double lap, std::vector<double> conv) {
    VariantEvidence v;
    v.grids["d_ver"] = grid(dver);
    v.grids["d_lmk"] = grid(lmk);
    v.grids["d_close_3"] = grid(close);
    v.grids["lap_energy_ratio"] = grid(lap);
    v.curves = curves(conv);
    return v;
  };
  e.variants["ver_only"] = variant(1.0, 1.0, 1.0, 2.0, {8, 8, 8});
  e.variants["wei_ver"] = variant(1.0, 1.0, 0.7, 2.0, {4, 4, 4});
  // The landmark loss: -20% on every other sequence, +20% on the rest (on
  // every seed), so the CI of the change holds 0 and is wide.
  VariantEvidence lmk = e.variants["wei_ver"];
  for (std::size_t k = 0; k < lmk.grids["d_close_3"].values.size(); ++k)
    lmk.grids["d_close_3"].values[k] *= (k % 2 == 0 ? 0.8 : 1.2);
  e.variants["wei_ver_lmk"] = lmk;
  VariantEvidence lap = lmk;
  lap.grids["lap_energy_ratio"] = grid(1.0);
  e.variants["Lap-Mod"] = lap;
  e.still_dver = grid(still_factor, 0.0);
  return e;
}

const json& claim(const json& claims, const std::string& id) {
  for (const auto& c : claims)
    if (c["id"] == id) return c;
  static const json none;
  ADD_FAILURE() << "no claim " << id;
  return none;
}

TEST(AblationAnalysis, ClaimsOnConstructedNumbers) {
  const json claims = ablation_claims(loss_ablation(2.0));  // every variant beats the still template
  ASSERT_EQ(claims.size(), 4u);
  // The mask: d_close_3 lower (supported), d_lmk unchanged: contradicted.
  const json& mask = claim(claims, "mask_lowers_closure_and_landmarks");
  ASSERT_EQ(mask["tests"].size(), 2u);
  EXPECT_EQ(mask["tests"][0]["direction"], "lower");
  EXPECT_EQ(mask["tests"][0]["verdict"], kSupported);
  EXPECT_NEAR(mask["tests"][0]["relative"].get<double>(), -0.3, 1e-6);
  EXPECT_NEAR(mask["tests"][0]["paper_relative"].get<double>(), 0.046 / 0.052 - 1, 1e-12);
  EXPECT_EQ(mask["tests"][1]["direction"], "unchanged");
  EXPECT_EQ(mask["tests"][1]["verdict"], kContradicted);
  EXPECT_EQ(mask["verdict"], kContradicted);
  EXPECT_NE(mask["rule"].get<std::string>().find("+-2%"), std::string::npos);
  // Convergence at epoch 4 against 8 on every seed: lower, -50%.
  const json& conv = claim(claims, "mask_converges_in_half_the_epochs");
  EXPECT_EQ(conv["verdict"], kSupported);
  EXPECT_DOUBLE_EQ(conv["tests"][0]["relative"].get<double>(), -0.5);
  // The landmark loss: a CI holding 0 is "cannot tell", not "unchanged".
  const json& lmk = claim(claims, "landmark_loss_cuts_closure_35");
  EXPECT_EQ(lmk["tests"][0]["direction"], "cannot tell");
  EXPECT_EQ(lmk["verdict"], kCannotTell);
  EXPECT_LT(lmk["tests"][0]["relative_low"].get<double>(), -0.02);
  EXPECT_GT(lmk["tests"][0]["relative_high"].get<double>(), 0.0);
  // Lap-Mod: the same metrics (unchanged: supported), half the energy (lower: supported).
  const json& lap = claim(claims, "lap_mod_keeps_metrics_removes_noise");
  ASSERT_EQ(lap["tests"].size(), 4u);
  for (int k = 0; k < 3; ++k) EXPECT_EQ(lap["tests"][k]["direction"], "unchanged") << k;
  EXPECT_EQ(lap["tests"][3]["quantity"], "lap_energy_ratio");
  EXPECT_EQ(lap["tests"][3]["direction"], "lower");
  EXPECT_EQ(lap["verdict"], kSupported);
  const json learned = learning_check(loss_ablation(2.0));
  EXPECT_TRUE(learned["Lap-Mod"]["learned"].get<bool>());
}

TEST(AblationAnalysis, AVariantThatDoesNotBeatTheStillTemplateMakesItsClaimsNotTestable) {
  // The still template's d_ver equals ver_only's and wei_ver's: they did not
  // learn (their CI is not below it), so their claims are not testable, even
  // the one whose numbers say "lower".
  AblationEvidence e = loss_ablation(1.0);
  e.variants["wei_ver_lmk"].grids["d_ver"] = grid(0.5);
  e.variants["Lap-Mod"].grids["d_ver"] = grid(0.5);
  const json learned = learning_check(e);
  EXPECT_FALSE(learned["ver_only"]["learned"].get<bool>());
  EXPECT_FALSE(learned["wei_ver"]["learned"].get<bool>());
  EXPECT_TRUE(learned["Lap-Mod"]["learned"].get<bool>());
  EXPECT_NE(learned["ver_only"]["text"].get<std::string>().find("did not learn"), std::string::npos);
  const json claims = ablation_claims(e);
  const json& mask = claim(claims, "mask_lowers_closure_and_landmarks");
  EXPECT_EQ(mask["verdict"], kNotTestable);
  EXPECT_EQ(mask["tests"][0]["direction"], "lower");  // still shown
  EXPECT_EQ(mask["tests"][0]["verdict"], kNotTestable);
  EXPECT_NE(mask["tests"][0]["note"].get<std::string>().find("wei_ver and ver_only did not beat the still template"),
            std::string::npos)
      << mask["tests"][0]["note"];
  EXPECT_EQ(claim(claims, "landmark_loss_cuts_closure_35")["verdict"], kNotTestable);  // wei_ver did not learn
  EXPECT_EQ(claim(claims, "lap_mod_keeps_metrics_removes_noise")["verdict"], kSupported);
  // Worse than the still template: did not learn either.
  e.still_dver = grid(0.4, 0.0);
  EXPECT_FALSE(learning_check(e)["Lap-Mod"]["learned"].get<bool>());
  // No still template: not compared (null), and the claims are judged.
  e.still_dver.reset();
  EXPECT_TRUE(learning_check(e)["ver_only"]["learned"].is_null());
  const json judged = ablation_claims(e);
  EXPECT_EQ(claim(judged, "mask_lowers_closure_and_landmarks")["verdict"], kContradicted);
}

TEST(AblationAnalysis, ConvergenceNeedsFlattenedCurves) {
  AblationEvidence e = loss_ablation(2.0);
  e.variants["ver_only"].curves = curves({8, std::nan(""), 8});
  const json claims = ablation_claims(e);
  const json& conv = claim(claims, "mask_converges_in_half_the_epochs");
  EXPECT_EQ(conv["verdict"], kCannotTell);
  EXPECT_NE(conv["tests"][0]["note"].get<std::string>().find("not flattened: ver_only@s1"), std::string::npos)
      << conv["tests"][0]["note"];
  // The margin is no finer than the validation interval: 2 epochs of 8 is 25%.
  e = loss_ablation(2.0);
  e.eval_interval_epochs = 2.0;
  e.variants["wei_ver"].curves = curves({7, 7, 7});
  const json claims2 = ablation_claims(e);
  const json& c2 = claim(claims2, "mask_converges_in_half_the_epochs");
  EXPECT_DOUBLE_EQ(c2["tests"][0]["margin"].get<double>(), 0.25);
  EXPECT_EQ(c2["tests"][0]["direction"], "unchanged");  // -12.5%, within one validation interval
}

}  // namespace
}  // namespace tb
