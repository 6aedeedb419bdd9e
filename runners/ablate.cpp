// talkbench ablate: the paper's ablations (runners/ablation.h).

#include <cstdio>

#include <fmt/format.h>

#include "core/error.h"
#include "core/strings.h"
#include "runners/ablation.h"
#include "runners/ablation_report.h"
#include "runners/cli.h"
#include "runners/commands.h"

namespace tb {

int run_ablate(const Args& args) {
  std::string spec, out, dataset, layout, seeds, threads = "1", print_config;
  bool no_render = false;
  ArgParser p("ablate", "Train every variant of an ablation for every seed, score them, and write the paper's tables "
                        "with verdicts.");
  p.positional("CONFIG|NAME", "a built-in (paper, paper-losses, paper-regularisation, paper-from-scratch, quick) or a "
                              "JSON file", &spec);
  p.option("--out", "DIR", "the ablation folder (a rerun resumes it)", &out, true);
  p.option("--dataset", "synth|LAYOUT:DIR", "the Stage II corpus (default: the config's, the synthetic corpus)", &dataset);
  p.option("--layout", "vocaset|biwi", "the synthetic corpus's layout (default vocaset)", &layout);
  p.option("--seeds", "N", "seeds 0..N-1 instead of the config's", &seeds);
  p.option("--threads", "N", "libtorch threads per training run (default 1)", &threads);
  p.flag("--no-render", "no heatmaps", &no_render);
  p.epilog(
      "Writes OUT/ablation.json, OUT/tables.md, OUT/tables.tex and OUT/report.html, beside the runs\n"
      "(OUT/stage1, OUT/runs/<variant>/seed<S>, OUT/score). Killed or interrupted, the same command\n"
      "resumes where it stopped, training included. Renders need a display (xvfb-run -a).\n"
      "Examples:\n"
      "  talkbench ablate quick --out /tmp/abl\n"
      "  xvfb-run -a talkbench ablate paper --out runs/paper\n"
      "  talkbench ablate paper-losses --layout biwi --out runs/biwi\n");
  if (!p.parse(args)) return 0;
  AblationConfig config = AblationConfig::from_spec(spec);
  AblateOptions o;
  o.out = out;
  o.dataset = dataset;
  o.layout = layout;
  if (!layout.empty()) {
    TB_CHECK(layout == "vocaset" || layout == "biwi", ConfigError, "ablate: --layout {}: vocaset or biwi", layout);
  }
  if (!seeds.empty()) o.seeds = static_cast<int>(p.to_int("--seeds", seeds, 1, 100));
  o.threads = static_cast<int>(p.to_int("--threads", threads, 1, 64));
  o.render = !no_render;
  o.command = {"talkbench", "ablate"};
  o.command.insert(o.command.end(), args.begin(), args.end());
  const nlohmann::json a = run_ablation(config, o);
  write_ablation_reports(out, a);
  std::string verdicts;
  for (const auto& c : a["claims"]) verdicts += fmt::format("\n  {}: {}", c.value("id", ""), c.value("verdict", ""));
  std::printf("%s/ablation.json, %s/tables.md, %s/tables.tex, %s/report.html (%.0f s)%s\n", out.c_str(), out.c_str(),
              out.c_str(), out.c_str(), a["timing_s"].value("total_s", 0.0), verdicts.c_str());
  return 0;
}

}  // namespace tb
