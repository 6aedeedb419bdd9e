#pragma once
// Stage II's loss terms (DESIGN.md section 7; the paper's equation s2loss),
// internal to the model layer (includes libtorch).
//
// Shapes: B items, F frames, V vertices; vertex arrays are [B, F, 3V] with
// x, y, z of each vertex together (the datasets' layout); W is F_s2's last
// weight [3V, D] (model/network.h vertex_head.out.weight), its rows in the
// same order.
//
//   lap_mod(W, L)        = mean over v, c, d of ((L W_c)_vd)^2
//                          W_c: the V x D matrix of coordinate c's rows
//   tikhonov(W)          = mean over every entry of W^2 (the same normalisation)
//   frame_laplacian(X,L) = mean over the valid frames t and v, c of ((L X_tc)_v)^2
//                          the Laplacian of every predicted frame, which
//                          Lap-Mod replaces; lap_mod(W) == frame_laplacian of
//                          the frame W e_d averaged over d (tested)
//   vertex_mae(P, G, w)  = sum_{t,v} w_v sum_c |P - G| / (3 * valid frames * sum_v w_v)
//   temporal_mae(P, G, w)= vertex_mae of the first differences over time (within each item)
//   landmark_mae(P, G, M, w) = vertex_mae of the landmarks K = M X (M: [L, V]
//                          barycentric weights of the embedding) with weights w [L]
// L is a V x V mesh Laplacian (core/topology.h: uniform or cotangent) as a
// sparse tensor (laplacian_tensor).

#include <map>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/SparseCore>
#include <torch/torch.h>

#include "core/landmarks.h"
#include "model/training_plan.h"

namespace tb::nn {

// A float32 sparse COO tensor [V, V] of an Eigen sparse matrix.
torch::Tensor laplacian_tensor(const Eigen::SparseMatrix<double>& laplacian);

torch::Tensor lap_mod_loss(const torch::Tensor& w, const torch::Tensor& laplacian);
torch::Tensor tikhonov_loss(const torch::Tensor& w);
// verts [B, F, 3V]; pad [B, F] bool (true at padding), or undefined for none.
torch::Tensor frame_laplacian_loss(const torch::Tensor& verts, const torch::Tensor& pad,
                                   const torch::Tensor& laplacian);
// pred, gt [B, F, 3V]; pad as above; weights [V] (all ones for ver_only).
torch::Tensor vertex_mae(const torch::Tensor& pred, const torch::Tensor& gt, const torch::Tensor& pad,
                         const torch::Tensor& weights);
torch::Tensor temporal_mae(const torch::Tensor& pred, const torch::Tensor& gt, const torch::Tensor& pad,
                           const torch::Tensor& weights);

// The [L, V] matrix of an embedding's barycentric weights (row l: landmark
// l's three vertices and weights). Throws ShapeError when a vertex id is
// outside [0, vertices).
torch::Tensor landmark_matrix(const LandmarkEmbedding& embedding, std::int64_t vertices);
// Landmarks of vertex frames [B, F, 3V] -> [B, F, 3L], coordinates together.
torch::Tensor landmarks_of(const torch::Tensor& verts, const torch::Tensor& matrix);
// Weights [L] of the 68 iBUG landmarks: 1, and `inner_mouth` for the inner
// lips 60-67 (the paper weights those higher). Throws ConfigError when
// landmarks != 68 or inner_mouth is not positive.
torch::Tensor landmark_weights(std::int64_t landmarks, double inner_mouth);
torch::Tensor landmark_mae(const torch::Tensor& pred, const torch::Tensor& gt, const torch::Tensor& pad,
                           const torch::Tensor& matrix, const torch::Tensor& weights);

// vertex_mae and temporal_mae (when `temporal`) of pred = x W^T + b (F_s2's
// last layer), in one pass and without forming pred; equal to them up to
// float rounding (the sums are taken in double) and differentiable in x, w
// and b: the forward pass keeps the signs of the errors and of their first
// differences (int8), the backward pass scales them. x [B, F, D] float32,
// w [J, D], b [J], gt [B, F, J] with J = 3K coordinates of K points, pad
// [B, F] (or undefined), weights [K]. The frames past an item's length are
// left out of the products. Returns {vertex, temporal}; temporal is
// undefined when `temporal` is false. Throws ShapeError as the two do.
std::pair<torch::Tensor, torch::Tensor> linear_vertex_and_temporal_mae(const torch::Tensor& x, const torch::Tensor& w,
                                                                       const torch::Tensor& b, const torch::Tensor& gt,
                                                                       const torch::Tensor& pad,
                                                                       const torch::Tensor& weights, bool temporal);

// Stage II's whole loss, as a training step computes it (model/training.h;
// the bench's BM_StageTwoStep runs the same function):
//   L = vertex_mae(w) [+ temporal_mae(w)] [+ landmark_mae(lw) (+ its temporal term)]
//       + lambda * (lap_mod(W) | tikhonov(W) | 0)
// each data term multiplied by its scale (a data-parallel rank's share of
// the global batch: `frames` for the per-frame terms, `pairs` for the
// first-difference terms); the regulariser is added only when
// parameter_terms (rank 0).
// The predicted landmarks are not taken from the vertices: landmark
// coordinate 3l + c is sum_k b_lk (W x + bias)_{3 v_lk + c}, so they are
// x W_K^T + bias_K with W_K [3L, D] the barycentric combinations of W's rows
// (and bias_K of the bias's), computed from the resampled hidden frames x;
// the ground truth's by the same combinations of the target's columns.
// Both MAE pairs are linear_vertex_and_temporal_mae.
struct StageTwoLossContext {
  torch::Tensor weights;           // [V] the weighting mask
  torch::Tensor ones;              // [V] all ones (ver_only)
  torch::Tensor landmark_rows;     // [3L, 3] int64: row 3l + c holds 3 v_lk + c, k = 0..2 (set_landmarks)
  torch::Tensor landmark_bary;     // [3L, 3] float: row 3l + c holds b_lk
  torch::Tensor landmark_weights;  // [L] landmark_weights
  torch::Tensor laplacian;         // [V, V] sparse (lap_mod)

  // landmark_rows and landmark_bary from an embedding's vertex ids and
  // weights, L x 3 each, row-major. Throws ShapeError when an id is outside
  // [0, vertices).
  void set_landmarks(const std::vector<std::int32_t>& ids, const std::vector<float>& bary, std::int64_t vertices);
};
struct StageTwoScales {
  double frames = 1;             // the per-frame terms' factor
  double pairs = 1;              // the first-difference terms' factor
  bool parameter_terms = true;   // add the regulariser
};
struct StageTwoTerms {
  torch::Tensor total;                  // the scalar to differentiate
  std::map<std::string, double> terms;  // each term's value as added (the regulariser's before lambda; 0 when not added)
};
// resampled [B, F, D] (model/network.h NetworkImpl::resampled: F_s2 before
// its last layer; the values past an item's frames do not count), target
// [B, F, 3V], pad [B, F] bool; w_out, b_out F_s2's last weight [3V, D] and
// bias [3V]. The vertices are never formed (linear_vertex_and_temporal_mae).
StageTwoTerms stage_two_loss(const StageTwoLoss& o, const StageTwoLossContext& c, const torch::Tensor& resampled,
                             const torch::Tensor& target, const torch::Tensor& pad, const torch::Tensor& w_out,
                             const torch::Tensor& b_out, const StageTwoScales& s = {});
// The same loss by the formulas above term by term from the vertices
// (vertex_mae, temporal_mae, landmark_mae of the dense [L, V] landmark
// matrix), the reference the tests hold stage_two_loss to. pred [B, F, 3V]
// zero past each item's frames.
StageTwoTerms stage_two_loss_reference(const StageTwoLoss& o, const StageTwoLossContext& c, const torch::Tensor& pred,
                                       const torch::Tensor& target, const torch::Tensor& pad,
                                       const torch::Tensor& w_out, const StageTwoScales& s = {});

}  // namespace tb::nn
