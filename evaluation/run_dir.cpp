#include "evaluation/run_dir.h"

#include <string>

namespace tb {

std::string path_component(std::string_view name) {
  if (name.empty()) return "~";
  static constexpr char kHex[] = "0123456789ABCDEF";
  std::string out;
  out.reserve(name.size());
  for (std::size_t i = 0; i < name.size(); ++i) {
    const auto c = static_cast<unsigned char>(name[i]);
    const bool keep = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' ||
                      c == '-' || (c == '.' && i > 0);
    if (keep) {
      out += static_cast<char>(c);
    } else {
      out += '~';
      out += kHex[c >> 4];
      out += kHex[c & 15];
    }
  }
  return out;
}

std::filesystem::path RunDir::result_file(std::string_view entry, std::string_view sequence,
                                          std::string_view token) const {
  return results_dir() / path_component(entry) / (path_component(sequence) + "=" + path_component(token) + ".json");
}

std::filesystem::path RunDir::gt_variation_of(std::string_view sequence) const {
  return results_dir() / "_gt" / (path_component(sequence) + ".npy");
}

std::filesystem::path RunDir::method_map(std::string_view method) const {
  return maps_dir() / (path_component(method) + ".npy");
}

std::filesystem::path RunDir::sequence_map(std::string_view method, std::string_view sequence) const {
  return maps_dir() / path_component(method) / (path_component(sequence) + ".npy");
}

std::filesystem::path RunDir::mouth_json(std::string_view sequence) const {
  return maps_dir() / "mouth" / (path_component(sequence) + ".json");
}

std::filesystem::path RunDir::alignment_of(std::string_view sequence) const {
  return alignments_dir() / (std::string(sequence) + ".TextGrid");
}

}  // namespace tb
