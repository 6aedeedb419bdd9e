#pragma once
// The inner loops of Stage II's fused MAE pass (model/losses.cpp,
// linear_vertex_and_temporal_mae), over one row of n coordinates. Plain C++
// without libtorch, in their own translation unit so that they are compiled
// with -O3 (vectorised): the model library's precompiled libtorch header
// would impose its -O2 on any file that includes it.
//
//   mae_row:       s_k = sign(e_k), returns sum_k w_k |e_k|, e = p - g
//   mae_diff_row:  the same for e = (p - prev_p) - (g - prev_g), temporal_mae's
//                  order of operations (so the signs are the reference's)
//   mae_grad_row:  o_k = w_k (a s1_k + c (s2_k - s2_next_k)); s2 and s2_next
//                  may be null (taken as 0)
// The sums are kept in sixteen float partial sums and added in double.
// Example: p = {1, -2}, g = {0, 0}, w = {1, 3} gives 7 and signs {1, -1}.

#include <cstdint>

namespace tb::nn {

double mae_row(const float* p, const float* g, const float* w, std::int8_t* s, std::int64_t n);
double mae_diff_row(const float* p, const float* g, const float* prev_p, const float* prev_g, const float* w,
                    std::int8_t* s, std::int64_t n);
void mae_grad_row(const std::int8_t* s1, const std::int8_t* s2, const std::int8_t* s2_next, const float* w, float a,
                  float c, float* o, std::int64_t n);

}  // namespace tb::nn
