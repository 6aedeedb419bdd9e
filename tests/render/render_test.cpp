// Renders through VTK: ctest runs this binary under `xvfb-run -a`. Without a
// display the rendering tests skip (and NoDisplay checks the error path).

#include "reports/render/render.h"

#include <sys/wait.h>

#include <cstdlib>
#include <fstream>
#include <tuple>
#include <typeinfo>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <vtkDataArray.h>
#include <vtkNew.h>
#include <vtkPLYReader.h>
#include <vtkPointData.h>
#include <vtkPolyData.h>
#include <vtkXMLPolyDataReader.h>

#include "core/atomic_file.h"
#include "core/error.h"
#include "datasets/formats/npy.h"
#include "reports/gallery.h"
#include "runners/commands.h"
#include "reports/render/render_loader.h"
#include "tests/render/image_check.h"
#include "tests/render/synthetic_run.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

using testing::TempDir;

bool have_display() {
  try {
    require_display();
    return true;
  } catch (const IoError&) {
    return false;
  }
}

#define REQUIRE_DISPLAY()                                                          \
  if (!have_display()) GTEST_SKIP() << "no X display (ctest runs this under xvfb-run -a)"

// One synthetic run rendered once at 240 px, shared by the tests that only read it.
class RenderedRun : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (!have_display()) return;
    dir_ = new TempDir();
    write_synthetic_run(dir_->path(), SyntheticRunOptions{});
    RenderOptions o;
    o.size_px = 240;
    result_ = new RenderResult(render_run(dir_->path(), o));
  }
  static void TearDownTestSuite() {
    delete result_;
    delete dir_;
    result_ = nullptr;
    dir_ = nullptr;
  }
  void SetUp() override { REQUIRE_DISPLAY(); }
  static std::filesystem::path renders() { return dir_->path() / "renders"; }
  static TempDir* dir_;
  static RenderResult* result_;
};
TempDir* RenderedRun::dir_ = nullptr;
RenderResult* RenderedRun::result_ = nullptr;

TEST_F(RenderedRun, WritesEveryKindOfPictureAndTheIndex) {
  std::vector<std::string> files;
  for (const auto& img : result_->images) files.push_back(img.file);
  for (const char* f : {"error_alpha_front.png", "error_alpha_side.png", "error_beta_front.png",
                        "error_beta_side.png", "diff_beta_minus_alpha_front.png", "diff_beta_minus_alpha_side.png",
                        "variation_front.png", "variation_side.png", "mask_front.png", "mask_side.png",
                        "mouth_s01.png"}) {
    EXPECT_NE(std::find(files.begin(), files.end(), f), files.end()) << f;
    EXPECT_TRUE(std::filesystem::exists(renders() / f)) << f;
  }
  // index.json lists the same images, and the gallery shows them.
  const auto gallery = read_gallery(dir_->path());
  ASSERT_EQ(gallery.size(), result_->images.size());
  const std::string html = render_gallery_html(dir_->path());
  EXPECT_NE(html.find("renders/error_beta_front.png"), std::string::npos);
  EXPECT_NE(html.find("renders/mouth_s01.png"), std::string::npos);
  // No temporary files are left behind.
  for (const auto& e : std::filesystem::directory_iterator(renders())) {
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
  }
}

TEST_F(RenderedRun, OneColourRangeSharedByAllMethods) {
  const Mesh mesh = synthetic_head(40, 60);
  const auto beta = synthetic_error(mesh, 1);  // the larger errors: 1.5 x alpha's
  EXPECT_FLOAT_EQ(static_cast<float>(result_->error_range_hi), *std::max_element(beta.begin(), beta.end()));
  const auto index = nlohmann::json::parse(read_file(renders() / "index.json"));
  EXPECT_DOUBLE_EQ(index["error_range"][1].get<double>(), result_->error_range_hi);
  // Under the shared range alpha's worst vertex (2/3 of the range) never
  // reaches the top colour; beta's does, on the mesh, in the front view.
  const Rgb top = sample_colormap(ColorMap::kViridis, 1.0);
  auto mesh_area = [](const RgbImage& img) {
    return crop(img, 0, img.height / 10, img.width * 4 / 5, img.height * 9 / 10);
  };
  const RgbImage alpha = mesh_area(read_png(renders() / "error_alpha_front.png"));
  const RgbImage beta_img = mesh_area(read_png(renders() / "error_beta_front.png"));
  EXPECT_EQ(share_near(alpha, top, 40), 0.0);
  EXPECT_GT(share_near(beta_img, top, 40), 0.0);
  // The difference range is symmetric: max |beta - alpha| = 0.5 * max alpha.
  const auto alpha_err = synthetic_error(mesh, 0);
  EXPECT_NEAR(result_->difference_range, 0.5 * *std::max_element(alpha_err.begin(), alpha_err.end()), 1e-5);
  EXPECT_DOUBLE_EQ(index["difference_range"][0].get<double>(), -result_->difference_range);
}

TEST_F(RenderedRun, PngSizeAndNonBackgroundShare) {
  for (const char* f : {"error_alpha_front.png", "error_alpha_side.png", "variation_front.png", "mask_side.png",
                        "diff_beta_minus_alpha_front.png"}) {
    const RgbImage img = read_png(renders() / f);
    EXPECT_EQ(img.width, 240) << f;
    EXPECT_EQ(img.height, 240) << f;
    const double share = non_background_share(img);
    EXPECT_GT(share, 0.20) << f;
    EXPECT_LT(share, 0.75) << f;
  }
  const RgbImage mouth = read_png(renders() / "mouth_s01.png");
  EXPECT_EQ(mouth.width, 300);
  EXPECT_EQ(mouth.height, 200);  // 240 x 3 / 4 = 180, raised to the line chart's least height
  EXPECT_GT(share_near(mouth, {0, 0, 0}, 30), 0.002);                      // the black ground truth, text
  EXPECT_GT(share_near(mouth, categorical_color(0), 30), 0.001);          // the first method's colour
}

TEST_F(RenderedRun, MaskShowsBothLevelColours) {
  const RgbImage img = crop(read_png(renders() / "mask_front.png"), 0, 24, 192, 216);
  EXPECT_GT(share_near(img, sample_colormap(ColorMap::kViridis, 0), 40), 0.005);
  EXPECT_GT(share_near(img, sample_colormap(ColorMap::kViridis, 1), 40), 0.005);
  const auto index = nlohmann::json::parse(read_file(renders() / "index.json"));
  EXPECT_EQ(index["mask"]["levels"], nlohmann::json({0.5, 1.5}));
  EXPECT_EQ(index["mask"]["counts"][0].get<int>() + index["mask"]["counts"][1].get<int>(), 40 * 60);
}

TEST_F(RenderedRun, VtpHasEveryArray) {
  vtkNew<vtkXMLPolyDataReader> reader;
  reader->SetFileName((renders() / "maps.vtp").c_str());
  reader->Update();
  vtkPolyData* poly = reader->GetOutput();
  ASSERT_EQ(poly->GetNumberOfPoints(), 40 * 60);
  EXPECT_EQ(poly->GetNumberOfPolys(), 2 * 39 * 60);
  for (const char* name : {"error_alpha", "error_beta", "diff_beta_minus_alpha", "gt_variation", "weight_mask",
                           "weight_level"}) {
    vtkDataArray* a = poly->GetPointData()->GetArray(name);
    ASSERT_NE(a, nullptr) << name;
    EXPECT_EQ(a->GetNumberOfTuples(), 40 * 60) << name;
  }
  const Mesh mesh = synthetic_head(40, 60);
  const auto beta = synthetic_error(mesh, 1);
  EXPECT_FLOAT_EQ(static_cast<float>(poly->GetPointData()->GetArray("error_beta")->GetTuple1(123)), beta[123]);
  double range[2];
  poly->GetPointData()->GetArray("weight_mask")->GetRange(range);
  EXPECT_DOUBLE_EQ(range[0], 0.5);
  EXPECT_DOUBLE_EQ(range[1], 1.5);
}

TEST_F(RenderedRun, PlyHasVertexColours) {
  const std::string bytes = read_file(renders() / "error_beta.ply");
  const std::string header = bytes.substr(0, bytes.find("end_header"));
  EXPECT_NE(header.find("element vertex 2400"), std::string::npos) << header;
  EXPECT_NE(header.find("property uchar red"), std::string::npos) << header;
  EXPECT_NE(header.find("property uchar green"), std::string::npos);
  EXPECT_NE(header.find("property uchar blue"), std::string::npos);
  vtkNew<vtkPLYReader> reader;
  reader->SetFileName((renders() / "error_beta.ply").c_str());
  reader->Update();
  vtkDataArray* rgb = reader->GetOutput()->GetPointData()->GetArray("RGB");
  ASSERT_NE(rgb, nullptr);
  ASSERT_EQ(rgb->GetNumberOfComponents(), 3);
  // The worst vertex of the worst method carries the top colour of viridis.
  const Mesh mesh = synthetic_head(40, 60);
  const auto beta = synthetic_error(mesh, 1);
  const auto worst = static_cast<vtkIdType>(std::max_element(beta.begin(), beta.end()) - beta.begin());
  EXPECT_EQ(rgb->GetComponent(worst, 0), 0xfd);
  EXPECT_EQ(rgb->GetComponent(worst, 1), 0xe7);
  EXPECT_EQ(rgb->GetComponent(worst, 2), 0x25);
}

TEST(Render, OneSequenceAndOptions) {
  REQUIRE_DISPLAY();
  TempDir dir;
  SyntheticRunOptions so;
  so.rows = 12;
  so.cols = 16;
  so.layout = "biwi";
  write_synthetic_run(dir.path(), so);
  RenderOptions o;
  o.size_px = 96;
  o.sequence = "s02";
  o.out_dir = dir / "out";
  o.error_max = 10;
  const RenderResult r = render_run(dir.path(), o);
  EXPECT_DOUBLE_EQ(r.error_range_hi, 10.0);
  EXPECT_TRUE(std::filesystem::exists(dir / "out" / "error_alpha__s02_front.png"));
  EXPECT_TRUE(std::filesystem::exists(dir / "out" / "mouth_s02.png"));
  EXPECT_TRUE(std::filesystem::exists(dir / "out" / "maps__s02.vtp"));
  const auto index = nlohmann::json::parse(read_file(dir / "out" / "index.json"));
  EXPECT_EQ(index["mask"]["levels"], nlohmann::json({0.5, 1.0, 2.0, 4.0}));  // BIWI's four levels
  o.sequence = "s99";
  EXPECT_THROW(render_run(dir.path(), o), ConfigError);
}

TEST(Render, BadRunFoldersThrow) {
  REQUIRE_DISPLAY();
  TempDir dir;
  EXPECT_THROW(render_run(dir.path(), RenderOptions{}), DatasetError);  // no maps/meta.json
  SyntheticRunOptions so;
  so.rows = 6;
  so.cols = 8;
  write_synthetic_run(dir.path(), so);
  const std::vector<float> short_map(10, 1.0f);
  write_npy(dir / "maps" / "beta.npy", short_map.data(), {10});
  EXPECT_THROW(render_run(dir.path(), RenderOptions{}), ShapeError);
  std::filesystem::remove(dir / "maps" / "beta.npy");
  EXPECT_THROW(render_run(dir.path(), RenderOptions{}), DatasetError);
  testing::write_bytes(dir / "maps" / "meta.json", "{\"methods\": [");
  EXPECT_THROW(render_run(dir.path(), RenderOptions{}), FormatError);
}

TEST(Render, WindowReuseIsDeterministic) {
  REQUIRE_DISPLAY();
  const Mesh mesh = synthetic_head(20, 30);
  MeshRenderer r(mesh, 128);
  ScalarStyle s;
  s.range_hi = 3;
  const auto e = synthetic_error(mesh, 0);
  const auto a = r.render(e, s, View::kFront);
  const auto side = r.render(e, s, View::kSide);
  const auto b = r.render(e, s, View::kFront);
  EXPECT_EQ(a, b);
  EXPECT_NE(a, side);
  EXPECT_THROW(r.render(std::vector<float>(5, 0.0f), s, View::kFront), ShapeError);
}

TEST(Render, GoldenImageWithinTolerance) {
  REQUIRE_DISPLAY();
  const RgbImage img = render_reference_heatmap(400);
  const auto golden = testing::source_dir() / "tests" / "golden" / "heatmap_front_400.png";
  if (const char* u = std::getenv("TB_UPDATE_GOLDEN"); u != nullptr && std::string(u) == "1") {
    write_png(golden, img);
  }
  const ImageDifference d = compare_images(img, read_png(golden), 24);
  EXPECT_LT(d.mean_abs, 2.0);
  EXPECT_LT(d.differing_share, 0.02);
}

// The render command without a display: one line, exit 1, no abort. In
// process (run_render throws the IoError that main prints) and, when the
// talkbench binary is built, as a child process with DISPLAY unset.
TEST(Render, NoDisplayIsOneLineAndExitOne) {
  TempDir dir;
  SyntheticRunOptions so;
  so.rows = 4;
  so.cols = 4;
  write_synthetic_run(dir.path(), so);
  const char* old = std::getenv("DISPLAY");
  const std::string saved = old ? old : "";
  std::string unset_message, dead_message;
  unsetenv("DISPLAY");
  try {
    run_render({dir.path().string()});
  } catch (const IoError& e) {
    unset_message = e.what();
  }
  setenv("DISPLAY", ":12345", 1);  // a display nobody serves
  try {
    run_render({dir.path().string()});
  } catch (const IoError& e) {
    dead_message = e.what();
  }
  if (old) {
    setenv("DISPLAY", saved.c_str(), 1);
  } else {
    unsetenv("DISPLAY");
  }
  EXPECT_NE(unset_message.find("DISPLAY is unset"), std::string::npos) << unset_message;
  EXPECT_NE(unset_message.find("xvfb-run -a"), std::string::npos) << unset_message;
  EXPECT_EQ(unset_message.find('\n'), std::string::npos);
  EXPECT_NE(dead_message.find("cannot connect to DISPLAY=:12345"), std::string::npos) << dead_message;
  EXPECT_FALSE(std::filesystem::exists(dir / "renders"));

  const std::filesystem::path talkbench = TB_TALKBENCH_PATH;
  if (!std::filesystem::exists(talkbench)) GTEST_SKIP() << "talkbench not built: " << talkbench;
  const auto err = dir / "stderr.txt";
  const std::string cmd = fmt::format("env -u DISPLAY '{}' render '{}' 2> '{}'", talkbench.string(),
                                      dir.path().string(), err.string());
  const int status = std::system(cmd.c_str());
  ASSERT_TRUE(WIFEXITED(status)) << "the command did not exit normally (aborted?)";
  EXPECT_EQ(WEXITSTATUS(status), 1);
  const std::string text = read_file(err);
  EXPECT_EQ(std::count(text.begin(), text.end(), '\n'), 1) << text;
  EXPECT_NE(text.find("talkbench: render: no X display (DISPLAY is unset)"), std::string::npos) << text;
}

// talkbench renders through libtb_render.so (reports/render/render_loader.h): the
// build's plugin opens, it writes what the library writes, and its errors
// cross the C boundary with their type, message and place.
TEST(RenderPlugin, OpensTheBuiltPlugin) {
  const LoadedRenderPlugin& p = load_render_plugin();
  EXPECT_TRUE(std::filesystem::equivalent(p.path, TB_RENDER_PLUGIN_PATH)) << p.path;
  EXPECT_EQ(p.plugin->abi_version, TB_RENDER_ABI_VERSION);
  EXPECT_EQ(std::string(p.plugin->vtk_version).rfind("9.", 0), 0u) << p.plugin->vtk_version;
}

TEST(RenderPlugin, WritesWhatTheLibraryWrites) {
  REQUIRE_DISPLAY();
  TempDir dir;
  SyntheticRunOptions so;
  so.rows = 12;
  so.cols = 16;
  write_synthetic_run(dir.path(), so);
  RenderOptions o;
  o.size_px = 96;
  o.sequence = "s02";
  o.mask_levels = {0.5, 1, 2};
  o.out_dir = dir / "library";
  const RenderResult library = render_run(dir.path(), o);
  RenderRequest q;
  q.size_px = 96;
  q.sequence = "s02";
  q.mask_levels = {0.5, 1, 2};
  q.out_dir = dir / "plugin";
  const RenderSummary plugin = render_plugin::render_run(dir.path(), q);
  EXPECT_EQ(plugin.images, library.images.size());
  EXPECT_EQ(plugin.data_files, library.data_files.size());
  EXPECT_EQ(plugin.error_range_hi, library.error_range_hi);
  EXPECT_EQ(plugin.difference_range, library.difference_range);
  EXPECT_EQ(plugin.out_dir, dir / "plugin");
  EXPECT_EQ(read_file(dir / "plugin" / "index.json"), read_file(dir / "library" / "index.json"));
  for (const auto& img : library.images) {
    const ImageDifference d =
        compare_images(read_png(dir / "plugin" / img.file), read_png(dir / "library" / img.file), 0);
    EXPECT_EQ(d.differing_share, 0.0) << img.file;
  }
}

TEST(RenderPlugin, ErrorsKeepTypeMessageAndPlace) {
  using Caught = std::tuple<std::string, std::string, std::string>;  // type, what(), place()
  auto caught = [](auto f) -> Caught {
    try {
      f();
    } catch (const Error& e) {
      return {typeid(e).name(), e.what(), e.place()};
    }
    return {"nothing thrown", "", ""};
  };
  auto both = [&](const std::filesystem::path& run, int size_px) {
    RenderOptions o;
    o.size_px = size_px;
    RenderRequest q;
    q.size_px = size_px;
    return std::make_pair(caught([&] { render_run(run, o); }), caught([&] { render_plugin::render_run(run, q); }));
  };
  TempDir dir;
  auto [missing_lib, missing_plugin] = both(dir.path(), 800);  // no maps/meta.json
  EXPECT_EQ(std::get<0>(missing_lib), typeid(DatasetError).name()) << std::get<1>(missing_lib);
  EXPECT_EQ(missing_plugin, missing_lib);
  auto [size_lib, size_plugin] = both(dir.path(), 10);  // options are checked first
  EXPECT_EQ(std::get<0>(size_lib), typeid(ConfigError).name()) << std::get<1>(size_lib);
  EXPECT_NE(std::get<2>(size_lib), "");  // a check macro's place
  EXPECT_EQ(size_plugin, size_lib);
  SyntheticRunOptions so;
  so.rows = 6;
  so.cols = 8;
  write_synthetic_run(dir.path(), so);
  const std::vector<float> short_map(10, 1.0f);
  write_npy(dir / "maps" / "beta.npy", short_map.data(), {10});  // maps are read before any window opens
  auto [shape_lib, shape_plugin] = both(dir.path(), 800);
  EXPECT_EQ(std::get<0>(shape_lib), typeid(ShapeError).name()) << std::get<1>(shape_lib);
  EXPECT_EQ(shape_plugin, shape_lib);
  testing::write_bytes(dir / "maps" / "meta.json", "{\"methods\": [");
  auto [format_lib, format_plugin] = both(dir.path(), 800);
  EXPECT_EQ(std::get<0>(format_lib), typeid(FormatError).name()) << std::get<1>(format_lib);
  EXPECT_EQ(format_plugin, format_lib);

  // No display: the same IoError line.
  const char* old = std::getenv("DISPLAY");
  const std::string saved = old ? old : "";
  unsetenv("DISPLAY");
  const Caught display_lib = caught([] { require_display(); });
  const Caught display_plugin = caught([] { render_plugin::require_display(); });
  if (old) setenv("DISPLAY", saved.c_str(), 1);
  EXPECT_EQ(std::get<0>(display_lib), typeid(IoError).name());
  EXPECT_NE(std::get<1>(display_lib).find("no X display (DISPLAY is unset)"), std::string::npos);
  EXPECT_EQ(display_plugin, display_lib);
}

}  // namespace
}  // namespace tb
