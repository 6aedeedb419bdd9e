#include "model/spline.h"

#include <cmath>

#include "core/error.h"

namespace tb {

namespace {

constexpr std::int64_t kMaxMatrixValues = std::int64_t{1} << 30;
constexpr double kMaxFrames = 1099511627776.0;  // 2^40
constexpr double kFloorSlackFrames = 1e-9;

void check_step(double step, const char* what) {
  TB_CHECK(std::isfinite(step) && step > 0.0, ConfigError, "spline resampling: {} must be finite and > 0, got {}", what,
           step);
}

}  // namespace

std::vector<float> spline_resample_matrix(std::int64_t n_in, double in_step_s, std::int64_t n_out, double out_step_s) {
  TB_CHECK(n_in >= 1, ConfigError, "spline resampling: n_in must be >= 1, got {}", n_in);
  TB_CHECK(n_out >= 0, ConfigError, "spline resampling: n_out must be >= 0, got {}", n_out);
  check_step(in_step_s, "in_step_s");
  check_step(out_step_s, "out_step_s");
  TB_CHECK(n_out == 0 || n_in <= kMaxMatrixValues / n_out, ConfigError,
           "spline resampling: a {} x {} matrix holds more than 2^30 values", n_out, n_in);

  const auto cols = static_cast<std::size_t>(n_in);
  std::vector<float> m(static_cast<std::size_t>(n_out) * cols, 0.0f);
  if (n_in == 1) {
    for (std::int64_t j = 0; j < n_out; ++j) m[static_cast<std::size_t>(j)] = 1.0f;
    return m;
  }

  // Thomas algorithm for tridiag(1, 4, 1) of p = n_in - 2 unknowns (the
  // interior second derivatives), factored once: inv_den[q] = 1 / (4 - c[q-1]),
  // c[q] = inv_den[q] (the super-diagonal over the pivot).
  const std::size_t p = cols - 2;
  std::vector<double> c(p), inv_den(p);
  for (std::size_t q = 0; q < p; ++q) {
    inv_den[q] = 1.0 / (4.0 - (q == 0 ? 0.0 : c[q - 1]));
    c[q] = inv_den[q];
  }
  std::vector<double> rhs(p), z(p), row(cols);

  const double last_t = static_cast<double>(n_in - 1);  // in units of in_step_s
  for (std::int64_t j = 0; j < n_out; ++j) {
    float* out = m.data() + static_cast<std::size_t>(j) * cols;
    const double t = static_cast<double>(j) * out_step_s / in_step_s;
    if (t >= last_t) {  // the last knot, and constant extrapolation past it
      out[cols - 1] = 1.0f;
      continue;
    }
    const auto k = std::min(static_cast<std::size_t>(std::floor(t)), cols - 2);
    const double u = t - static_cast<double>(k);
    if (u == 0.0) {
      out[k] = 1.0f;
      continue;
    }
    // s = (1-u) y_k + u y_{k+1} + h^2/6 (g m_k + d m_{k+1}); with m_interior =
    // 6/h^2 A^-1 D y (A symmetric) the m part is (A^-1 w)^T D y, w = (g, d) at
    // the interior indices k - 1, k.
    std::fill(row.begin(), row.end(), 0.0);
    row[k] = 1.0 - u;
    row[k + 1] = u;
    if (p > 0) {
      const double g = (1.0 - u) * (1.0 - u) * (1.0 - u) - (1.0 - u);
      const double d = u * u * u - u;
      std::fill(rhs.begin(), rhs.end(), 0.0);
      if (k >= 1) rhs[k - 1] = g;  // m_k is interior when 0 < k
      if (k < p) rhs[k] = d;       // m_{k+1} is interior when k + 1 < n_in - 1
      double prev = 0.0;
      for (std::size_t q = 0; q < p; ++q) {
        prev = (rhs[q] - prev) * inv_den[q];
        z[q] = prev;
      }
      for (std::size_t q = p - 1; q-- > 0;) z[q] -= c[q] * z[q + 1];
      // D^T z: interior q is knot q + 1, whose second difference is y_q - 2 y_{q+1} + y_{q+2}.
      for (std::size_t q = 0; q < p; ++q) {
        row[q] += z[q];
        row[q + 1] -= 2.0 * z[q];
        row[q + 2] += z[q];
      }
    }
    for (std::size_t i = 0; i < cols; ++i) out[i] = static_cast<float>(row[i]);
  }
  return m;
}

std::int64_t resampled_frames(std::int64_t n_in, double in_step_s, double out_fps) {
  TB_CHECK(n_in >= 1, ConfigError, "resampled frames: n_in must be >= 1, got {}", n_in);
  check_step(in_step_s, "in_step_s");
  TB_CHECK(std::isfinite(out_fps) && out_fps > 0.0, ConfigError,
           "resampled frames: out_fps must be finite and > 0, got {}", out_fps);
  const double frames = static_cast<double>(n_in - 1) * in_step_s * out_fps;
  TB_CHECK(frames <= kMaxFrames, ConfigError,
           "resampled frames: {} frames of {} s at {} fps is more than 2^40 output frames", n_in, in_step_s, out_fps);
  return static_cast<std::int64_t>(std::floor(frames + kFloorSlackFrames)) + 1;
}

}  // namespace tb
