#include "core/json_text.h"

#include "core/strings.h"

namespace tb {

namespace {

bool all_valid(const nlohmann::json& j) {
  if (j.is_string()) return is_valid_utf8(j.get_ref<const std::string&>());
  if (j.is_object()) {
    for (auto it = j.begin(); it != j.end(); ++it)
      if (!is_valid_utf8(it.key()) || !all_valid(it.value())) return false;
    return true;
  }
  if (j.is_array()) {
    for (const auto& x : j)
      if (!all_valid(x)) return false;
  }
  return true;
}

nlohmann::json sanitised(const nlohmann::json& j) {
  if (j.is_string()) return printable_utf8(j.get_ref<const std::string&>());
  if (j.is_object()) {
    nlohmann::json out = nlohmann::json::object();
    for (auto it = j.begin(); it != j.end(); ++it) out[printable_utf8(it.key())] = sanitised(it.value());
    return out;
  }
  if (j.is_array()) {
    nlohmann::json out = nlohmann::json::array();
    for (const auto& x : j) out.push_back(sanitised(x));
    return out;
  }
  return j;
}

}  // namespace

std::string dump_json(const nlohmann::json& j, int indent) {
  return all_valid(j) ? j.dump(indent) : sanitised(j).dump(indent);
}

}  // namespace tb
