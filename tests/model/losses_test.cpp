// Stage II's loss terms (model/losses.h).

#include <array>
#include <cmath>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/landmarks.h"
#include "core/topology.h"
#include "model/losses.h"
#include "model/training_plan.h"

namespace tb {
namespace {

// Two triangles sharing an edge: 4 vertices.
Topology quad() { return Topology(4, {{0, 1, 2}, {0, 2, 3}}); }

TEST(Losses, LapModIsZeroForATranslationAndMatchesTheFrameLaplacian) {
  const auto l = nn::laplacian_tensor(quad().uniform_laplacian());
  // Every vertex moved by the same vector: the Laplacian of each column is 0.
  auto w = torch::zeros({12, 2});
  for (int v = 0; v < 4; ++v) {
    w[3 * v][0] = 1.0f;
    w[3 * v + 2][1] = -2.0f;
  }
  EXPECT_NEAR(nn::lap_mod_loss(w, l).item<double>(), 0.0, 1e-12);
  // Random W: Lap-Mod equals the per-frame Laplacian of the frames W e_d,
  // averaged over d.
  torch::manual_seed(1);
  w = torch::randn({12, 3});
  const auto frames = w.t().unsqueeze(0);  // [1, D frames, 3V]
  EXPECT_NEAR(nn::lap_mod_loss(w, l).item<double>(),
              nn::frame_laplacian_loss(frames, torch::Tensor(), l).item<double>(), 1e-6);
  // Hand value: one vertex moved by 1 in x; uniform L row i: x_i - mean of its neighbours.
  // Vertex 1 (neighbours 0, 2): L x = [-1/3, 1, -1/3, 0] for x = e_1 (vertices 0 and 2 have 3
  // neighbours each, vertex 3 is not next to 1) -> squares 1/9 + 1 + 1/9; y, z zero; mean over 12.
  auto e = torch::zeros({12, 1});
  e[3][0] = 1.0f;
  EXPECT_NEAR(nn::lap_mod_loss(e, l).item<double>(), (1.0 / 9 + 1.0 + 1.0 / 9) / 12.0, 1e-6);
}

TEST(Losses, LapModGradientReachesOnlyW) {
  const auto l = nn::laplacian_tensor(quad().uniform_laplacian());
  auto w = torch::randn({12, 2}, torch::requires_grad());
  nn::lap_mod_loss(w, l).backward();
  ASSERT_TRUE(w.grad().defined());
  EXPECT_GT(w.grad().abs().sum().item<double>(), 0.0);
}

TEST(Losses, TikhonovIsTheMeanSquare) {
  const auto w = torch::tensor({1.0f, -2.0f, 3.0f, 0.0f, 0.0f, 0.0f}).view({6, 1});
  EXPECT_FLOAT_EQ(nn::tikhonov_loss(w).item<float>(), 14.0f / 6.0f);
}

TEST(Losses, WeightedVertexMaeOnHandValuesIgnoresPadding) {
  // One item, 2 frames (the second padding), 2 vertices weighted 1 and 3.
  auto pred = torch::zeros({1, 2, 6});
  auto gt = torch::zeros({1, 2, 6});
  pred[0][0][0] = 1.0f;   // vertex 0 x off by 1
  pred[0][0][4] = 2.0f;   // vertex 1 y off by 2
  pred[0][1][0] = 100.0f; // padding: ignored
  const auto pad = torch::tensor({false, true}).view({1, 2});
  const auto w = torch::tensor({1.0f, 3.0f});
  // (1 * 1 + 3 * 2) / (3 * 1 frame * 4) = 7 / 12
  EXPECT_NEAR(nn::vertex_mae(pred, gt, pad, w).item<double>(), 7.0 / 12.0, 1e-7);
  // Unweighted: (1 + 2) / (3 * 1 * 2) = 0.5
  EXPECT_NEAR(nn::vertex_mae(pred, gt, pad, torch::ones({2})).item<double>(), 0.5, 1e-7);
  EXPECT_THROW(nn::vertex_mae(pred, gt, pad, torch::ones({3})), ShapeError);
}

TEST(Losses, TemporalMaeComparesFirstDifferences) {
  // A constant offset has the ground truth's differences: zero temporal loss.
  auto gt = torch::randn({2, 5, 6});
  EXPECT_NEAR(nn::temporal_mae(gt + 3.0, gt, torch::Tensor(), torch::ones({2})).item<double>(), 0.0, 1e-6);
  // A jump between frames 1 and 2 of item 0 by 1 in one coordinate of one of 2 vertices:
  // one difference of 8 (2 items x 4) is off by 1 -> 1 / (3 * 8 * 2).
  auto pred = gt.clone();
  pred[0].slice(0, 2).select(1, 0) += 1.0;
  EXPECT_NEAR(nn::temporal_mae(pred, gt, torch::Tensor(), torch::ones({2})).item<double>(), 1.0 / 48.0, 1e-6);
}

TEST(Losses, LandmarkMaeUsesTheBarycentricPointsAndWeighsTheInnerMouth) {
  // 68 landmarks on 70 vertices: landmark l at the midpoint of vertices l and l + 1.
  std::vector<LandmarkEmbedding::Landmark> lms;
  for (int l = 0; l < 68; ++l) lms.push_back({{l, l + 1, l + 2}, {0.5f, 0.5f, 0.0f}});
  const LandmarkEmbedding e(lms);
  const auto m = nn::landmark_matrix(e, 70);
  auto gt = torch::randn({1, 3, 210});
  // The landmarks of a frame are the midpoints.
  const auto k = nn::landmarks_of(gt, m);
  ASSERT_EQ(k.sizes(), (std::vector<std::int64_t>{1, 3, 204}));
  EXPECT_NEAR(k[0][1][3 * 10 + 2].item<float>(), 0.5f * (gt[0][1][3 * 10 + 2] + gt[0][1][3 * 11 + 2]).item<float>(),
              1e-6);
  // Vertex 65 moved by 2 in x moves landmarks 64 and 65 by 1 (both inner mouth,
  // weight 4): (4 * 1 + 4 * 1) / (3 * 3 frames * (60 + 8 * 4)) per frame, 3 frames.
  auto pred = gt.clone();
  pred.select(2, 3 * 65) += 2.0;
  const auto w = nn::landmark_weights(68, 4.0);
  EXPECT_NEAR(nn::landmark_mae(pred, gt, torch::Tensor(), m, w).item<double>(), 8.0 / (3.0 * 92.0), 1e-5);
  // Vertex 60 moved by 2 moves landmarks 59 (weight 1) and 60 (inner mouth, weight 4).
  pred = gt.clone();
  pred.select(2, 3 * 60) += 2.0;
  EXPECT_NEAR(nn::landmark_mae(pred, gt, torch::Tensor(), m, w).item<double>(), 5.0 / (3.0 * 92.0), 1e-5);
  EXPECT_THROW(nn::landmark_weights(51, 2.0), ConfigError);
  EXPECT_THROW(nn::landmark_matrix(e, 60), ShapeError);
}

// A strip of triangles (i, i + 1, i + 2) over n vertices.
Topology strip(int n) {
  std::vector<std::array<std::int32_t, 3>> faces;
  for (int i = 0; i + 2 < n; ++i) faces.push_back({i, i + 1, i + 2});
  return Topology(n, faces);
}

// Relative agreement of two tensors (max |a - b| over max |b|).
double relative(const torch::Tensor& a, const torch::Tensor& b) {
  return ((a.to(torch::kFloat64) - b.to(torch::kFloat64)).abs().max() / b.to(torch::kFloat64).abs().max()).item<double>();
}

// linear_vertex_and_temporal_mae against vertex_mae + temporal_mae of the
// layer's output: values and the gradients of x, W and b.
struct LinearCase {
  torch::Tensor x, w, b, gt, pad, weights;
};

void expect_linear_maes_match(const LinearCase& c, bool temporal, const std::string& what) {
  auto xa = c.x.clone().requires_grad_(true), wa = c.w.clone().requires_grad_(true), ba = c.b.clone().requires_grad_(true);
  auto xb = c.x.clone().requires_grad_(true), wb = c.w.clone().requires_grad_(true), bb = c.b.clone().requires_grad_(true);
  const auto pa = torch::nn::functional::linear(xa, wa, ba);
  const auto va = nn::vertex_mae(pa, c.gt, c.pad, c.weights);
  const auto [vb, tb] = nn::linear_vertex_and_temporal_mae(xb, wb, bb, c.gt, c.pad, c.weights, temporal);
  EXPECT_NEAR(vb.item<double>(), va.item<double>(), 1e-6 * va.item<double>()) << what;
  // Different factors on the two terms reach the gradient as they should.
  torch::Tensor la = 0.7 * va, lb = 0.7 * vb;
  if (temporal) {
    const auto ta = nn::temporal_mae(pa, c.gt, c.pad, c.weights);
    EXPECT_NEAR(tb.item<double>(), ta.item<double>(), 1e-6 * ta.item<double>()) << what;
    la = la + 1.3 * ta;
    lb = lb + 1.3 * tb;
  } else {
    EXPECT_FALSE(tb.defined()) << what;
  }
  la.backward();
  lb.backward();
  EXPECT_LT(relative(xb.grad(), xa.grad()), 1e-5) << what;
  EXPECT_LT(relative(wb.grad(), wa.grad()), 1e-5) << what;
  EXPECT_LT(relative(bb.grad(), ba.grad()), 1e-5) << what;
  if (c.pad.defined()) {
    // Frames past an item's length have no gradient.
    EXPECT_EQ((xb.grad() * c.pad.unsqueeze(-1)).abs().max().item<float>(), 0.0f) << what;
  }
}

TEST(Losses, TheFusedLinearMaesEqualTheFormulasAndTheirGradients) {
  torch::manual_seed(5);
  // Three items of 7, 4 and 6 frames (padded to 7), 9 vertices. Small
  // integers throughout, so that the layer's output is exact and a third of
  // the coordinates lie exactly on the ground truth (the sign's tie at 0).
  LinearCase c;
  c.x = torch::randint(-3, 4, {3, 7, 4}).to(torch::kFloat32);
  c.w = torch::randint(-3, 4, {27, 4}).to(torch::kFloat32);
  c.b = torch::randint(-3, 4, {27}).to(torch::kFloat32);
  const auto exact = torch::nn::functional::linear(c.x, c.w, c.b);
  c.gt = torch::where(torch::rand({3, 7, 27}) < 0.33, exact, exact + torch::randn({3, 7, 27}));
  c.pad = torch::arange(7).unsqueeze(0) >= torch::tensor({7, 4, 6}).unsqueeze(1);
  c.weights = torch::rand({9}) + 0.5;
  ASSERT_GT(c.gt.eq(exact).sum().item<std::int64_t>(), 100);
  expect_linear_maes_match(c, true, "padded, temporal");
  expect_linear_maes_match(c, false, "padded");
  LinearCase none = c;
  none.pad = torch::Tensor();
  expect_linear_maes_match(none, true, "no padding, temporal");
  // In blocks of 256 coordinates (here 2.7 blocks), with a padding hole
  // inside an item (frame 2 of item 0: the pairs (1, 2) and (2, 3) are out,
  // (3, 4) is in).
  LinearCase wide;
  wide.x = torch::randn({2, 6, 4});
  wide.w = torch::randn({690, 4});
  wide.b = torch::randn({690});
  wide.gt = torch::randn({2, 6, 690});
  wide.pad = torch::zeros({2, 6}, torch::kBool);
  wide.pad[0][2] = true;
  wide.pad[1].slice(0, 4).fill_(true);
  wide.weights = torch::rand({230}) + 0.5;
  expect_linear_maes_match(wide, true, "blocks, a hole");
  // More valid frames than one product of the forward pass takes (64): pairs
  // across the tiles.
  LinearCase tall;
  tall.x = torch::randn({2, 75, 3});
  tall.w = torch::randn({60, 3});
  tall.b = torch::randn({60});
  tall.gt = torch::randn({2, 75, 60});
  tall.pad = torch::arange(75).unsqueeze(0) >= torch::tensor({75, 71}).unsqueeze(1);
  tall.weights = torch::rand({20}) + 0.5;
  expect_linear_maes_match(tall, true, "tiles");
  // The hand value of TemporalMaeComparesFirstDifferences (the layer the identity).
  const auto g2 = torch::randn({2, 5, 6});
  auto p2 = g2.clone();
  p2[0].slice(0, 2).select(1, 0) += 1.0;
  const auto eye = torch::eye(6), zero = torch::zeros({6});
  EXPECT_NEAR(
      nn::linear_vertex_and_temporal_mae(p2, eye, zero, g2, torch::Tensor(), torch::ones({2}), true).second.item<double>(),
      1.0 / 48.0, 1e-6);
  EXPECT_THROW(nn::linear_vertex_and_temporal_mae(p2, eye, zero, g2, torch::Tensor(), torch::ones({3}), true), ShapeError);
  EXPECT_THROW(nn::linear_vertex_and_temporal_mae(p2, eye.slice(0, 0, 3), zero, g2, torch::Tensor(), torch::ones({2}), true),
               ShapeError);
  EXPECT_THROW(nn::linear_vertex_and_temporal_mae(p2.slice(1, 0, 1), eye, zero, g2.slice(1, 0, 1), torch::Tensor(),
                                                  torch::ones({2}), true),
               ShapeError);
}

// stage_two_loss (landmarks from the rows of W, the fused MAEs) against the
// formulas term by term from the vertices (stage_two_loss_reference):
// every term and the gradients of the resampled frames, W and the bias.
TEST(Losses, StageTwoLossEqualsTheReferenceFormulasAndTheirGradients) {
  const std::int64_t v = 100, d = 5;  // 300 coordinates: more than one block of the fused pass
  std::vector<std::int32_t> ids;
  std::vector<float> bary;
  for (int l = 0; l < 68; ++l) {
    ids.insert(ids.end(), {l, l + 1, l + 2});
    bary.insert(bary.end(), {0.2f, 0.5f, 0.3f});
  }
  ids[3 * 10 + 2] = 10;  // a landmark naming one vertex twice
  nn::StageTwoLossContext c;
  torch::manual_seed(6);
  c.weights = torch::rand({v}) + 0.5;
  c.ones = torch::ones({v});
  c.set_landmarks(ids, bary, v);
  c.landmark_weights = nn::landmark_weights(68, 2.0);
  c.laplacian = nn::laplacian_tensor(strip(static_cast<int>(v)).uniform_laplacian());
  const std::vector<std::int64_t> frames = {6, 3, 5};
  const auto pad = torch::arange(6).unsqueeze(0) >= torch::tensor(frames).unsqueeze(1);
  const auto target = torch::randn({3, 6, 3 * v});
  const auto x0 = torch::randn({3, 6, d}).masked_fill(pad.unsqueeze(-1), 0.0);  // zero past the frames, as HeadOutput's
  const auto w0 = torch::randn({3 * v, d}) * 0.5, b0 = torch::randn({3 * v});
  std::vector<StageTwoLoss> options(5);
  options[1].temporal = false;
  options[2].vertex_mask = false;
  options[2].regulariser = Regulariser::kTikhonov;
  options[3].landmarks = false;
  options[3].regulariser = Regulariser::kNone;
  options[4].inner_mouth_weight = 3.0;
  const std::vector<nn::StageTwoScales> scales = {{}, {0.4, 0.3, false}};
  for (std::size_t i = 0; i < options.size(); ++i) {
    for (const auto& sc : scales) {
      c.landmark_weights = nn::landmark_weights(68, options[i].inner_mouth_weight);
      auto xa = x0.clone().requires_grad_(true), wa = w0.clone().requires_grad_(true), ba = b0.clone().requires_grad_(true);
      auto xb = x0.clone().requires_grad_(true), wb = w0.clone().requires_grad_(true), bb = b0.clone().requires_grad_(true);
      const auto pred_a = torch::nn::functional::linear(xa, wa, ba).masked_fill(pad.unsqueeze(-1), 0.0);
      const auto ra = nn::stage_two_loss_reference(options[i], c, pred_a, target, pad, wa, sc);
      const auto rb = nn::stage_two_loss(options[i], c, xb, target, pad, wb, bb, sc);
      ASSERT_EQ(ra.terms.size(), rb.terms.size()) << i;
      for (const auto& [name, value] : ra.terms) {
        EXPECT_NEAR(rb.terms.at(name), value, 1e-5 * std::abs(value) + 1e-12) << i << " " << name;
      }
      EXPECT_NEAR(rb.total.item<double>(), ra.total.item<double>(), 1e-5 * ra.total.item<double>()) << i;
      ra.total.backward();
      rb.total.backward();
      EXPECT_LT(relative(xb.grad(), xa.grad()), 1e-5) << i;
      EXPECT_LT(relative(wb.grad(), wa.grad()), 1e-5) << i;
      EXPECT_LT(relative(bb.grad(), ba.grad()), 1e-5) << i;
    }
  }
  EXPECT_THROW(c.set_landmarks({0, 1, 100}, {1.0f, 0.0f, 0.0f}, v), ShapeError);
}

}  // namespace
}  // namespace tb
