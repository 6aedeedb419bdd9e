#pragma once
// What score and merge do after the run: the tables and report.html from
// summary.json, then (--render) the heatmaps; the outputs named on stdout.

#include <filesystem>

#include "evaluation/score_result.h"

namespace tb {

// Returns 0 (the command's exit status).
int write_score_reports(const std::filesystem::path& out, const ScoreResult& r, bool render);

}  // namespace tb
