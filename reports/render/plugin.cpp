#include "reports/render/plugin.h"

#include <cstring>
#include <exception>
#include <filesystem>
#include <new>
#include <string>

#include <vtkVersion.h>

#include "core/error.h"
#include "core/interrupt.h"
#include "reports/render/render.h"

namespace {

// Copies `text` into buf[size], NUL-terminated; a cut text ends in "...".
void copy_text(const std::string& text, char* buf, std::size_t size) {
  if (size == 0) return;
  if (text.size() < size) {
    std::memcpy(buf, text.c_str(), text.size() + 1);
    return;
  }
  const std::size_t keep = size > 4 ? size - 4 : size - 1;
  std::memcpy(buf, text.data(), keep);
  std::memcpy(buf + keep, "...", size - 1 - keep);
  buf[size - 1] = '\0';
}

void set_error(TbRenderError* error, int kind, const std::string& message, const std::string& place = "") {
  if (error == nullptr) return;
  error->kind = kind;
  copy_text(message, error->message, sizeof error->message);
  copy_text(place, error->place, sizeof error->place);
}

// The most derived tb::Error type of `e`, as the host will rethrow it.
int kind_of(const tb::Error& e) {
  if (dynamic_cast<const tb::ShapeError*>(&e)) return TB_RENDER_SHAPE_ERROR;
  if (dynamic_cast<const tb::FormatError*>(&e)) return TB_RENDER_FORMAT_ERROR;
  if (dynamic_cast<const tb::DatasetError*>(&e)) return TB_RENDER_DATASET_ERROR;
  if (dynamic_cast<const tb::ConfigError*>(&e)) return TB_RENDER_CONFIG_ERROR;
  if (dynamic_cast<const tb::ModelError*>(&e)) return TB_RENDER_MODEL_ERROR;
  if (dynamic_cast<const tb::IoError*>(&e)) return TB_RENDER_IO_ERROR;
  if (dynamic_cast<const tb::InternalError*>(&e)) return TB_RENDER_INTERNAL_ERROR;
  if (dynamic_cast<const tb::UsageError*>(&e)) return TB_RENDER_USAGE_ERROR;
  if (dynamic_cast<const tb::Interrupted*>(&e)) return TB_RENDER_INTERRUPTED;
  return TB_RENDER_ERROR;
}

// Runs `body`, turning whatever it throws into *error: nothing unwinds out of
// the plugin. Returns 0 on success, 1 on failure.
template <typename Body>
int guarded(TbRenderError* error, Body&& body) {
  try {
    body();
    if (error != nullptr) set_error(error, TB_RENDER_OK, "");
    return 0;
  } catch (const tb::Error& e) {
    set_error(error, kind_of(e), e.what(), e.place());
  } catch (const std::filesystem::filesystem_error& e) {
    // What main prints for it: "PATH: reason" (or the reason alone).
    const std::string path = e.path1().empty() ? std::string() : e.path1().string() + ": ";
    set_error(error, TB_RENDER_IO_ERROR, path + e.code().message());
  } catch (const std::bad_alloc&) {
    set_error(error, TB_RENDER_OUT_OF_MEMORY, "out of memory");
  } catch (const std::exception& e) {
    set_error(error, TB_RENDER_EXCEPTION, e.what());
  } catch (...) {
    set_error(error, TB_RENDER_EXCEPTION, "an unknown exception in the render plugin");
  }
  return 1;
}

int require_display(TbRenderError* error) {
  return guarded(error, [] { tb::require_display(); });
}

tb::RenderOptions to_options(const TbRenderOptions* in) {
  tb::RenderOptions o;
  if (in == nullptr) return o;
  if (in->size_px != 0) o.size_px = in->size_px;
  if (in->sequence != nullptr) o.sequence = in->sequence;
  if (in->out_dir != nullptr) o.out_dir = in->out_dir;
  if (in->mask_levels != nullptr) o.mask_levels.assign(in->mask_levels, in->mask_levels + in->mask_level_count);
  if (in->mask_quantiles != nullptr) {
    o.mask_quantiles.assign(in->mask_quantiles, in->mask_quantiles + in->mask_quantile_count);
  }
  o.error_max = in->error_max;
  return o;
}

int render_run(const char* run_dir, const TbRenderOptions* options, TbRenderSummary* summary,
               TbRenderError* error) {
  return guarded(error, [&] {
    TB_CHECK(run_dir != nullptr && summary != nullptr, tb::InternalError, "render plugin: null run_dir or summary");
    const tb::RenderResult r = tb::render_run(run_dir, to_options(options));
    const std::string out = r.out_dir.string();
    TB_CHECK(out.size() < sizeof summary->out_dir, tb::IoError, "{}: the path is longer than {} bytes", out,
             sizeof summary->out_dir - 1);
    summary->images = r.images.size();
    summary->data_files = r.data_files.size();
    summary->error_range_hi = r.error_range_hi;
    summary->difference_range = r.difference_range;
    copy_text(out, summary->out_dir, sizeof summary->out_dir);
  });
}

const TbRenderPlugin kPlugin = {TB_RENDER_ABI_VERSION, VTK_VERSION, require_display, render_run};

}  // namespace

extern "C" const TbRenderPlugin* tb_render_plugin() { return &kPlugin; }
