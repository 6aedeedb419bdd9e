#pragma once
// Natural cubic spline resampling as a fixed linear operator: the model
// multiplies its frame-rate features (16 ms Mel frames) by this matrix to get
// them at the mesh frame rate (30 or 25 fps), so gradients pass through.
//
// The spline through the knots (t_i = i h, y_i), i in [0, n_in), h = in_step_s:
// on [t_k, t_{k+1}], with u = (t - t_k) / h,
//   s(t) = (1 - u) y_k + u y_{k+1} + h^2 / 6 [((1 - u)^3 - (1 - u)) m_k + (u^3 - u) m_{k+1}],
// where the second derivatives m are natural (m_0 = m_{n_in-1} = 0) and, for
// 0 < i < n_in - 1,
//   m_{i-1} + 4 m_i + m_{i+1} = 6 / h^2 (y_{i-1} - 2 y_i + y_{i+1}).
// s is linear in y: s(t_j) = sum_i M[j][i] y_i, and M is what is returned.
//
// Example: n_in = 3, h = 1, out_step_s = 0.5 (t = 0, 0.5, 1, 1.5, 2, 2.5):
//   m_1 = 1.5 (y_0 - 2 y_1 + y_2), so s(0.5) = 0.5 y_0 + 0.5 y_1 - m_1 / 16
//   = [0.40625, 0.6875, -0.09375]; rows 0, 2, 4 are the unit rows of y_0, y_1,
//   y_2; row 5 (t = 2.5, past the end) is [0, 0, 1].

#include <cstdint>
#include <vector>

namespace tb {

// Row-major n_out x n_in matrix M with s(t_j) = sum_i M[j][i] y_i for the
// natural cubic spline above, evaluated at t_j = j * out_step_s (seconds).
// Outside the knots' span [0, (n_in - 1) in_step_s] the spline is continued
// by its end value (constant extrapolation: such a row is the unit row of
// y_{n_in-1}). n_in == 1: every row is [1]; n_in == 2: linear interpolation.
// Rows sum to 1 (up to float rounding); a linear y is reproduced exactly
// inside the span; where t_j is a knot, row j is that knot's unit row.
// n_out == 0 gives an empty matrix.
//
// Built in double, stored as float. Cost: for each row that falls strictly
// between two knots, one tridiagonal solve of n_in - 2 unknowns (Thomas
// algorithm, factored once) and a second difference: about 10 n_in flops a
// row, O(n_out n_in) in all (a 30 s clip, 1875 Mel frames to 900 frames at
// 30 fps: ~2 * 10^7 flops); memory beyond the result O(n_in).
//
// Throws ConfigError on n_in < 1, n_out < 0, a step that is not finite or
// not > 0, or a result of more than 2^30 values.
std::vector<float> spline_resample_matrix(std::int64_t n_in, double in_step_s, std::int64_t n_out, double out_step_s);

// The number of output frames at out_fps for n_in input frames in_step_s
// apart: the frames whose time j / out_fps lies within the input's span
// [0, (n_in - 1) in_step_s], i.e. floor((n_in - 1) in_step_s out_fps) + 1.
// The floor allows 1e-9 frames of rounding ((n_in - 1) in_step_s out_fps
// = 59.99999999999 counts as 60), so a span that ends on an output frame keeps it.
// Throws ConfigError on n_in < 1, a step or rate that is not finite or not
// > 0, or a count beyond 2^40.
// Example: 5 s of 16 kHz audio is 313 Mel frames (1 + floor(80000 / 256));
// resampled_frames(313, 0.016, 30) == 150 (312 * 0.016 * 30 = 149.76) and
// resampled_frames(313, 0.016, 25) == 125 (124.8); resampled_frames(1, 0.016, 30) == 1.
std::int64_t resampled_frames(std::int64_t n_in, double in_step_s, double out_fps);

}  // namespace tb
