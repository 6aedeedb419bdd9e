#pragma once
// BIWI's .vl vertex files: a vertex count header, then count x 3 float32
// (x, y, z). The header is a uint32 in some releases and a uint64 in others;
// the reader tells them apart by the file size (4 + 12 n or 8 + 12 n bytes).

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "core/digest.h"

namespace tb {

// V x 3 positions, row-major. Throws FormatError naming the file when the
// size matches neither header width.
// A non-finite coordinate is a FormatError too.
// Example: 4 + 12 bytes with header 1 is one vertex; 8 + 12 bytes with a
// uint64 header 1 is one vertex; 20 bytes is neither.
std::vector<float> read_vl(const std::filesystem::path& path, FileDigest* digest = nullptr);
// The same from bytes in memory; `name` stands for the file in messages.
std::vector<float> parse_vl(std::string_view bytes, const std::string& name);
// Writes the uint32 header form, or the uint64 one (atomic); used by tests and the synthetic corpus.
void write_vl(const std::filesystem::path& path, const std::vector<float>& positions_v3, bool uint64_header = false);

}  // namespace tb
