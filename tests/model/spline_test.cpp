#include "model/spline.h"

#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.h"

namespace tb {
namespace {

// The natural cubic spline through (i h, y_i), built independently of
// model/spline.cpp: the 4 (n - 1) coefficients of the pieces
// s_k(t) = a_k + b_k x + c_k x^2 + d_k x^3, x = t - k h, from the full linear
// system (interpolation at both ends of each piece, C1 and C2 continuity at
// the inner knots, s'' = 0 at both ends) by dense Gaussian elimination with
// partial pivoting.
class ReferenceSpline {
 public:
  ReferenceSpline(const std::vector<double>& y, double h) : h_(h), pieces_(y.size() - 1) {
    const std::size_t u = 4 * pieces_;
    std::vector<std::vector<double>> a(u, std::vector<double>(u + 1, 0.0));
    std::size_t row = 0;
    for (std::size_t k = 0; k < pieces_; ++k) {
      const std::size_t c = 4 * k;
      a[row][c] = 1.0;  // s_k(0) = y_k
      a[row++][u] = y[k];
      for (int p = 0; p < 4; ++p) a[row][c + p] = std::pow(h, p);  // s_k(h) = y_{k+1}
      a[row++][u] = y[k + 1];
    }
    for (std::size_t k = 0; k + 1 < pieces_; ++k) {
      const std::size_t c = 4 * k, n = 4 * (k + 1);
      a[row][c + 1] = 1.0;  // s_k'(h) = s_{k+1}'(0)
      a[row][c + 2] = 2.0 * h;
      a[row][c + 3] = 3.0 * h * h;
      a[row++][n + 1] = -1.0;
      a[row][c + 2] = 2.0;  // s_k''(h) = s_{k+1}''(0)
      a[row][c + 3] = 6.0 * h;
      a[row++][n + 2] = -2.0;
    }
    a[row++][2] = 2.0;  // s_0''(0) = 0
    const std::size_t l = 4 * (pieces_ - 1);
    a[row][l + 2] = 2.0;  // s_last''(h) = 0
    a[row++][l + 3] = 6.0 * h;
    EXPECT_EQ(row, u);
    for (std::size_t col = 0; col < u; ++col) {
      std::size_t pivot = col;
      for (std::size_t r = col + 1; r < u; ++r) {
        if (std::abs(a[r][col]) > std::abs(a[pivot][col])) pivot = r;
      }
      std::swap(a[col], a[pivot]);
      for (std::size_t r = 0; r < u; ++r) {
        if (r == col || a[r][col] == 0.0) continue;
        const double f = a[r][col] / a[col][col];
        for (std::size_t k = col; k <= u; ++k) a[r][k] -= f * a[col][k];
      }
    }
    coef_.resize(u);
    for (std::size_t r = 0; r < u; ++r) coef_[r] = a[r][u] / a[r][r];
  }

  // t inside [0, (n - 1) h].
  double operator()(double t) const {
    auto k = static_cast<std::size_t>(std::floor(t / h_));
    if (k >= pieces_) k = pieces_ - 1;
    const double x = t - static_cast<double>(k) * h_;
    const double* c = &coef_[4 * k];
    return c[0] + x * (c[1] + x * (c[2] + x * c[3]));
  }

 private:
  double h_;
  std::size_t pieces_;
  std::vector<double> coef_;
};

std::vector<double> apply(const std::vector<float>& m, std::int64_t n_out, const std::vector<double>& y) {
  std::vector<double> out(static_cast<std::size_t>(n_out), 0.0);
  for (std::size_t j = 0; j < out.size(); ++j) {
    for (std::size_t i = 0; i < y.size(); ++i) out[j] += static_cast<double>(m[j * y.size() + i]) * y[i];
  }
  return out;
}

TEST(Spline, WorkedExampleOfTheHeader) {
  const std::vector<float> m = spline_resample_matrix(3, 1.0, 6, 0.5);
  const std::vector<float> expected = {1,         0,       0,        0.40625f, 0.6875f, -0.09375f, 0, 1, 0,
                                       -0.09375f, 0.6875f, 0.40625f, 0,        0,       1,         0, 0, 1};
  ASSERT_EQ(m.size(), expected.size());
  for (std::size_t i = 0; i < m.size(); ++i) EXPECT_FLOAT_EQ(m[i], expected[i]) << i;
}

TEST(Spline, MatchesADenseReferenceOnRandomData) {
  std::mt19937 rng(7);
  std::normal_distribution<double> normal(0.0, 1.0);
  struct Case {
    std::int64_t n_in;
    double in_step_s, out_step_s;
  };
  for (const Case c : {Case{3, 0.016, 1.0 / 30}, Case{4, 0.016, 0.01}, Case{12, 0.016, 1.0 / 30},
                       Case{12, 0.016, 1.0 / 25}, Case{25, 0.04, 0.013}, Case{40, 0.016, 0.005}}) {
    std::vector<double> y(static_cast<std::size_t>(c.n_in));
    for (double& v : y) v = normal(rng);
    const ReferenceSpline reference(y, c.in_step_s);
    const std::int64_t n_out = resampled_frames(c.n_in, c.in_step_s, 1.0 / c.out_step_s);
    const std::vector<float> m = spline_resample_matrix(c.n_in, c.in_step_s, n_out, c.out_step_s);
    ASSERT_EQ(m.size(), static_cast<std::size_t>(n_out * c.n_in));
    const std::vector<double> got = apply(m, n_out, y);
    double worst = 0.0;
    for (std::int64_t j = 0; j < n_out; ++j) {
      const double t = std::min(static_cast<double>(j) * c.out_step_s, static_cast<double>(c.n_in - 1) * c.in_step_s);
      worst = std::max(worst, std::abs(got[static_cast<std::size_t>(j)] - reference(t)));
    }
    EXPECT_LT(worst, 1e-5) << "n_in " << c.n_in << " out_step " << c.out_step_s;
  }
}

TEST(Spline, ReproducesLinearFunctionsAndExtrapolatesTheEndValue) {
  const std::int64_t n_in = 50;
  const double h = 0.016, out_step = 1.0 / 30;
  std::vector<double> y(n_in);
  for (std::int64_t i = 0; i < n_in; ++i) y[static_cast<std::size_t>(i)] = 3.0 - 20.0 * static_cast<double>(i) * h;
  const std::int64_t n_out = 40;  // 39 / 30 s is past the last knot (0.784 s)
  const std::vector<double> got = apply(spline_resample_matrix(n_in, h, n_out, out_step), n_out, y);
  for (std::int64_t j = 0; j < n_out; ++j) {
    const double t = static_cast<double>(j) * out_step;
    const double expected = t <= static_cast<double>(n_in - 1) * h ? 3.0 - 20.0 * t : y.back();
    EXPECT_NEAR(got[static_cast<std::size_t>(j)], expected, 2e-5) << j;
  }
  EXPECT_DOUBLE_EQ(got.back(), y.back());
}

TEST(Spline, RowsSumToOneAtAnyLength) {
  for (const std::int64_t n_in : {1, 2, 3, 313, 1875}) {
    const std::int64_t n_out = resampled_frames(n_in, 0.016, 30.0);
    const std::vector<float> m = spline_resample_matrix(n_in, 0.016, n_out, 1.0 / 30);
    for (std::int64_t j = 0; j < n_out; ++j) {
      double sum = 0.0;
      for (std::int64_t i = 0; i < n_in; ++i) sum += m[static_cast<std::size_t>(j * n_in + i)];
      ASSERT_NEAR(sum, 1.0, 1e-5) << "n_in " << n_in << " row " << j;
    }
  }
}

TEST(Spline, InterpolatesTheKnotsWhereOutputTimesHitThem) {
  const std::int64_t n_in = 21, n_out = 11;
  const std::vector<float> m = spline_resample_matrix(n_in, 0.02, n_out, 0.04);
  for (std::int64_t j = 0; j < n_out; ++j) {
    for (std::int64_t i = 0; i < n_in; ++i) {
      EXPECT_NEAR(m[static_cast<std::size_t>(j * n_in + i)], i == 2 * j ? 1.0 : 0.0, 1e-6) << j << " " << i;
    }
  }
}

TEST(Spline, OneAndTwoKnotsAreConstantAndLinear) {
  EXPECT_EQ(spline_resample_matrix(1, 0.016, 3, 0.1), (std::vector<float>{1, 1, 1}));
  const std::vector<float> m = spline_resample_matrix(2, 1.0, 4, 0.25);
  EXPECT_EQ(m, (std::vector<float>{1, 0, 0.75f, 0.25f, 0.5f, 0.5f, 0.25f, 0.75f}));
  EXPECT_TRUE(spline_resample_matrix(5, 0.016, 0, 0.1).empty());
}

TEST(Spline, FiveSecondsOfMelFramesTo30And25Fps) {
  const std::int64_t mel_frames = 1 + 80000 / 256;  // 5 s at 16 kHz, hop 256
  ASSERT_EQ(mel_frames, 313);
  EXPECT_EQ(resampled_frames(mel_frames, 0.016, 30.0), 150);
  EXPECT_EQ(resampled_frames(mel_frames, 0.016, 25.0), 125);
  for (const double fps : {30.0, 25.0}) {
    const std::int64_t n_out = resampled_frames(mel_frames, 0.016, fps);
    const std::vector<float> m = spline_resample_matrix(mel_frames, 0.016, n_out, 1.0 / fps);
    EXPECT_EQ(m.size(), static_cast<std::size_t>(n_out * mel_frames));
    // The last output frame lies inside the span: not the extrapolated unit row.
    const float* last = m.data() + (n_out - 1) * mel_frames;
    EXPECT_LT(last[mel_frames - 1], 0.99f) << fps;
  }
}

TEST(Spline, ResampledFramesCountsTheFramesInsideTheSpan) {
  EXPECT_EQ(resampled_frames(1, 0.016, 30.0), 1);
  EXPECT_EQ(resampled_frames(2, 0.016, 30.0), 1);
  EXPECT_EQ(resampled_frames(126, 0.016, 30.0), 61);  // 125 * 0.016 = 2 s exactly: frame 60 is at the end
  EXPECT_EQ(resampled_frames(126, 0.016, 25.0), 51);
  // 145 * 0.016 * 25 is 57.99999999999999 in double: frame 58 (2.32 s) ends the span and is kept.
  EXPECT_EQ(resampled_frames(146, 0.016, 25.0), 59);
}

TEST(Spline, BadArgumentsAreConfigErrors) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  EXPECT_THROW(spline_resample_matrix(0, 0.016, 3, 0.1), ConfigError);
  EXPECT_THROW(spline_resample_matrix(3, 0.016, -1, 0.1), ConfigError);
  for (const double bad : {0.0, -0.016, nan, inf}) {
    EXPECT_THROW(spline_resample_matrix(3, bad, 3, 0.1), ConfigError) << bad;
    EXPECT_THROW(spline_resample_matrix(3, 0.016, 3, bad), ConfigError) << bad;
    EXPECT_THROW(resampled_frames(3, bad, 30.0), ConfigError) << bad;
    EXPECT_THROW(resampled_frames(3, 0.016, bad), ConfigError) << bad;
  }
  EXPECT_THROW(resampled_frames(0, 0.016, 30.0), ConfigError);
  EXPECT_THROW(resampled_frames(3, 1e300, 30.0), ConfigError);
  EXPECT_THROW(spline_resample_matrix(std::int64_t{1} << 20, 0.016, std::int64_t{1} << 20, 0.1), ConfigError);
  try {
    spline_resample_matrix(3, 0.016, 3, -1.0);
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_STREQ(e.what(), "spline resampling: out_step_s must be finite and > 0, got -1");
  }
}

}  // namespace
}  // namespace tb
