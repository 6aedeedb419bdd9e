#include "metrics/embedding.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Core>

#include "core/error.h"
#include "metrics/aggregate.h"

namespace tb {

namespace {

using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

constexpr double kEntropyTolerance = 1e-5;  // nats
constexpr int kCalibrationSteps = 100;
constexpr double kMinJointP = 1e-12;
constexpr double kMinGain = 0.01;
constexpr double kInitialStd = 1e-2;  // N(0, 1e-4): variance 1e-4

// points: n x d, every value finite. `fn` names the caller in the message.
void check_points(const char* fn, const std::vector<double>& points, int n, int d) {
  TB_CHECK(n >= 0, ShapeError, "{}: the point count n must be >= 0, got {}", fn, n);
  TB_CHECK(d >= 1, ShapeError, "{}: the dimension d must be >= 1, got {}", fn, d);
  const std::int64_t expected = static_cast<std::int64_t>(n) * d;
  TB_CHECK(static_cast<std::int64_t>(points.size()) == expected, ShapeError,
           "{}: points has {} values, expected n * d = {} (n {}, d {})", fn, points.size(), expected, n, d);
  for (std::int64_t k = 0; k < expected; ++k) {
    TB_CHECK(std::isfinite(points[static_cast<std::size_t>(k)]), ShapeError,
             "{}: points row {}, column {} is {} (every value must be finite)", fn, k / d, k % d,
             points[static_cast<std::size_t>(k)]);
  }
}

void check_perplexity(double perplexity) {
  TB_CHECK(std::isfinite(perplexity) && perplexity >= 1.0, ConfigError,
           "perplexity must be a finite number >= 1, got {}", perplexity);
}

// Fills p_row (n values) with p_j|i for the given row of squared distances
// and returns whether the entropy reached ln(perplexity) within tolerance.
// Weights are exp(-beta (D_ij - min_j D_ij)): the shift cancels in the
// normalisation and keeps the nearest weight at 1 (no underflow to 0 / 0).
bool calibrate_row(const double* dist, int n, int i, double log_perplexity, double* p_row, double* beta_out) {
  double d_min = std::numeric_limits<double>::infinity();
  for (int j = 0; j < n; ++j) {
    if (j != i) d_min = std::min(d_min, dist[j]);
  }
  double sum_w = 0.0;
  // H(beta) = ln S + beta * sum_j (D_j - d_min) w_j / S, S = sum_j w_j.
  auto entropy_at = [&](double beta) {
    sum_w = 0.0;
    double sum_dw = 0.0;
    for (int j = 0; j < n; ++j) {
      if (j == i) {
        p_row[j] = 0.0;
        continue;
      }
      const double shifted = dist[j] - d_min;
      const double w = std::exp(-beta * shifted);
      p_row[j] = w;
      sum_w += w;
      sum_dw += shifted * w;
    }
    return std::log(sum_w) + beta * sum_dw / sum_w;
  };

  double beta = 1.0;
  double lo = 0.0;
  double hi = std::numeric_limits<double>::infinity();
  double best_beta = beta;
  double best_miss = std::numeric_limits<double>::infinity();
  double evaluated = std::numeric_limits<double>::quiet_NaN();
  bool calibrated = false;
  for (int step = 0; step < kCalibrationSteps; ++step) {
    const double miss = entropy_at(beta) - log_perplexity;
    evaluated = beta;
    if (std::abs(miss) < best_miss) {
      best_miss = std::abs(miss);
      best_beta = beta;
    }
    if (std::abs(miss) < kEntropyTolerance) {
      calibrated = true;
      break;
    }
    if (miss > 0.0) {  // too flat: sharpen
      lo = beta;
      beta = std::isinf(hi) ? beta * 2.0 : (beta + hi) / 2.0;
    } else {  // too peaked: widen
      hi = beta;
      beta = (beta + lo) / 2.0;
    }
  }
  if (!(evaluated == best_beta)) entropy_at(best_beta);
  for (int j = 0; j < n; ++j) p_row[j] /= sum_w;
  *beta_out = best_beta;
  return calibrated;
}

// The conditional affinities without argument checks (n >= 2).
ConditionalAffinities conditional_affinities_unchecked(const std::vector<double>& points, int n, int d,
                                                       double perplexity) {
  const Eigen::Map<const RowMatrix> x(points.data(), n, d);
  const std::size_t nn = static_cast<std::size_t>(n);
  ConditionalAffinities out;
  out.p.assign(nn * nn, 0.0);
  out.beta.assign(nn, 0.0);
  const double log_perplexity = std::log(perplexity);
  std::vector<double> dist(nn);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) dist[static_cast<std::size_t>(j)] = (x.row(i) - x.row(j)).squaredNorm();
    if (!calibrate_row(dist.data(), n, i, log_perplexity, out.p.data() + i * nn,
                       &out.beta[static_cast<std::size_t>(i)])) {
      ++out.uncalibrated_rows;
    }
  }
  return out;
}

// One pass over the pairs i < j of the embedding y (n x 2). Writes, per point,
// force[4 i + 0..1] = sum_j p_ij w_ij (y_i - y_j) and
// force[4 i + 2..3] = sum_j w_ij^2 (y_i - y_j), and returns Z = sum_{i != j} w_ij.
// The gradient is then g_i = 4 (e * force[0..1] - force[2..3] / Z).
double pair_forces(const std::vector<double>& p, const std::vector<double>& y, int n, std::vector<double>& force) {
  std::fill(force.begin(), force.end(), 0.0);
  const std::size_t nn = static_cast<std::size_t>(n);
  double z = 0.0;
  for (std::size_t i = 0; i < nn; ++i) {
    const double* p_row = p.data() + i * nn;
    const double yi0 = y[2 * i];
    const double yi1 = y[2 * i + 1];
    double a0 = 0.0, a1 = 0.0, r0 = 0.0, r1 = 0.0;
    for (std::size_t j = i + 1; j < nn; ++j) {
      const double dx = yi0 - y[2 * j];
      const double dy = yi1 - y[2 * j + 1];
      const double w = 1.0 / (1.0 + dx * dx + dy * dy);
      z += w;
      const double pw = p_row[j] * w;
      const double ww = w * w;
      a0 += pw * dx;
      a1 += pw * dy;
      r0 += ww * dx;
      r1 += ww * dy;
      double* fj = force.data() + 4 * j;
      fj[0] -= pw * dx;
      fj[1] -= pw * dy;
      fj[2] -= ww * dx;
      fj[3] -= ww * dy;
    }
    double* fi = force.data() + 4 * i;
    fi[0] += a0;
    fi[1] += a1;
    fi[2] += r0;
    fi[3] += r1;
  }
  return 2.0 * z;
}

// KL(P || Q) = sum_{i != j} p_ij ln(p_ij Z / w_ij) at the embedding y.
double kl_divergence(const std::vector<double>& p, const std::vector<double>& y, int n) {
  const std::size_t nn = static_cast<std::size_t>(n);
  auto w_of = [&](std::size_t i, std::size_t j) {
    const double dx = y[2 * i] - y[2 * j];
    const double dy = y[2 * i + 1] - y[2 * j + 1];
    return 1.0 / (1.0 + dx * dx + dy * dy);
  };
  double z = 0.0;
  for (std::size_t i = 0; i < nn; ++i) {
    for (std::size_t j = i + 1; j < nn; ++j) z += w_of(i, j);
  }
  z *= 2.0;
  double kl = 0.0;
  for (std::size_t i = 0; i < nn; ++i) {
    for (std::size_t j = i + 1; j < nn; ++j) {
      const double pij = p[i * nn + j];
      kl += pij * std::log(pij * z / w_of(i, j));
    }
  }
  return 2.0 * kl;
}

}  // namespace

void TsneOptions::check() const {
  check_perplexity(perplexity);
  TB_CHECK(iterations >= 1, ConfigError, "iterations must be >= 1, got {}", iterations);
  TB_CHECK(std::isfinite(learning_rate), ConfigError, "learning_rate must be finite (> 0, or <= 0 for auto), got {}",
           learning_rate);
  TB_CHECK(std::isfinite(early_exaggeration) && early_exaggeration >= 1.0, ConfigError,
           "early_exaggeration must be a finite number >= 1, got {}", early_exaggeration);
  TB_CHECK(exaggeration_iterations >= 0, ConfigError, "exaggeration_iterations must be >= 0, got {}",
           exaggeration_iterations);
  TB_CHECK(max_points >= 2, ConfigError, "max_points must be >= 2, got {}", max_points);
}

ConditionalAffinities conditional_affinities(const std::vector<double>& points, int n, int d, double perplexity) {
  check_perplexity(perplexity);
  check_points("conditional_affinities", points, n, d);
  TB_CHECK(n >= 2, ShapeError, "conditional_affinities: needs n >= 2 points, got {}", n);
  return conditional_affinities_unchecked(points, n, d, perplexity);
}

TsneResult tsne(const std::vector<double>& points, int n, int d, const TsneOptions& options) {
  options.check();
  check_points("tsne", points, n, d);
  TB_CHECK(n <= options.max_points, ConfigError,
           "tsne: {} points exceed max_points {} (exact t-SNE costs O(n^2) time and 8 n^2 bytes); "
           "subsample the points or raise max_points",
           n, options.max_points);
  TsneResult result;
  const std::size_t nn = static_cast<std::size_t>(n);
  if (n <= 1) {
    result.xy.assign(2 * nn, 0.0);
    return result;
  }
  result.perplexity_used = std::max(1.0, std::min(options.perplexity, (n - 1) / 3.0));
  result.learning_rate_used =
      options.learning_rate > 0.0 ? options.learning_rate : std::max(n / options.early_exaggeration / 4.0, 50.0);
  result.iterations = options.iterations;

  // Joint affinities, symmetrised in place: p_ij = max((p_j|i + p_i|j) / 2n, 1e-12).
  ConditionalAffinities conditional = conditional_affinities_unchecked(points, n, d, result.perplexity_used);
  result.uncalibrated_rows = conditional.uncalibrated_rows;
  std::vector<double> p = std::move(conditional.p);
  for (std::size_t i = 0; i < nn; ++i) {
    for (std::size_t j = i + 1; j < nn; ++j) {
      const double v = std::max((p[i * nn + j] + p[j * nn + i]) / (2.0 * n), kMinJointP);
      p[i * nn + j] = v;
      p[j * nn + i] = v;
    }
  }

  // Initial positions: Box-Muller on SplitMix64 uniforms.
  std::vector<double> y(2 * nn);
  SplitMix64 rng(options.seed);
  const double two_pi = 2.0 * 3.14159265358979323846;
  for (std::size_t i = 0; i < nn; ++i) {
    const double u1 = static_cast<double>((rng.next() >> 11) + 1) * 0x1.0p-53;  // (0, 1]
    const double u2 = static_cast<double>(rng.next() >> 11) * 0x1.0p-53;        // [0, 1)
    const double r = kInitialStd * std::sqrt(-2.0 * std::log(u1));
    y[2 * i] = r * std::cos(two_pi * u2);
    y[2 * i + 1] = r * std::sin(two_pi * u2);
  }

  std::vector<double> force(4 * nn);
  std::vector<double> update(2 * nn, 0.0);
  std::vector<double> gains(2 * nn, 1.0);
  const double eta = result.learning_rate_used;
  for (int it = 0; it < options.iterations; ++it) {
    const bool exaggerating = it < options.exaggeration_iterations;
    const double e = exaggerating ? options.early_exaggeration : 1.0;
    const double momentum = exaggerating ? 0.5 : 0.8;
    const double z = pair_forces(p, y, n, force);
    double mean0 = 0.0, mean1 = 0.0;
    for (std::size_t i = 0; i < nn; ++i) {
      for (std::size_t c = 0; c < 2; ++c) {
        const std::size_t k = 2 * i + c;
        const double g = 4.0 * (e * force[4 * i + c] - force[4 * i + 2 + c] / z);
        gains[k] = g * update[k] < 0.0 ? gains[k] + 0.2 : std::max(gains[k] * 0.8, kMinGain);
        update[k] = momentum * update[k] - eta * gains[k] * g;
        y[k] += update[k];
      }
      mean0 += y[2 * i];
      mean1 += y[2 * i + 1];
    }
    mean0 /= n;
    mean1 /= n;
    for (std::size_t i = 0; i < nn; ++i) {
      y[2 * i] -= mean0;
      y[2 * i + 1] -= mean1;
    }
  }
  result.kl_divergence = kl_divergence(p, y, n);
  result.xy = std::move(y);
  return result;
}

std::optional<double> silhouette_score(const std::vector<double>& points, int n, int d,
                                       const std::vector<int>& labels) {
  check_points("silhouette_score", points, n, d);
  TB_CHECK(static_cast<std::int64_t>(labels.size()) == n, ShapeError,
           "silhouette_score: labels has {} values, expected one per point ({})", labels.size(), n);
  std::vector<int> distinct = labels;
  std::sort(distinct.begin(), distinct.end());
  distinct.erase(std::unique(distinct.begin(), distinct.end()), distinct.end());
  if (distinct.size() < 2) return std::nullopt;

  const std::size_t nn = static_cast<std::size_t>(n);
  const std::size_t k = distinct.size();
  std::vector<std::size_t> cluster(nn);
  std::vector<double> size(k, 0.0);
  for (std::size_t i = 0; i < nn; ++i) {
    cluster[i] =
        static_cast<std::size_t>(std::lower_bound(distinct.begin(), distinct.end(), labels[i]) - distinct.begin());
    size[cluster[i]] += 1.0;
  }
  // sum[i * k + c] = sum of the distances from i to the points of cluster c.
  const Eigen::Map<const RowMatrix> x(points.data(), n, d);
  std::vector<double> sum(nn * k, 0.0);
  for (std::size_t i = 0; i < nn; ++i) {
    for (std::size_t j = i + 1; j < nn; ++j) {
      const double dist =
          std::sqrt((x.row(static_cast<Eigen::Index>(i)) - x.row(static_cast<Eigen::Index>(j))).squaredNorm());
      sum[i * k + cluster[j]] += dist;
      sum[j * k + cluster[i]] += dist;
    }
  }
  double total = 0.0;
  for (std::size_t i = 0; i < nn; ++i) {
    const std::size_t own = cluster[i];
    if (size[own] < 2.0) continue;  // s(i) = 0 for a point alone in its cluster
    const double a = sum[i * k + own] / (size[own] - 1.0);
    double b = std::numeric_limits<double>::infinity();
    for (std::size_t c = 0; c < k; ++c) {
      if (c != own) b = std::min(b, sum[i * k + c] / size[c]);
    }
    const double m = std::max(a, b);
    if (m > 0.0) total += (b - a) / m;
  }
  return total / n;
}

}  // namespace tb
