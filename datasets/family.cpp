#include "datasets/family.h"

#include <algorithm>

#include "core/error.h"
#include "core/strings.h"

namespace tb {

const std::vector<DatasetFamily>& dataset_families() {
  static const std::vector<DatasetFamily> kFamilies = {
      {"vocaset", {"vocaset", "vocaset-original"}, 30.0, 60.0, 5023, "m", 100.0, 1000.0, "VOCAset", {0.5, 1.5}},
      {"biwi", {"biwi", "biwi-raw"}, 25.0, 25.0, 23370, "biwi", 1.0, 0.0, "BIWI", {0.5, 1.0, 2.0, 4.0}},
  };
  return kFamilies;
}

const DatasetFamily* family_of_layout(std::string_view layout) {
  for (const auto& f : dataset_families())
    if (std::find(f.layouts.begin(), f.layouts.end(), layout) != f.layouts.end()) return &f;
  return nullptr;
}

const DatasetFamily& find_family(std::string_view name) {
  std::vector<std::string> names;
  for (const auto& f : dataset_families()) {
    if (f.name == name) return f;
    names.push_back(f.name);
  }
  throw ConfigError(fmt::format("unknown dataset family '{}'; known: {}", name, join(names, ", ")));
}

bool is_family_name(std::string_view name) {
  const auto& f = dataset_families();
  return std::any_of(f.begin(), f.end(), [&](const DatasetFamily& x) { return x.name == name; });
}

std::string family_names_or() {
  std::vector<std::string> names;
  for (const auto& f : dataset_families()) names.push_back(f.name);
  return join(names, " or ");
}

std::vector<double> family_mask_levels(std::string_view layout, const std::vector<double>& otherwise) {
  const DatasetFamily* f = family_of_layout(layout);
  return f != nullptr ? f->mask_levels : otherwise;
}

}  // namespace tb
