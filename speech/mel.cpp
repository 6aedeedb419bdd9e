#include "speech/mel.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numbers>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include <fmt/format.h>

#include "core/error.h"

namespace tb {

namespace {

// Slaney's constants: linear below 1 kHz (200/3 Hz per mel), logarithmic above.
constexpr double kLinearHzPerMel = 200.0 / 3.0;
constexpr double kLogStartHz = 1000.0;
constexpr double kLogStartMel = kLogStartHz / kLinearHzPerMel;  // 15
const double kLogStep = std::log(6.4) / 27.0;                   // ln(6.4) / 27 per mel

const char* power_name(SpectrumPower p) { return p == SpectrumPower::kPower ? "power" : "magnitude"; }

// torch.linspace(lo, hi, n)[i] (n >= 2), as torch computes it: from the start
// in the first half, from the end in the second (equal in double to 1e-16).
double linspace_at(double lo, double hi, int n, int i) {
  const double step = (hi - lo) / (n - 1);
  return i < n / 2 ? lo + step * i : hi - step * (n - 1 - i);
}

// Index into x[0, n) of padded position i (i may be negative or >= n), by
// reflection without repeating the edge, repeated as numpy.pad(mode="reflect").
std::int64_t reflect_index(std::int64_t i, std::int64_t n) {
  if (n == 1) return 0;
  const std::int64_t period = 2 * (n - 1);
  std::int64_t r = (i < 0 ? -i : i) % period;
  return r >= n ? period - r : r;
}

}  // namespace

void MelOptions::check() const {
  const auto fail = [](const std::string& what) { throw ConfigError("MelOptions." + what); };
  if (sample_rate_hz < 1000 || sample_rate_hz > 1000000)
    fail(fmt::format("sample_rate_hz: {} is outside [1000, 1000000]", sample_rate_hz));
  if (n_fft < 16 || n_fft > 65536 || (n_fft & (n_fft - 1)) != 0)
    fail(fmt::format("n_fft: {} is not a power of two in [16, 65536]", n_fft));
  if (hop < 1 || hop > n_fft) fail(fmt::format("hop: {} is outside [1, {}] (n_fft)", hop, n_fft));
  if (n_mels < 1 || n_mels > n_fft / 2 + 1)
    fail(fmt::format("n_mels: {} is outside [1, {}] (n_fft / 2 + 1)", n_mels, n_fft / 2 + 1));
  const double nyquist = sample_rate_hz / 2.0;
  if (!(std::isfinite(f_max_hz) && f_max_hz > 0.0 && f_max_hz <= nyquist))
    fail(fmt::format("f_max_hz: {} is outside (0, {}] (sample_rate_hz / 2)", f_max_hz, nyquist));
  if (!(std::isfinite(f_min_hz) && f_min_hz >= 0.0 && f_min_hz < f_max_hz))
    fail(fmt::format("f_min_hz: {} is outside [0, {}) (f_max_hz)", f_min_hz, f_max_hz));
  if (power != SpectrumPower::kMagnitude && power != SpectrumPower::kPower)
    fail(fmt::format("power: {} is neither 1 (magnitude) nor 2 (power)", static_cast<int>(power)));
  if (!(std::isfinite(log_floor) && log_floor > 0.0))
    fail(fmt::format("log_floor: {} is not a finite number > 0", log_floor));
}

nlohmann::json MelOptions::to_json() const {
  return nlohmann::json{{"sample_rate_hz", sample_rate_hz},
                        {"n_fft", n_fft},
                        {"win_length", n_fft},
                        {"window", "hann (periodic)"},
                        {"hop", hop},
                        {"n_mels", n_mels},
                        {"f_min_hz", f_min_hz},
                        {"f_max_hz", f_max_hz},
                        {"center", true},
                        {"pad_mode", "reflect"},
                        {"mel_scale", "slaney"},
                        {"norm", "slaney"},
                        {"power", power_name(power)},
                        {"log", log ? "natural" : "none"},
                        {"log_floor", log_floor}};
}

double mel_slaney(double hz) {
  if (hz < kLogStartHz) return hz / kLinearHzPerMel;
  return kLogStartMel + std::log(hz / kLogStartHz) / kLogStep;
}

double hz_from_mel_slaney(double mel) {
  if (mel < kLogStartMel) return mel * kLinearHzPerMel;
  return kLogStartHz * std::exp(kLogStep * (mel - kLogStartMel));
}

namespace {

// One filter of step 4: its first bin with a nonzero weight and the weights
// from there to its last nonzero one.
struct FilterRun {
  int first_bin = 0;
  std::vector<double> weights;
};

// torchaudio.functional.melscale_fbanks(norm="slaney", mel_scale="slaney"),
// filter by filter, each evaluated only on the bins near its support.
std::vector<FilterRun> slaney_filters(const MelOptions& o) {
  o.check();
  const int bins = o.n_fft / 2 + 1;
  const int m_count = o.n_mels;
  // torchaudio: all_freqs = linspace(0, sample_rate // 2, n_freqs).
  const double top_hz = static_cast<double>(o.sample_rate_hz / 2);
  const double bin_hz = top_hz / (bins - 1);
  const double mel_lo = mel_slaney(o.f_min_hz);
  const double mel_hi = mel_slaney(o.f_max_hz);
  std::vector<double> f_pts(static_cast<std::size_t>(m_count) + 2);
  for (int i = 0; i < m_count + 2; ++i) f_pts[i] = hz_from_mel_slaney(linspace_at(mel_lo, mel_hi, m_count + 2, i));
  std::vector<FilterRun> runs(static_cast<std::size_t>(m_count));
  for (int m = 0; m < m_count; ++m) {
    // The support (f_m, f_{m+2}) in bins, widened by one bin each side.
    const int lo = std::max(0, static_cast<int>(std::floor(f_pts[m] / bin_hz)) - 1);
    const int hi = std::min(bins - 1, static_cast<int>(std::ceil(f_pts[m + 2] / bin_hz)) + 1);
    const double norm = 2.0 / (f_pts[m + 2] - f_pts[m]);  // Slaney: unit area in Hz
    FilterRun& run = runs[m];
    for (int k = lo; k <= hi; ++k) {
      const double f = linspace_at(0.0, top_hz, bins, k);
      const double down = (f - f_pts[m]) / (f_pts[m + 1] - f_pts[m]);
      const double up = (f_pts[m + 2] - f) / (f_pts[m + 2] - f_pts[m + 1]);
      const double w = std::max(0.0, std::min(down, up)) * norm;
      if (w == 0.0 && run.weights.empty()) continue;  // before the first nonzero weight
      if (run.weights.empty()) run.first_bin = k;
      run.weights.push_back(w);
    }
    while (!run.weights.empty() && run.weights.back() == 0.0) run.weights.pop_back();
  }
  return runs;
}

}  // namespace

std::vector<double> mel_filterbank(const MelOptions& o) {
  const std::vector<FilterRun> runs = slaney_filters(o);
  const std::size_t m_count = runs.size();
  std::vector<double> fb(static_cast<std::size_t>(o.n_fft / 2 + 1) * m_count, 0.0);
  for (std::size_t m = 0; m < m_count; ++m) {
    for (std::size_t i = 0; i < runs[m].weights.size(); ++i)
      fb[(static_cast<std::size_t>(runs[m].first_bin) + i) * m_count + m] = runs[m].weights[i];
  }
  return fb;
}

MelSpectrogram::MelSpectrogram(const MelOptions& options) : options_(options) {
  options_.check();
  const int n = options_.n_fft;
  const int m = n / 2;
  half_ = m;
  std::vector<double> window(static_cast<std::size_t>(n));
  for (int j = 0; j < n; ++j) window[j] = 0.5 - 0.5 * std::cos(2.0 * std::numbers::pi * j / n);
  // Bit reversal of log2(m) bits: input k of the half-size FFT goes to position bitrev(k).
  int bits = 0;
  while ((1 << bits) < m) ++bits;
  gather_.resize(static_cast<std::size_t>(m));
  gather_w_even_.resize(static_cast<std::size_t>(m));
  gather_w_odd_.resize(static_cast<std::size_t>(m));
  for (int p = 0; p < m; ++p) {
    int r = 0;
    for (int b = 0; b < bits; ++b) r |= ((p >> b) & 1) << (bits - 1 - b);
    gather_[p] = 2 * r;
    gather_w_even_[p] = window[2 * r];
    gather_w_odd_[p] = window[2 * r + 1];
  }
  // Twiddles of the passes after the first (see fft passes in transform()),
  // each from its own cos/sin (no recurrence, no drift).
  const auto push_twiddles = [this](int span, int count, int multiple) {
    for (int j = 0; j < count; ++j) twiddles_.push_back(std::cos(-2.0 * std::numbers::pi * multiple * j / span));
    for (int j = 0; j < count; ++j) twiddles_.push_back(std::sin(-2.0 * std::numbers::pi * multiple * j / span));
  };
  int h = 4;
  for (; 4 * h <= m; h *= 4) {
    push_twiddles(4 * h, h, 2);
    push_twiddles(4 * h, h, 1);
    push_twiddles(4 * h, h, 3);
  }
  if (h < m) push_twiddles(2 * h, h, 1);
  split_re_.resize(static_cast<std::size_t>(m) + 1);
  split_im_.resize(static_cast<std::size_t>(m) + 1);
  for (int k = 0; k <= m; ++k) {
    const double a = -2.0 * std::numbers::pi * k / n;
    split_re_[k] = std::cos(a);
    split_im_[k] = std::sin(a);
  }
  // The filterbank, kept sparse: each filter's run of nonzero weights (an
  // empty run, when there are more filters than bins can hold, gives E = 0).
  std::vector<FilterRun> runs = slaney_filters(options_);
  filters_.resize(runs.size());
  for (std::size_t f = 0; f < runs.size(); ++f) {
    filters_[f].first_bin = runs[f].first_bin;
    filters_[f].weights = std::move(runs[f].weights);
  }
}

namespace {

// Two doubles (SSE2 on x86-64, NEON on arm64; GCC and clang vector extension).
// Element-wise arithmetic only, without FMA contraction (ISO mode): a build
// gives the same bits for the same input, run after run.
using V2 = double __attribute__((vector_size(16)));

inline V2 load2(const double* p) {
  V2 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
inline void store2(double* p, V2 v) { std::memcpy(p, &v, sizeof v); }
inline V2 reversed(V2 v) { return V2{v[1], v[0]}; }

}  // namespace

// Decimation in time: positions in bit-reversed order, then passes that merge
// spans. The first pass (spans 2 and 4 together, twiddles 1 and -i) reads the
// windowed frame directly; then radix-4 passes (two radix-2 stages of spans
// 2h and 4h in one sweep: x1, x3 by w^(2j), then x2, x3 by w^j and -i w^j,
// written as c1 = w^(2j) x1, c2 = w^j x2, c3 = w^(3j) x3, w = e^(-2 pi i / 4h))
// for h = 4, 16, ...; and a last radix-2 pass when log2(n/2) calls for it.
void MelSpectrogram::transform(const float* frame, double* __restrict re, double* __restrict im) const {
  const int m = half_;
  for (int q = 0; q < m; q += 4) {
    double xr[4], xi[4];
    for (int r = 0; r < 4; ++r) {
      const int g = gather_[q + r];
      xr[r] = gather_w_even_[q + r] * static_cast<double>(frame[g]);
      xi[r] = gather_w_odd_[q + r] * static_cast<double>(frame[g + 1]);
    }
    const double b0r = xr[0] + xr[1], b0i = xi[0] + xi[1];
    const double b1r = xr[0] - xr[1], b1i = xi[0] - xi[1];
    const double sr = xr[2] + xr[3], si = xi[2] + xi[3];
    const double dr = xr[2] - xr[3], di = xi[2] - xi[3];
    re[q] = b0r + sr;
    im[q] = b0i + si;
    re[q + 2] = b0r - sr;
    im[q + 2] = b0i - si;
    re[q + 1] = b1r + di;  // b1 - i d
    im[q + 1] = b1i - dr;
    re[q + 3] = b1r - di;  // b1 + i d
    im[q + 3] = b1i + dr;
  }
  const double* tw = twiddles_.data();
  int h = 4;
  for (; 4 * h <= m; h *= 4) {
    const double* w1r = tw;
    const double* w1i = tw + h;
    const double* w2r = tw + 2 * h;
    const double* w2i = tw + 3 * h;
    const double* w3r = tw + 4 * h;
    const double* w3i = tw + 5 * h;
    tw += 6 * h;
    for (int s = 0; s < m; s += 4 * h) {
      double* r0 = re + s;
      double* i0 = im + s;
      for (int j = 0; j < h; j += 2) {
        const V2 x0r = load2(r0 + j), x0i = load2(i0 + j);
        const V2 x1r = load2(r0 + j + h), x1i = load2(i0 + j + h);
        const V2 x2r = load2(r0 + j + 2 * h), x2i = load2(i0 + j + 2 * h);
        const V2 x3r = load2(r0 + j + 3 * h), x3i = load2(i0 + j + 3 * h);
        const V2 a1r = load2(w1r + j), a1i = load2(w1i + j);
        const V2 a2r = load2(w2r + j), a2i = load2(w2i + j);
        const V2 a3r = load2(w3r + j), a3i = load2(w3i + j);
        const V2 c1r = x1r * a1r - x1i * a1i, c1i = x1r * a1i + x1i * a1r;
        const V2 c2r = x2r * a2r - x2i * a2i, c2i = x2r * a2i + x2i * a2r;
        const V2 c3r = x3r * a3r - x3i * a3i, c3i = x3r * a3i + x3i * a3r;
        const V2 b0r = x0r + c1r, b0i = x0i + c1i;
        const V2 b1r = x0r - c1r, b1i = x0i - c1i;
        const V2 sr = c2r + c3r, si = c2i + c3i;
        const V2 dr = c2r - c3r, di = c2i - c3i;
        store2(r0 + j, b0r + sr);
        store2(i0 + j, b0i + si);
        store2(r0 + j + 2 * h, b0r - sr);
        store2(i0 + j + 2 * h, b0i - si);
        store2(r0 + j + h, b1r + di);
        store2(i0 + j + h, b1i - dr);
        store2(r0 + j + 3 * h, b1r - di);
        store2(i0 + j + 3 * h, b1i + dr);
      }
    }
  }
  if (h < m) {  // the last stage, span m = 2h
    const double* wr = tw;
    const double* wi = tw + h;
    for (int j = 0; j < h; j += 2) {
      const V2 ar = load2(re + j), ai = load2(im + j);
      const V2 br = load2(re + j + h), bi = load2(im + j + h);
      const V2 cr = load2(wr + j), ci = load2(wi + j);
      const V2 tr = br * cr - bi * ci, ti = br * ci + bi * cr;
      store2(re + j, ar + tr);
      store2(im + j, ai + ti);
      store2(re + j + h, ar - tr);
      store2(im + j + h, ai - ti);
    }
  }
}

// The split step for the pair (k, m - k), 1 <= k <= m/2, of Z = transform():
//   E = (Z[k] + conj Z[m-k]) / 2,  O = -i (Z[k] - conj Z[m-k]) / 2,  T = e^(-2 pi i k / n) O,
//   X[k] = E + T,  X[m-k] = conj(E - T);  X[0] = Re Z[0] + Im Z[0],  X[m] = Re Z[0] - Im Z[0].
void MelSpectrogram::power_spectrum(const double* re, const double* im, double* power) const {
  const int m = half_;
  power[0] = (re[0] + im[0]) * (re[0] + im[0]);
  power[m] = (re[0] - im[0]) * (re[0] - im[0]);
  const V2 half = {0.5, 0.5};
  for (int k = 1; k <= m / 2; k += 2) {  // pairs k, k + 1; b = m - k, m - k - 1 read reversed
    const V2 ar = load2(re + k), ai = load2(im + k);
    const V2 br = reversed(load2(re + m - k - 1)), bi = reversed(load2(im + m - k - 1));
    const V2 er = half * (ar + br), ei = half * (ai - bi);
    const V2 orr = half * (ai + bi), oi = half * (br - ar);
    const V2 wr = load2(split_re_.data() + k), wi = load2(split_im_.data() + k);
    const V2 tr = wr * orr - wi * oi, ti = wr * oi + wi * orr;
    const V2 pr = er + tr, pi = ei + ti;  // X[k]
    const V2 qr = er - tr, qi = ei - ti;  // conj X[m - k]
    store2(power + k, pr * pr + pi * pi);
    store2(power + m - k - 1, reversed(qr * qr + qi * qi));
  }
}

void MelSpectrogram::spectrum(const float* frame, double* out) const {
  const int m = half_;
  std::vector<double> re(static_cast<std::size_t>(m)), im(static_cast<std::size_t>(m));
  transform(frame, re.data(), im.data());
  out[0] = re[0] + im[0];
  out[1] = 0.0;
  out[2 * m] = re[0] - im[0];
  out[2 * m + 1] = 0.0;
  for (int k = 1; k <= m / 2; ++k) {
    const int b = m - k;
    const double er = 0.5 * (re[k] + re[b]), ei = 0.5 * (im[k] - im[b]);
    const double orr = 0.5 * (im[k] + im[b]), oi = 0.5 * (re[b] - re[k]);
    const double tr = split_re_[k] * orr - split_im_[k] * oi, ti = split_re_[k] * oi + split_im_[k] * orr;
    out[2 * k] = er + tr;
    out[2 * k + 1] = ei + ti;
    out[2 * b] = er - tr;
    out[2 * b + 1] = -(ei - ti);
  }
}

void MelSpectrogram::compute_into(std::span<const float> samples, float* out) const {
  const auto count = static_cast<std::int64_t>(samples.size());
  TB_CHECK(count > 0, ShapeError, "mel spectrum: no samples");
  for (std::int64_t i = 0; i < count; ++i) {
    if (!std::isfinite(samples[static_cast<std::size_t>(i)]))
      throw FormatError(fmt::format("mel spectrum: sample {} is not a finite number", i));
  }
  const int n = options_.n_fft;
  const int m = half_;
  const int m_count = options_.n_mels;
  const bool magnitude = options_.power == SpectrumPower::kMagnitude;
  const double floor = options_.log_floor;
  const std::int64_t frames = this->frames(count);
  std::vector<double> re(static_cast<std::size_t>(m)), im(static_cast<std::size_t>(m));
  std::vector<double> spec(static_cast<std::size_t>(m) + 1);
  std::vector<float> edge(static_cast<std::size_t>(n));  // a padded frame that reaches past either end
  const float* x = samples.data();
  for (std::int64_t t = 0; t < frames; ++t) {
    const std::int64_t start = t * options_.hop - m;  // first sample of the frame in x's indices
    const float* f = edge.data();
    if (start >= 0 && start + n <= count) {
      f = x + start;
    } else {
      for (int j = 0; j < n; ++j) edge[j] = x[reflect_index(start + j, count)];
    }
    transform(f, re.data(), im.data());
    power_spectrum(re.data(), im.data(), spec.data());
    if (magnitude) {
      int k = 0;
#if defined(__SSE2__)
      for (; k + 2 <= m + 1; k += 2) _mm_storeu_pd(spec.data() + k, _mm_sqrt_pd(_mm_loadu_pd(spec.data() + k)));
#endif
      for (; k <= m; ++k) spec[k] = std::sqrt(spec[k]);
    }
    float* row = out + t * m_count;
    for (int mel = 0; mel < m_count; ++mel) {
      const Filter& filter = filters_[mel];
      const double* s = spec.data() + filter.first_bin;
      const double* w = filter.weights.data();
      const std::size_t len = filter.weights.size();
      // Four partial sums (two lanes, two chains), so the adds do not wait on each other.
      V2 acc0 = {0.0, 0.0}, acc1 = {0.0, 0.0};
      std::size_t i = 0;
      for (; i + 4 <= len; i += 4) {
        acc0 += load2(w + i) * load2(s + i);
        acc1 += load2(w + i + 2) * load2(s + i + 2);
      }
      double e = (acc0[0] + acc1[0]) + (acc0[1] + acc1[1]);
      for (; i < len; ++i) e += w[i] * s[i];
      row[mel] = static_cast<float>(options_.log ? std::log(std::max(e, floor)) : e);
    }
  }
}

MelSpectrum MelSpectrogram::compute(std::span<const float> samples) const {
  MelSpectrum out;
  out.n_mels = options_.n_mels;
  out.frame_rate_hz = static_cast<double>(options_.sample_rate_hz) / options_.hop;
  TB_CHECK(!samples.empty(), ShapeError, "mel spectrum: no samples");
  out.frames = frames(static_cast<std::int64_t>(samples.size()));
  out.values.resize(static_cast<std::size_t>(out.frames) * static_cast<std::size_t>(out.n_mels));
  compute_into(samples, out.values.data());
  return out;
}

MelSpectrum log_mel_spectrogram(std::span<const float> samples, const MelOptions& options) {
  return MelSpectrogram(options).compute(samples);
}

}  // namespace tb
