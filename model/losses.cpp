#include "model/losses.h"

#include <cmath>

#include "core/error.h"

namespace tb::nn {

namespace {

void check_verts(const torch::Tensor& x, const char* what) {
  TB_CHECK(x.dim() == 3 && x.size(2) % 3 == 0, ShapeError, "{}: vertices must be [B, F, 3V], not {} dimensions", what,
           x.dim());
}

// [B, F] float: 1 at valid frames.
torch::Tensor valid_of(const torch::Tensor& x, const torch::Tensor& pad) {
  if (!pad.defined()) return torch::ones({x.size(0), x.size(1)}, x.options());
  TB_CHECK(pad.dim() == 2 && pad.size(0) == x.size(0) && pad.size(1) == x.size(1), ShapeError,
           "the padding mask must be [B, F] = [{}, {}]", x.size(0), x.size(1));
  return pad.logical_not().to(x.dtype());
}

// (L Y) for Y [V, K] dense.
torch::Tensor apply(const torch::Tensor& laplacian, const torch::Tensor& y) {
  TB_CHECK(laplacian.dim() == 2 && laplacian.size(0) == y.size(0) && laplacian.size(1) == y.size(0), ShapeError,
           "the Laplacian is [{}, {}] for {} vertices", laplacian.size(0), laplacian.size(1), y.size(0));
  return torch::mm(laplacian, y);
}

}  // namespace

torch::Tensor laplacian_tensor(const Eigen::SparseMatrix<double>& l) {
  std::vector<std::int64_t> rows, cols;
  std::vector<float> values;
  for (int k = 0; k < l.outerSize(); ++k) {
    for (Eigen::SparseMatrix<double>::InnerIterator it(l, k); it; ++it) {
      rows.push_back(it.row());
      cols.push_back(it.col());
      values.push_back(static_cast<float>(it.value()));
    }
  }
  const auto n = static_cast<std::int64_t>(values.size());
  auto index = torch::stack({torch::tensor(rows, torch::kInt64), torch::tensor(cols, torch::kInt64)});
  auto v = torch::from_blob(values.data(), {n}, torch::kFloat32).clone();
  return torch::sparse_coo_tensor(index.view({2, n}), v, {l.rows(), l.cols()}).coalesce();
}

torch::Tensor lap_mod_loss(const torch::Tensor& w, const torch::Tensor& laplacian) {
  TB_CHECK(w.dim() == 2 && w.size(0) % 3 == 0, ShapeError, "Lap-Mod: W must be [3V, D], not [{}, {}]", w.size(0),
           w.dim() > 1 ? w.size(1) : 0);
  const auto v = w.size(0) / 3, d = w.size(1);
  // Rows 3v + c: [V, 3 D], one column per (c, d).
  return apply(laplacian, w.reshape({v, 3 * d})).pow(2).mean();
}

torch::Tensor tikhonov_loss(const torch::Tensor& w) { return w.pow(2).mean(); }

torch::Tensor frame_laplacian_loss(const torch::Tensor& verts, const torch::Tensor& pad,
                                   const torch::Tensor& laplacian) {
  check_verts(verts, "the frame Laplacian");
  const auto b = verts.size(0), f = verts.size(1), v = verts.size(2) / 3;
  const auto valid = valid_of(verts, pad);  // [B, F]
  // [V, 3 B F]: every frame's coordinates as columns.
  const auto cols = verts.reshape({b * f, v, 3}).permute({1, 0, 2}).reshape({v, b * f * 3});
  const auto e = apply(laplacian, cols).pow(2).reshape({v, b * f, 3}).sum(std::vector<std::int64_t>{0, 2});  // per frame
  return (e * valid.reshape({b * f})).sum() / (valid.sum().clamp_min(1.0) * v * 3);
}

torch::Tensor vertex_mae(const torch::Tensor& pred, const torch::Tensor& gt, const torch::Tensor& pad,
                         const torch::Tensor& weights) {
  check_verts(pred, "vertex MAE");
  TB_CHECK(pred.sizes() == gt.sizes(), ShapeError, "vertex MAE: prediction and ground truth shapes differ");
  const auto b = pred.size(0), f = pred.size(1), v = pred.size(2) / 3;
  TB_CHECK(weights.dim() == 1 && weights.size(0) == v, ShapeError, "vertex MAE: {} weights for {} vertices",
           weights.numel(), v);
  const auto valid = valid_of(pred, pad);
  const auto err = (pred - gt).abs().reshape({b, f, v, 3}).sum(3);  // [B, F, V]
  const auto weighted = (err * weights.view({1, 1, v})).sum(2);     // [B, F]
  return (weighted * valid).sum() / (valid.sum().clamp_min(1.0) * 3.0 * weights.sum());
}

torch::Tensor temporal_mae(const torch::Tensor& pred, const torch::Tensor& gt, const torch::Tensor& pad,
                           const torch::Tensor& weights) {
  check_verts(pred, "temporal MAE");
  TB_CHECK(pred.size(1) >= 2, ShapeError, "temporal MAE: {} frames give no difference", pred.size(1));
  const auto dp = pred.slice(1, 1) - pred.slice(1, 0, -1);
  const auto dg = gt.slice(1, 1) - gt.slice(1, 0, -1);
  // A difference is valid when both of its frames are.
  torch::Tensor dpad;
  if (pad.defined()) dpad = pad.slice(1, 1).logical_or(pad.slice(1, 0, -1));
  return vertex_mae(dp, dg, dpad, weights);
}

torch::Tensor landmark_matrix(const LandmarkEmbedding& embedding, std::int64_t vertices) {
  embedding.check_within(vertices);
  const auto l = static_cast<std::int64_t>(embedding.size());
  auto m = torch::zeros({l, vertices}, torch::kFloat32);
  auto* p = m.data_ptr<float>();
  for (std::int64_t i = 0; i < l; ++i) {
    const auto& lm = embedding.landmarks()[static_cast<std::size_t>(i)];
    for (int k = 0; k < 3; ++k) p[i * vertices + lm.vertices[k]] += lm.weights[k];
  }
  return m;
}

torch::Tensor landmarks_of(const torch::Tensor& verts, const torch::Tensor& matrix) {
  check_verts(verts, "landmarks");
  const auto b = verts.size(0), f = verts.size(1), v = verts.size(2) / 3;
  TB_CHECK(matrix.dim() == 2 && matrix.size(1) == v, ShapeError, "landmarks: the embedding is for {} vertices, the "
           "frames have {}", matrix.dim() == 2 ? matrix.size(1) : 0, v);
  // [L, V] x [V, 3 B F] -> [L, B F, 3] -> [B, F, 3L].
  const auto cols = verts.reshape({b * f, v, 3}).permute({1, 0, 2}).reshape({v, b * f * 3});
  return torch::mm(matrix, cols).reshape({matrix.size(0), b * f, 3}).permute({1, 0, 2}).reshape({b, f, -1});
}

torch::Tensor landmark_weights(std::int64_t landmarks, double inner_mouth) {
  TB_CHECK(landmarks == 68, ConfigError, "landmark weights: {} landmarks; the inner mouth is defined for the 68 iBUG "
           "landmarks", landmarks);
  TB_CHECK(std::isfinite(inner_mouth) && inner_mouth > 0.0, ConfigError,
           "landmark weights: inner_mouth {} is not a positive number", inner_mouth);
  auto w = torch::ones({68});
  w.slice(0, 60, 68).fill_(inner_mouth);
  return w;
}

torch::Tensor landmark_mae(const torch::Tensor& pred, const torch::Tensor& gt, const torch::Tensor& pad,
                           const torch::Tensor& matrix, const torch::Tensor& weights) {
  return vertex_mae(landmarks_of(pred, matrix), landmarks_of(gt, matrix), pad, weights);
}

StageTwoTerms stage_two_loss(const StageTwoLoss& o, const StageTwoLossContext& c, const torch::Tensor& pred,
                             const torch::Tensor& target, const torch::Tensor& pad, const torch::Tensor& w_out,
                             const StageTwoScales& s) {
  StageTwoTerms out;
  const auto& w = o.vertex_mask ? c.weights : c.ones;
  auto add = [&](const char* name, torch::Tensor t, bool pairs) {
    const double scale = pairs ? s.pairs : s.frames;
    if (scale != 1.0) t = t * scale;
    out.terms[name] = t.item<double>();
    out.total = out.total.defined() ? out.total + t : t;
  };
  add("vertex", vertex_mae(pred, target, pad, w), false);
  if (o.temporal) add("vertex_temporal", temporal_mae(pred, target, pad, w), true);
  if (o.landmarks) {
    const auto kp = landmarks_of(pred, c.landmark_matrix), kg = landmarks_of(target, c.landmark_matrix);
    add("landmark", vertex_mae(kp, kg, pad, c.landmark_weights), false);
    if (o.temporal) add("landmark_temporal", temporal_mae(kp, kg, pad, c.landmark_weights), true);
  }
  if (o.regulariser != "none" && o.lambda > 0) {
    if (!s.parameter_terms) {
      out.terms[o.regulariser] = 0.0;
    } else {
      const auto r = o.regulariser == "lap_mod" ? lap_mod_loss(w_out, c.laplacian) : tikhonov_loss(w_out);
      out.terms[o.regulariser] = r.item<double>();
      out.total = out.total + o.lambda * r;
    }
  }
  return out;
}

}  // namespace tb::nn
