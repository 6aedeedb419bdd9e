#pragma once
// Triangle meshes from OBJ and PLY files (ascii and binary, float or double
// vertices, any integer index type), and a PLY writer.
//
// Polygons with more than three corners are fan-triangulated. OBJ faces may
// be "f v", "f v/vt", "f v/vt/vn" or "f v//vn", 1-based or negative
// (relative) indices.

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "core/digest.h"
#include "core/topology.h"

namespace tb {

struct Mesh {
  std::vector<float> positions;  // V x 3, row-major
  Topology topology;
  std::int64_t num_vertices() const { return static_cast<std::int64_t>(positions.size() / 3); }
};

// Dispatches on the extension (.ply, .obj; case-insensitive). Throws
// FormatError naming the file and what was wrong. Vertex indices in messages
// are as the file writes them: OBJ 1-based (or negative) with the line,
// "m.obj: line 7: face names vertex 5024, but the file has 5023 vertices
// (OBJ indices are 1-based)"; PLY 0-based with the face row and byte,
// "m.ply: face 3 (byte 812): face names vertex 5023, outside [0, 5023) (PLY
// indices are 0-based)".
Mesh read_mesh(const std::filesystem::path& path, FileDigest* digest = nullptr);
Mesh read_ply(const std::filesystem::path& path, FileDigest* digest = nullptr);
Mesh read_obj(const std::filesystem::path& path, FileDigest* digest = nullptr);
// The same from bytes in memory; `name` stands for the file in messages.
// Faces keep the file's order and corner order; vertex counts in a PLY header
// are checked against the bytes that follow before anything is allocated.
Mesh parse_ply(std::string_view bytes, const std::string& name);
Mesh parse_obj(std::string_view bytes, const std::string& name);

// Binary little-endian PLY: float xyz, optional uchar red/green/blue per
// vertex (colors_rgb: V x 3 or empty), uchar count + int32 indices. Atomic.
void write_ply(const std::filesystem::path& path, const std::vector<float>& positions_v3,
               const Topology& topology, const std::vector<std::uint8_t>& colors_rgb = {});
// "v x y z" and "f a b c" (1-based). Atomic.
void write_obj(const std::filesystem::path& path, const std::vector<float>& positions_v3,
               const Topology& topology);

}  // namespace tb
