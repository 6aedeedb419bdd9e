#include "metrics/mtm.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>

#include "core/error.h"

namespace tb {

std::vector<double> gaussian_smooth(const std::vector<double>& x, double sigma) {
  TB_CHECK(sigma > 0 && std::isfinite(sigma), ConfigError, "gaussian smoothing: sigma {} is not > 0", sigma);
  const auto n = static_cast<std::int64_t>(x.size());
  if (n == 0) return {};
  const auto radius = static_cast<std::int64_t>(4.0 * sigma + 0.5);
  std::vector<double> w(static_cast<std::size_t>(radius + 1));
  double total = 0.0;
  for (std::int64_t k = -radius; k <= radius; ++k) total += std::exp(-0.5 / (sigma * sigma) * static_cast<double>(k * k));
  for (std::int64_t k = 0; k <= radius; ++k)
    w[static_cast<std::size_t>(k)] = std::exp(-0.5 / (sigma * sigma) * static_cast<double>(k * k)) / total;
  // Half-sample reflection, repeated for curves shorter than the radius.
  const std::int64_t period = 2 * n;
  auto at = [&](std::int64_t i) {
    std::int64_t k = ((i % period) + period) % period;
    if (k >= n) k = period - 1 - k;
    return x[static_cast<std::size_t>(k)];
  };
  std::vector<double> out(x.size());
  for (std::int64_t i = 0; i < n; ++i) {
    // The order scipy sums a symmetric filter in: the centre, then each pair.
    double s = x[static_cast<std::size_t>(i)] * w[0];
    for (std::int64_t k = 1; k <= radius; ++k) s += (at(i - k) + at(i + k)) * w[static_cast<std::size_t>(k)];
    out[static_cast<std::size_t>(i)] = s;
  }
  return out;
}

std::vector<std::int64_t> local_maxima(const std::vector<double>& x) {
  std::vector<std::int64_t> peaks;
  const auto n = static_cast<std::int64_t>(x.size());
  const std::int64_t last = n - 1;
  std::int64_t i = 1;
  while (i < last) {
    if (x[static_cast<std::size_t>(i - 1)] < x[static_cast<std::size_t>(i)]) {
      std::int64_t ahead = i + 1;
      while (ahead < last && x[static_cast<std::size_t>(ahead)] == x[static_cast<std::size_t>(i)]) ++ahead;
      if (x[static_cast<std::size_t>(ahead)] < x[static_cast<std::size_t>(i)]) {
        peaks.push_back((i + ahead - 1) / 2);
        i = ahead;
      }
    }
    ++i;
  }
  return peaks;
}

std::vector<std::pair<std::int64_t, std::int64_t>> ddtw_path(const std::vector<double>& x,
                                                             const std::vector<double>& y) {
  const auto n = static_cast<std::int64_t>(x.size()), m = static_cast<std::int64_t>(y.size());
  if (n == 0 || m == 0) return {};
  auto diff = [](const std::vector<double>& v) {
    std::vector<double> d(v.size(), 0.0);
    for (std::size_t i = 1; i < v.size(); ++i) d[i] = v[i] - v[i - 1];
    return d;
  };
  const std::vector<double> dx = diff(x), dy = diff(y);
  // Two rows of accumulated cost, and per cell the step the trace back takes
  // from it: the first of (diagonal, up, left) holding the smallest value, as
  // np.argmin picks. n x m bytes instead of (n + 1)(m + 1) doubles.
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> prev(static_cast<std::size_t>(m + 1), inf), cur(static_cast<std::size_t>(m + 1), inf);
  prev[0] = 0.0;
  enum : unsigned char { kDiag, kUp, kLeft };
  std::vector<unsigned char> step(static_cast<std::size_t>(n * m));
  for (std::int64_t i = 1; i <= n; ++i) {
    cur[0] = inf;
    for (std::int64_t j = 1; j <= m; ++j) {
      const double diag = prev[static_cast<std::size_t>(j - 1)], up = prev[static_cast<std::size_t>(j)],
                   left = cur[static_cast<std::size_t>(j - 1)];
      const unsigned char s = diag <= up && diag <= left ? kDiag : up <= left ? kUp : kLeft;
      step[static_cast<std::size_t>((i - 1) * m + (j - 1))] = s;
      const double cost = std::abs(dx[static_cast<std::size_t>(i - 1)] - dy[static_cast<std::size_t>(j - 1)]);
      cur[static_cast<std::size_t>(j)] = cost + std::min({up, left, diag});
    }
    std::swap(prev, cur);
  }
  std::vector<std::pair<std::int64_t, std::int64_t>> path;
  std::int64_t i = n, j = m;
  while (i > 0 && j > 0) {
    path.emplace_back(i - 1, j - 1);
    switch (step[static_cast<std::size_t>((i - 1) * m + (j - 1))]) {
      case kDiag: --i; --j; break;
      case kUp: --i; break;
      default: --j; break;
    }
  }
  std::reverse(path.begin(), path.end());
  return path;
}

MtmValue mean_temporal_misalignment(const std::vector<double>& gt_distance, const std::vector<double>& pred_distance,
                                    double sigma) {
  const std::vector<double> g = gaussian_smooth(gt_distance, sigma), p = gaussian_smooth(pred_distance, sigma);
  auto extrema = [](const std::vector<double>& s) {
    std::map<std::int64_t, bool> kind;  // index -> is a maximum
    for (std::int64_t i : local_maxima(s)) kind[i] = true;
    std::vector<double> neg(s.size());
    for (std::size_t i = 0; i < s.size(); ++i) neg[i] = -s[i];
    for (std::int64_t i : local_maxima(neg)) kind[i] = false;
    return kind;
  };
  const std::map<std::int64_t, bool> eg = extrema(g), ep = extrema(p);
  std::vector<std::int64_t> order;
  for (const auto& [i, _] : eg) order.push_back(i);
  MtmValue v;
  double sum = 0.0;
  const auto last = static_cast<std::int64_t>(g.size()) - 1;
  for (const auto& [i, j] : ddtw_path(g, p)) {
    const auto a = eg.find(i), b = ep.find(j);
    if (a == eg.end() || b == ep.end() || a->second != b->second) continue;
    const auto pos = std::lower_bound(order.begin(), order.end(), i) - order.begin();
    const std::int64_t lo = pos > 0 ? order[static_cast<std::size_t>(pos - 1)] : 0;
    const std::int64_t hi = pos + 1 < static_cast<std::ptrdiff_t>(order.size()) ? order[static_cast<std::size_t>(pos + 1)] : last;
    if (j < lo || j > hi) continue;
    sum += static_cast<double>(std::abs(i - j));
    ++v.matches;
  }
  v.defined = v.matches > 0;
  v.mean_frames = v.defined ? sum / static_cast<double>(v.matches) : 0.0;
  return v;
}

}  // namespace tb
