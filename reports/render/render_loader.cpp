#include "reports/render/render_loader.h"

#include <new>
#include <stdexcept>

#include <fmt/format.h>

#include "core/error.h"
#include "core/interrupt.h"
#include "core/plugin_loader.h"

namespace tb {

namespace {

LoadedRenderPlugin open_render_plugin() {
  const OpenedPlugin p = open_plugin(
      {"libtb_render.so", "TB_RENDER_PLUGIN", "reports/render", "tb_render_plugin", TB_RENDER_ABI_VERSION});
  if (p.table == nullptr) {
    throw IoError(fmt::format(
        "cannot open the render plugin libtb_render.so (build the target tb_render_plugin, or set TB_RENDER_PLUGIN): {}",
        p.tried));
  }
  return {static_cast<const TbRenderPlugin*>(p.table), p.path};
}

template <typename E>
[[noreturn]] void throw_placed(const TbRenderError& error) {
  E e(error.message);
  if (error.place[0] != '\0') e.set_place(error.place);
  throw e;
}

}  // namespace

const LoadedRenderPlugin& load_render_plugin() {
  static const LoadedRenderPlugin loaded = open_render_plugin();
  return loaded;
}

void rethrow_render_error(const TbRenderError& error) {
  switch (error.kind) {
    case TB_RENDER_SHAPE_ERROR: throw_placed<ShapeError>(error);
    case TB_RENDER_FORMAT_ERROR: throw_placed<FormatError>(error);
    case TB_RENDER_DATASET_ERROR: throw_placed<DatasetError>(error);
    case TB_RENDER_CONFIG_ERROR: throw_placed<ConfigError>(error);
    case TB_RENDER_MODEL_ERROR: throw_placed<ModelError>(error);
    case TB_RENDER_IO_ERROR: throw_placed<IoError>(error);
    case TB_RENDER_INTERNAL_ERROR: throw_placed<InternalError>(error);
    case TB_RENDER_USAGE_ERROR: throw_placed<UsageError>(error);
    case TB_RENDER_INTERRUPTED: throw_placed<Interrupted>(error);
    case TB_RENDER_ERROR: throw_placed<Error>(error);
    case TB_RENDER_OUT_OF_MEMORY: throw std::bad_alloc();
    case TB_RENDER_EXCEPTION: throw std::runtime_error(error.message);
    default:
      throw InternalError(fmt::format("render plugin: unknown error kind {}: {}", error.kind, error.message));
  }
}

}  // namespace tb

void TbRenderOptions::check() const {
  TB_CHECK(mask_level_count == 0 || mask_levels != nullptr, tb::InternalError,
           "render options: {} mask levels and no array", mask_level_count);
  TB_CHECK(mask_quantile_count == 0 || mask_quantiles != nullptr, tb::InternalError,
           "render options: {} mask quantiles and no array", mask_quantile_count);
}

namespace tb {

namespace render_plugin {

void require_display() {
  TbRenderError error{};
  if (load_render_plugin().plugin->require_display(&error) != 0) rethrow_render_error(error);
}

RenderSummary render_run(const std::filesystem::path& run_dir, const RenderRequest& request) {
  const std::string dir = run_dir.string(), sequence = request.sequence, out = request.out_dir.string();
  TbRenderOptions options{};
  options.size_px = request.size_px;
  options.sequence = sequence.c_str();
  options.out_dir = out.c_str();
  options.mask_levels = request.mask_levels.data();
  options.mask_level_count = request.mask_levels.size();
  options.mask_quantiles = request.mask_quantiles.data();
  options.mask_quantile_count = request.mask_quantiles.size();
  options.error_max = request.error_max;
  options.check();
  TbRenderSummary summary{};
  TbRenderError error{};
  if (load_render_plugin().plugin->render_run(dir.c_str(), &options, &summary, &error) != 0) {
    rethrow_render_error(error);
  }
  RenderSummary s;
  s.images = summary.images;
  s.data_files = summary.data_files;
  s.error_range_hi = summary.error_range_hi;
  s.difference_range = summary.difference_range;
  s.out_dir = summary.out_dir;
  return s;
}

}  // namespace render_plugin

}  // namespace tb
