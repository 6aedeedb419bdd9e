#include "pipelines/compare_command.h"

#include <cstdio>
#include <optional>
#include <system_error>

#include <fmt/format.h>

#include "core/atomic_file.h"
#include "core/error.h"
#include "core/input_file.h"
#include "core/json_text.h"
#include "core/progress.h"
#include "evaluation/result_cache.h"
#include "evaluation/run_dir.h"
#include "reports/compare_report.h"
#include "reports/render/render_loader.h"

namespace tb {

namespace fs = std::filesystem;
using json = nlohmann::json;

void CompareCommand::check() const {
  TB_CHECK(!base.empty() && !now.empty(), ConfigError, "compare: give BASE and NEW run folders");
  options.check();
  for (const auto& r : fail_if) parse_gate_rule(r);
}

namespace {

std::vector<GateRule> gate_rules(const CompareCommand& c) {
  std::vector<GateRule> rules;
  for (const auto& r : c.fail_if) rules.push_back(parse_gate_rule(r));
  if (!c.rules_file.empty()) {
    for (auto& r : read_gate_rules(c.rules_file)) rules.push_back(std::move(r));
  }
  return rules;
}

// Why a change map cannot be written for a method ("" when it can).
std::string change_map_problem(const RunDir& b, const RunDir& n, const MethodComparison& m, std::int64_t vertices) {
  std::error_code ec;
  if (m.paired_sequences.empty()) return "no sequence paired";
  for (const fs::path& f : {n.maps_meta(), n.template_ply(), n.gt_variation_map()}) {
    if (!fs::is_regular_file(f, ec)) return fmt::format("NEW has no {}", f.string());
  }
  for (const auto& s : m.paired_sequences) {
    if (!fs::is_regular_file(b.sequence_map(m.base_label, s), ec))
      return fmt::format("BASE has no {}", b.sequence_map(m.base_label, s).string());
    if (!fs::is_regular_file(n.sequence_map(m.new_label, s), ec))
      return fmt::format("NEW has no {}", n.sequence_map(m.new_label, s).string());
  }
  return vertices > 0 ? "" : "NEW's summary.json gives no vertex count";
}

void copy_map(const fs::path& from, const fs::path& to, std::int64_t vertices) {
  const std::vector<float> m = read_vertex_map(from, vertices);
  TB_CHECK(!m.empty(), FormatError, "{}: not a float32 map of {} vertices", from.string(), vertices);
  write_vertex_map(to, m);
}

// OUT/change/<method>/maps: BASE's and NEW's errors as the two methods of a
// run-like maps folder. Returns the folder.
fs::path write_change_maps(const RunDir& b, const RunDir& n, const MethodComparison& m, std::int64_t vertices,
                           const fs::path& out, std::string& base_name, std::string& new_name) {
  const fs::path dir = out / "change" / path_component(m.new_label);
  const RunDir c(dir);
  base_name = "BASE-" + m.base_label;
  new_name = "NEW-" + m.new_label;
  std::vector<fs::path> bm, nm;
  for (const auto& s : m.paired_sequences) {
    bm.push_back(b.sequence_map(m.base_label, s));
    nm.push_back(n.sequence_map(m.new_label, s));
  }
  std::int64_t bused = 0, nused = 0;
  const std::vector<float> bmean = mean_vertex_map(bm, vertices, &bused), nmean = mean_vertex_map(nm, vertices, &nused);
  TB_CHECK(bused == static_cast<std::int64_t>(bm.size()) && nused == static_cast<std::int64_t>(nm.size()), FormatError,
           "{}: a per-sequence error map of {} is not a float32 map of {} vertices", out.string(), m.new_label,
           vertices);
  fs::create_directories(c.maps_dir());
  write_vertex_map(c.method_map(base_name), bmean);
  write_vertex_map(c.method_map(new_name), nmean);
  for (const auto& w : m.worst) {
    fs::create_directories(c.sequence_map(base_name, w.sequence).parent_path());
    fs::create_directories(c.sequence_map(new_name, w.sequence).parent_path());
    copy_map(b.sequence_map(m.base_label, w.sequence), c.sequence_map(base_name, w.sequence), vertices);
    copy_map(n.sequence_map(m.new_label, w.sequence), c.sequence_map(new_name, w.sequence), vertices);
  }
  copy_map(n.gt_variation_map(), c.gt_variation_map(), vertices);
  write_file_atomic(c.template_ply(), read_input_text(n.template_ply(), kMaxTextInputBytes << 2));
  json meta = parse_json(read_input_text(n.maps_meta(), kMaxTextInputBytes), n.maps_meta().string());
  TB_CHECK(meta.is_object(), FormatError, "{}: not a JSON object", n.maps_meta().string());
  meta["methods"] = {base_name, new_name};
  meta["sequences"] = m.paired_sequences;
  meta["map_description"] = fmt::format("per-vertex L2 error of BASE {} and NEW {}, over the {} paired sequences",
                                        m.base_label, m.new_label, m.paired_sequences.size());
  write_file_atomic(c.maps_meta(), dump_json(meta, 2) + "\n");
  return dir;
}

// The front view of the difference picture a render wrote into `dir`.
std::string difference_picture(const fs::path& dir) {
  const fs::path index = dir / "index.json";
  const json j = parse_json(read_input_text(index, kMaxTextInputBytes), index.string());
  for (const auto& img : j.value("images", json::array())) {
    const std::string file = img.value("file", "");
    if (img.value("kind", "") == "difference" && file.find("_front") != std::string::npos) return file;
  }
  return "";
}

void render_change(const fs::path& dir, const MethodComparison& m, const fs::path& out, CompareLinks& links,
                   std::size_t& images) {
  const RenderSummary s = render_plugin::render_run(dir, RenderRequest{});
  images += s.images;
  if (const std::string f = difference_picture(s.out_dir); !f.empty())
    links.mean[m.new_label] = fs::relative(s.out_dir / f, out).generic_string();
  for (const auto& w : m.worst) {
    RenderRequest r;
    r.sequence = w.sequence;
    r.out_dir = RunDir(dir).renders_dir() / path_component(w.sequence);
    const RenderSummary ws = render_plugin::render_run(dir, r);
    images += ws.images;
    if (const std::string f = difference_picture(ws.out_dir); !f.empty())
      links.rows[{m.new_label, w.sequence}] = fs::relative(ws.out_dir / f, out).generic_string();
  }
}

}  // namespace

CompareOutcome run_compare_command(const CompareCommand& command) {
  command.check();
  const std::vector<GateRule> rules = gate_rules(command);
  if (command.render) render_plugin::require_display();
  const RunRecord base = read_run_record(command.base, "BASE");
  const RunRecord now = read_run_record(command.now, "NEW");
  CompareOutcome o;
  try {
    o.comparison = compare_runs(base, now, rules, command.options);
  } catch (const json::exception& e) {  // a field of the right name and the wrong type
    throw FormatError(fmt::format("compare: {} or {}: a field has an unexpected type ({})",
                                  RunDir(command.base).summary_json().string(),
                                  RunDir(command.now).summary_json().string(), e.what()));
  }
  o.out = command.out.empty() ? command.now / "compare" : command.out;
  fs::create_directories(o.out);
  const RunDir b(command.base), n(command.now);
  const std::int64_t vertices = now.summary.at("run").at("dataset").value("vertices", std::int64_t{0});
  CompareLinks links;
  // Rendering is the slow part: its progress is shown; writing the maps is not.
  std::optional<Progress> progress;
  if (command.render) progress.emplace("compare: change heatmaps", static_cast<std::int64_t>(o.comparison.methods.size()),
                                       "methods");
  for (const auto& m : o.comparison.methods) {
    const std::string problem = change_map_problem(b, n, m, vertices);
    if (!problem.empty()) {
      o.comparison.notes.push_back(fmt::format("no change map for {}: {}", m.new_label, problem));
      if (progress) progress->tick();
      continue;
    }
    std::string base_name, new_name;
    const fs::path dir = write_change_maps(b, n, m, vertices, o.out, base_name, new_name);
    o.change_maps.push_back(dir);
    links.maps[m.new_label] = fs::relative(dir, o.out).generic_string();
    if (command.render) render_change(dir, m, o.out, links, o.images);
    if (progress) progress->tick();
  }
  if (progress) progress->finish();
  write_file_atomic(o.out / "compare.json", dump_json(compare_json(o.comparison, base, now, links), 2) + "\n");
  write_file_atomic(o.out / "compare.junit.xml", compare_junit(o.comparison));
  write_file_atomic(o.out / "compare.md", compare_markdown(o.comparison, base, now, links));
  return o;
}

}  // namespace tb
