#include "model/model_loader.h"

#include <fmt/format.h>

#include "core/error.h"
#include "core/plugin_loader.h"

namespace tb {

namespace {
LoadedModelPlugin open_model_plugin() {
  const OpenedPlugin p =
      open_plugin({"libtb_model.so", "TB_MODEL_PLUGIN", "model", "tb_model_plugin", TB_MODEL_ABI_VERSION});
  if (p.table == nullptr) {
    throw ModelError(fmt::format("cannot open the model plugin libtb_model.so (build it with -DTB_BUILD_MODEL=ON, "
                                 "or set TB_MODEL_PLUGIN): {}",
                                 p.tried));
  }
  return {static_cast<const TbModelPlugin*>(p.table), p.path};
}
}  // namespace

const LoadedModelPlugin& load_model_plugin() {
  static const LoadedModelPlugin loaded = open_model_plugin();
  return loaded;
}

}  // namespace tb
