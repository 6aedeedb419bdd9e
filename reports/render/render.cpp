#include "reports/render/render.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>

#include <X11/Xlib.h>
// Xlib defines these as macros; VTK and the standard library use the names.
#undef Bool
#undef Status
#undef None
#undef Success
#undef Always

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <vtkActor.h>
#include <vtkCamera.h>
#include <vtkCellArray.h>
#include <vtkFloatArray.h>
#include <vtkIdTypeArray.h>
#include <vtkImageData.h>
#include <vtkLookupTable.h>
#include <vtkNew.h>
#include <vtkPNGWriter.h>
#include <vtkPointData.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkPolyDataMapper.h>
#include <vtkPolyDataNormals.h>
#include <vtkProperty.h>
#include <vtkRenderWindow.h>
#include <vtkRenderer.h>
#include <vtkScalarBarActor.h>
#include <vtkSmartPointer.h>
#include <vtkTextActor.h>
#include <vtkTextProperty.h>
#include <vtkUnsignedCharArray.h>
#include <vtkVariant.h>
#include <vtkWindowToImageFilter.h>
#include <vtkXMLPolyDataWriter.h>

#include "core/atomic_file.h"
#include "core/error.h"
#include "core/json_text.h"
#include "core/progress.h"
#include "core/strings.h"
#include "datasets/family.h"
#include "datasets/formats/npy.h"
#include "evaluation/run_dir.h"
#include "metrics/weight_masks.h"

namespace tb {

// ---------------------------------------------------------------------------
// Display check

void require_display() {
  const char* display = std::getenv("DISPLAY");
  if (display == nullptr || *display == '\0') {
    throw IoError("render: no X display (DISPLAY is unset); VTK here renders through X, run under xvfb-run -a");
  }
  // The connection stays open for the life of the process, never closed: an
  // X server started by xvfb-run resets when its last client disconnects,
  // and a render window opened during the reset gets "bad X server
  // connection" and aborts. With this client always connected, a command
  // that renders several times (compare: the means, then each worst
  // sequence) never meets a reset.
  static Display* held = nullptr;
  if (held == nullptr) held = XOpenDisplay(nullptr);
  Display* dpy = held;
  if (dpy == nullptr) {
    throw IoError(fmt::format(
        "render: no X display (cannot connect to DISPLAY={}); run under xvfb-run -a", display));
  }
  int opcode = 0, event = 0, error = 0;
  const bool glx = XQueryExtension(dpy, "GLX", &opcode, &event, &error) != 0;
  if (!glx) {
    throw IoError(fmt::format("render: the X display DISPLAY={} has no GLX; run under xvfb-run -a", display));
  }
}

const char* view_name(View view) { return view == View::kFront ? "front" : "side"; }


namespace {

// ---------------------------------------------------------------------------
// VTK helpers

vtkSmartPointer<vtkPolyData> to_polydata(const Mesh& mesh) {
  const std::int64_t v = mesh.num_vertices();
  TB_CHECK(v > 0 && mesh.topology.num_vertices() == v, ShapeError,
           "render: mesh has {} positions but its topology {} vertices", v, mesh.topology.num_vertices());
  TB_CHECK(mesh.topology.num_faces() > 0, ShapeError, "render: mesh has no faces");
  vtkNew<vtkPoints> points;
  points->SetDataTypeToFloat();
  points->SetNumberOfPoints(v);
  for (std::int64_t i = 0; i < v; ++i) {
    const float* p = mesh.positions.data() + 3 * i;
    points->SetPoint(i, p[0], p[1], p[2]);
  }
  vtkNew<vtkIdTypeArray> conn;
  vtkNew<vtkIdTypeArray> offsets;
  conn->SetNumberOfValues(3 * mesh.topology.num_faces());
  offsets->SetNumberOfValues(mesh.topology.num_faces() + 1);
  vtkIdType k = 0;
  for (std::int64_t f = 0; f < mesh.topology.num_faces(); ++f) {
    offsets->SetValue(f, 3 * f);
    for (int c = 0; c < 3; ++c) conn->SetValue(k++, mesh.topology.faces()[static_cast<std::size_t>(f)][c]);
  }
  offsets->SetValue(mesh.topology.num_faces(), k);
  vtkNew<vtkCellArray> cells;
  cells->SetData(offsets, conn);
  auto poly = vtkSmartPointer<vtkPolyData>::New();
  poly->SetPoints(points);
  poly->SetPolys(cells);
  return poly;
}

vtkSmartPointer<vtkFloatArray> to_float_array(const std::string& name, const std::vector<float>& values) {
  auto a = vtkSmartPointer<vtkFloatArray>::New();
  a->SetName(name.c_str());
  a->SetNumberOfValues(static_cast<vtkIdType>(values.size()));
  for (std::size_t i = 0; i < values.size(); ++i) a->SetValue(static_cast<vtkIdType>(i), values[i]);
  return a;
}

// The window's pixels as VTK image data (bottom row first), no copy to RGB.
vtkSmartPointer<vtkImageData> grab_image(vtkRenderWindow* window) {
  vtkNew<vtkWindowToImageFilter> grab;
  grab->SetInput(window);
  grab->SetInputBufferTypeToRGB();
  grab->ReadFrontBufferOff();
  grab->ShouldRerenderOff();
  grab->Update();
  vtkSmartPointer<vtkImageData> image = grab->GetOutput();
  return image;
}

// Top row first, tightly packed RGB.
std::vector<std::uint8_t> grab_rgb(vtkRenderWindow* window) {
  vtkSmartPointer<vtkImageData> img = grab_image(window);
  int dims[3];
  img->GetDimensions(dims);
  const auto* src = static_cast<const std::uint8_t*>(img->GetScalarPointer());
  const int comps = img->GetNumberOfScalarComponents();
  std::vector<std::uint8_t> out(static_cast<std::size_t>(dims[0]) * dims[1] * 3);
  for (int y = 0; y < dims[1]; ++y) {
    const std::uint8_t* row = src + static_cast<std::size_t>(dims[1] - 1 - y) * dims[0] * comps;
    for (int x = 0; x < dims[0]; ++x) {
      for (int c = 0; c < 3; ++c) out[(static_cast<std::size_t>(y) * dims[0] + x) * 3 + c] = row[x * comps + c];
    }
  }
  return out;
}

void write_png_atomic(vtkImageData* image, const std::filesystem::path& png) {
  vtkNew<vtkPNGWriter> writer;
  writer->SetInputData(image);
  writer->SetCompressionLevel(2);  // level 5 costs about 0.1 s more per 800 px view
  writer->WriteToMemoryOn();
  writer->Write();
  vtkUnsignedCharArray* bytes = writer->GetResult();
  TB_CHECK(bytes != nullptr && bytes->GetNumberOfValues() > 0, IoError, "{}: PNG encoding failed", png.string());
  write_file_atomic(png, bytes->GetPointer(0), static_cast<std::size_t>(bytes->GetNumberOfValues()));
}

// Breaks `text` at spaces into at most `max_lines` lines of about `width`
// characters (the last line takes the rest).
std::string wrap_words(const std::string& text, std::size_t width, int max_lines) {
  std::string out;
  std::size_t line_start = 0;
  int lines = 1;
  std::size_t pos = 0;
  while (pos < text.size()) {
    std::size_t next = text.find(' ', pos);
    if (next == std::string::npos) next = text.size();
    if (next - line_start > width && pos > line_start && lines < max_lines) {
      out.back() = '\n';  // the space before this word
      line_start = pos;
      ++lines;
    }
    out.append(text, pos, next - pos);
    if (next < text.size()) out += ' ';
    pos = next + 1;
  }
  return out;
}

void style_text(vtkTextProperty* p, int size_px, bool bold) {
  p->SetFontFamilyToArial();
  p->SetFontSize(size_px);
  p->SetColor(0.05, 0.05, 0.05);
  p->SetBold(bold);
  p->SetItalic(false);
  p->SetShadow(false);
}

}  // namespace

// ---------------------------------------------------------------------------
// MeshRenderer

// Layout of the square window (normalised): the mesh on the left 80 % below a
// 10 % title band, the scalar bar on the right.
constexpr double kMeshRight = 0.80;
constexpr double kTitleBottom = 0.88;

struct MeshRenderer::Impl {
  int size = 800;
  std::int64_t vertices = 0;
  double bounds[6] = {0, 0, 0, 0, 0, 0};
  vtkNew<vtkRenderWindow> window;
  vtkNew<vtkRenderer> mesh_ren, bar_ren, text_ren;
  vtkSmartPointer<vtkPolyData> poly;
  vtkNew<vtkPolyDataMapper> mapper;
  vtkNew<vtkActor> actor;
  vtkNew<vtkScalarBarActor> bar;
  vtkNew<vtkTextActor> title, subtitle;
  // A categorical legend (masks): a title and one swatch + label per level,
  // drawn with text actors because the scalar bar's annotation layout clips.
  vtkNew<vtkTextActor> legend_title;
  std::vector<vtkSmartPointer<vtkTextActor>> swatches, swatch_labels;

  void show_legend(const std::vector<std::string>& labels, const std::string& heading) {
    const int k = static_cast<int>(labels.size());
    while (static_cast<int>(swatches.size()) < k) {
      auto sw = vtkSmartPointer<vtkTextActor>::New();
      auto lb = vtkSmartPointer<vtkTextActor>::New();
      for (vtkTextActor* t : {sw.Get(), lb.Get()}) {
        t->SetTextScaleModeToNone();
        t->GetPositionCoordinate()->SetCoordinateSystemToNormalizedViewport();
        style_text(t->GetTextProperty(), std::max(9, size / 52), false);
        bar_ren->AddActor2D(t);
      }
      sw->GetTextProperty()->SetFontSize(std::max(12, size / 26));
      sw->GetTextProperty()->SetBackgroundOpacity(1.0);
      sw->GetTextProperty()->SetFrame(true);
      sw->GetTextProperty()->SetFrameColor(0.3, 0.3, 0.3);
      sw->SetInput("    ");
      swatches.push_back(sw);
      swatch_labels.push_back(lb);
    }
    legend_title->SetInput(heading.c_str());
    legend_title->SetVisibility(!heading.empty() && k > 0);
    const double step = std::min(0.1, 0.8 / std::max(1, k));
    for (std::size_t j = 0; j < swatches.size(); ++j) {
      const bool on = static_cast<int>(j) < k;
      swatches[j]->SetVisibility(on);
      swatch_labels[j]->SetVisibility(on);
      if (!on) continue;
      const int level = k - 1 - static_cast<int>(j);  // the largest weight on top
      const Rgb c = sample_colormap(ColorMap::kViridis, k == 1 ? 0.0 : static_cast<double>(level) / (k - 1));
      swatches[j]->GetTextProperty()->SetBackgroundColor(c[0], c[1], c[2]);
      const double y = 0.80 - step * static_cast<double>(j);
      swatches[j]->GetPositionCoordinate()->SetValue(0.08, y);
      swatch_labels[j]->SetInput(labels[static_cast<std::size_t>(level)].c_str());
      swatch_labels[j]->GetPositionCoordinate()->SetValue(0.40, y + 0.005);
    }
  }

  void set_camera(View view) {
    const double cx = 0.5 * (bounds[0] + bounds[1]), cy = 0.5 * (bounds[2] + bounds[3]),
                 cz = 0.5 * (bounds[4] + bounds[5]);
    const double dx = bounds[1] - bounds[0], dy = bounds[3] - bounds[2], dz = bounds[5] - bounds[4];
    const double diag = std::max(1e-9, std::sqrt(dx * dx + dy * dy + dz * dz));
    vtkCamera* cam = mesh_ren->GetActiveCamera();
    cam->ParallelProjectionOn();
    cam->SetFocalPoint(cx, cy, cz);
    cam->SetViewUp(0, 1, 0);
    double horizontal = dx;
    if (view == View::kFront) {
      cam->SetPosition(cx, cy, cz + 2 * diag);
    } else {
      cam->SetPosition(cx + 2 * diag, cy, cz);
      horizontal = dz;
    }
    const double aspect = kMeshRight / kTitleBottom;  // viewport width / height
    cam->SetParallelScale(0.5 * std::max({dy, horizontal / aspect, 1e-9}) * 1.12);
    mesh_ren->ResetCameraClippingRange();
  }
};

MeshRenderer::MeshRenderer(const Mesh& mesh, int size_px) : impl_(std::make_unique<Impl>()) {
  TB_CHECK(size_px >= 64 && size_px <= 4096, ConfigError, "render: size is {} px, expected 64..4096", size_px);
  require_display();
  Impl& m = *impl_;
  m.size = size_px;
  m.vertices = mesh.num_vertices();
  vtkSmartPointer<vtkPolyData> raw = to_polydata(mesh);
  vtkNew<vtkPolyDataNormals> normals;
  normals->SetInputData(raw);
  normals->SplittingOff();  // keep one point per vertex so scalars stay aligned
  normals->ConsistencyOn();
  normals->AutoOrientNormalsOff();
  normals->ComputePointNormalsOn();
  normals->ComputeCellNormalsOff();
  normals->Update();
  m.poly = vtkSmartPointer<vtkPolyData>::New();
  m.poly->ShallowCopy(normals->GetOutput());
  TB_CHECK(m.poly->GetNumberOfPoints() == m.vertices, ShapeError,
           "render: normals changed the vertex count ({} -> {})", m.vertices, m.poly->GetNumberOfPoints());
  m.poly->GetBounds(m.bounds);

  m.mapper->SetInputData(m.poly);
  m.mapper->ScalarVisibilityOn();
  m.mapper->SetScalarModeToUsePointData();
  m.mapper->SetColorModeToMapScalars();
  m.actor->SetMapper(m.mapper);
  vtkProperty* prop = m.actor->GetProperty();
  prop->SetInterpolationToPhong();
  prop->SetAmbient(0.25);
  prop->SetDiffuse(0.75);
  prop->SetSpecular(0.0);

  const double white[3] = {1, 1, 1};
  for (vtkRenderer* r : {m.mesh_ren.Get(), m.bar_ren.Get(), m.text_ren.Get()}) {
    r->SetBackground(white);
    m.window->AddRenderer(r);
  }
  m.mesh_ren->SetViewport(0, 0, kMeshRight, kTitleBottom);
  m.bar_ren->SetViewport(kMeshRight, 0, 1, kTitleBottom);
  m.text_ren->SetViewport(0, kTitleBottom, 1, 1);
  m.mesh_ren->AddActor(m.actor);
  // No FXAA: on a loaded 2-core machine it costs 30-50 ms of an 800 px view.
  m.mesh_ren->UseFXAAOff();

  m.bar->SetOrientationToVertical();
  m.bar->GetPositionCoordinate()->SetCoordinateSystemToNormalizedViewport();
  m.bar->GetPositionCoordinate()->SetValue(0.08, 0.06);
  m.bar->GetPosition2Coordinate()->SetCoordinateSystemToNormalizedViewport();
  m.bar->GetPosition2Coordinate()->SetValue(0.84, 0.86);
  m.bar->SetBarRatio(0.28);
  m.bar->SetNumberOfLabels(5);
  m.bar->SetLabelFormat("%.3g");
  m.bar->UnconstrainedFontSizeOn();
  m.bar->SetTextPositionToSucceedScalarBar();
  style_text(m.bar->GetTitleTextProperty(), std::max(10, size_px / 45), true);
  style_text(m.bar->GetLabelTextProperty(), std::max(9, size_px / 52), false);
  style_text(m.bar->GetAnnotationTextProperty(), std::max(9, size_px / 52), false);
  m.bar_ren->AddActor2D(m.bar);
  style_text(m.legend_title->GetTextProperty(), std::max(10, size_px / 45), true);
  m.legend_title->SetTextScaleModeToNone();
  m.legend_title->GetPositionCoordinate()->SetCoordinateSystemToNormalizedViewport();
  m.legend_title->GetPositionCoordinate()->SetValue(0.08, 0.90);
  m.legend_title->SetVisibility(false);
  m.bar_ren->AddActor2D(m.legend_title);

  style_text(m.title->GetTextProperty(), std::max(12, size_px / 28), true);
  style_text(m.subtitle->GetTextProperty(), std::max(9, size_px / 50), false);
  for (vtkTextActor* t : {m.title.Get(), m.subtitle.Get()}) {
    t->SetTextScaleModeToNone();
    t->GetPositionCoordinate()->SetCoordinateSystemToNormalizedViewport();
    m.text_ren->AddActor2D(t);
  }
  m.title->GetPositionCoordinate()->SetValue(0.025, 0.60);
  m.subtitle->GetPositionCoordinate()->SetValue(0.025, 0.06);

  m.window->SetOffScreenRendering(1);
  m.window->SetMultiSamples(0);
  m.window->SetSize(size_px, size_px);
}

MeshRenderer::~MeshRenderer() = default;

int MeshRenderer::size_px() const { return impl_->size; }

void MeshRenderer::draw(const std::vector<float>& scalars, const ScalarStyle& style, View view) {
  Impl& m = *impl_;
  TB_CHECK_EQ(static_cast<std::int64_t>(scalars.size()), m.vertices, ShapeError, "render: scalars per vertex");
  vtkSmartPointer<vtkFloatArray> array = to_float_array("scalars", scalars);
  m.poly->GetPointData()->SetScalars(array);

  vtkNew<vtkLookupTable> lut;
  if (style.level_labels.empty()) {
    TB_CHECK(style.range_hi > style.range_lo, ConfigError, "render: colour range [{}, {}] is empty",
             style.range_lo, style.range_hi);
    constexpr int kEntries = 256;
    const std::vector<std::uint8_t> table = colormap_table_u8(style.map, kEntries);
    lut->SetNumberOfTableValues(kEntries);
    for (int i = 0; i < kEntries; ++i) {
      lut->SetTableValue(i, table[3 * i] / 255.0, table[3 * i + 1] / 255.0, table[3 * i + 2] / 255.0, 1.0);
    }
    lut->SetTableRange(style.range_lo, style.range_hi);
    m.mapper->SetScalarRange(style.range_lo, style.range_hi);
    m.mapper->InterpolateScalarsBeforeMappingOn();
    m.bar->SetNumberOfLabels(5);  // odd: a symmetric range labels its zero
  } else {
    // K flat colours over [-0.5, K - 0.5]: level k maps to entry k.
    const int k = static_cast<int>(style.level_labels.size());
    lut->SetNumberOfTableValues(k);
    for (int level = 0; level < k; ++level) {
      const Rgb c = sample_colormap(ColorMap::kViridis, k == 1 ? 0.0 : static_cast<double>(level) / (k - 1));
      lut->SetTableValue(level, c[0], c[1], c[2], 1.0);
    }
    lut->SetTableRange(-0.5, k - 0.5);
    m.mapper->SetScalarRange(-0.5, k - 0.5);
    m.mapper->InterpolateScalarsBeforeMappingOff();
  }
  m.mapper->SetLookupTable(lut);
  m.mapper->UseLookupTableScalarRangeOff();
  const bool categorical = !style.level_labels.empty();
  m.bar->SetVisibility(!categorical);
  m.show_legend(categorical ? style.level_labels : std::vector<std::string>{}, style.bar_title);
  m.bar->SetLookupTable(lut);
  m.bar->SetTitle(style.bar_title.c_str());
  m.title->SetInput(style.title.c_str());
  m.subtitle->SetInput(wrap_words(style.subtitle, 82, 2).c_str());
  m.set_camera(view);
  m.window->Render();
}

std::vector<std::uint8_t> MeshRenderer::render(const std::vector<float>& scalars, const ScalarStyle& style,
                                               View view) {
  draw(scalars, style, view);
  return grab_rgb(impl_->window);
}

void MeshRenderer::render_png(const std::vector<float>& scalars, const ScalarStyle& style, View view,
                              const std::filesystem::path& png) {
  draw(scalars, style, view);
  write_png_atomic(grab_image(impl_->window), png);
}

// ---------------------------------------------------------------------------
// Data files

void write_vtp(const std::filesystem::path& path, const Mesh& mesh, const std::vector<PointArray>& arrays) {
  vtkSmartPointer<vtkPolyData> poly = to_polydata(mesh);
  for (const auto& a : arrays) {
    TB_CHECK_EQ(static_cast<std::int64_t>(a.values.size()), mesh.num_vertices(), ShapeError,
                fmt::format("vtp array '{}' length", a.name));
    poly->GetPointData()->AddArray(to_float_array(a.name, a.values));
  }
  vtkNew<vtkXMLPolyDataWriter> writer;
  writer->SetInputData(poly);
  writer->SetDataModeToBinary();
  writer->WriteToOutputStringOn();
  TB_CHECK(writer->Write() == 1, IoError, "{}: VTK XML writer failed", path.string());
  write_file_atomic(path, writer->GetOutputString());
}

void write_colored_ply(const std::filesystem::path& path, const Mesh& mesh, const std::vector<float>& values,
                       ColorMap map, double lo, double hi) {
  TB_CHECK_EQ(static_cast<std::int64_t>(values.size()), mesh.num_vertices(), ShapeError, "ply colours per vertex");
  TB_CHECK(hi > lo, ConfigError, "ply colour range [{}, {}] is empty", lo, hi);
  std::vector<std::uint8_t> rgb(values.size() * 3);
  for (std::size_t i = 0; i < values.size(); ++i) {
    const Rgb c = sample_colormap(map, (values[i] - lo) / (hi - lo));
    for (int k = 0; k < 3; ++k) {
      rgb[3 * i + static_cast<std::size_t>(k)] = static_cast<std::uint8_t>(std::lround(std::clamp(c[k], 0.0, 1.0) * 255.0));
    }
  }
  write_ply(path, mesh.positions, mesh.topology, rgb);
}

// ---------------------------------------------------------------------------
// A run folder

void RenderOptions::check() const {
  TB_CHECK(size_px >= 64 && size_px <= 4096, ConfigError, "render: --size is {}, expected 64..4096", size_px);
  TB_CHECK(std::isfinite(error_max) && error_max >= 0, ConfigError, "render: --error-max is {}, expected >= 0",
           error_max);
  WeightMaskOptions masks;
  if (!mask_levels.empty()) masks.levels = mask_levels;
  masks.quantiles = mask_quantiles;
  if (!mask_quantiles.empty() || !mask_levels.empty()) masks.check();
}

namespace {

nlohmann::json read_json(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw DatasetError(fmt::format("{}: missing", path.string()));
  return parse_json(read_file(path), path.string());
}

std::vector<float> read_float_vector(const nlohmann::json& j, const std::string& file, const std::string& key) {
  if (!j.is_array()) throw format_error(file, key, "expected an array of numbers");
  std::vector<float> out;
  out.reserve(j.size());
  for (const auto& x : j) {
    if (x.is_number()) {
      out.push_back(x.get<float>());
    } else if (x.is_null()) {
      out.push_back(std::numeric_limits<float>::quiet_NaN());  // a frame without a value
    } else {
      throw format_error(file, key, "expected an array of numbers");
    }
  }
  return out;
}

// A per-vertex map of the run folder (evaluation/run_dir.h), float (V,).
std::vector<float> read_map(const std::filesystem::path& path, std::int64_t vertices) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) {
    throw DatasetError(fmt::format("{}: missing (named by maps/meta.json)", path.string()));
  }
  const NdArray a = read_npy(path);
  const bool vector_shape = a.shape.size() == 1 || (a.shape.size() == 2 && a.shape[1] == 1);
  TB_CHECK(vector_shape && a.shape[0] == vertices, ShapeError,
           "{}: expected shape ({},) (one value per template vertex), got {} dimension(s), {} value(s)",
           path.string(), vertices, a.shape.size(), a.element_count());
  std::vector<float> v = a.to_vector<float>();
  for (std::size_t i = 0; i < v.size(); ++i) {
    TB_CHECK(std::isfinite(v[i]), ShapeError, "{}: value {} is not finite", path.string(), i);
  }
  return v;
}

std::string fmt_value(double v) { return fmt::format("{:.3g}", v); }

std::string joined(const std::vector<double>& v) {
  std::string out;
  for (std::size_t i = 0; i < v.size(); ++i) out += (i ? ", " : "") + fmt_value(v[i]);
  return out;
}

// What maps/meta.json says: the methods, the sequences, the unit and what
// the maps show.
struct RenderMeta {
  std::vector<std::string> methods, sequences;
  std::string unit, map_description, map_quantity, layout;
};

RenderMeta read_render_meta(const RunDir& run, const RenderOptions& options) {
  const std::string meta_file = run.maps_meta().string();
  const nlohmann::json meta = read_json(run.maps_meta());
  if (!meta.is_object() || !meta.contains("methods") || !meta["methods"].is_array()) {
    throw format_error(meta_file, "", "expected an object with an array \"methods\"");
  }
  RenderMeta m;
  for (const auto& x : meta["methods"]) {
    if (!x.is_string()) throw format_error(meta_file, "methods", "expected strings");
    m.methods.push_back(x.get<std::string>());
  }
  TB_CHECK(!m.methods.empty(), DatasetError, "{}: no methods to render", meta_file);
  if (meta.contains("sequences") && meta["sequences"].is_array()) {
    for (const auto& x : meta["sequences"]) {
      if (x.is_string()) m.sequences.push_back(x.get<std::string>());
    }
  }
  auto meta_string = [&](const char* key) {
    return meta.contains(key) && meta[key].is_string() ? meta[key].get<std::string>() : std::string();
  };
  m.unit = meta_string("error_unit");
  // Maps of another per-vertex quantity than the error (ablate's Laplacian
  // energy): what they show, for the pictures' subtitles and bar titles.
  m.map_description = meta_string("map_description");
  m.map_quantity = meta_string("map_quantity");
  m.layout = meta_string("layout");
  if (!options.sequence.empty()) {
    TB_CHECK(m.sequences.empty() || std::find(m.sequences.begin(), m.sequences.end(), options.sequence) !=
                                        m.sequences.end(),
             ConfigError, "render: --sequence {} is not among the run's {} sequences", options.sequence,
             m.sequences.size());
  }
  return m;
}

// The maps a render draws: per method its errors, the differences to the
// first method, the ground truth's variation and the weighting mask, with
// their colour ranges.
struct RenderMaps {
  std::vector<std::vector<float>> errors, diffs;
  std::vector<float> variation;
  double hi = 1, d = 1, var_hi = 1;
  WeightMaskOptions mask_options;
  WeightMask mask;
};

RenderMaps read_render_maps(const RunDir& run, const RenderMeta& meta, const RenderOptions& options,
                            std::int64_t vertices) {
  RenderMaps m;
  for (const auto& x : meta.methods) {
    m.errors.push_back(read_map(options.sequence.empty() ? run.method_map(x) : run.sequence_map(x, options.sequence),
                                vertices));
  }
  m.variation = read_map(run.gt_variation_map(), vertices);
  double hi = options.error_max;
  if (hi <= 0) {
    for (const auto& e : m.errors) hi = std::max(hi, static_cast<double>(*std::max_element(e.begin(), e.end())));
  }
  m.hi = hi <= 0 ? 1 : hi;  // every error is zero: any range shows it
  double d = 0;
  for (std::size_t i = 1; i < m.errors.size(); ++i) {
    std::vector<float> diff(static_cast<std::size_t>(vertices));
    for (std::size_t v = 0; v < diff.size(); ++v) {
      diff[v] = m.errors[i][v] - m.errors[0][v];
      d = std::max(d, static_cast<double>(std::abs(diff[v])));
    }
    m.diffs.push_back(std::move(diff));
  }
  m.d = d <= 0 ? 1 : d;
  m.mask_options.levels = options.mask_levels.empty() ? family_mask_levels(meta.layout, m.mask_options.levels) : options.mask_levels;
  m.mask_options.quantiles = options.mask_quantiles;
  m.mask = derive_weight_mask(m.variation, m.mask_options);
  const double var_hi = *std::max_element(m.variation.begin(), m.variation.end());
  m.var_hi = var_hi <= 0 ? 1 : var_hi;
  return m;
}

// A sequence's mouth series (maps/mouth/<sequence>.json), the methods in the
// run's order so that colours match across plots.
MouthSeries read_mouth_series(const std::filesystem::path& mouth_file, const std::string& mouth_seq,
                              const RenderMeta& meta) {
  const std::vector<std::string>& methods = meta.methods;
  const std::string& unit = meta.unit;
  const nlohmann::json j = read_json(mouth_file);
  const std::string f = mouth_file.string();
  if (!j.is_object()) throw format_error(f, "", "expected an object");
  MouthSeries s;
  s.sequence = mouth_seq;
  s.unit = unit;
  if (!j.contains("fps") || !j["fps"].is_number()) throw format_error(f, "fps", "expected a number");
  s.fps = j["fps"].get<double>();
  if (!j.contains("gt")) throw format_error(f, "gt", "expected an array of numbers");
  s.gt = read_float_vector(j["gt"], f, "gt");
  if (j.contains("methods")) {
    if (!j["methods"].is_object()) throw format_error(f, "methods", "expected an object of arrays");
    for (const auto& m : methods) {  // the run's order, so colours match across plots
      if (j["methods"].contains(m)) {
        s.methods.push_back(m);
        s.predicted.push_back(read_float_vector(j["methods"][m], f, "methods." + m));
      }
    }
  }
  if (j.contains("events")) {
    if (!j["events"].is_array()) throw format_error(f, "events", "expected an array of frames");
    for (const auto& e : j["events"]) {
      if (!e.is_number_integer()) throw format_error(f, "events", "expected integer frames");
      s.events.push_back(e.get<std::int64_t>());
    }
  }
  if (j.contains("events_source") && j["events_source"].is_string()) s.events_source = j["events_source"];
  return s;
}

// The inner-mouth distance plot of the chosen sequence, else of the first
// with a mouth file; a line on stderr when there is none.
void render_mouth(const RunDir& run, const RenderMeta& meta, const RenderOptions& options,
                  const std::filesystem::path& out, RenderResult& result) {
  std::error_code ec;
  std::string mouth_seq = options.sequence;
  if (mouth_seq.empty()) {
    for (const auto& s : meta.sequences) {
      if (std::filesystem::exists(run.mouth_json(s), ec)) {
        mouth_seq = s;
        break;
      }
    }
  }
  const std::filesystem::path mouth_file = run.mouth_json(mouth_seq);
  if (mouth_seq.empty() || !std::filesystem::exists(mouth_file, ec)) {
    std::fprintf(stderr, "render: no maps/mouth/<sequence>.json%s: no mouth-distance plot\n",
                 mouth_seq.empty() ? "" : fmt::format(" for {}", mouth_seq).c_str());
    return;
  }
  const MouthSeries s = read_mouth_series(mouth_file, mouth_seq, meta);
  const std::string file = fmt::format("mouth_{}.png", path_component(mouth_seq));
  write_mouth_plot(s, options.size_px * 5 / 4, options.size_px * 3 / 4, out / file);
  result.images.push_back(
      {file,
       fmt::format("inner-mouth distance over time, sequence {}: ground truth (black) and {} method(s); "
                   "dashed lines: {} closure events ({})",
                   mouth_seq, s.methods.size(), s.events.size(), s.events_source.empty() ? "?" : s.events_source),
       "mouth"});
}

// Data files: one .vtp with every array, one coloured PLY per picture kind.
void write_render_data(const Mesh& mesh, const RenderMeta& meta, const RenderMaps& m, const std::string& suffix,
                       const std::filesystem::path& out, RenderResult& result) {
  const std::vector<std::string>& methods = meta.methods;
  std::vector<PointArray> arrays;
  for (std::size_t i = 0; i < methods.size(); ++i) arrays.push_back({"error_" + methods[i], m.errors[i]});
  for (std::size_t i = 1; i < methods.size(); ++i) {
    arrays.push_back({fmt::format("diff_{}_minus_{}", methods[i], methods[0]), m.diffs[i - 1]});
  }
  arrays.push_back({"gt_variation", m.variation});
  arrays.push_back({"weight_mask", m.mask.weight});
  arrays.push_back({"weight_level", std::vector<float>(m.mask.level.begin(), m.mask.level.end())});
  const std::string vtp = fmt::format("maps{}.vtp", suffix);
  write_vtp(out / vtp, mesh, arrays);
  result.data_files.push_back(vtp);
  for (std::size_t i = 0; i < methods.size(); ++i) {
    const std::string ply = fmt::format("error_{}{}.ply", path_component(methods[i]), suffix);
    write_colored_ply(out / ply, mesh, m.errors[i], ColorMap::kViridis, 0, m.hi);
    result.data_files.push_back(ply);
  }
  write_colored_ply(out / "variation.ply", mesh, m.variation, ColorMap::kViridis, 0, m.var_hi);
  result.data_files.push_back("variation.ply");
}

// OUT/index.json: the pictures and data files, the ranges, the mask.
void write_render_index(const RenderResult& result, const RenderMeta& meta, const RenderMaps& m,
                        const RenderOptions& options, const std::filesystem::path& out) {
  nlohmann::json index;
  index["images"] = nlohmann::json::array();
  for (const auto& img : result.images) {
    index["images"].push_back({{"file", img.file}, {"caption", img.caption}, {"kind", img.kind}});
  }
  index["data_files"] = result.data_files;
  index["error_unit"] = meta.unit;
  index["error_range"] = {0.0, m.hi};
  index["difference_range"] = {-result.difference_range, result.difference_range};
  index["variation_range"] = {0.0, m.var_hi};
  index["mask"] = {{"levels", m.mask_options.levels},
                   {"quantiles", m.mask_options.effective_quantiles()},
                   {"thresholds", m.mask.thresholds},
                   {"counts", m.mask.counts}};
  index["sequence"] = options.sequence;
  index["size_px"] = options.size_px;
  write_file_atomic(out / "index.json", dump_json(index, 2) + "\n");
}

// Every picture of the maps: per method its errors, the differences, the
// ground truth's variation, the weighting mask; front and side views each.
void render_maps(MeshRenderer& renderer, const RenderMeta& meta, const RenderMaps& m, const std::string& scope,
                 const std::string& suffix, const std::filesystem::path& out, Progress& progress,
                 RenderResult& result) {
  const std::vector<std::string>& methods = meta.methods;
  const std::string unit_text = meta.unit.empty() ? "dataset units" : meta.unit;
  auto emit = [&](const std::vector<float>& scalars, const ScalarStyle& style, const std::string& stem,
                  const std::string& kind, const std::string& caption) {
    for (View view : {View::kFront, View::kSide}) {
      const std::string file = fmt::format("{}{}_{}.png", stem, suffix, view_name(view));
      renderer.render_png(scalars, style, view, out / file);
      result.images.push_back({file, fmt::format("{} ({} view)", caption, view_name(view)), kind});
      progress.tick();
    }
  };
  const double hi = m.hi, d = m.d, var_hi = m.var_hi;
  for (std::size_t i = 0; i < methods.size(); ++i) {
    ScalarStyle style;
    style.title = methods[i];
    style.subtitle = meta.map_description.empty()
                         ? fmt::format("per-vertex L2 error (d_ver of each vertex), {}", scope)
                         : fmt::format("{}, {}", meta.map_description, scope);
    style.bar_title = fmt::format("{}\n({})", meta.map_quantity.empty() ? std::string("error") : meta.map_quantity, unit_text);
    style.range_lo = 0;
    style.range_hi = hi;
    emit(m.errors[i], style, "error_" + path_component(methods[i]), "error",
         fmt::format("{}: per-vertex mean L2 error, {}; colour range 0 to {} {} shared by all methods", methods[i],
                     scope, fmt_value(hi), unit_text));
  }
  for (std::size_t i = 1; i < methods.size(); ++i) {
    ScalarStyle style;
    style.title = fmt::format("{} minus {}", methods[i], methods[0]);
    style.subtitle = fmt::format("difference of per-vertex L2 error, {}; red: {} errs more", scope, methods[i]);
    style.bar_title = fmt::format("difference\n({})", unit_text);
    style.map = ColorMap::kCoolWarm;
    style.range_lo = -d;
    style.range_hi = d;
    emit(m.diffs[i - 1], style, fmt::format("diff_{}_minus_{}", path_component(methods[i]), path_component(methods[0])),
         "difference",
         fmt::format("{} minus {}: difference of per-vertex error, {}; blue: {} errs less, red: more (range +-{} {})",
                     methods[i], methods[0], scope, methods[i], fmt_value(d), unit_text));
  }
  {
    ScalarStyle style;
    style.title = "Ground truth: temporal variation";
    style.subtitle = "per-vertex std over time (sqrt of summed x, y, z variance), mean over sequences";
    style.bar_title = fmt::format("std\n({})", unit_text);
    style.range_lo = 0;
    style.range_hi = var_hi;
    emit(m.variation, style, "variation", "variation",
         fmt::format("ground truth: per-vertex temporal std, mean over sequences (0 to {} {})", fmt_value(var_hi),
                     unit_text));
  }
  {
    ScalarStyle style;
    style.title = fmt::format("Weighting mask: {} levels", m.mask_options.levels.size());
    const std::vector<double> q = m.mask_options.effective_quantiles();
    style.subtitle = q.empty() ? std::string("one level everywhere")
                               : fmt::format("level = number of variation quantiles [{}] exceeded", joined(q));
    style.bar_title = "weight";
    for (std::size_t k = 0; k < m.mask_options.levels.size(); ++k) {
      style.level_labels.push_back(
          fmt::format("{}\n{} v", fmt_value(m.mask_options.levels[k]), m.mask.counts[k]));
    }
    std::vector<float> levels(m.mask.level.begin(), m.mask.level.end());
    emit(levels, style, "mask", "mask",
         fmt::format("weighting mask: weights [{}] at variation thresholds [{}] {} (quantiles [{}])",
                     joined(m.mask_options.levels), joined(m.mask.thresholds), unit_text, joined(q)));
  }
}

}  // namespace

RenderResult render_run(const std::filesystem::path& run_dir, const RenderOptions& options) {
  options.check();
  const RunDir run(run_dir);
  const RenderMeta meta = read_render_meta(run, options);
  const Mesh mesh = read_mesh(run.template_ply());
  const RenderMaps maps = read_render_maps(run, meta, options, mesh.num_vertices());
  RenderResult result;
  result.error_range_hi = maps.hi;
  result.difference_range = maps.diffs.empty() ? 0 : maps.d;

  const std::filesystem::path out = options.out_dir.empty() ? run.renders_dir() : options.out_dir;
  result.out_dir = out;
  std::error_code ec;
  std::filesystem::create_directories(out, ec);
  TB_CHECK(!ec, IoError, "{}: cannot create the folder: {}", out.string(), ec.message());
  const std::string scope =
      options.sequence.empty()
          ? (meta.sequences.empty() ? std::string("mean over the split")
                                    : fmt::format("mean over the split ({} sequences)", meta.sequences.size()))
          : fmt::format("mean over sequence {}", options.sequence);
  const std::string suffix = options.sequence.empty() ? "" : "__" + path_component(options.sequence);

  const int n_views = 2 * static_cast<int>(maps.errors.size() + maps.diffs.size() + 2);
  Progress progress("render", n_views + 1, "views");
  MeshRenderer renderer(mesh, options.size_px);
  render_maps(renderer, meta, maps, scope, suffix, out, progress, result);
  render_mouth(run, meta, options, out, result);
  progress.tick();
  write_render_data(mesh, meta, maps, suffix, out, result);
  progress.finish();
  write_render_index(result, meta, maps, options, out);
  return result;
}

}  // namespace tb
