#include "core/plugin_loader.h"

#include <dlfcn.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>

#include <fmt/format.h>

#ifndef TB_BUILD_DIR_COMPILED
#define TB_BUILD_DIR_COMPILED ""
#endif

namespace tb {

std::vector<std::string> plugin_candidates(const PluginSpec& spec) {
  if (const char* env = std::getenv(spec.env_var.c_str()); env != nullptr && *env != '\0') return {env};
  std::vector<std::string> out;
  auto add = [&](const std::filesystem::path& p) {
    const std::string s = p.lexically_normal().string();
    if (std::find(out.begin(), out.end(), s) == out.end()) out.push_back(s);
  };
  std::error_code ec;
  const auto exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    add(exe.parent_path() / ".." / spec.build_subdir / spec.file);
    add(exe.parent_path() / ".." / "lib" / "talkbench" / spec.file);
  }
  if (*TB_BUILD_DIR_COMPILED != '\0') add(std::filesystem::path(TB_BUILD_DIR_COMPILED) / spec.build_subdir / spec.file);
  out.push_back(spec.file);  // no '/': dlopen searches
  return out;
}

OpenedPlugin open_plugin(const PluginSpec& spec) {
  OpenedPlugin out;
  auto failed = [&](const std::string& path, const std::string& why) {
    out.tried += fmt::format("{}{}: {}", out.tried.empty() ? "" : "; ", path, why);
  };
  for (const auto& path : plugin_candidates(spec)) {
    std::error_code ec;
    if (path.find('/') != std::string::npos && !std::filesystem::exists(path, ec)) {
      failed(path, "no such file");
      continue;
    }
    void* handle = ::dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (handle == nullptr) {
      const char* why = ::dlerror();  // names the file itself
      failed(path.find('/') != std::string::npos ? path : "the dynamic loader's search path",
             why != nullptr ? why : "dlopen failed");
      continue;
    }
    using Getter = const void* (*)();
    auto get = reinterpret_cast<Getter>(::dlsym(handle, spec.symbol.c_str()));
    if (get == nullptr) {
      failed(path, fmt::format("no {} symbol", spec.symbol));
      continue;
    }
    const void* table = get();
    // Every plugin table starts with `int abi_version`.
    const int abi = table != nullptr ? *static_cast<const int*>(table) : -1;
    if (abi != spec.abi_version) {
      failed(path, fmt::format("plugin ABI {} does not match {}", abi, spec.abi_version));
      continue;
    }
    out.table = table;
    out.path = path;
    return out;
  }
  return out;
}

}  // namespace tb
