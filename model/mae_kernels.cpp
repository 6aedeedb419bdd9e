#include "model/mae_kernels.h"

#include <cmath>

namespace tb::nn {

namespace {

constexpr int kLanes = 16;

template <bool kDifferences>
double signed_sum(const float* __restrict p, const float* __restrict g, const float* __restrict prev_p,
                  const float* __restrict prev_g, const float* __restrict w, std::int8_t* __restrict s,
                  std::int64_t n) {
  float lane[kLanes] = {};
  auto one = [&](std::int64_t i, float& acc) {
    const float e = kDifferences ? (p[i] - prev_p[i]) - (g[i] - prev_g[i]) : p[i] - g[i];
    acc += w[i] * std::fabs(e);
    s[i] = static_cast<std::int8_t>((e > 0.0f) - (e < 0.0f));
  };
  std::int64_t k = 0;
  for (; k + kLanes <= n; k += kLanes) {
    for (int u = 0; u < kLanes; ++u) one(k + u, lane[u]);
  }
  for (; k < n; ++k) one(k, lane[0]);
  double sum = 0;
  for (const float x : lane) sum += x;
  return sum;
}

}  // namespace

double mae_row(const float* p, const float* g, const float* w, std::int8_t* s, std::int64_t n) {
  return signed_sum<false>(p, g, nullptr, nullptr, w, s, n);
}

double mae_diff_row(const float* p, const float* g, const float* prev_p, const float* prev_g, const float* w,
                    std::int8_t* s, std::int64_t n) {
  return signed_sum<true>(p, g, prev_p, prev_g, w, s, n);
}

void mae_grad_row(const std::int8_t* __restrict s1, const std::int8_t* __restrict s2,
                  const std::int8_t* __restrict s2_next, const float* __restrict w, float a, float c,
                  float* __restrict o, std::int64_t n) {
  if (s2 == nullptr || c == 0.0f) {
    for (std::int64_t k = 0; k < n; ++k) o[k] = w[k] * (a * static_cast<float>(s1[k]));
  } else if (s2_next == nullptr) {
    for (std::int64_t k = 0; k < n; ++k) o[k] = w[k] * (a * static_cast<float>(s1[k]) + c * static_cast<float>(s2[k]));
  } else {
    for (std::int64_t k = 0; k < n; ++k) {
      o[k] = w[k] * (a * static_cast<float>(s1[k]) + c * static_cast<float>(s2[k] - s2_next[k]));
    }
  }
}

}  // namespace tb::nn
