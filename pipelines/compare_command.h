#pragma once
// `talkbench compare BASE NEW` as one call (docs/ci.md): the rules from
// --fail-if and --rules, both runs read and compared (evaluation/compare.h),
// then into OUT (default NEW/compare):
//   compare.md, compare.json, compare.junit.xml (reports/compare_report.h);
//   change/<method>/maps/: a run-like maps folder per matched method, whose
//     two "methods" are BASE's and NEW's errors averaged over the paired
//     sequences (and the worst sequences' own maps), on NEW's template, so
//     `talkbench render` draws NEW minus BASE per vertex (diverging colours);
//     written when both runs have their maps/;
//   with `render`: change/<method>/renders/ (the means) and
//     renders/<sequence>/ (the worst sequences), linked from compare.md.
// Every file is written atomically; compare.md, compare.json and the JUnit
// file last, so a run stopped halfway leaves no verdict behind.
//
//   CompareCommand c;  c.base = "runs/main";  c.now = "runs/pr";  c.fail_if = {"d_ver>+2%"};
//   const CompareOutcome o = run_compare_command(c);   // o.comparison.failed(): exit 3

#include <filesystem>
#include <string>
#include <vector>

#include "evaluation/compare.h"

namespace tb {

struct CompareCommand {
  std::filesystem::path base, now;
  std::filesystem::path out;          // "": NEW/compare
  std::vector<std::string> fail_if;   // rules, in order
  std::filesystem::path rules_file;   // more rules, after them
  CompareOptions options;
  bool render = false;                // the change heatmaps (the render plugin; needs an X display)
  // Throws ConfigError naming the field (the rules' own errors included).
  void check() const;
};

struct CompareOutcome {
  Comparison comparison;
  std::filesystem::path out;
  std::vector<std::filesystem::path> change_maps;  // the change/<method> folders written
  std::size_t images = 0;                          // pictures rendered
};

CompareOutcome run_compare_command(const CompareCommand& command);

}  // namespace tb
