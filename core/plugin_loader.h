#pragma once
// Finds and opens one of talkbench's plugins (the model's libtb_model.so, the
// renders' libtb_render.so) with dlopen, so that a heavy dependency (libtorch,
// VTK) is loaded only by the commands that use it. model/model_loader.h and
// reports/render/render_loader.h are the typed faces of this.
//
// Search order for a plugin FILE that lives in the build tree's folder SUBDIR:
//   1. $ENV_VAR, when set: that path alone (an explicit choice never falls
//      back to another copy);
//   2. <dir of the executable>/../SUBDIR/FILE (talkbench in the build tree);
//   3. <dir of the executable>/../lib/talkbench/FILE (an install);
//   4. <build dir>/SUBDIR/FILE, the build tree this was compiled in (the test
//      binaries, which live elsewhere in it);
//   5. FILE through the dynamic loader's own search (LD_LIBRARY_PATH, ...).
// A candidate is taken when dlopen(RTLD_NOW | RTLD_LOCAL) opens it, it
// exports SYMBOL (an extern "C" function returning a pointer to the plugin's
// table) and the table's first member, an int, equals the expected ABI version.
//
// Example:
//   const OpenedPlugin p = open_plugin({"libtb_render.so", "TB_RENDER_PLUGIN", "reports/render",
//                                       "tb_render_plugin", TB_RENDER_ABI_VERSION});
//   if (p.table == nullptr) throw IoError("cannot open ...: " + p.tried);

#include <string>
#include <vector>

namespace tb {

struct PluginSpec {
  std::string file;          // "libtb_render.so"
  std::string env_var;       // "TB_RENDER_PLUGIN": a path that overrides the search
  std::string build_subdir;  // "reports/render": the plugin's folder in the build tree
  std::string symbol;        // "tb_render_plugin"
  int abi_version = 0;       // what the table's first int must be
};

struct OpenedPlugin {
  const void* table = nullptr;  // what SYMBOL returned; null when no candidate opened
  std::string path;             // the candidate it came from
  // Every candidate that failed and why, "; "-separated, one line:
  // "/b/reports/render/libtb_render.so: no such file; ...; the dynamic
  // loader's search path: libtb_render.so: cannot open shared object file: ...".
  std::string tried;
};

// The candidates in search order (duplicates removed), as described above.
std::vector<std::string> plugin_candidates(const PluginSpec& spec);

// Opens the first candidate that qualifies; never throws. The library stays
// open for the life of the process.
OpenedPlugin open_plugin(const PluginSpec& spec);

}  // namespace tb
