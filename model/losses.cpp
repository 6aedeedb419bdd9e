#include "model/losses.h"

#include <algorithm>
#include <cmath>

#include <ATen/Parallel.h>

#include "core/error.h"
#include "model/mae_kernels.h"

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

namespace {

// vertex_mae and temporal_mae of pred = x W^T + b in one pass. Row i of
// the valid frames (pad false), w3 [J] the weight of each coordinate's point:
//   vertex   = sum_i sum_j w3_j |e_ij| / z1,            e = pred - gt
//   temporal = sum_i pair_i sum_j w3_j |d_ij| / z2,     d_i = (p_i - p_{i-1}) - (g_i - g_{i-1})
// pair_i: frames i and i - 1 are one item's consecutive valid frames; z1, z2
// the denominators of vertex_mae (3 x valid frames x sum of weights) and of
// temporal_mae (3 x valid pairs x sum). The forward pass works in tiles of
// kRows valid frames: their predictions are made (one matrix product),
// compared with the target and dropped, so the [B, F, J] prediction is never
// in memory; it keeps the signs s1 of e and s2 of d (0 where the pair is not
// valid) as int8. The backward pass rebuilds dL/dpred in blocks of kBlock
// coordinates (of every valid frame),
//   dL/dp_ij = w3_j (g1 / z1 s1_ij + g2 / z2 (s2_ij - s2_{i+1, j})),
// for the products into x, W and b. Frames past an item's length are left
// out of the products.
struct LinearVertexTemporalMae : torch::autograd::Function<LinearVertexTemporalMae> {
  static constexpr std::int64_t kRows = 64;    // frames per product of the forward pass
  static constexpr std::int64_t kBlock = 256;  // coordinates per block of the backward pass

  static torch::autograd::variable_list forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& x,
                                                const torch::Tensor& w, const torch::Tensor& bias,
                                                const torch::Tensor& gt, const torch::Tensor& pad,
                                                const torch::Tensor& weights, bool temporal) {
    const std::int64_t b = x.size(0), f = x.size(1), d = x.size(2), j = w.size(0);
    const auto g = gt.detach().contiguous();
    const auto wd = w.detach().contiguous();
    const auto bd = bias.detach().contiguous();
    const auto w3 = weights.detach().to(torch::kFloat32).repeat_interleave(3).contiguous();
    // The valid rows r = b F + t in order, and whether row i's predecessor
    // (i - 1) is its item's previous frame.
    const auto valid = pad.logical_not().contiguous();
    const bool* vp = valid.data_ptr<bool>();
    std::vector<std::int64_t> rows;
    std::vector<std::uint8_t> paired;
    for (std::int64_t r = 0; r < b * f; ++r) {
      if (!vp[r]) continue;
      paired.push_back(r % f > 0 && vp[r - 1] ? 1 : 0);
      rows.push_back(r);
    }
    const auto n = static_cast<std::int64_t>(rows.size());
    std::int64_t n_pairs = 0;
    for (const auto q : paired) n_pairs += q;
    const double w_sum = weights.detach().to(torch::kFloat64).sum().item<double>();
    const double z1 = std::max<double>(static_cast<double>(n), 1.0) * 3.0 * w_sum;
    const double z2 = std::max<double>(static_cast<double>(n_pairs), 1.0) * 3.0 * w_sum;
    const auto index = torch::tensor(rows, torch::kInt64);
    const auto xv = x.detach().reshape({b * f, d}).index_select(0, index).contiguous();  // [N, D]
    auto s1 = torch::empty({n, j}, torch::kInt8);
    auto s2 = temporal ? torch::empty({n, j}, torch::kInt8) : torch::Tensor();
    std::vector<double> part1(static_cast<std::size_t>(n), 0.0), part2(part1.size(), 0.0);
    const float* gp = g.data_ptr<float>();
    const float* wp = w3.data_ptr<float>();
    std::int8_t* s1p = s1.data_ptr<std::int8_t>();
    std::int8_t* s2p = temporal ? s2.data_ptr<std::int8_t>() : nullptr;
    std::vector<float> last(static_cast<std::size_t>(j));  // the previous tile's last prediction row
    for (std::int64_t i0 = 0; i0 < n; i0 += kRows) {
      const std::int64_t rn = std::min(kRows, n - i0);
      const auto pred = torch::addmm(bd, xv.narrow(0, i0, rn), wd.t());  // [rn, J]
      const float* pp = pred.data_ptr<float>();
      at::parallel_for(0, rn, 4, [&](std::int64_t begin, std::int64_t end) {
        for (std::int64_t q = begin; q < end; ++q) {
          const std::int64_t i = i0 + q;
          const float* pr = pp + q * j;
          const float* gr = gp + rows[static_cast<std::size_t>(i)] * j;
          part1[static_cast<std::size_t>(i)] = mae_row(pr, gr, wp, s1p + i * j, j);
          if (!temporal) continue;
          std::int8_t* c = s2p + i * j;
          if (paired[static_cast<std::size_t>(i)]) {
            // The predecessor is the previous valid row, its item's frame t - 1.
            const float* prev = q > 0 ? pr - j : last.data();
            part2[static_cast<std::size_t>(i)] = mae_diff_row(pr, gr, prev, gr - j, wp, c, j);
          } else {
            std::fill(c, c + j, std::int8_t{0});
          }
        }
      });
      std::copy(pp + (rn - 1) * j, pp + rn * j, last.begin());
    }
    double sum1 = 0, sum2 = 0;  // in a fixed order: the same for any thread count
    for (std::size_t i = 0; i < part1.size(); ++i) {
      sum1 += part1[i];
      sum2 += part2[i];
    }
    ctx->save_for_backward({xv, wd, s1, temporal ? s2 : torch::Tensor(), w3, index});
    ctx->saved_data["z1"] = z1;
    ctx->saved_data["z2"] = z2;
    ctx->saved_data["temporal"] = temporal;
    ctx->saved_data["b"] = b;
    ctx->saved_data["f"] = f;
    const auto opts = x.options();
    return {torch::full({}, sum1 / z1, opts), torch::full({}, temporal ? sum2 / z2 : 0.0, opts)};
  }

  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx,
                                                 torch::autograd::variable_list grad) {
    const auto saved = ctx->get_saved_variables();
    const auto& xv = saved[0];
    const auto& w = saved[1];
    const auto& s1 = saved[2];
    const auto& s2 = saved[3];
    const auto& w3 = saved[4];
    const auto& index = saved[5];
    const bool temporal = ctx->saved_data["temporal"].toBool();
    const std::int64_t b = ctx->saved_data["b"].toInt(), f = ctx->saved_data["f"].toInt();
    const float a = grad[0].defined() ? static_cast<float>(grad[0].item<double>() / ctx->saved_data["z1"].toDouble()) : 0.0f;
    const float c = temporal && grad[1].defined()
                        ? static_cast<float>(grad[1].item<double>() / ctx->saved_data["z2"].toDouble())
                        : 0.0f;
    const std::int64_t n = xv.size(0), d = xv.size(1), j = w.size(0);
    auto grad_xv = torch::zeros({n, d}, torch::kFloat32);
    auto grad_w = torch::empty({j, d}, torch::kFloat32);
    auto grad_b = torch::empty({j}, torch::kFloat32);
    const std::int8_t* s1p = s1.data_ptr<std::int8_t>();
    const std::int8_t* s2p = temporal ? s2.data_ptr<std::int8_t>() : nullptr;
    const float* wp = w3.data_ptr<float>();
    const std::int64_t blocks = (j + kBlock - 1) / kBlock;
    for (std::int64_t k = 0; k < blocks; ++k) {
      const std::int64_t j0 = k * kBlock, m = std::min(kBlock, j - j0);
      auto gb = torch::empty({n, m}, torch::kFloat32);  // dL/dpred of the block
      float* op = gb.data_ptr<float>();
      at::parallel_for(0, n, 16, [&](std::int64_t begin, std::int64_t end) {
        for (std::int64_t i = begin; i < end; ++i) {
          // s2 of row i + 1 is 0 unless row i is its predecessor.
          const std::int8_t* y = s2p == nullptr ? nullptr : s2p + i * j + j0;
          mae_grad_row(s1p + i * j + j0, y, y == nullptr || i + 1 == n ? nullptr : y + j, wp + j0, a, c, op + i * m, m);
        }
      });
      const auto wk = w.narrow(0, j0, m);
      grad_xv.addmm_(gb, wk);
      auto gw = grad_w.narrow(0, j0, m);
      at::mm_out(gw, gb.t(), xv);
      auto gbias = grad_b.narrow(0, j0, m);
      at::sum_out(gbias, gb, {0});
    }
    auto grad_x = torch::zeros({b * f, d}, torch::kFloat32);
    grad_x.index_copy_(0, index, grad_xv);
    return {grad_x.view({b, f, d}), grad_w, grad_b, torch::Tensor(), torch::Tensor(), torch::Tensor(), torch::Tensor()};
  }
};

// The [L, V] landmark matrix of a context's landmark rows.
torch::Tensor dense_landmarks(const StageTwoLossContext& c, std::int64_t vertices) {
  const auto l = c.landmark_rows.size(0) / 3;
  auto m = torch::zeros({l, vertices}, torch::kFloat32);
  const auto rows = c.landmark_rows.contiguous();
  const auto bary = c.landmark_bary.contiguous();
  const auto* r = rows.data_ptr<std::int64_t>();
  const auto* w = bary.data_ptr<float>();
  auto* p = m.data_ptr<float>();
  for (std::int64_t i = 0; i < l; ++i) {
    for (int k = 0; k < 3; ++k) p[i * vertices + r[9 * i + k] / 3] += w[9 * i + k];
  }
  return m;
}

// The regulariser's term (after the data terms are in `out`).
void add_regulariser(const StageTwoLoss& o, const StageTwoLossContext& c, const torch::Tensor& w_out,
                     const StageTwoScales& s, StageTwoTerms& out) {
  if (o.regulariser == Regulariser::kNone || o.lambda <= 0) return;
  const std::string& name = regulariser_names().name(o.regulariser);
  if (!s.parameter_terms) {
    out.terms[name] = 0.0;
    return;
  }
  const auto r = o.regulariser == Regulariser::kLapMod ? lap_mod_loss(w_out, c.laplacian) : tikhonov_loss(w_out);
  out.terms[name] = r.item<double>();
  out.total = out.total + o.lambda * r;
}

}  // namespace

std::pair<torch::Tensor, torch::Tensor> linear_vertex_and_temporal_mae(const torch::Tensor& x, const torch::Tensor& w,
                                                                       const torch::Tensor& b, const torch::Tensor& gt,
                                                                       const torch::Tensor& pad,
                                                                       const torch::Tensor& weights, bool temporal) {
  check_verts(gt, "vertex MAE");
  TB_CHECK(x.dim() == 3 && w.dim() == 2 && b.dim() == 1 && x.size(2) == w.size(1) && w.size(0) == b.size(0) &&
               w.size(0) == gt.size(2) && x.size(0) == gt.size(0) && x.size(1) == gt.size(1),
           ShapeError, "vertex MAE: the frames [B, F, D], the layer [J, D] + [J] and the ground truth [B, F, J] do not agree");
  for (const auto* t : {&x, &w, &b, &gt}) {
    TB_CHECK(t->scalar_type() == torch::kFloat32 && t->device().is_cpu(), ShapeError,
             "vertex MAE: the fused pass takes float32 CPU tensors");
  }
  const auto v = gt.size(2) / 3;
  TB_CHECK(weights.dim() == 1 && weights.size(0) == v, ShapeError, "vertex MAE: {} weights for {} vertices",
           weights.numel(), v);
  if (pad.defined()) {
    TB_CHECK(pad.dim() == 2 && pad.size(0) == gt.size(0) && pad.size(1) == gt.size(1), ShapeError,
             "the padding mask must be [B, F] = [{}, {}]", gt.size(0), gt.size(1));
  }
  TB_CHECK(!temporal || gt.size(1) >= 2, ShapeError, "temporal MAE: {} frames give no difference", gt.size(1));
  const auto pd = pad.defined() ? pad.to(torch::kBool) : torch::zeros({gt.size(0), gt.size(1)}, torch::kBool);
  const auto out = LinearVertexTemporalMae::apply(x, w, b, gt, pd, weights, temporal);
  return {out[0], temporal ? out[1] : torch::Tensor()};
}

void StageTwoLossContext::set_landmarks(const std::vector<std::int32_t>& ids, const std::vector<float>& bary,
                                        std::int64_t vertices) {
  TB_CHECK(ids.size() == bary.size() && ids.size() % 3 == 0, ShapeError,
           "the landmark embedding: {} vertex ids and {} weights (3 of each per landmark)", ids.size(), bary.size());
  const auto l = static_cast<std::int64_t>(ids.size() / 3);
  landmark_rows = torch::empty({3 * l, 3}, torch::kInt64);
  landmark_bary = torch::empty({3 * l, 3}, torch::kFloat32);
  auto* r = landmark_rows.data_ptr<std::int64_t>();
  auto* w = landmark_bary.data_ptr<float>();
  for (std::int64_t i = 0; i < l; ++i) {
    for (int k = 0; k < 3; ++k) {
      const std::int64_t id = ids[static_cast<std::size_t>(3 * i + k)];
      TB_CHECK(id >= 0 && id < vertices, ShapeError, "landmark {} names vertex {} of {}", i, id, vertices);
      for (int c = 0; c < 3; ++c) {
        r[(3 * i + c) * 3 + k] = 3 * id + c;
        w[(3 * i + c) * 3 + k] = bary[static_cast<std::size_t>(3 * i + k)];
      }
    }
  }
}

StageTwoTerms stage_two_loss(const StageTwoLoss& o, const StageTwoLossContext& c, const torch::Tensor& resampled,
                             const torch::Tensor& target, const torch::Tensor& pad, const torch::Tensor& w_out,
                             const torch::Tensor& b_out, const StageTwoScales& s) {
  StageTwoTerms out;
  auto add = [&](const char* name, torch::Tensor t, bool pairs) {
    const double scale = pairs ? s.pairs : s.frames;
    if (scale != 1.0) t = t * scale;
    out.terms[name] = t.item<double>();
    out.total = out.total.defined() ? out.total + t : t;
  };
  const auto [vertex, vertex_temporal] = linear_vertex_and_temporal_mae(
      resampled, w_out, b_out, target, pad, o.vertex_mask ? c.weights : c.ones, o.temporal);
  add("vertex", vertex, false);
  if (o.temporal) add("vertex_temporal", vertex_temporal, true);
  if (o.landmarks) {
    TB_CHECK(c.landmark_rows.defined(), ShapeError, "the landmark loss: the context has no landmark rows");
    const auto rows = c.landmark_rows.view({-1});
    const auto n = c.landmark_rows.size(0);
    const auto bary = c.landmark_bary.unsqueeze(-1);                                      // [3L, 3, 1]
    const auto w_k = (w_out.index_select(0, rows).view({n, 3, -1}) * bary).sum(1);         // [3L, D]
    const auto b_k = (b_out.index_select(0, rows).view({n, 3}) * c.landmark_bary).sum(1);  // [3L]
    const auto kg = (target.index_select(2, rows).view({target.size(0), target.size(1), n, 3}) * c.landmark_bary)
                        .sum(3);
    const auto [landmark, landmark_temporal] =
        linear_vertex_and_temporal_mae(resampled, w_k, b_k, kg, pad, c.landmark_weights, o.temporal);
    add("landmark", landmark, false);
    if (o.temporal) add("landmark_temporal", landmark_temporal, true);
  }
  add_regulariser(o, c, w_out, s, out);
  return out;
}

StageTwoTerms stage_two_loss_reference(const StageTwoLoss& o, const StageTwoLossContext& c, const torch::Tensor& pred,
                                       const torch::Tensor& target, const torch::Tensor& pad,
                                       const torch::Tensor& w_out, const StageTwoScales& s) {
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
    const auto m = dense_landmarks(c, pred.size(2) / 3);
    const auto kp = landmarks_of(pred, m), kg = landmarks_of(target, m);
    add("landmark", vertex_mae(kp, kg, pad, c.landmark_weights), false);
    if (o.temporal) add("landmark_temporal", temporal_mae(kp, kg, pad, c.landmark_weights), true);
  }
  add_regulariser(o, c, w_out, s, out);
  return out;
}

}  // namespace tb::nn
