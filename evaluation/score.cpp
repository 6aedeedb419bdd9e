#include "evaluation/score.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <optional>
#include <set>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "core/atomic_file.h"
#include "core/error.h"
#include "core/interrupt.h"
#include "core/json_text.h"
#include "core/progress.h"
#include "core/provenance.h"
#include "datasets/formats/mesh.h"
#include "datasets/formats/wav.h"
#include "evaluation/identity.h"
#include "evaluation/result_cache.h"
#include "evaluation/run_dir.h"
#include "evaluation/run_lock.h"
#include "evaluation/summary.h"
#include "metrics/aggregate.h"
#include "metrics/registry.h"

namespace tb {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// The mean of equally long per-vertex maps (those of another length are left
// out); empty when there is none.
std::vector<float> mean_map(const std::vector<const std::vector<float>*>& maps) {
  std::vector<double> sum;
  std::int64_t n = 0;
  for (const std::vector<float>* v : maps) {
    if (v->empty()) continue;
    if (sum.empty()) sum.assign(v->size(), 0.0);
    if (v->size() != sum.size()) continue;
    for (std::size_t i = 0; i < v->size(); ++i) sum[i] += (*v)[i];
    ++n;
  }
  std::vector<float> mean(n > 0 ? sum.size() : 0);
  for (std::size_t i = 0; i < mean.size(); ++i) mean[i] = static_cast<float>(sum[i] / static_cast<double>(n));
  return mean;
}

json skipped_json(const std::vector<SkippedItem>& items) {
  json out = json::array();
  for (const auto& s : items) {
    json j = {{"item", s.item}, {"reason", s.reason}};
    if (!s.sequence.empty()) j["sequence"] = s.sequence;
    out.push_back(j);
  }
  return out;
}

// The digests of the prediction files `cands` would read, in the order
// choose_prediction reads them; a file that cannot be read is left out (the
// cached result then differs and the sequence is scored, which reports it).
FileDigests current_digests(const Adapter& adapter, const std::vector<PredictionKey>& cands) {
  FileDigests out;
  for (const auto& k : cands) {
    try {
      for (const auto& f : adapter.files_of(k)) out.push_back(digest_file(f));
    } catch (const Error&) {
    }
  }
  return out;
}

// One sequence's scores over several samples of a prediction: poolable
// metrics pool the samples' items (sums and counts added), per-sequence
// metrics take the mean of the defined samples; the maps and the mouth series
// are means over the samples (the first sample's length where they differ).
// One sample: its scores as they are.
SequenceScores combine_samples(std::vector<SequenceScores>& per_sample, const MetricEvaluator& evaluator) {
  if (per_sample.size() == 1) return std::move(per_sample.front());
  SequenceScores out = per_sample.front();
  const double n = static_cast<double>(per_sample.size());
  for (std::size_t k = 0; k < out.values.size(); ++k) {
    SequenceValue v;
    const bool poolable = evaluator.metrics()[k]->poolable;
    std::int64_t defined = 0;
    for (const auto& s : per_sample) {
      const SequenceValue& x = s.values[k];
      if (!x.defined) continue;
      ++defined;
      v.sum += x.sum;
      v.sum_sq += x.sum_sq;
      v.count += x.count;
      if (!poolable) v.value += x.value;
    }
    v.defined = defined > 0 && (!poolable || v.count > 0);
    if (v.defined) v.value = poolable ? v.sum / static_cast<double>(v.count) : v.value / static_cast<double>(defined);
    out.values[k] = v;
  }
  auto mean_of = [&](auto member) {
    auto& first = out.*member;
    for (std::size_t i = 1; i < per_sample.size(); ++i) {
      const auto& other = per_sample[i].*member;
      if (other.size() != first.size()) return;
      for (std::size_t j = 0; j < first.size(); ++j) first[j] += other[j];
    }
    for (auto& x : first) x = static_cast<std::decay_t<decltype(x)>>(x / n);
  };
  mean_of(&SequenceScores::vertex_error);
  mean_of(&SequenceScores::mouth_pred);
  return out;
}

// Per metric the sample standard deviation (n - 1) of the samples' values.
std::map<std::string, double> sample_spread(const std::vector<SequenceScores>& per_sample,
                                            const std::vector<std::string>& metrics) {
  std::map<std::string, double> out;
  for (std::size_t k = 0; k < metrics.size(); ++k) {
    std::vector<double> v;
    for (const auto& s : per_sample)
      if (s.values[k].defined) v.push_back(s.values[k].value);
    if (v.size() >= 2) out[metrics[k]] = sample_std_of(v);
  }
  return out;
}

// FaceDiffuser's diversity formula (evaluation/compute_objective_metrics.py,
// there across conditions) across the samples: the mean over sample pairs of
// the mean over frames and vertices of |P_i - P_j|, dataset units, over the
// frames both have.
double sample_diversity(const std::vector<VertexSequence>& samples) {
  double total = 0.0;
  std::int64_t pairs = 0;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    for (std::size_t j = i + 1; j < samples.size(); ++j) {
      const std::int64_t T = std::min(samples[i].frames(), samples[j].frames());
      const std::int64_t V = samples[i].vertices();
      double sum = 0.0;
      for (std::int64_t t = 0; t < T; ++t) {
        const float* a = samples[i].frame_data(t);
        const float* b = samples[j].frame_data(t);
        for (std::int64_t v = 0; v < V; ++v) {
          const double dx = a[3 * v] - b[3 * v], dy = a[3 * v + 1] - b[3 * v + 1], dz = a[3 * v + 2] - b[3 * v + 2];
          sum += std::sqrt(dx * dx + dy * dy + dz * dz);
        }
      }
      if (T > 0 && V > 0) {
        total += sum / static_cast<double>(T * V);
        ++pairs;
      }
    }
  }
  return pairs > 0 ? total / static_cast<double>(pairs) : 0.0;
}

// "each metric's default (sequences; frames for mve, lve_sq)".
std::string default_pooling_text(const std::vector<std::string>& metrics) {
  std::vector<std::string> frames;
  for (const auto& m : metrics)
    if (find_metric(m).default_pooling == Pooling::kFrames) frames.push_back(m);
  return frames.empty() ? "each metric's default (sequences)"
                        : fmt::format("each metric's default (sequences; frames for {})", fmt::join(frames, ", "));
}

// "A, B" of the keys' conditions ("none" for a key without one).
std::string conditions_of(const std::vector<PredictionKey>& keys) {
  std::vector<std::string> names;
  for (const auto& k : keys) names.push_back(k.condition.empty() ? "none" : k.condition);
  return fmt::format("{}", fmt::join(names, ", "));
}

}  // namespace

ScoreResult score_run(const ScoreOptions& options) {
  const auto t_start = Clock::now();
  ScoreResult result;
  auto stage = [&](const std::string& line) {
    if (!options.quiet) std::fprintf(stderr, "%s\n", line.c_str());
  };

  // 1. Everything the run reads. The run folder is locked first: a second
  // run on it is refused before it reads anything.
  options.check();
  std::optional<RunLock> lock;
  if (options.lock_run_dir) lock.emplace(options.out, "score");
  const std::unique_ptr<ScoreInputs> inputs_ptr = open_score_inputs(options);
  ScoreInputs& in = *inputs_ptr;
  const Dataset& ds = *in.dataset;
  const std::vector<SampleInfo>& samples = in.samples;
  const std::vector<std::string>& conditions = in.conditions;
  const std::vector<std::string>& metric_list = in.metrics;
  const MetricContext& ctx = in.context;
  const std::string& layout = in.layout;
  const fs::path& root = in.root;
  std::vector<std::string> notes = in.notes;
  const std::int64_t V = ds.vertices_per_frame();
  result.read_s += in.open_s;

  EvaluateOptions eopt;
  eopt.length = parse_length_policy(options.length);
  eopt.mouth_series = ctx.landmarks != nullptr;
  MetricEvaluator evaluator(metric_list, ctx, eopt);
  EvaluateOptions dver_opt = eopt;
  dver_opt.vertex_error_map = false;
  dver_opt.gt_variation_map = false;
  dver_opt.mouth_series = false;
  MetricEvaluator dver_eval({"d_ver"}, ctx, dver_opt);
  const std::vector<std::string> units = evaluator.unit_labels();

  // Configuration and fingerprints.
  const std::string alignments =
      options.alignments_dir.empty() ? (root / "alignments").string() : options.alignments_dir.string();
  json config = {
      {"dataset", {{"layout", layout}, {"dir", root.string()}}},
      {"split", options.split},
      {"part", options.split == "all" ? "all" : options.part},
      {"metrics", metric_list},
      {"metrics_option", options.metrics},
      {"pooling", options.pooling.empty() ? "default per metric" : options.pooling},
      {"length", options.length},
      {"identity", options.identity},
      {"lips", options.lips},
      {"upper_face", options.upper_face},
      {"landmarks", options.landmarks},
      {"inputs", in.input_files},
      {"mesh", in.mesh_path.string()},
      {"alignments", alignments},
      {"scale", ctx.scale},
      {"mm_per_unit", ctx.mm_per_unit},
      {"bootstrap_resamples", options.bootstrap_resamples},
      {"seed", options.seed},
      {"out", options.out.string()},
  };
  json preds_json = json::array();
  for (const auto& p : options.preds)
    preds_json.push_back(
        {{"adapter", p.adapter}, {"dir", p.dir.string()}, {"label", p.label}, {"simulation", p.simulation}});
  config["preds"] = preds_json;
  json base_fp = {{"talkbench", version()},   {"layout", layout},
                  {"dataset", root.string()}, {"metrics", metric_list},
                  {"length", options.length}, {"identity", options.identity},
                  {"scale", ctx.scale},       {"mm_per_unit", ctx.mm_per_unit},
                  {"alignments", alignments}, {"conditions", conditions}};
  for (const auto& [k, v] : in.input_files.items()) {
    const FileDigest d = digest_file(v.get<std::string>());
    base_fp["inputs"][k] = {d.path, d.bytes, d.hex()};
  }

  stage(fmt::format("score: {} sequences of {} ({}, split {}{}), {} method(s), {} metrics", samples.size(),
                    root.string(), layout, options.split, options.split == "all" ? "" : " " + options.part,
                    options.preds.size(), metric_list.size()));

  // 2. Score every method.
  const Identity identity = parse_identity(options.identity);
  const SampleChoice sample_choice = parse_sample_choice(options.samples);
  const bool greedy = identity.mode == Identity::Mode::kGreedy;
  RunResults rr;
  std::int64_t sequences_done = 0;
  const char* kill_env = std::getenv("TB_SCORE_KILL_AFTER");
  const long long kill_after = kill_env ? std::atoll(kill_env) : -1;
  const char* interrupt_env = std::getenv("TB_SCORE_INTERRUPT_AFTER");
  const long long interrupt_after = interrupt_env ? std::atoll(interrupt_env) : -1;
  std::int64_t alignment_events = 0, geometry_events = 0;
  std::int64_t frames_dropped_total = 0;
  std::vector<float> template_positions;
  std::map<std::string, std::string> alignment_errors;  // sequence -> why its TextGrid was not used
  const RunDir run(options.out);

  for (std::size_t mi = 0; mi < options.preds.size(); ++mi) {
    const PredSpec& spec = options.preds[mi];
    const Adapter& adapter = *in.adapters[mi];
    std::map<std::string, std::vector<PredictionKey>> keys_of;
    const std::vector<PredictionKey> kept = select_samples(adapter.list(), sample_choice);
    for (const auto& k : kept) keys_of[k.sequence].push_back(k);
    {
      std::set<int> numbers;
      for (const auto& k : adapter.list()) numbers.insert(k.sample);
      if (numbers.size() > 1 || (!numbers.empty() && *numbers.begin() != 0)) {
        std::set<int> scored;
        for (const auto& k : kept) scored.insert(k.sample);
        notes.push_back(fmt::format(
            "{}: samples {} of each (sequence, condition) found; {} (--samples {})", spec.label,
            fmt::join(numbers, ", "),
            sample_choice.mode == SampleChoice::Mode::kAll
                ? "every sample scored, each metric averaged over them, their spread and diversity under samples"
                : fmt::format("sample {} scored", fmt::join(scored, ", ")),
            options.samples));
      }
    }
    json method_fp = base_fp;
    method_fp["samples"] = options.samples;
    method_fp["adapter"] = spec.adapter;
    method_fp["pred_dir"] = fs::absolute(spec.dir).lexically_normal().string();
    const std::string fingerprint = fingerprint_of(method_fp);

    // Sequences of the split that the loader skipped are skipped by every method.
    for (const SkippedItem& sk : in.dataset_skipped)
      rr.skipped[spec.label].push_back({sk.sequence, sk.reason.find(sk.item) != std::string::npos
                                                         ? fmt::format("dataset: {}", sk.reason)
                                                         : fmt::format("dataset: {}: {}", sk.item, sk.reason)});

    // The entries of this method.
    const std::vector<std::string> method_conditions = entry_conditions(identity, keys_of);
    std::vector<std::string> entry_labels;
    for (const auto& c : method_conditions) {
      Entry e;
      e.method = mi;
      e.condition = c;
      e.label = entry_label(identity, spec.label, c);
      rr.entries.push_back(e);
      entry_labels.push_back(e.label);
    }

    Progress progress(fmt::format("score {}", spec.label),
                      static_cast<std::int64_t>(samples.size() * method_conditions.size()), "seq");
    for (const SampleInfo& info : samples) {
      const auto kit = keys_of.find(info.id);
      std::optional<Sample> sample;  // loaded on demand, once per sequence
      std::string load_error;        // why it could not be loaded
      auto load_gt = [&]() -> const Sample* {
        if (!sample && load_error.empty()) {
          const auto t0 = Clock::now();
          try {
            sample = ds.load(info);
          } catch (const Error& e) {
            load_error = fmt::format("dataset: {}", e.what());
          }
          result.read_s += seconds_since(t0);
          if (sample && template_positions.empty() && !sample->template_v3.empty())
            template_positions = sample->template_v3;
          if (sample && !sample->alignment_error.empty()) alignment_errors[info.id] = sample->alignment_error;
        }
        return sample ? &*sample : nullptr;
      };
      for (std::size_t ci = 0; ci < method_conditions.size(); ++ci) {
        throw_if_interrupted(fmt::format("score {}", spec.label));
        const std::string& entry = entry_labels[ci];
        const fs::path result_path = run.result_file(entry, info.id, result_token(identity, method_conditions[ci]));
        const fs::path map_path = run.sequence_map(entry, info.id);
        const fs::path gtvar_path = run.gt_variation_of(info.id);
        auto& skipped = rr.skipped[entry];

        const std::vector<PredictionKey> cands =
            kit == keys_of.end() ? std::vector<PredictionKey>{}
                                 : candidates(identity, method_conditions[ci], kit->second, conditions);
        if (cands.empty()) {
          const std::string reason =
              kit == keys_of.end()
                  ? fmt::format("no prediction in {} (expected {})", spec.dir.string(), adapter.pattern())
                  : fmt::format("no prediction conditioned on {} in {} (its conditions for this sequence: {})",
                                identity.subject, spec.dir.string(), conditions_of(kit->second));
          skipped.push_back({info.id, reason});
          progress.tick();
          continue;
        }

        // The ground truth is read (and its files digested) whether the
        // sequence is scored now or its result reused: a result is reused only
        // while every file it read holds the same bytes.
        const Sample* loaded = load_gt();
        if (loaded == nullptr) {  // a damaged dataset file: this sequence is skipped, the run goes on
          skipped.push_back({info.id, load_error});
          progress.tick();
          continue;
        }

        // Resume.
        if (std::optional<SeqResult> r = read_result(result_path, fingerprint)) {
          const auto t0 = Clock::now();
          if (r->inputs != result_inputs(current_digests(adapter, cands), loaded->inputs)) r.reset();
          result.read_s += seconds_since(t0);
          if (r && r->scored) {
            if (fs::exists(map_path)) r->vertex_error_scaled = read_vertex_map(map_path, V);
            if (!rr.gt_variation.count(info.id) && fs::exists(gtvar_path)) {
              std::vector<float> g = read_vertex_map(gtvar_path, V);
              if (!g.empty()) rr.gt_variation[info.id] = std::move(g);
            }
            if (!r->vertex_error_scaled.empty() && rr.gt_variation.count(info.id)) {
              rr.non_finite[entry] += r->non_finite;
              for (const auto& rj : r->rejected) skipped.push_back(rj);
              rr.results[entry][info.id] = std::move(*r);
              ++result.reused;
              progress.tick();
              continue;
            }
          } else if (r) {
            rr.non_finite[entry] += r->non_finite;
            skipped.push_back({info.id, r->reason});
            rr.results[entry][info.id] = std::move(*r);
            ++result.reused;
            progress.tick();
            continue;
          }
        }

        // Score now.
        const Sample& gt_sample = *loaded;
        const VertexSequence& gt = gt_sample.vertices;
        SeqResult r;
        r.inputs = result_inputs({}, gt_sample.inputs);
        auto skip = [&](const std::string& reason) {
          r.scored = false;
          r.reason = reason;
          skipped.push_back({info.id, reason});
        };
        const NonFinite gt_bad = find_non_finite(gt);
        if (gt_bad.count > 0) {
          skip(fmt::format("the ground truth has {} non-finite coordinate(s) (NaN or Inf) in {}", gt_bad.count,
                           frames_text(gt_bad.frames)));
        } else {
          Choice choice = choose_prediction(adapter, cands, gt, info.id, eopt.length, greedy, dver_eval);
          result.read_s += choice.read_s;
          result.score_s += choice.score_s;
          r.inputs = result_inputs(choice.digests, gt_sample.inputs);
          r.non_finite = choice.non_finite;
          r.rejected = choice.rejected;
          r.candidates = choice.candidates;
          if (choice.chosen.empty()) {
            skip(choice.reason.empty() ? "no usable prediction" : choice.reason);
          } else {
            // Conditions left out of the greedy choice (NaN or Inf) are listed, never silent.
            for (const auto& rj : r.rejected) skipped.push_back(rj);
            const auto t1 = Clock::now();
            SequenceInput si;
            si.gt = &gt;
            si.template_v3 = gt_sample.template_v3.empty() ? nullptr : gt_sample.template_v3.data();
            si.alignment = gt_sample.alignment ? &*gt_sample.alignment : nullptr;
            // Every sample of the chosen condition (one unless --samples all).
            std::vector<SequenceScores> per_sample;
            for (const VertexSequence& p : choice.chosen) {
              si.pred = &p;
              per_sample.push_back(evaluator.evaluate(si));
            }
            SequenceScores s = combine_samples(per_sample, evaluator);
            if (per_sample.size() > 1) {
              for (const auto& k : choice.chosen_keys) r.samples.push_back(k.sample);
              r.sample_spread = sample_spread(per_sample, metric_list);
              r.sample_diversity = sample_diversity(choice.chosen) * ctx.scale;
            }
            result.score_s += seconds_since(t1);
            r.scored = true;
            r.condition = choice.condition;
            r.frames = s.length.frames;
            r.pred_frames = choice.chosen.front().frames();
            r.gt_frames = gt.frames();
            r.pred_dropped = s.length.pred_dropped;
            r.gt_dropped = s.length.gt_dropped;
            for (std::size_t k = 0; k < metric_list.size(); ++k) r.values[metric_list[k]] = s.values[k];
            r.events = s.events;
            r.events_source = std::string(events_source_name(s.events_source));
            r.mouth_pred = s.mouth_pred;
            r.mouth_gt = s.mouth_gt;
            r.vertex_error_scaled.resize(s.vertex_error.size());
            for (std::size_t v = 0; v < s.vertex_error.size(); ++v)
              r.vertex_error_scaled[v] = static_cast<float>(s.vertex_error[v] * ctx.scale);
            const auto t2 = Clock::now();
            write_vertex_map(map_path, r.vertex_error_scaled);
            if (!rr.gt_variation.count(info.id)) {
              std::vector<float> g(s.gt_variation.size());
              for (std::size_t v = 0; v < g.size(); ++v) g[v] = static_cast<float>(s.gt_variation[v] * ctx.scale);
              write_vertex_map(gtvar_path, g);
              rr.gt_variation[info.id] = std::move(g);
            }
            result.write_s += seconds_since(t2);
          }
        }
        const auto t3 = Clock::now();
        write_result(result_path, r, fingerprint, entry, info.id);
        result.write_s += seconds_since(t3);
        rr.non_finite[entry] += r.non_finite;
        rr.results[entry][info.id] = std::move(r);
        ++result.scored;
        ++sequences_done;
        progress.tick();
        if (kill_after >= 0 && sequences_done >= kill_after) std::raise(SIGKILL);
        if (interrupt_after >= 0 && sequences_done == interrupt_after) std::raise(SIGINT);
      }
    }
    progress.finish();
    for (const auto& sk : adapter.skipped())
      rr.skipped[spec.label].push_back(
          {sk.item, fmt::format("ignored by the {} adapter: {}", spec.adapter, sk.reason)});
  }

  // 3. The common sequences and the aggregates.
  const std::vector<std::string> common = common_sequences(rr, samples);
  result.sequences = static_cast<std::int64_t>(common.size());
  // Tables over no sequence would show values that no computation gave.
  TB_CHECK(!common.empty(), DatasetError, "score: no sequence of the {} in the split is scored by every method: {}",
           samples.size(), why_nothing_common(rr, samples));
  if (common.size() < samples.size())
    notes.push_back(
        fmt::format("{} of {} sequences are scored by every method; the tables use those {} (the others are "
                    "listed under skipped)",
                    common.size(), samples.size(), common.size()));
  for (const auto& id : common) {
    for (const auto& e : rr.entries) {
      const SeqResult& r = rr.results[e.label][id];
      frames_dropped_total += r.pred_dropped + r.gt_dropped;
      if (r.events_source == "alignment") ++alignment_events;
      if (r.events_source == "geometry") ++geometry_events;
    }
  }
  const bool has_close = std::any_of(metric_list.begin(), metric_list.end(),
                                     [](const std::string& m) { return m.rfind("d_close_", 0) == 0; });
  if (has_close && geometry_events > 0) {
    notes.push_back(fmt::format(
        "closure events of {} of {} scored sequences come from the ground-truth geometry (no usable alignment TextGrid "
        "in {}): d_close_k is then measured at the local minima of the ground truth's mouth opening",
        geometry_events / std::max<std::int64_t>(1, static_cast<std::int64_t>(rr.entries.size())), common.size(),
        alignments));
  }
  if (has_close && !alignment_errors.empty()) {
    std::vector<std::string> which;
    for (const auto& [id, why] : alignment_errors) which.push_back(fmt::format("{} ({})", id, why));
    notes.push_back(
        fmt::format("the alignment of {} sequence(s) could not be read, so their closure events come from "
                    "the ground-truth geometry: {}",
                    alignment_errors.size(), fmt::join(which, "; ")));
  }
  if (frames_dropped_total > 0)
    notes.push_back(
        fmt::format("{} frame(s) dropped to align prediction and ground-truth lengths (--length {}); per "
                    "sequence in metrics.csv",
                    frames_dropped_total, options.length));
  {
    std::vector<std::string> sims;
    for (const auto& p : options.preds)
      if (!p.simulation.empty()) sims.push_back(p.label);
    if (!sims.empty())
      notes.push_back(
          fmt::format("{} {} simulation{} made from the ground truth, not model output: each shows what one "
                      "planted degradation does to the metrics (see Methods)",
                      fmt::join(sims, ", "), sims.size() == 1 ? "is a" : "are", sims.size() == 1 ? "" : "s"));
  }

  SummaryOptions so;
  so.metrics = metric_list;
  so.units = units;
  so.pooling = options.pooling;
  so.aggregate.bootstrap_resamples = options.bootstrap_resamples;
  so.aggregate.seed = options.seed;
  const json methods = methods_json(rr, common, options.preds, greedy, so);
  const json comparisons = comparisons_json(rr, common, so);
  std::vector<std::string> order;
  for (const auto& e : rr.entries) order.push_back(e.label);

  // 4. Outputs.
  const auto t_write = Clock::now();
  write_file_atomic(run.metrics_csv(), metrics_csv(rr, samples, so));
  // maps/.
  {
    json meta = {{"layout", layout},
                 {"units", ctx.units},
                 {"scale", ctx.scale},
                 {"mm_per_unit", ctx.mm_per_unit},
                 {"error_unit", unit_label(find_metric("d_ver"), ctx)},
                 {"methods", order},
                 {"sequences", common},
                 {"fps", ds.fps()}};
    write_file_atomic(run.maps_meta(), dump_json(meta, 2) + "\n");
    for (const auto& e : rr.entries) {
      std::vector<const std::vector<float>*> maps;
      for (const auto& id : common) maps.push_back(&rr.results[e.label][id].vertex_error_scaled);
      const std::vector<float> mean = mean_map(maps);
      if (!mean.empty()) write_vertex_map(run.method_map(e.label), mean);
    }
    {
      std::vector<const std::vector<float>*> maps;
      for (const auto& id : common) {
        auto it = rr.gt_variation.find(id);
        if (it != rr.gt_variation.end()) maps.push_back(&it->second);
      }
      const std::vector<float> mean = mean_map(maps);
      if (!mean.empty()) write_vertex_map(run.gt_variation_map(), mean);
    }
    if (in.mesh) {
      const Mesh& mesh = *in.mesh;
      const std::vector<float>& pos =
          template_positions.size() == mesh.positions.size() ? template_positions : mesh.positions;
      write_ply(run.template_ply(), pos, mesh.topology);
    } else {
      notes.push_back("maps/template.ply not written: no mesh with faces (give --mesh FILE); renders need it");
    }
    if (ctx.landmarks) {
      for (const auto& id : common) {
        json mj = {{"fps", ds.fps()}};
        const SeqResult& first = rr.results[rr.entries.front().label][id];
        std::vector<double> g = first.mouth_gt;
        for (auto& x : g) x *= ctx.scale;
        mj["gt"] = g;
        json per = json::object();
        for (const auto& e : rr.entries) {
          std::vector<double> p = rr.results[e.label][id].mouth_pred;
          for (auto& x : p) x *= ctx.scale;
          per[e.label] = p;
        }
        mj["methods"] = per;
        mj["events"] = first.events;
        mj["events_source"] = first.events_source == "alignment" ? "alignment" : "geometry";
        write_file_atomic(run.mouth_json(id), dump_json(mj) + "\n");
      }
    }
  }
  // summary.json.
  Provenance prov = Provenance::capture(options.command, options.seed);
  prov.config = config;
  prov.add_library("libsndfile", sndfile_version());
  prov.add_library("libsamplerate", samplerate_version());
  result.total_s = seconds_since(t_start);
  json run_json = {
      {"dataset",
       {{"layout", layout},
        {"dir", root.string()},
        {"synthetic", in.synthetic},
        {"fps", ds.fps()},
        {"units", ds.units()},
        {"vertices", V}}},
      {"split", options.split},
      {"part", options.split == "all" ? "all" : options.part},
      {"n_split", samples.size()},
      {"n_split_skipped_by_loader", in.dataset_skipped.size()},
      {"n_sequences", common.size()},
      {"sequences", common},
      {"identity", options.identity},
      {"pooling", options.pooling.empty() ? default_pooling_text(metric_list) : options.pooling},
      {"length", options.length},
      {"units", fmt::format("d_ver, d_lmk, d_sigma, d_close_k in {}; lip_max_mm in {}; mve in {}, lve_sq and "
                            "fdd in {} (raw, as the peers print them)",
                            unit_label(find_metric("d_ver"), ctx), unit_label(find_metric("lip_max_mm"), ctx),
                            unit_label(find_metric("mve"), ctx), unit_label(find_metric("lve_sq"), ctx))},
      {"conditions", conditions},
      {"dataset_skipped", skipped_json(ds.skipped())},
      {"dataset_notes", skipped_json(ds.notes())},
      {"metric_order", metric_list},
      {"notes", notes},
      {"timing_s",
       {{"read", result.read_s},
        {"score", result.score_s},
        {"write_results", result.write_s},
        {"total_before_summary", result.total_s}}},
      {"resume", {{"reused", result.reused}, {"scored", result.scored}}}};
  json summary = {{"methods", methods},
                  {"method_order", order},
                  {"comparisons", comparisons},
                  {"run", run_json},
                  {"provenance", prov.to_json()}};
  write_file_atomic(run.summary_json(), dump_json(summary, 2) + "\n");
  const double write_s = seconds_since(t_write);
  result.total_s = seconds_since(t_start);
  result.write_s += write_s;
  stage(
      fmt::format("score: {} sequences x {} method(s) in {} ({} reused, {} scored now; reading {}, metrics {}, "
                  "writing {})",
                  common.size(), rr.entries.size(), format_duration(result.total_s), result.reused, result.scored,
                  format_duration(result.read_s), format_duration(result.score_s), format_duration(result.write_s)));
  result.summary = std::move(summary);
  return result;
}

}  // namespace tb
