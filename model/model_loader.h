#pragma once
// Opens the model plugin (libtb_model.so, the only library that links
// libtorch) on demand, so that only model commands pay libtorch's start-up.
//
// Search order (core/plugin_loader.h): $TB_MODEL_PLUGIN alone when set;
// <dir of talkbench>/../model/libtb_model.so (the build tree);
// <dir of talkbench>/../lib/talkbench/libtb_model.so (an install); the build
// tree it was compiled in; then the dynamic loader's own search for
// "libtb_model.so". Throws ModelError listing what was tried and why.

#include <string>

#include "model/plugin.h"

namespace tb {

struct LoadedModelPlugin {
  const TbModelPlugin* plugin = nullptr;
  std::string path;
};

// Opened once per process; later calls return the same plugin.
const LoadedModelPlugin& load_model_plugin();

}  // namespace tb
