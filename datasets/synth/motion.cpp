#include "datasets/synth/motion.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numbers>
#include <string_view>

#include <Eigen/Geometry>

#include "core/error.h"
#include "datasets/synth/random.h"

namespace tb {

namespace {


// Geometry of the fields at full strength, metres (times units_per_metre).
constexpr double kJawMaxRad = 0.11;       // jaw 1: about 12 mm at the lips
constexpr double kLipOpenM = 0.005;       // open 1: lips 5 mm further apart
constexpr double kRoundForwardM = 0.006;  // round 1: lips 6 mm forward
constexpr double kRoundNarrow = 0.18;     // round 1: lip region 18% narrower
constexpr double kSpreadWide = 0.12;      // spread 1: 12% wider
constexpr double kBrowM = 0.003;          // brow 1: 3 mm up
constexpr double kHeadPitchRad = 0.006;   // head motion amplitudes
constexpr double kHeadYawRad = 0.005;
constexpr double kHeadRollRad = 0.003;

struct Viseme {
  float jaw, open, round, spread, dominance;
};

bool is_vowel(std::string_view base) {
  static constexpr std::string_view kVowels[] = {"AA", "AE", "AH", "AO", "AW", "AX", "AY", "EH", "ER",
                                                 "EY", "IH", "IX", "IY", "OW", "OY", "UH", "UW", "AXR"};
  return std::find(std::begin(kVowels), std::end(kVowels), base) != std::end(kVowels);
}

Viseme viseme_of(const std::string& label) {
  if (is_silence(label)) return {0.0f, 0.0f, 0.0f, 0.0f, 0.7f};
  std::string b = phone_base(label);
  if (b == "AH" && label.back() == '0') b = "AX";  // unstressed AH is a reduced schwa
  struct Entry {
    const char* phone;
    Viseme v;
  };
  static const Entry kTable[] = {
      {"AA", {1.00f, 0.80f, 0.10f, 0.10f, 0.8f}}, {"AE", {0.90f, 0.70f, 0.00f, 0.40f, 0.8f}},
      {"AH", {0.75f, 0.60f, 0.00f, 0.10f, 0.8f}}, {"AX", {0.55f, 0.45f, 0.00f, 0.10f, 0.6f}},
      {"AO", {0.85f, 0.60f, 0.50f, 0.00f, 0.8f}}, {"AW", {0.85f, 0.65f, 0.40f, 0.00f, 0.8f}},
      {"AY", {0.85f, 0.65f, 0.00f, 0.30f, 0.8f}}, {"EH", {0.60f, 0.50f, 0.00f, 0.40f, 0.8f}},
      {"ER", {0.40f, 0.35f, 0.45f, 0.00f, 0.7f}}, {"AXR", {0.40f, 0.35f, 0.45f, 0.00f, 0.7f}},
      {"EY", {0.50f, 0.45f, 0.00f, 0.55f, 0.8f}}, {"IH", {0.35f, 0.35f, 0.00f, 0.50f, 0.7f}},
      {"IX", {0.35f, 0.35f, 0.00f, 0.50f, 0.7f}}, {"IY", {0.25f, 0.25f, 0.00f, 0.80f, 0.8f}},
      {"OW", {0.55f, 0.45f, 0.80f, 0.00f, 0.8f}}, {"OY", {0.60f, 0.50f, 0.60f, 0.10f, 0.8f}},
      {"UH", {0.35f, 0.30f, 0.70f, 0.00f, 0.7f}}, {"UW", {0.25f, 0.20f, 1.00f, 0.00f, 0.8f}},
      {"B", {0.15f, 0.00f, 0.00f, 0.00f, 1.0f}},  {"P", {0.15f, 0.00f, 0.00f, 0.00f, 1.0f}},
      {"M", {0.15f, 0.00f, 0.00f, 0.00f, 1.0f}},  {"F", {0.15f, 0.05f, 0.00f, 0.10f, 0.9f}},
      {"V", {0.15f, 0.05f, 0.00f, 0.10f, 0.9f}},  {"TH", {0.25f, 0.20f, 0.00f, 0.20f, 0.6f}},
      {"DH", {0.25f, 0.20f, 0.00f, 0.20f, 0.6f}}, {"T", {0.30f, 0.20f, 0.00f, 0.10f, 0.5f}},
      {"D", {0.30f, 0.20f, 0.00f, 0.10f, 0.5f}},  {"N", {0.30f, 0.20f, 0.00f, 0.10f, 0.5f}},
      {"L", {0.30f, 0.25f, 0.00f, 0.10f, 0.5f}},  {"S", {0.15f, 0.12f, 0.00f, 0.35f, 0.7f}},
      {"Z", {0.15f, 0.12f, 0.00f, 0.35f, 0.7f}},  {"SH", {0.20f, 0.20f, 0.60f, 0.00f, 0.8f}},
      {"ZH", {0.20f, 0.20f, 0.60f, 0.00f, 0.8f}}, {"CH", {0.20f, 0.20f, 0.60f, 0.00f, 0.8f}},
      {"JH", {0.20f, 0.20f, 0.60f, 0.00f, 0.8f}}, {"K", {0.35f, 0.25f, 0.00f, 0.00f, 0.35f}},
      {"G", {0.35f, 0.25f, 0.00f, 0.00f, 0.35f}}, {"NG", {0.35f, 0.25f, 0.00f, 0.00f, 0.35f}},
      {"HH", {0.40f, 0.30f, 0.00f, 0.00f, 0.3f}}, {"R", {0.30f, 0.20f, 0.40f, 0.00f, 0.5f}},
      {"W", {0.20f, 0.10f, 1.00f, 0.00f, 0.9f}},  {"Y", {0.25f, 0.20f, 0.00f, 0.50f, 0.5f}},
  };
  for (const auto& e : kTable) {
    if (b == e.phone) {
      Viseme v = e.v;
      if (is_vowel(b) && !label.empty() && label.back() == '1') v.jaw *= 1.1f;
      return v;
    }
  }
  return {0.30f, 0.20f, 0.00f, 0.00f, 0.4f};  // unknown phone: a neutral consonant
}

// Low-discrepancy value in [0, 1) for subject i along dimension d.
double spread_unit(std::uint64_t seed, int i, int d) {
  static constexpr double kSteps[] = {0.6180339887498949, 0.4142135623730951, 0.7320508075688772, 0.2360679774997898,
                                      0.6457513110645907, 0.3166247903554, 0.1622776601683795, 0.8284271247461903,
                                      0.5825756949558398, 0.4721359549995796};
  synth_detail::SplitMix rng(synth_detail::mix(seed, 0x5354594Cull + static_cast<std::uint64_t>(d)));
  const double start = rng.unit();
  const double x = start + kSteps[d % 10] * i;
  return x - std::floor(x);
}

}  // namespace

std::vector<double> SubjectStyle::vector() const {
  return {jaw_gain, jaw_bias, lip_gain, round_gain, spread_gain, coarticulation, lag_s, brow_gain};
}

SubjectStyle subject_style(std::uint64_t seed, int subject_index, int voice) {
  TB_CHECK(subject_index >= 0, ConfigError, "subject index {} is negative", subject_index);
  auto u = [&](int d, double lo, double hi) { return lo + (hi - lo) * spread_unit(seed, subject_index, d); };
  SubjectStyle s;
  s.jaw_gain = u(0, 0.65, 1.35);
  s.jaw_bias = u(1, -0.05, 0.15);
  s.lip_gain = u(2, 0.7, 1.3);
  s.round_gain = u(3, 0.6, 1.4);
  s.spread_gain = u(4, 0.6, 1.4);
  s.coarticulation = u(5, 0.75, 1.35);
  s.lag_s = u(6, -0.035, 0.035);
  s.brow_gain = u(7, 0.2, 1.0);
  s.head_motion_gain = u(8, 0.5, 1.5);
  s.f0_shift = u(9, 0.88, 1.12);
  s.duration_stretch = u(3, 0.92, 1.1);  // rounder speakers speak a little slower
  s.voice = voice >= 0 ? voice % 3 : static_cast<int>(synth_detail::mix(seed, static_cast<std::uint64_t>(subject_index)) % 3);
  return s;
}

std::int64_t frames_for(double duration_s, double fps) {
  return std::max<std::int64_t>(1, std::llround(duration_s * fps));
}

namespace {

// A phone's viseme as a Gaussian target in time (width from the phone's
// duration and the subject's coarticulation).
struct Target {
  double centre, width, dominance;
  Viseme v;
  bool speech;
};
std::vector<Target> viseme_targets(const std::vector<Interval>& ph, const SubjectStyle& style) {
  std::vector<Target> targets;
  targets.reserve(ph.size());
  for (const auto& p : ph) {
    const double dur = std::max(0.0, p.end_s - p.start_s);
    const Viseme v = viseme_of(p.label);
    targets.push_back({p.centre_s(), style.coarticulation * (0.5 * dur + 0.04), v.dominance, v, !is_silence(p.label)});
  }
  return targets;
}

// A closed-lips plateau around a bilabial's centre: fully closed over
// [centre - left, centre + right], raised-cosine ramps outside it.
struct Seal {
  double centre, left, right, ramp_left, ramp_right;
};
std::vector<Seal> seal_plateaus(const std::vector<Interval>& ph, double fps) {
  std::vector<Seal> seals;
  for (std::size_t k = 0; k < ph.size(); ++k) {
    if (!is_bilabial(ph[k].label)) continue;
    const double c0 = ph[k].centre_s(), dur = ph[k].end_s - ph[k].start_s;
    const double prev = k > 0 ? ph[k - 1].centre_s() : ph[k].start_s - 0.2;
    const double next = k + 1 < ph.size() ? ph[k + 1].centre_s() : ph[k].end_s + 0.2;
    const bool prev_bilabial = k > 0 && is_bilabial(ph[k - 1].label);
    const bool next_bilabial = k + 1 < ph.size() && is_bilabial(ph[k + 1].label);
    const double h = std::max(0.25 * dur, 0.6 / fps);
    Seal s{c0, 0, 0, 0, 0};
    s.left = prev_bilabial ? c0 - prev : std::min(h, 0.8 * (c0 - prev));
    s.right = next_bilabial ? next - c0 : std::min(h, 0.8 * (next - c0));
    s.ramp_left = prev_bilabial ? 0.0 : std::min(0.07, 0.9 * (c0 - s.left - prev));
    s.ramp_right = next_bilabial ? 0.0 : std::min(0.07, 0.9 * (next - c0 - s.right));
    // Beside a pause the lips stay closed into it (a closed mouth at rest
    // before "bob"), opening over the pause's outer half.
    if (k > 0 && is_silence(ph[k - 1].label)) {
      const double half = 0.5 * (ph[k - 1].end_s - ph[k - 1].start_s);
      s.left = std::max(s.left, c0 - ph[k].start_s + 0.5 * half);
      s.ramp_left = 0.9 * half;
    }
    if (k + 1 < ph.size() && is_silence(ph[k + 1].label)) {
      const double half = 0.5 * (ph[k + 1].end_s - ph[k + 1].start_s);
      s.right = std::max(s.right, ph[k].end_s - c0 + 0.5 * half);
      s.ramp_right = 0.9 * half;
    }
    seals.push_back(s);
  }
  return seals;
}

// The targets' dominance-weighted blend at motion time tm; the nearest
// target alone where no weight reaches it.
struct Blend {
  double jaw = 0, open = 0, round = 0, spread = 0, envelope = 0;
};
Blend blend_targets(const std::vector<Target>& targets, double tm) {
  double sw = 0, jaw = 0, open = 0, rnd = 0, spr = 0, env = 0, swr = 0;
  double best_d = 1e300;
  const Target* nearest = nullptr;
  for (const auto& g : targets) {
    const double d = (tm - g.centre) / g.width;
    if (std::abs(tm - g.centre) < best_d) {
      best_d = std::abs(tm - g.centre);
      nearest = &g;
    }
    if (d * d > 40.0) continue;
    const double w = g.dominance * std::exp(-d * d);
    // Rounding is anticipated more by rounded phones (their dominance grows with the target).
    const double wr = w * (1.0 + g.v.round);
    sw += w;
    swr += wr;
    jaw += w * g.v.jaw;
    open += w * g.v.open;
    spr += w * g.v.spread;
    rnd += wr * g.v.round;
    env += w * (g.speech ? 1.0 : 0.0);
  }
  if (sw < 1e-12) {
    if (nearest != nullptr) {
      jaw = nearest->v.jaw, open = nearest->v.open, rnd = nearest->v.round, spr = nearest->v.spread;
      env = nearest->speech ? 1.0 : 0.0;
    }
    sw = swr = 1.0;
  }
  Blend b;
  b.jaw = jaw / sw, b.open = open / sw, b.spread = spr / sw, b.envelope = env / sw, b.round = rnd / swr;
  return b;
}

// How closed the lips are at time t: the highest of the plateaus there.
double seal_at(const std::vector<Seal>& seals, double t) {
  double seal = 0.0;
  for (const auto& s : seals) {
    const double d = t - s.centre;
    double v = 0.0;
    if (d >= -s.left && d <= s.right) {
      v = 1.0;
    } else if (d < -s.left && s.ramp_left > 0 && d > -s.left - s.ramp_left) {
      v = 0.5 * (1.0 - std::cos(std::numbers::pi * (d + s.left + s.ramp_left) / s.ramp_left));
    } else if (d > s.right && s.ramp_right > 0 && d < s.right + s.ramp_right) {
      v = 0.5 * (1.0 + std::cos(std::numbers::pi * (d - s.right) / s.ramp_right));
    }
    seal = std::max(seal, v);
  }
  return seal;
}

// Brow raise at motion time tm: a Gaussian bump on every primary-stressed vowel.
double brow_at(const std::vector<Interval>& ph, double tm) {
  double brow = 0.0;
  for (const auto& p : ph) {
    if (p.label.empty() || p.label.back() != '1') continue;
    const double d = (tm - p.centre_s()) / 0.12;
    if (d * d < 40.0) brow += std::exp(-d * d);
  }
  return brow;
}

}  // namespace

MotionCurves motion_curves(const Alignment& alignment, const SubjectStyle& style, double fps, std::int64_t frames) {
  TB_CHECK(fps > 0, ShapeError, "motion_curves: fps {} must be positive", fps);
  TB_CHECK(frames >= 1, ShapeError, "motion_curves: {} frames, expected at least 1", frames);
  MotionCurves c;
  c.fps = fps;
  const auto T = static_cast<std::size_t>(frames);
  c.jaw.assign(T, 0.0f);
  c.open.assign(T, 0.0f);
  c.round.assign(T, 0.0f);
  c.spread.assign(T, 0.0f);
  c.seal.assign(T, 0.0f);
  c.brow.assign(T, 0.0f);
  const auto& ph = alignment.phones;
  const std::vector<Target> targets = viseme_targets(ph, style);
  const std::vector<Seal> seals = seal_plateaus(ph, fps);
  for (std::size_t f = 0; f < T; ++f) {
    const double t = static_cast<double>(f) / fps;
    const double tm = t - style.lag_s;  // the motion's clock
    const Blend b = blend_targets(targets, tm);
    c.jaw[f] = static_cast<float>(std::clamp(style.jaw_gain * b.jaw + style.jaw_bias * b.envelope, 0.0, 1.5));
    c.open[f] = static_cast<float>(std::clamp(style.lip_gain * b.open, 0.0, 1.5));
    c.round[f] = static_cast<float>(std::clamp(style.round_gain * b.round, 0.0, 1.5));
    c.spread[f] = static_cast<float>(std::clamp(style.spread_gain * b.spread, 0.0, 1.5));
    c.seal[f] = static_cast<float>(seal_at(seals, t));
    c.brow[f] = static_cast<float>(std::min(1.0, style.brow_gain * brow_at(ph, tm)));
  }
  return c;
}

VertexSequence animate(const HeadMesh& head, const std::vector<float>& template_v3, const MotionCurves& curves,
                       const SubjectStyle& style, const AnimateOptions& options) {
  const std::int64_t V = head.num_vertices();
  TB_CHECK_EQ(static_cast<std::int64_t>(template_v3.size()), V * 3, ShapeError, "animate: template size (V x 3)");
  const std::int64_t T = curves.frames();
  TB_CHECK(T >= 1 && curves.fps > 0, ShapeError, "animate: {} frames at {} fps", T, curves.fps);
  VertexSequence seq(T, V, curves.fps, head.units);
  float* out = seq.mutable_data();
  const HeadRig& rig = head.rig;
  const double u = head.units_per_metre;
  const double px = rig.jaw_pivot[0], py = rig.jaw_pivot[1], pz = rig.jaw_pivot[2];
  (void)px;
  double phase[6];
  {
    synth_detail::SplitMix rng(synth_detail::mix(options.seed, 0x4E4F44ull));
    for (double& p : phase) p = rng.uniform(0.0, 2.0 * std::numbers::pi);
  }
  for (std::int64_t f = 0; f < T; ++f) {
    const auto fi = static_cast<std::size_t>(f);
    float* x = out + f * V * 3;
    std::memcpy(x, template_v3.data(), static_cast<std::size_t>(V) * 3 * sizeof(float));
    const double open = curves.open[fi] * kLipOpenM * u * 0.5;
    const double fwd = curves.round[fi] * kRoundForwardM * u;
    const double widen = -kRoundNarrow * curves.round[fi] + kSpreadWide * curves.spread[fi];
    const double brow = curves.brow[fi] * kBrowM * u;
    const double a = curves.jaw[fi] * kJawMaxRad;
    const double ca = std::cos(a), sa = std::sin(a);
    for (std::int32_t v : rig.active) {
      const auto vi = static_cast<std::size_t>(v);
      double X = x[vi * 3], Y = x[vi * 3 + 1], Z = x[vi * 3 + 2];
      const double wo = rig.lip_open[vi], ww = rig.lip_wide[vi];
      Y += rig.lip_side[vi] * open * wo + brow * rig.brow[vi];
      Z += fwd * ww;
      X *= 1.0 + widen * ww;
      const double wj = rig.jaw[vi];
      if (wj > 0.0f) {
        const double ry = Y - py, rz = Z - pz;
        const double qy = py + ry * ca - rz * sa, qz = pz + ry * sa + rz * ca;
        Y += wj * (qy - Y);
        Z += wj * (qz - Z);
      }
      x[vi * 3] = static_cast<float>(X);
      x[vi * 3 + 1] = static_cast<float>(Y);
      x[vi * 3 + 2] = static_cast<float>(Z);
    }
    const double seal = curves.seal[fi];
    if (seal > 0.0) {
      static constexpr double kFalloff[HeadRig::kSealRows] = {0.55, 0.25, 0.08};
      for (const auto& col : rig.slit) {
        float* up = x + static_cast<std::size_t>(col.upper) * 3;
        float* lo = x + static_cast<std::size_t>(col.lower) * 3;
        double d[3];
        for (int k = 0; k < 3; ++k) d[k] = 0.5 * (static_cast<double>(lo[k]) - up[k]);
        if (seal >= 1.0) {
          for (int k = 0; k < 3; ++k) {
            const auto mid = static_cast<float>(0.5 * (static_cast<double>(lo[k]) + up[k]));
            up[k] = mid;
            lo[k] = mid;
          }
        } else {
          for (int k = 0; k < 3; ++k) {
            up[k] = static_cast<float>(up[k] + seal * d[k]);
            lo[k] = static_cast<float>(lo[k] - seal * d[k]);
          }
        }
        for (int r = 0; r < HeadRig::kSealRows; ++r) {
          float* a1 = x + static_cast<std::size_t>(col.above[static_cast<std::size_t>(r)]) * 3;
          float* b1 = x + static_cast<std::size_t>(col.below[static_cast<std::size_t>(r)]) * 3;
          for (int k = 0; k < 3; ++k) {
            a1[k] = static_cast<float>(a1[k] + seal * kFalloff[r] * d[k]);
            b1[k] = static_cast<float>(b1[k] - seal * kFalloff[r] * d[k]);
          }
        }
      }
    }
    if (options.head_motion) {
      const double t = static_cast<double>(f) / curves.fps;
      const double g = style.head_motion_gain;
      const double pitch = g * kHeadPitchRad * (0.6 * std::sin(2 * std::numbers::pi * 0.31 * t + phase[0]) + 0.4 * std::sin(2 * std::numbers::pi * 0.73 * t + phase[1]));
      const double yaw = g * kHeadYawRad * (0.7 * std::sin(2 * std::numbers::pi * 0.23 * t + phase[2]) + 0.3 * std::sin(2 * std::numbers::pi * 0.61 * t + phase[3]));
      const double roll = g * kHeadRollRad * std::sin(2 * std::numbers::pi * 0.17 * t + phase[4]);
      const Eigen::Matrix3d R = (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitY()) *
                                 Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitX()) *
                                 Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()))
                                    .toRotationMatrix();
      const Eigen::Vector3d c(rig.neck_pivot[0], rig.neck_pivot[1], rig.neck_pivot[2]);
      for (std::int64_t v = 0; v < V; ++v) {
        float* p = x + v * 3;
        const Eigen::Vector3d q = c + R * (Eigen::Vector3d(p[0], p[1], p[2]) - c);
        for (int k = 0; k < 3; ++k) p[k] = static_cast<float>(q[k]);
      }
    }
  }
  return seq;
}

}  // namespace tb
