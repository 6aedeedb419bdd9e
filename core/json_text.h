#pragma once
// JSON text that is always valid: nlohmann::json throws on a string that is
// not UTF-8 (a folder named with latin-1 bytes, a file name from another
// system). Every file talkbench writes as JSON goes through dump_json, which
// writes each invalid byte of a string or key as the text \xNN
// (core/strings.h printable_utf8); valid UTF-8 is written as it is.
//
//   dump_json({{"dir", "/data/caf\xE9"}})   // {"dir":"/data/caf\\xE9"}

#include <string>

#include <nlohmann/json.hpp>

namespace tb {

// j.dump(indent) with invalid UTF-8 escaped as above. Throws nothing but bad_alloc.
std::string dump_json(const nlohmann::json& j, int indent = -1);

}  // namespace tb
