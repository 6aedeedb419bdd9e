#include "model/adam.h"

#include <cmath>

namespace tb {

Adam::Adam(std::vector<torch::Tensor> params, double beta1, double beta2, double eps)
    : params_(std::move(params)), beta1_(beta1), beta2_(beta2), eps_(eps) {
  for (const auto& p : params_) {
    m_.push_back(torch::zeros_like(p));
    v_.push_back(torch::zeros_like(p));
  }
}

double Adam::grad_norm() const {
  torch::NoGradGuard no_grad;
  double norm_sq = 0;
  for (const auto& p : params_) {
    if (p.grad().defined()) norm_sq += p.grad().pow(2).sum().item<double>();
  }
  return std::sqrt(norm_sq);
}

void Adam::step(double lr, std::int64_t t, double scale) {
  torch::NoGradGuard no_grad;
  const double bc1 = 1.0 - std::pow(beta1_, static_cast<double>(t));
  const double bc2 = 1.0 - std::pow(beta2_, static_cast<double>(t));
  for (std::size_t i = 0; i < params_.size(); ++i) {
    if (!params_[i].grad().defined()) continue;
    const auto g = params_[i].grad() * scale;
    m_[i].mul_(beta1_).add_(g, 1.0 - beta1_);
    v_[i].mul_(beta2_).addcmul_(g, g, 1.0 - beta2_);
    const auto denom = (v_[i] / bc2).sqrt_().add_(eps_);
    params_[i].addcdiv_(m_[i], denom, -lr / bc1);
  }
}

}  // namespace tb
