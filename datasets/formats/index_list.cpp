#include "datasets/formats/index_list.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <limits>
#include <string>
#include <string_view>

#include "core/atomic_file.h"
#include "core/error.h"
#include "core/input_file.h"
#include "datasets/formats/pickle.h"
#include "datasets/formats/text_tokens.h"

namespace tb {

namespace {

// Calls fn(token, line) for each token: commas, square brackets and
// whitespace separate them (so a pair of [ ] around the list is allowed).
template <typename Fn>
void for_each_token(std::string_view text, const std::string& name, Fn&& fn) {
  TextTokens tokens(text, name, ",[]");
  while (const auto t = tokens.next()) fn(t->text, t->line);
}

std::string shown(std::string_view token) {
  std::string s(token.substr(0, 32));
  for (char& c : s) {
    if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) >= 0x7F) c = '?';
  }
  return s;
}

bool ends_with_ci(std::string_view s, std::string_view suffix) {
  if (s.size() < suffix.size()) return false;
  for (std::size_t i = 0; i < suffix.size(); ++i) {
    if (std::tolower(static_cast<unsigned char>(s[s.size() - suffix.size() + i])) != suffix[i]) return false;
  }
  return true;
}

void check_id(std::int64_t id, const std::string& name, const std::string& where) {
  if (id < 0 || id > std::numeric_limits<std::int32_t>::max()) {
    throw format_error(name, where, fmt::format("vertex id {} is outside [0, 2^31)", id));
  }
}

std::vector<std::int64_t> ids_from(const PyValue& v, const std::string& name) {
  std::vector<std::int64_t> out;
  if (v.is_array()) {
    const NdArray& a = v.array();
    if (a.dtype.size() < 2 || (a.dtype[1] != 'i' && a.dtype[1] != 'u')) {
      throw format_error(name, "", fmt::format("expected an integer array of ids, got dtype {}", a.dtype));
    }
    if (a.shape.size() > 1) throw format_error(name, "", fmt::format("expected a 1-d array of ids, got {} dimensions", a.shape.size()));
    out = a.to_vector<std::int64_t>();
  } else if (v.is_list() || v.is_tuple()) {
    const auto& items = v.is_list() ? v.list() : std::get<PyTuple>(v.v).items;
    out.reserve(items.size());
    for (std::size_t i = 0; i < items.size(); ++i) {
      if (!items[i].is_int()) throw format_error(name, fmt::format("item {}", i), fmt::format("expected an int id, got a {}", items[i].type_name()));
      out.push_back(items[i].integer());
    }
  } else {
    throw format_error(name, "", fmt::format("expected a list or array of ids, got a {}", v.type_name()));
  }
  for (std::size_t i = 0; i < out.size(); ++i) check_id(out[i], name, fmt::format("item {}", i));
  return out;
}

}  // namespace

std::vector<std::int64_t> parse_index_list(std::string_view text, const std::string& name) {
  std::vector<std::int64_t> ids;
  for_each_token(text, name, [&](std::string_view token, std::size_t line) {
    std::int64_t v = 0;
    auto r = std::from_chars(token.data(), token.data() + token.size(), v);
    if (r.ec == std::errc::result_out_of_range && r.ptr == token.data() + token.size()) {
      throw format_error(name, fmt::format("line {}", line), fmt::format("vertex id {} is outside [0, 2^31)", shown(token)));
    }
    if (r.ec != std::errc() || r.ptr != token.data() + token.size()) {
      double d = 0;
      auto rd = std::from_chars(token.data(), token.data() + token.size(), d);
      const bool is_float = rd.ec == std::errc() && rd.ptr == token.data() + token.size();
      throw format_error(name, fmt::format("line {}", line),
                         is_float ? fmt::format("'{}' is not a vertex id (a float mask? select with a threshold: {}@0.1)", shown(token), name)
                                  : fmt::format("expected a vertex id, got '{}'", shown(token)));
    }
    check_id(v, name, fmt::format("line {}", line));
    ids.push_back(v);
  });
  return ids;
}

std::vector<float> parse_float_mask(std::string_view text, const std::string& name) {
  std::vector<float> mask;
  for_each_token(text, name, [&](std::string_view token, std::size_t line) {
    double v = 0;
    auto r = std::from_chars(token.data(), token.data() + token.size(), v);
    if (r.ec != std::errc() || r.ptr != token.data() + token.size() || !std::isfinite(v)) {
      throw format_error(name, fmt::format("line {}", line), fmt::format("expected a finite mask value, got '{}'", shown(token)));
    }
    mask.push_back(static_cast<float>(v));
  });
  return mask;
}

std::vector<std::int64_t> read_index_list(const std::filesystem::path& path, FileDigest* digest) {
  return parse_index_list(read_input_text(path, kMaxTextInputBytes, digest), path.string());
}

std::vector<float> read_float_mask(const std::filesystem::path& path, FileDigest* digest) {
  return parse_float_mask(read_input_text(path, kMaxTextInputBytes, digest), path.string());
}

std::vector<std::int64_t> read_pickled_ids(const std::filesystem::path& path, const std::string& key,
                                           FileDigest* digest) {
  const Pickle p = read_pickle(path, digest);
  const std::string name = path.string();
  if (key.empty()) return ids_from(p.value, name);
  if (!p.value.is_dict()) throw format_error(name, "", fmt::format("expected a dict to take key '{}' from, got a {}", key, p.value.type_name()));
  const PyValue* v = p.value.find(key);
  if (v == nullptr) {
    std::string keys;
    for (const auto& [k, unused] : p.value.dict()) {
      (void)unused;
      std::string ks;
      try {
        ks = k.key_string();
      } catch (const FormatError&) {
        ks.push_back('?');  // (assigning "?" trips GCC 12's false -Wrestrict)
      }
      if (!keys.empty()) keys += ", ";
      keys += ks;
    }
    throw format_error(name, "", fmt::format("no key '{}' (keys: {})", key, keys));
  }
  return ids_from(*v, name + ":" + key);
}

std::vector<VertexSetSpecPart> parse_vertex_set_spec(const std::string& spec, const std::string& name) {
  if (spec.empty()) throw ConfigError(fmt::format("{}: an empty vertex-set spec", name));
  std::vector<VertexSetSpecPart> parts;
  std::size_t start = 0;
  while (start <= spec.size()) {
    std::size_t plus = spec.find('+', start);
    if (plus == std::string::npos) plus = spec.size();
    std::string part = spec.substr(start, plus - start);
    start = plus + 1;
    if (part.empty()) throw ConfigError(fmt::format("{}: an empty part in vertex-set spec '{}'", name, spec));
    VertexSetSpecPart out;
    // "FILE.pkl:KEY" or "FILE.pkl"
    const std::size_t colon = part.rfind(':');
    if (colon != std::string::npos && ends_with_ci(std::string_view(part).substr(0, colon), ".pkl")) {
      out.key = part.substr(colon + 1);
      part.resize(colon);
      if (out.key.empty()) throw ConfigError(fmt::format("{}: an empty key in '{}'", name, spec));
    }
    if (!ends_with_ci(part, ".pkl")) {
      // "FILE@THRESHOLD": a float mask, strictly above the threshold.
      const std::size_t at = part.rfind('@');
      if (at != std::string::npos) {
        const std::string t = part.substr(at + 1);
        double threshold = 0;
        auto r = std::from_chars(t.data(), t.data() + t.size(), threshold);
        if (t.empty() || r.ec != std::errc() || r.ptr != t.data() + t.size() || !std::isfinite(threshold)) {
          throw ConfigError(fmt::format("{}: bad mask threshold '{}' in '{}' (expected FILE@0.1)", name, t, spec));
        }
        part.resize(at);
        out.has_threshold = true;
        // Compared as float, as VertexSet::from_mask does (0.1f > 0.1 in double).
        out.threshold = static_cast<float>(threshold);
      }
    }
    out.file = part;
    parts.push_back(std::move(out));
  }
  return parts;
}

VertexSet vertex_set_from_spec(const std::string& spec, const std::string& name, FileDigests* read) {
  std::vector<std::int64_t> all;
  for (const VertexSetSpecPart& part : parse_vertex_set_spec(spec, name)) {
    FileDigest d;
    if (ends_with_ci(part.file.string(), ".pkl")) {
      const auto ids = read_pickled_ids(part.file, part.key, &d);
      all.insert(all.end(), ids.begin(), ids.end());
    } else if (part.has_threshold) {
      const auto mask = read_float_mask(part.file, &d);
      for (std::size_t i = 0; i < mask.size(); ++i) {
        if (mask[i] > part.threshold) all.push_back(static_cast<std::int64_t>(i));
      }
    } else {
      const auto ids = read_index_list(part.file, &d);
      all.insert(all.end(), ids.begin(), ids.end());
    }
    if (read != nullptr && std::none_of(read->begin(), read->end(),
                                        [&](const FileDigest& x) { return x.path == d.path; })) {
      read->push_back(d);
    }
  }
  return VertexSet::from_ids(name, all);
}

void write_index_list(const std::filesystem::path& path, const std::vector<std::int32_t>& ids) {
  std::string out;
  out.reserve(ids.size() * 7 + 1);
  for (std::size_t i = 0; i < ids.size(); ++i) {
    if (i > 0) out += ", ";
    out += std::to_string(ids[i]);
  }
  out.push_back('\n');
  write_file_atomic(path, out);
}

}  // namespace tb
