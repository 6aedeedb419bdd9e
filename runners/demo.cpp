#include <cstdio>
#include <string>

#include <fmt/format.h>

#include "core/progress.h"
#include "runners/cli.h"
#include "runners/commands.h"
#include "pipelines/demo_run.h"

namespace tb {

int run_demo(const Args& args) {
  std::string out = "talkbench-demo", layout = "vocaset", subjects, sentences, seed, model_steps;
  bool render = false;
  ArgParser p("demo",
              "Synthesise a small corpus, make simulated method outputs (lag, over-smoothing, damping, another "
              "subject's style), score them with every metric and write the report.");
  p.option("--out", "DIR", "output folder (default ./talkbench-demo)", &out);
  p.option("--layout", "vocaset|biwi", "the synthetic corpus's layout (default vocaset)", &layout);
  p.option("--subjects", "N", "synthetic subjects (default 4)", &subjects);
  p.option("--sentences", "N", "sentences per subject (default 6)", &sentences);
  p.option("--seed", "N", "corpus and bootstrap seed (default 0)", &seed);
  p.option("--model-steps", "N", "train the reference model for N steps in the demo (default 300; 0: no model row)",
           &model_steps);
  p.flag("--render", "also render error heatmaps and mouth plots into DIR/renders (needs a display: xvfb-run -a)",
         &render);
  p.epilog("The simulations stand in for baselines and are labelled as such in every table. The reference model's\n"
           "row is the small configuration trained here for a few steps (Stage II from scratch), labelled so.\n");
  if (!p.parse(args)) return 0;
  DemoOptions o;
  o.out = out;
  o.layout = layout;
  if (!subjects.empty()) o.subjects = static_cast<int>(p.to_int("--subjects", subjects, 2, 12));
  if (!sentences.empty()) o.sentences = static_cast<int>(p.to_int("--sentences", sentences, 1, 40));
  if (!seed.empty()) o.seed = p.to_seed("--seed", seed);
  o.render = render;
  if (!model_steps.empty()) o.model_steps = static_cast<int>(p.to_int("--model-steps", model_steps, 0, 100000));
  o.command = {"talkbench", "demo"};
  o.command.insert(o.command.end(), args.begin(), args.end());
  const DemoResult r = demo_run(o);
  std::printf("demo: %lld sequences, %zu simulated methods%s scored in %s\n",
              static_cast<long long>(r.score.sequences), demo_simulations().size(),
              o.model_steps > 0 && r.model_note.empty() ? " and the reference model (trained here)" : "",
              format_duration(r.total_s).c_str());
  std::printf("report: %s\n", r.report.string().c_str());
  std::printf("tables: %s\n", (o.out / "tables.md").string().c_str());
  return 0;
}

}  // namespace tb
