#include "pipelines/demo_run.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>

#include <fmt/format.h>

#include "baselines/still.h"
#include "core/error.h"
#include "core/progress.h"
#include "datasets/dataset.h"
#include "datasets/family.h"
#include "datasets/formats/npy.h"
#include "datasets/synth/synth.h"
#include "evaluation/inputs.h"
#include "evaluation/run_dir.h"
#include "evaluation/run_lock.h"
#include "reports/report_html.h"
#include "model/config.h"
#include "pipelines/model_predictions.h"
#include "reports/render/render_loader.h"
#include "pipelines/training_data.h"
#include "pipelines/training_run.h"

namespace tb {

namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;

constexpr int kLagFrames = 2;
constexpr double kSmoothSigmaFrames = 3.0;
constexpr double kDamping = 0.3;

VertexSequence lagged(const VertexSequence& gt, int lag) {
  VertexSequence p(gt.frames(), gt.vertices(), gt.fps(), gt.units());
  const std::size_t per = static_cast<std::size_t>(gt.vertices() * 3);
  for (std::int64_t t = 0; t < gt.frames(); ++t) {
    const std::int64_t src = std::max<std::int64_t>(0, t - lag);
    std::copy_n(gt.frame_data(src), per, p.mutable_data() + t * static_cast<std::int64_t>(per));
  }
  return p;
}

VertexSequence smoothed(const VertexSequence& gt, double sigma) {
  const int radius = static_cast<int>(std::ceil(3.0 * sigma));
  std::vector<double> w(2 * radius + 1);
  double wsum = 0.0;
  for (int k = -radius; k <= radius; ++k) wsum += w[k + radius] = std::exp(-0.5 * (k / sigma) * (k / sigma));
  for (auto& x : w) x /= wsum;
  VertexSequence p(gt.frames(), gt.vertices(), gt.fps(), gt.units());
  const std::int64_t per = gt.vertices() * 3;
  std::vector<double> acc(static_cast<std::size_t>(per));
  for (std::int64_t t = 0; t < gt.frames(); ++t) {
    std::fill(acc.begin(), acc.end(), 0.0);
    for (int k = -radius; k <= radius; ++k) {
      const std::int64_t src = std::clamp<std::int64_t>(t + k, 0, gt.frames() - 1);
      const float* f = gt.frame_data(src);
      const double wk = w[k + radius];
      for (std::int64_t i = 0; i < per; ++i) acc[i] += wk * f[i];
    }
    float* dst = p.mutable_data() + t * per;
    for (std::int64_t i = 0; i < per; ++i) dst[i] = static_cast<float>(acc[i]);
  }
  return p;
}

VertexSequence damped(const VertexSequence& gt, const std::vector<float>& template_v3, const std::vector<float>& mouth_w,
                      double damping) {
  VertexSequence p = gt.copy();
  float* d = p.mutable_data();
  const std::int64_t V = gt.vertices();
  for (std::int64_t t = 0; t < gt.frames(); ++t) {
    for (std::int64_t v = 0; v < V; ++v) {
      const double keep = 1.0 - damping * mouth_w[static_cast<std::size_t>(v)];
      for (int a = 0; a < 3; ++a) {
        const std::size_t i = static_cast<std::size_t>((t * V + v) * 3 + a);
        const double base = template_v3[static_cast<std::size_t>(v * 3 + a)];
        d[i] = static_cast<float>(base + (d[i] - base) * keep);
      }
    }
  }
  return p;
}

void write_faceformer(const fs::path& dir, const std::string& sequence, const std::string& condition,
                      const VertexSequence& s) {
  write_npy(dir / fmt::format("{}_condition_{}.npy", sequence, condition), s.data(),
            {s.frames(), s.vertices() * 3});
}

}  // namespace

std::vector<std::pair<std::string, std::string>> demo_simulations(double fps) {
  return {
      {"sim-lag2", fmt::format("sim: lag {} frames (the ground truth delayed by {} frames, {:.0f} ms at {:g} fps)",
                               kLagFrames, kLagFrames, 1000.0 * kLagFrames / fps, fps)},
      {"sim-smooth", "sim: over-smoothed (the ground truth blurred in time, Gaussian sigma 3 frames)"},
      {"sim-damped", "sim: mouth damped 30% (jaw and lip displacements from the template x 0.7)"},
      {"sim-style", "sim: another subject's style (same alignment and head, the next subject's style vector)"},
  };
}

void DemoOptions::check() const {
  TB_CHECK(!out.empty(), ConfigError, "demo: out is empty");
  TB_CHECK(is_family_name(layout), ConfigError, "demo: layout '{}': expected {}", layout, family_names_or());
  TB_CHECK(subjects >= 2 && subjects <= 12, ConfigError, "demo: subjects {}: expected 2..12", subjects);
  TB_CHECK(sentences >= 1 && sentences <= 40, ConfigError, "demo: sentences {}: expected 1..40", sentences);
  TB_CHECK(bootstrap_resamples >= 1, ConfigError, "demo: bootstrap_resamples {}: expected >= 1", bootstrap_resamples);
  TB_CHECK(model_steps >= 0 && model_steps <= 100000, ConfigError, "demo: model_steps {}: expected 0..100000",
           model_steps);
}

namespace {

// How much each vertex moves with the mouth: the largest of its jaw and lip
// rig weights, in [0, 1].
std::vector<float> mouth_weights(const HeadMesh& head) {
  std::vector<float> mouth_w(static_cast<std::size_t>(head.num_vertices()), 0.0f);
  for (std::size_t v = 0; v < mouth_w.size(); ++v) {
    const float w = std::max({head.rig.jaw[v], head.rig.lip_open[v], head.rig.lip_wide[v]});
    mouth_w[v] = std::clamp(w, 0.0f, 1.0f);
  }
  return mouth_w;
}

// The four simulated methods' outputs of every sequence, in FaceFormer's
// file format, into preds/<label>/. Throws DatasetError for a sequence of
// another subject or without an alignment, ShapeError for a template that is
// not one frame.
void simulate_methods(const DemoOptions& options, const Dataset& ds, const HeadMesh& head, const fs::path& preds) {
  const std::vector<std::string> subjects = synth_subject_names(options.layout, options.subjects);
  const std::vector<float> mouth_w = mouth_weights(head);
  for (const auto& [label, desc] : demo_simulations()) fs::create_directories(preds / label);
  Progress progress("demo: simulate", static_cast<std::int64_t>(ds.list().size()), "seq");
  for (const SampleInfo& info : ds.list()) {
    const Sample s = ds.load(info);
    const VertexSequence& gt = s.vertices;
    const auto subject_it = std::find(subjects.begin(), subjects.end(), info.subject);
    TB_CHECK(subject_it != subjects.end(), DatasetError, "demo: {}: subject {} is not one of the corpus's", info.id,
             info.subject);
    const int index = static_cast<int>(subject_it - subjects.begin());
    write_faceformer(preds / "sim-lag2", info.id, info.subject, lagged(gt, kLagFrames));
    write_faceformer(preds / "sim-smooth", info.id, info.subject, smoothed(gt, kSmoothSigmaFrames));
    TB_CHECK(s.template_v3.size() == gt.size() / static_cast<std::size_t>(std::max<std::int64_t>(1, gt.frames())),
             ShapeError, "demo: {}: the template has {} floats, a frame {}", info.id, s.template_v3.size(),
             gt.vertices() * 3);
    write_faceformer(preds / "sim-damped", info.id, info.subject, damped(gt, s.template_v3, mouth_w, kDamping));
    TB_CHECK(s.alignment.has_value(), DatasetError, "demo: {}: the synthetic corpus has no alignment for it", info.id);
    const int other = (index + 1) % options.subjects;
    const SubjectStyle style = subject_style(options.seed, other, synth_voice(options.layout, other));
    const VertexSequence styled = synth_sequence(head, options.seed, index, *s.alignment, style, gt.fps(), gt.frames());
    write_faceformer(preds / "sim-style", info.id, info.subject, styled);
    progress.tick();
  }
  progress.finish();
}

// The score run of the demo: every sequence of the corpus, the simulations
// (labelled as such), then the still template beside them: each subject's
// template held still (a reference row, baselines/still.h); a model that does
// not beat it has not learned to animate.
ScoreOptions demo_score_options(const DemoOptions& options, const fs::path& corpus, const fs::path& preds, double fps) {
  ScoreOptions o;
  o.layout = options.layout;
  o.dataset_dir = corpus;
  o.split = "all";
  for (const auto& [label, desc] : demo_simulations(fps)) {
    PredSpec p;
    p.adapter = "faceformer";
    p.dir = preds / label;
    p.label = label;
    p.simulation = desc;
    o.preds.push_back(p);
  }
  o.out = options.out;
  o.seed = options.seed;
  o.bootstrap_resamples = options.bootstrap_resamples;
  o.synthetic_hint = true;
  o.lock_run_dir = false;
  o.quiet = options.quiet;
  o.command = options.command;
  o.preds.push_back(parse_pred_spec(kStillAdapter));
  return o;
}

// The reference model, trained here: the small configuration, Stage II from
// scratch on the corpus's train part (pipelines/training_run.h), for
// model_steps steps into OUT/model; its predictions added to `o`. A
// ModelError (no model plugin, ...) leaves its row out with a note.
void add_reference_model(const DemoOptions& options, const fs::path& corpus, double fps, std::int64_t vertices,
                         std::int64_t sequences, ScoreOptions& o, DemoResult& result) {
  const auto tm = Clock::now();
  try {
    ModelConfig c = ModelConfig::preset("small");
    c.fps = fps;
    c.vertices = static_cast<int>(vertices);
    TrainingDataOptions d;
    d.stage = 2;
    d.layout = options.layout;
    d.dataset_dir = corpus;
    d.split = "ratio:75-25-0";
    const PreparedTraining data = prepare_training_data(d, c);
    TrainRunSpec spec;
    spec.options.stage = 2;
    spec.options.steps = options.model_steps;
    spec.options.batch_size = 4;
    spec.options.warmup = std::clamp<std::int64_t>(options.model_steps / 10, 1, 100);  // the cosine schedule's
    spec.options.checkpoint_every = options.model_steps;
    spec.options.seed = options.seed;
    spec.config = c;
    spec.out_dir = options.out / "model";
    spec.label = "demo: train the reference model";
    spec.provenance = {{"command", options.command}};
    const TrainRunResult tr = run_training(data, spec);
    PredSpec p = write_model_predictions(o, {"model", tr.checkpoint, "reference-model"}, "self", 1);
    p.description = fmt::format(
        "the reference model, small configuration, trained in this demo: Stage II from scratch (no Stage I), {} "
        "steps on {} of these sequences (the ratio:75-25-0 train part; the other {} unseen); not the paper's "
        "training",
        tr.summary.value("step", 0), data.train_items, sequences - data.train_items);
    o.preds.push_back(p);
  } catch (const ModelError& e) {
    result.model_note = fmt::format("the reference model's row is left out: {}", e.what());
    if (!options.quiet) std::fprintf(stderr, "%s\n", ("demo: " + result.model_note).c_str());
  }
  result.model_s = seconds_since(tm);
}

}  // namespace

DemoResult demo_run(const DemoOptions& options) {
  options.check();
  // Without a display --render fails now, before the corpus is made.
  if (options.render) render_plugin::require_display();
  const auto t0 = Clock::now();
  DemoResult result;
  auto stage = [&](const std::string& line) {
    if (!options.quiet) std::fprintf(stderr, "%s\n", line.c_str());
  };
  const fs::path corpus = options.out / "corpus";
  const fs::path preds = options.out / "predictions";
  const RunLock lock(options.out, "demo");  // the corpus, the predictions, the run and its renders

  // 1. The corpus.
  SynthOptions so;
  so.layout = options.layout;
  so.subjects = options.subjects;
  so.sentences = options.sentences;
  so.seed = options.seed;
  so.progress = !options.quiet;
  const SynthSummary synth = write_synthetic_corpus(so, corpus);
  result.synth_s = seconds_since(t0);
  stage(fmt::format("demo: synthetic corpus of {} subjects x {} sentences ({} sequences, {} vertices) in {}",
                    options.subjects, options.sentences, synth.sequences, synth.vertices,
                    format_duration(result.synth_s)));

  // 2. The simulations.
  const auto t1 = Clock::now();
  DatasetOptions dopt;
  dopt.load_audio = false;
  const auto ds = open_dataset(options.layout, corpus, dopt);
  const HeadMesh head = make_head(synth_preset(options.layout));
  simulate_methods(options, *ds, head, preds);
  result.simulate_s = seconds_since(t1);

  // 3. Score through the score pipeline: the simulations, the still
  // template, the reference model trained here.
  ScoreOptions o = demo_score_options(options, corpus, preds, ds->fps());
  if (options.model_steps > 0)
    add_reference_model(options, corpus, ds->fps(), head.num_vertices(), synth.sequences, o, result);
  result.score = score_run(o);
  write_run_reports(options.out, result.score.summary);

  // 4. Renders.
  if (options.render) {
    const auto t2 = Clock::now();
    render_plugin::render_run(options.out, RenderRequest{});
    write_run_reports(options.out);
    result.render_s = seconds_since(t2);
  }
  result.report = RunDir(options.out).report_html();
  result.total_s = seconds_since(t0);
  return result;
}

}  // namespace tb
