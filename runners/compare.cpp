// talkbench compare: a new score run against a baseline, as a CI gate
// (pipelines/compare_command.h, docs/ci.md).

#include <cstdio>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "core/error.h"
#include "pipelines/compare_command.h"
#include "reports/compare_report.h"
#include "runners/cli.h"
#include "runners/commands.h"

namespace tb {

namespace {

constexpr const char* kCompareEpilog =
    "Rules: METRIC>+X% (relative to BASE's mean), METRIC>+X or METRIC>+XUNIT (absolute, in the metric's unit),\n"
    "'<' for a decrease. A rule fails when the whole 95% paired bootstrap CI of the change (NEW minus BASE) lies\n"
    "beyond its threshold, passes when the whole CI lies within it, and otherwise cannot tell (--on mean: the\n"
    "change alone decides). Runs must share dataset, split, identity, length, pooling, units, vertex sets and\n"
    "metric revisions, and every paired sequence its dataset files' bytes; the first difference is refused unless\n"
    "--allow names it. Exit codes: 0 no rule failed, 1 bad input (one line), 2 bad usage, 3 a rule failed.\n"
    "A stored baseline is summary.json, metrics.csv and results/ of its run folder; maps/ adds the change maps.\n"
    "Example:\n"
    "  talkbench compare runs/main runs/pr --fail-if 'd_ver>+2%' --fail-if 'lip_max_mm>+0.1mm' --out gate\n";

}  // namespace

int run_compare(const Args& args) {
  CompareCommand c;
  std::vector<std::string> pairs;
  ArgParser p("compare", "Compare a score run (NEW) with a baseline run (BASE): paired changes per metric with "
                         "their CI, pass/fail rules, compare.md, compare.json, JUnit XML and change maps.");
  p.positional("BASE", "the baseline's run folder (or its stored summary.json, metrics.csv and results/)", &c.base);
  p.positional("NEW", "the new run folder", &c.now);
  p.multi("--fail-if", "RULE", "a rule, e.g. 'd_ver>+2%', 'd_close_3>+0.005', 'lip_max_mm>+0.1mm'",
          &c.fail_if);
  p.option("--rules", "FILE", "more rules, one per line ('#' comments)", &c.rules_file);
  p.multi("--methods", "BASE_LABEL=NEW_LABEL", "pair these methods (default: the labels in both runs)",
          &pairs);
  p.multi("--allow", "FIELD", "let this field differ between the runs, e.g. split or dataset_files",
          &c.options.allow);
  p.option("--on", "ci|mean", "what a rule judges: the whole CI of the change, or its mean", &c.options.on,
           verdict_on_names());
  p.option("--worst", "K", "sequences listed per method as those that got worse most", &c.options.worst,
           Range{0, 100});
  p.option("--out", "DIR", "where compare.md, compare.json, compare.junit.xml and change/ go (default NEW/compare)",
           &c.out);
  p.flag("--render", "also render the change heatmaps (needs an X display: xvfb-run -a)", &c.render);
  p.epilog(kCompareEpilog);
  if (!p.parse(args)) return 0;
  for (const auto& pair : pairs) {
    const std::size_t eq = pair.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == pair.size())
      throw UsageError(fmt::format("compare: --methods {}: expected BASE_LABEL=NEW_LABEL", pair));
    c.options.methods.emplace_back(pair.substr(0, eq), pair.substr(eq + 1));
  }
  const CompareOutcome o = run_compare_command(c);
  std::printf("%s\n", verdict_line(o.comparison).c_str());
  for (const auto& x : o.comparison.outcomes) {
    std::printf("  %-12s %s on %s: %s\n", std::string(verdict_name(x.verdict)).c_str(), x.rule.text.c_str(),
                x.method.c_str(), x.detail.c_str());
  }
  std::printf("wrote %s/{compare.md, compare.json, compare.junit.xml}", o.out.string().c_str());
  if (!o.change_maps.empty()) std::printf(", change maps in %s/change", o.out.string().c_str());
  if (o.images > 0) std::printf(" (%zu pictures)", o.images);
  std::printf("\n");
  return o.comparison.failed() ? 3 : 0;
}

}  // namespace tb
