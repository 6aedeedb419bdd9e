#pragma once
// Adam (Kingma and Ba) with bias correction, as training uses it
// (model/training.h): the gradients' global L2 norm, then one step on every
// parameter that has a gradient, the gradient scaled (the clip) first.
//
//   Adam adam(params, 0.9, 0.98, 1e-9);
//   const double norm = adam.grad_norm();
//   adam.step(lr, t, norm > clip ? clip / (norm + 1e-6) : 1.0);   // t = 1, 2, ...
//
// Per parameter p with gradient g (scaled by s): m = b1 m + (1 - b1) s g,
// v = b2 v + (1 - b2) (s g)^2, p -= lr / (1 - b1^t) * m / (sqrt(v / (1 - b2^t)) + eps).

#include <cstdint>
#include <vector>

#include <torch/torch.h>

namespace tb {

class Adam {
 public:
  Adam(std::vector<torch::Tensor> params, double beta1, double beta2, double eps);

  // sqrt(sum over the parameters with a gradient of sum g^2).
  double grad_norm() const;
  // One step at learning rate `lr`, step number t >= 1 (the bias correction's),
  // every gradient times `scale`. Parameters without a gradient are left as they are.
  void step(double lr, std::int64_t t, double scale);

  std::vector<torch::Tensor>& first_moments() { return m_; }
  std::vector<torch::Tensor>& second_moments() { return v_; }
  const std::vector<torch::Tensor>& params() const { return params_; }

 private:
  std::vector<torch::Tensor> params_, m_, v_;
  double beta1_, beta2_, eps_;
};

}  // namespace tb
