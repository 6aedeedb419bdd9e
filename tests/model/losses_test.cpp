// Stage II's loss terms (model/losses.h).

#include <vector>

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/landmarks.h"
#include "core/topology.h"
#include "model/losses.h"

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

}  // namespace
}  // namespace tb
