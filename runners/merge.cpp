// talkbench merge: the shards of a score run (score --shard I/N) joined into
// one run folder (evaluation/shard.h).

#include <string>
#include <vector>

#include "evaluation/run_lock.h"
#include "evaluation/shard.h"
#include "reports/render/render_loader.h"
#include "runners/cli.h"
#include "runners/commands.h"
#include "runners/score_reports.h"

namespace tb {

int run_merge(const Args& args) {
  MergeOptions m;
  std::vector<std::string> dirs;
  bool render = false;
  ArgParser p("merge", "Join the shards of a score run (score --shard I/N) into one run folder, identical to a "
                       "single-machine run: summary.json, tables, report.html, maps/.");
  p.positionals("SHARD_DIR", "the shards' run folders (a folder whose shards/ holds them stands for them all)",
                &dirs);
  p.option("--out", "DIR", "the merged run folder", &m.out, true);
  p.flag("--render", "also render the merged run's heatmaps (needs an X display: xvfb-run -a)", &render);
  p.epilog(
      "Checks that the shards agree on dataset, split, metrics and options (naming the first difference), and that\n"
      "together they cover the split exactly once (naming what is missing, with the shard that should have scored\n"
      "it, or doubled). Example:\n"
      "  talkbench merge /shared/run1/shards/1 /shared/run1/shards/2 --out /shared/run1\n");
  if (!p.parse(args)) return 0;
  if (render) render_plugin::require_display();
  m.shards.assign(dirs.begin(), dirs.end());
  m.command = {"talkbench", "merge"};
  m.command.insert(m.command.end(), args.begin(), args.end());
  const ScoreResult r = merge_runs(m);
  const RunLock lock(m.out, "merge");  // held through the tables and renders
  return write_score_reports(m.out, r, render);
}

}  // namespace tb
