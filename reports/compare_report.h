#pragma once
// What `talkbench compare` writes (evaluation/compare.h holds the numbers):
//   compare.md        for a pull-request comment: the verdict line first, the
//                     rules, then per method the metrics with their change,
//                     its CI and an arrow, and the sequences that got worse
//                     most with links to their change heatmaps
//   compare.json      every number of it, for scripts
//   compare.junit.xml one test case per rule and method (pass, failure, or
//                     skipped for "cannot tell"), as GitLab, GitHub and
//                     Jenkins display JUnit reports
//
//   CompareLinks links;  links.mean["model"] = "change/model/renders/diff_..._front.png";
//   write_file_atomic(out / "compare.md", compare_markdown(c, base, now, links));

#include <map>
#include <string>
#include <utility>

#include <nlohmann/json.hpp>

#include "evaluation/compare.h"

namespace tb {

// Pictures of the change maps, relative to the folder compare.md is in.
struct CompareLinks {
  std::map<std::string, std::string> mean;  // NEW's method label -> its mean change map
  std::map<std::pair<std::string, std::string>, std::string> rows;  // (label, sequence) -> that sequence's
  std::map<std::string, std::string> maps;  // NEW's method label -> its change maps' folder (a run-like folder)
};

// The verdict in one line: "FAIL: 1 of 3 rule checks failed (d_ver>+2% on
// model)", "PASS: 3 rule checks passed", "PASS: 2 passed, 1 cannot tell",
// "PASS: no rules given (the changes only)".
std::string verdict_line(const Comparison& c);

std::string compare_markdown(const Comparison& c, const RunRecord& base, const RunRecord& now,
                             const CompareLinks& links);
nlohmann::json compare_json(const Comparison& c, const RunRecord& base, const RunRecord& now,
                            const CompareLinks& links);
std::string compare_junit(const Comparison& c);

// `text` for XML content and attribute values: html_escape (reports/gallery.h:
// & < > " ' as entities, invalid UTF-8 as \xNN) after the bytes XML 1.0
// forbids (controls other than tab, LF, CR) are written as "?".
// Example: xml_escape("a<b\x01") == "a&lt;b?".
std::string xml_escape(const std::string& text);

}  // namespace tb
