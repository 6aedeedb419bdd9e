#pragma once
// The reports of an ablation run (pipelines/ablation.h) from what
// ablation.json holds: OUT/tables.md (the tables in the paper's layout, mean
// and 95% CI per cell, the paper's numbers beside, labelled not comparable on
// the synthetic corpus; the verdicts; where the time went), OUT/tables.tex
// (booktabs, the best mean per column in bold) and OUT/report.html (the
// tables, the loss curves and the renders).

#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace tb {

// The metrics an ablation scores and tabulates, in the tables' column order:
// d_ver, d_lmk, d_close_3.
const std::vector<std::string>& ablation_metrics();

void write_ablation_reports(const std::filesystem::path& out, const nlohmann::json& ablation);

}  // namespace tb
