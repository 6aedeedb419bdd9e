#include <cstdio>
#include <string>

#include <fmt/format.h>

#include "core/progress.h"
#include "runners/cli.h"
#include "runners/commands.h"
#include "pipelines/demo_run.h"

namespace tb {

int run_demo(const Args& args) {
  DemoOptions o;
  ArgParser p("demo",
              "Synthesise a small corpus, make simulated method outputs (lag, over-smoothing, damping, another "
              "subject's style), score them with every metric and write the report.");
  p.option("--out", "DIR", "output folder (default ./{})", &o.out);
  p.option("--layout", "vocaset|biwi", "the synthetic corpus's layout", &o.layout);
  p.option("--subjects", "N", "synthetic subjects", &o.subjects, Range{2, 12});
  p.option("--sentences", "N", "sentences per subject", &o.sentences, Range{1, 40});
  p.seed("--seed", "N", "corpus and bootstrap seed", &o.seed);
  p.option("--model-steps", "N", "train the reference model for N steps in the demo (default {}; 0: no model row)",
           &o.model_steps, Range{0, 100000});
  p.flag("--render", "also render error heatmaps and mouth plots into DIR/renders (needs a display: xvfb-run -a)",
         &o.render);
  p.epilog("The simulations stand in for baselines and are labelled as such in every table. The reference model's\n"
           "row is the small configuration trained here for a few steps (Stage II from scratch), labelled so.\n");
  if (!p.parse(args)) return 0;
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
