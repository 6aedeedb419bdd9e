#include "runners/score_reports.h"

#include <cstdio>

#include "reports/render/render_loader.h"
#include "reports/report_html.h"

namespace tb {

namespace fs = std::filesystem;

int write_score_reports(const fs::path& out, const ScoreResult& r, bool render) {
  write_run_reports(out, r.summary);
  std::printf("wrote %s/{summary.json, tables.md, tables.tex, tables.csv, report.html, metrics.csv}\n",
              out.string().c_str());
  std::printf("%lld sequences scored by every method; report: %s/report.html\n",
              static_cast<long long>(r.sequences), out.string().c_str());
  if (render) {
    const RenderSummary rr = render_plugin::render_run(out, RenderRequest{});
    write_run_reports(out);  // report.html now shows the renders
    std::printf("render: %zu image(s) in %s/renders\n", rr.images, out.string().c_str());
  }
  return 0;
}

}  // namespace tb
