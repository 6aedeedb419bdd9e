#include "tests/render/synthetic_run.h"

#include <cmath>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "core/atomic_file.h"
#include "core/error.h"
#include "datasets/formats/npy.h"
#include "evaluation/run_dir.h"
#include "reports/render/render.h"

namespace tb {

void SyntheticRunOptions::check() const {
  TB_CHECK(rows >= 3, ConfigError, "synthetic run: rows is {}, expected >= 3", rows);
  TB_CHECK(cols >= 3, ConfigError, "synthetic run: cols is {}, expected >= 3", cols);
  TB_CHECK(!methods.empty(), ConfigError, "synthetic run: methods is empty");
  TB_CHECK(frames >= 2, ConfigError, "synthetic run: frames is {}, expected >= 2", frames);
  TB_CHECK(fps > 0 && std::isfinite(fps), ConfigError, "synthetic run: fps is {}, expected > 0", fps);
}

Mesh synthetic_head(int rows, int cols) {
  TB_CHECK(rows >= 3 && cols >= 3, ConfigError, "synthetic head: {} x {} grid, expected >= 3 x 3", rows, cols);
  Mesh mesh;
  mesh.positions.reserve(static_cast<std::size_t>(rows) * cols * 3);
  for (int r = 0; r < rows; ++r) {
    const double theta = M_PI * (r + 0.5) / rows;  // 0 at the top
    for (int c = 0; c < cols; ++c) {
      const double phi = 2 * M_PI * c / cols;  // 0 faces +z
      double x = 0.08 * std::sin(theta) * std::sin(phi);
      const double y = 0.11 * std::cos(theta);
      double z = 0.09 * std::sin(theta) * std::cos(phi);
      // Nose: a bump on the front, slightly above the middle.
      const double nose = 0.025 * std::exp(-(x * x + (y - 0.01) * (y - 0.01)) / (2 * 0.015 * 0.015));
      if (z > 0) z += nose;
      mesh.positions.push_back(static_cast<float>(x));
      mesh.positions.push_back(static_cast<float>(y));
      mesh.positions.push_back(static_cast<float>(z));
    }
  }
  std::vector<Topology::Face> faces;
  for (int r = 0; r + 1 < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      const int a = r * cols + c, b = r * cols + (c + 1) % cols;
      const int d = (r + 1) * cols + c, e = (r + 1) * cols + (c + 1) % cols;
      // Counter-clockwise seen from outside (normals point outwards).
      faces.push_back({a, d, b});
      faces.push_back({b, d, e});
    }
  }
  mesh.topology = Topology(static_cast<std::int64_t>(rows) * cols, std::move(faces));
  return mesh;
}

namespace {
double mouth_bump(const float* p) {
  const double dx = p[0], dy = p[1] + 0.04, dz = std::min(0.0, static_cast<double>(p[2]) - 0.09);
  return std::exp(-(dx * dx + dy * dy + dz * dz) / (2 * 0.035 * 0.035));
}
}  // namespace

std::vector<float> synthetic_error(const Mesh& mesh, int method) {
  TB_CHECK(method >= 0, ConfigError, "synthetic error: method index {}", method);
  std::vector<float> e(static_cast<std::size_t>(mesh.num_vertices()));
  for (std::size_t v = 0; v < e.size(); ++v) {
    e[v] = static_cast<float>((1.0 + 0.5 * method) * (0.2 + 1.8 * mouth_bump(&mesh.positions[3 * v])));
  }
  return e;
}

std::vector<float> synthetic_variation(const Mesh& mesh) {
  std::vector<float> s(static_cast<std::size_t>(mesh.num_vertices()));
  for (std::size_t v = 0; v < s.size(); ++v) {
    const float* p = &mesh.positions[3 * v];
    s[v] = static_cast<float>(0.5 * mouth_bump(p) * (1.0 + 0.5 * std::sin(p[0] * 40.0)));
  }
  return s;
}

void write_synthetic_run(const std::filesystem::path& dir, const SyntheticRunOptions& o) {
  o.check();
  const RunDir run(dir);
  std::filesystem::create_directories(run.maps_dir() / "mouth");
  const Mesh mesh = synthetic_head(o.rows, o.cols);
  write_ply(run.template_ply(), mesh.positions, mesh.topology);
  const std::vector<std::int64_t> shape = {mesh.num_vertices()};
  for (std::size_t i = 0; i < o.methods.size(); ++i) {
    const std::vector<float> e = synthetic_error(mesh, static_cast<int>(i));
    write_npy(run.method_map(o.methods[i]), e.data(), shape);
    for (std::size_t s = 0; s < o.sequences.size(); ++s) {
      std::vector<float> es = e;
      const float f = static_cast<float>(0.8 + 0.4 * static_cast<double>(s) / std::max<std::size_t>(1, o.sequences.size()));
      for (float& x : es) x *= f;
      write_npy(run.sequence_map(o.methods[i], o.sequences[s]), es.data(), shape);
    }
  }
  const std::vector<float> var = synthetic_variation(mesh);
  write_npy(run.gt_variation_map(), var.data(), shape);

  for (const auto& seq : o.sequences) {
    nlohmann::json j;
    j["fps"] = o.fps;
    std::vector<double> gt;
    std::vector<std::int64_t> events;
    const double period_s = 0.6;
    for (int t = 0; t < o.frames; ++t) {
      const double time_s = t / o.fps;
      gt.push_back(4.0 * (1.0 - std::abs(std::cos(M_PI * time_s / period_s))));
    }
    for (int t = 1; t + 1 < o.frames; ++t) {
      if (gt[t] <= gt[t - 1] && gt[t] < gt[t + 1] && gt[t] < 0.5) events.push_back(t);
    }
    j["gt"] = gt;
    j["methods"] = nlohmann::json::object();
    for (std::size_t i = 0; i < o.methods.size(); ++i) {
      std::vector<double> p;
      for (int t = 0; t < o.frames; ++t) {
        const double time_s = (t - 1.0 - static_cast<double>(i)) / o.fps;  // a lag per method
        p.push_back((0.85 - 0.1 * static_cast<double>(i)) * 4.0 *
                        (1.0 - std::abs(std::cos(M_PI * time_s / period_s))) + 0.3 + 0.2 * static_cast<double>(i));
      }
      j["methods"][o.methods[i]] = p;
    }
    j["events"] = events;
    j["events_source"] = "geometry";
    write_file_atomic(run.mouth_json(seq), j.dump() + "\n");
  }

  nlohmann::json meta;
  meta["layout"] = o.layout;
  meta["units"] = "m";
  meta["scale"] = 1000.0;
  meta["mm_per_unit"] = 1000.0;
  meta["error_unit"] = o.error_unit;
  meta["methods"] = o.methods;
  meta["sequences"] = o.sequences;
  meta["fps"] = o.fps;
  write_file_atomic(run.maps_meta(), meta.dump(2) + "\n");
}

RgbImage render_reference_heatmap(int size_px) {
  const Mesh mesh = synthetic_head(40, 60);
  MeshRenderer renderer(mesh, size_px);
  ScalarStyle style;
  style.title = "reference";
  style.subtitle = "synthetic head, per-vertex error (golden image)";
  style.bar_title = "error\n(mm)";
  style.range_lo = 0;
  style.range_hi = 3;
  RgbImage image;
  image.width = image.height = size_px;
  image.rgb = renderer.render(synthetic_error(mesh, 1), style, View::kFront);
  return image;
}

}  // namespace tb
