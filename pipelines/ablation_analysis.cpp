#include "pipelines/ablation_analysis.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <fmt/format.h>

#include "core/error.h"
#include "core/strings.h"

namespace tb {

using nlohmann::json;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

json number_or_null(double x) { return std::isfinite(x) ? json(x) : json(); }

std::string percent(double x) { return std::isfinite(x) ? fmt::format("{:+.1f}%", 100.0 * x) : "-"; }

}  // namespace

const char* direction_name(Measured d) {
  switch (d) {
    case Measured::kLower: return "lower";
    case Measured::kHigher: return "higher";
    case Measured::kUnchanged: return "unchanged";
    case Measured::kCannotTell: break;
  }
  return "cannot tell";
}

const char* claimed_name(Claimed c) {
  switch (c) {
    case Claimed::kLower: return "lower";
    case Claimed::kHigher: return "higher";
    case Claimed::kUnchanged: break;
  }
  return "unchanged";
}

Measured direction_of(double lo, double hi, double margin) {
  if (!std::isfinite(lo) || !std::isfinite(hi)) return Measured::kCannotTell;
  if (lo >= -margin && hi <= margin) return Measured::kUnchanged;
  if (hi < 0) return Measured::kLower;
  if (lo > 0) return Measured::kHigher;
  return Measured::kCannotTell;
}

std::string claim_verdict(Claimed claimed, double lo, double hi, double margin) {
  const Measured d = direction_of(lo, hi, margin);
  if (d == Measured::kCannotTell) return kCannotTell;
  switch (claimed) {
    case Claimed::kLower:
      return d == Measured::kLower ? kSupported : kContradicted;
    case Claimed::kHigher:
      return d == Measured::kHigher ? kSupported : kContradicted;
    case Claimed::kUnchanged:
      if (d == Measured::kUnchanged) return kSupported;
      return hi < -margin || lo > margin ? kContradicted : kCannotTell;
  }
  return kCannotTell;
}

std::string combine_verdicts(const std::vector<std::string>& vs) {
  if (vs.empty()) return kCannotTell;
  if (std::find(vs.begin(), vs.end(), kNotTestable) != vs.end()) return kNotTestable;
  if (std::find(vs.begin(), vs.end(), kContradicted) != vs.end()) return kContradicted;
  if (std::all_of(vs.begin(), vs.end(), [](const std::string& v) { return v == kSupported; })) return kSupported;
  return kCannotTell;
}

json CurveAssessment::to_json() const {
  return {{"points", points},
          {"enough", enough},
          {"flattened", flattened},
          {"moved", moved},
          {"tail_change", number_or_null(tail_change)},
          {"plateau", number_or_null(plateau)},
          {"converged_at", number_or_null(converged_at)},
          {"text", text}};
}

CurveAssessment assess_curve(const std::vector<double>& x_in, const std::vector<double>& y_in, double tolerance) {
  TB_CHECK_EQ(y_in.size(), x_in.size(), ShapeError, "assess_curve: the curve's values against its x");
  std::vector<double> x, y;
  for (std::size_t i = 0; i < x_in.size(); ++i) {
    if (!std::isfinite(x_in[i]) || !std::isfinite(y_in[i])) continue;
    x.push_back(x_in[i]);
    y.push_back(y_in[i]);
  }
  CurveAssessment a;
  a.points = x.size();
  a.enough = a.points >= kMinCurvePoints;
  a.tail_change = a.plateau = a.converged_at = kNaN;
  if (a.points == 0) {
    a.text = "no validation point";
    return a;
  }
  const std::size_t n = a.points;
  const std::size_t tail = std::min(n, std::max<std::size_t>(3, (n + 2) / 3));
  const std::size_t b = n - tail;
  double mx = 0, my = 0;
  for (std::size_t i = b; i < n; ++i) {
    mx += x[i];
    my += y[i];
  }
  mx /= static_cast<double>(tail);
  my /= static_cast<double>(tail);
  a.plateau = my;
  if (!a.enough) {
    a.text = fmt::format("too few points to tell ({}; at least {} are needed)", n, kMinCurvePoints);
    return a;
  }
  double sxy = 0, sxx = 0;
  for (std::size_t i = b; i < n; ++i) {
    sxy += (x[i] - mx) * (y[i] - my);
    sxx += (x[i] - mx) * (x[i] - mx);
  }
  const double slope = sxx > 0 ? sxy / sxx : 0.0;
  const double change = slope * (x[n - 1] - x[b]);
  a.tail_change = my != 0 ? change / std::abs(my) : (change == 0 ? 0.0 : std::copysign(INFINITY, change));
  const double drop = y[0] - my;  // how far the curve came, from its first point to its tail
  a.moved = std::abs(drop) > tolerance * std::abs(my);
  const bool tail_flat = std::abs(a.tail_change) <= tolerance;
  const bool still_moving = tail_flat && a.moved && std::abs(change) > kTailShareOfDrop * std::abs(drop);
  a.flattened = tail_flat && a.moved && !still_moving;
  if (tail_flat && !a.moved) {
    a.text = fmt::format("flat from its first point: its tail's mean is {} from it, within {:.0f}%, so it tells nothing "
                         "of convergence (nothing learned after the first pass, or everything before it)",
                         percent(-drop / std::abs(my)), 100 * tolerance);
  } else if (still_moving) {
    a.text = fmt::format("not flattened: still moving, the last {} of {} points change by {} (fitted), more than {:.0f}% "
                         "of the whole curve's {}",
                         tail, n, percent(a.tail_change), 100 * kTailShareOfDrop, percent(-drop / std::abs(my)));
  } else if (a.flattened) {
    const double band = tolerance * std::abs(my);
    std::size_t j = n - 1;
    if (std::abs(y[j] - my) <= band) {
      while (j > 0 && std::abs(y[j - 1] - my) <= band) --j;
    }
    a.converged_at = x[j];
    a.text = fmt::format("flattened: the last {} of {} points change by {} (fitted), within {:.0f}%; converged at {:.3g}",
                         tail, n, percent(a.tail_change), 100 * tolerance, a.converged_at);
  } else {
    a.text = fmt::format("not flattened: {}, the last {} of {} points change by {} (fitted), more than {:.0f}%",
                         a.tail_change < 0 ? "still falling" : "rising", tail, n, percent(a.tail_change),
                         100 * tolerance);
  }
  return a;
}

double laplacian_energy(const Eigen::SparseMatrix<double>& L, const float* x, std::int64_t frames, std::int64_t v,
                        const std::vector<float>& tmpl, double scale, std::vector<double>* per_vertex) {
  TB_CHECK(L.rows() == v && L.cols() == v, ShapeError, "laplacian_energy: L is {} x {}, the frames have {} vertices",
           L.rows(), L.cols(), v);
  TB_CHECK(tmpl.empty() || static_cast<std::int64_t>(tmpl.size()) == 3 * v, ShapeError,
           "laplacian_energy: the template has {} values, {} vertices need {}", tmpl.size(), v, 3 * v);
  if (per_vertex != nullptr && per_vertex->empty()) per_vertex->assign(static_cast<std::size_t>(v), 0.0);
  TB_CHECK(per_vertex == nullptr || static_cast<std::int64_t>(per_vertex->size()) == v, ShapeError,
           "laplacian_energy: per_vertex holds {} values, not {}", per_vertex ? per_vertex->size() : 0, v);
  double e = 0;
  Eigen::MatrixXd f(v, 3);
  for (std::int64_t t = 0; t < frames; ++t) {
    for (std::int64_t i = 0; i < v; ++i) {
      for (int c = 0; c < 3; ++c) {
        const std::size_t k = static_cast<std::size_t>(i * 3 + c);
        const float base = tmpl.empty() ? 0.0f : tmpl[k];
        f(i, c) = (static_cast<double>(x[(t * v + i) * 3 + c]) - base) * scale;
      }
    }
    const Eigen::MatrixXd lf = L * f;
    const Eigen::VectorXd rows = lf.rowwise().squaredNorm();
    e += rows.sum();
    if (per_vertex != nullptr)
      for (std::int64_t i = 0; i < v; ++i) (*per_vertex)[static_cast<std::size_t>(i)] += rows(i);
  }
  return e;
}

json learning_check(const AblationEvidence& e) {
  json out = json::object();
  for (const auto& [name, v] : e.variants) {
    const auto it = v.grids.find("d_ver");
    if (!e.still_dver || it == v.grids.end()) {
      out[name] = {{"learned", nullptr}, {"text", "not compared with the still template (it was not scored)"}};
      continue;
    }
    const ClusterComparison c = cluster_compare(it->second, *e.still_dver, e.aggregate);
    const bool learned = std::isfinite(c.ci_high) && c.ci_high < 0;
    const std::string cmp =
        fmt::format("d_ver {:.4g} against the still template's {:.4g}: difference {:+.4g} [{:+.4g}, {:+.4g}]", c.mean_a,
                    c.mean_b, c.difference, c.ci_low, c.ci_high);
    out[name] = {{"learned", learned},
                 {"d_ver", number_or_null(c.mean_a)},
                 {"still_d_ver", number_or_null(c.mean_b)},
                 {"difference", number_or_null(c.difference)},
                 {"ci_low", number_or_null(c.ci_low)},
                 {"ci_high", number_or_null(c.ci_high)},
                 {"n_sequences", c.n_sequences},
                 {"text", learned ? "learned: " + cmp
                                  : "did not learn (does not beat the still template): " + cmp +
                                        "; its claims are not testable here"}};
  }
  return out;
}

namespace {

struct TestSpec {
  std::string a, b, quantity;
  Claimed claimed = Claimed::kLower;
  std::string paper;             // what the paper says of the size ("0.046 / 0.052 in tab:loss", "about 35%")
  double paper_relative = kNaN;  // the paper's A / B - 1, where it gives numbers
};

// The seeds x 1 grid of each seed's convergence epoch (NaN where its curve
// has not flattened), and the seeds whose curve has not.
SeedGrid epochs_of(const VariantEvidence& v, const std::vector<std::uint64_t>& seeds, const std::string& name,
                   std::vector<std::string>* unflattened) {
  SeedGrid g;
  g.seeds = static_cast<std::int64_t>(seeds.size());
  g.sequences = 1;
  g.values.assign(seeds.size(), kNaN);
  for (std::size_t s = 0; s < seeds.size(); ++s) {
    if (s < v.curves.size() && v.curves[s].flattened) {
      g.values[s] = v.curves[s].converged_at;
    } else {
      unflattened->push_back(fmt::format("{}@s{}", name, seeds[s]));
    }
  }
  return g;
}

json run_test(const AblationEvidence& e, const json& learned, const TestSpec& t) {
  const VariantEvidence& va = e.variants.at(t.a);
  const VariantEvidence& vb = e.variants.at(t.b);
  json j = {{"a", t.a},
            {"b", t.b},
            {"quantity", t.quantity},
            {"claimed", claimed_name(t.claimed)},
            {"paper", t.paper},
            {"paper_relative", number_or_null(t.paper_relative)}};
  std::vector<std::string> notes;
  std::optional<SeedGrid> ga, gb;
  double margin = e.margin;
  if (t.quantity == "convergence_epoch") {
    std::vector<std::string> flat;
    ga = epochs_of(va, e.seeds, t.a, &flat);
    gb = epochs_of(vb, e.seeds, t.b, &flat);
    if (!flat.empty()) notes.push_back(fmt::format("validation curve not flattened: {}", join(flat, ", ")));
  } else {
    const auto ia = va.grids.find(t.quantity), ib = vb.grids.find(t.quantity);
    if (ia != va.grids.end()) ga = ia->second;
    if (ib != vb.grids.end()) gb = ib->second;
  }
  std::string verdict = kCannotTell;
  if (ga && gb) {
    const ClusterComparison c = cluster_compare(*ga, *gb, e.aggregate);
    if (t.quantity == "convergence_epoch" && e.eval_interval_epochs > 0 && c.mean_b > 0) {
      margin = std::max(margin, e.eval_interval_epochs / c.mean_b);  // no finer than the validation passes
    }
    j.update({{"mean_a", number_or_null(c.mean_a)},
              {"mean_b", number_or_null(c.mean_b)},
              {"difference", number_or_null(c.difference)},
              {"ci_low", number_or_null(c.ci_low)},
              {"ci_high", number_or_null(c.ci_high)},
              {"relative", number_or_null(c.relative)},
              {"relative_low", number_or_null(c.relative_low)},
              {"relative_high", number_or_null(c.relative_high)},
              {"p_two_sided", number_or_null(c.p_two_sided)},
              {"n_sequences", c.n_sequences},
              {"n_seeds", c.n_seeds}});
    j["direction"] = direction_name(direction_of(c.relative_low, c.relative_high, margin));
    if (c.n_sequences == 0) notes.push_back("no value defined in both");
    if (notes.empty()) verdict = claim_verdict(t.claimed, c.relative_low, c.relative_high, margin);
  } else {
    j["direction"] = direction_name(Measured::kCannotTell);
    notes.push_back(fmt::format("no {} for {}", t.quantity, ga ? t.b : t.a));
  }
  j["margin"] = margin;
  std::vector<std::string> not_learned;
  for (const std::string& v : {t.a, t.b}) {
    if (learned.contains(v) && learned[v]["learned"].is_boolean() && !learned[v]["learned"].get<bool>())
      not_learned.push_back(v);
  }
  if (!not_learned.empty()) {
    verdict = kNotTestable;
    notes.insert(notes.begin(), fmt::format("{} did not beat the still template", join(not_learned, " and ")));
  }
  j["verdict"] = verdict;
  j["note"] = join(notes, "; ");
  return j;
}

std::string rule_text(double margin) {
  return fmt::format(
      "the paired cluster-bootstrap 95% CI (sequences resampled, seeds nested) of the relative change A / B - 1: "
      "unchanged inside the equivalence margin +-{:.0f}%, else lower or higher when it excludes 0, else cannot "
      "tell; the claimed direction measured: supported, the other or unchanged: contradicted; a variant that does "
      "not beat the still template: not testable",
      100 * margin);
}

}  // namespace

json ablation_claims(const AblationEvidence& e) {
  const json learned = learning_check(e);
  auto has = [&](const char* v) { return e.variants.count(v) != 0; };
  json claims = json::array();
  auto add = [&](const char* id, const char* says, const std::vector<TestSpec>& tests) {
    json tj = json::array();
    std::vector<std::string> verdicts;
    for (const auto& t : tests) {
      tj.push_back(run_test(e, learned, t));
      verdicts.push_back(tj.back()["verdict"]);
    }
    claims.push_back({{"id", id},
                      {"says", says},
                      {"verdict", combine_verdicts(verdicts)},
                      {"rule", rule_text(e.margin)},
                      {"tests", tj}});
  };
  if (has("ver_only") && has("wei_ver")) {
    add("mask_lowers_closure_and_landmarks",
        "The weighting mask (wei_ver) lowers the mouth-closure and landmark distances below ver_only's.",
        {{"wei_ver", "ver_only", "d_close_3", Claimed::kLower, "0.046 against 0.052 (tab:loss)", 0.046 / 0.052 - 1},
         {"wei_ver", "ver_only", "d_lmk", Claimed::kLower, "0.194 against 0.201 (tab:loss)", 0.194 / 0.201 - 1}});
    add("mask_converges_in_half_the_epochs",
        "With the weighting mask, training converges in about half the epochs (200 against 400).",
        {{"wei_ver", "ver_only", "convergence_epoch", Claimed::kLower, "200 against 400 epochs", -0.5}});
  }
  if (has("wei_ver") && has("wei_ver_lmk")) {
    add("landmark_loss_cuts_closure_35",
        "The landmark loss (wei_ver_lmk) cuts the mouth-closure distance by about 35% from wei_ver's.",
        {{"wei_ver_lmk", "wei_ver", "d_close_3", Claimed::kLower, "about 35% (0.030 against 0.046 in tab:loss)", -0.35}});
  }
  if (has("wei_ver_lmk") && has("Lap-Mod")) {
    add("lap_mod_keeps_metrics_removes_noise",
        "Lap-Mod leaves d_ver, d_lmk and d_close_3 nearly unchanged but removes high-frequency noise.",
        {{"Lap-Mod", "wei_ver_lmk", "d_ver", Claimed::kUnchanged, "0.061 against 0.061 (tab:loss)", 0.0},
         {"Lap-Mod", "wei_ver_lmk", "d_lmk", Claimed::kUnchanged, "0.185 against 0.183 (tab:loss)", 0.185 / 0.183 - 1},
         {"Lap-Mod", "wei_ver_lmk", "d_close_3", Claimed::kUnchanged, "0.030 against 0.030 (tab:loss)", 0.0},
         {"Lap-Mod", "wei_ver_lmk", "lap_energy_ratio", Claimed::kLower, "less visible high-frequency noise (a figure)",
          kNaN}});
  }
  if (has("Lap-Mod") && (has("Tik1.0") || has("Tik10.0"))) {
    std::vector<TestSpec> tests;
    for (const char* tik : {"Tik1.0", "Tik10.0"}) {
      if (has(tik)) tests.push_back({tik, "Lap-Mod", "p999_vertex_error", Claimed::kHigher, "obvious residual outliers (a figure)", kNaN});
    }
    add("tikhonov_leaves_outliers", "Obvious residual outliers persist for both levels of Tikhonov regularisation.",
        tests);
  }
  if (has("Lap-Mod") && has("from_scratch")) {
    add("stage1_halves_closure",
        "Stage I pre-training halves the mouth-closure distance of Stage II from scratch (0.060 to 0.030).",
        {{"Lap-Mod", "from_scratch", "d_close_3", Claimed::kLower, "0.030 against 0.060 (the prose after tab:loss)",
          -0.5}});
  }
  return claims;
}

}  // namespace tb
