#include "core/error.h"

namespace tb {

FormatError format_error(const std::string& file, const std::string& where, const std::string& what) {
  if (where.empty()) return FormatError(fmt::format("{}: {}", file, what));
  return FormatError(fmt::format("{}: {}: {}", file, where, what));
}

}  // namespace tb
