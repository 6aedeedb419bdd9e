#include "datasets/formats/mesh.h"

#include <cmath>
#include <cstring>
#include <string>

#include <gtest/gtest.h>
#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>

#include "core/atomic_file.h"
#include "core/error.h"
#include "core/landmarks.h"
#include "datasets/formats/inspect.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

using ::tb::testing::TempDir;
using ::tb::testing::write_bytes;

// A unit square of two triangles.
const char* kAsciiSquare =
    "ply\nformat ascii 1.0\ncomment hand-made\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
    "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
    "0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n";

TEST(Mesh, AsciiPlyQuadIsFanTriangulated) {
  const Mesh m = parse_ply(kAsciiSquare, "square.ply");
  EXPECT_EQ(m.num_vertices(), 4);
  ASSERT_EQ(m.topology.num_faces(), 2);
  EXPECT_EQ(m.topology.faces()[0], (Topology::Face{0, 1, 2}));
  EXPECT_EQ(m.topology.faces()[1], (Topology::Face{0, 2, 3}));
  EXPECT_FLOAT_EQ(m.positions[2 * 3 + 1], 1.0f);
}

std::string be32(std::uint32_t v) {
  return std::string{static_cast<char>(v >> 24), static_cast<char>(v >> 16), static_cast<char>(v >> 8), static_cast<char>(v)};
}

TEST(Mesh, BinaryBigEndianWithUnknownPropertiesAndElements) {
  // Vertices: double x, uchar flag (unknown), float y, float z; an unknown
  // "edge" element; faces: ushort count, uint indices, plus a float quality.
  std::string s =
      "ply\r\nformat binary_big_endian 1.0\r\nelement vertex 3\r\nproperty double x\r\nproperty uchar flag\r\n"
      "property float y\r\nproperty float z\r\nelement edge 1\r\nproperty int a\r\nproperty int b\r\n"
      "element face 1\r\nproperty list ushort uint vertex_indices\r\nproperty float quality\r\nend_header\r\n";
  auto put_double = [&](double d) {
    std::uint64_t u;
    std::memcpy(&u, &d, 8);
    for (int i = 7; i >= 0; --i) s.push_back(static_cast<char>(u >> (8 * i)));
  };
  auto put_float = [&](float f) {
    std::uint32_t u;
    std::memcpy(&u, &f, 4);
    s += be32(u);
  };
  for (int i = 0; i < 3; ++i) {
    put_double(i + 0.5);
    s.push_back('\x07');
    put_float(10.0f * i);
    put_float(-1.0f);
  }
  s += be32(0) + be32(1);
  s += std::string("\x00\x03", 2) + be32(2) + be32(0) + be32(1);
  put_float(0.25f);
  const Mesh m = parse_ply(s, "be.ply");
  ASSERT_EQ(m.num_vertices(), 3);
  EXPECT_EQ(m.positions, (std::vector<float>{0.5f, 0, -1, 1.5f, 10, -1, 2.5f, 20, -1}));
  ASSERT_EQ(m.topology.num_faces(), 1);
  EXPECT_EQ(m.topology.faces()[0], (Topology::Face{2, 0, 1}));  // corner order kept
}

TEST(Mesh, ObjFaceForms) {
  const char* obj =
      "# comment\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\n"
      "f 1 2 3\nf 1/1 3/1 4/1\nf 1/1/1 2/1/1 3/1/1\nf 1//1 3//1 4//1\nf -4 -3 -2 -1\n";
  const Mesh m = parse_obj(obj, "forms.obj");
  EXPECT_EQ(m.num_vertices(), 4);
  ASSERT_EQ(m.topology.num_faces(), 6);
  EXPECT_EQ(m.topology.faces()[1], (Topology::Face{0, 2, 3}));
  EXPECT_EQ(m.topology.faces()[4], (Topology::Face{0, 1, 2}));
  EXPECT_EQ(m.topology.faces()[5], (Topology::Face{0, 2, 3}));
}

TEST(Mesh, WritePlyRoundTripsWithAndWithoutColours) {
  TempDir dir;
  const std::vector<float> pos = {0.125f, -2.5f, 3e-7f, 1, 0, 0, 0, 1, 0, 1, 1, 1};
  const Topology topo(4, {{0, 1, 2}, {1, 3, 2}});
  write_ply(dir / "a.ply", pos, topo);
  const Mesh a = read_mesh(dir / "a.ply");
  EXPECT_EQ(a.positions, pos);
  EXPECT_EQ(a.topology, topo);
  write_ply(dir / "c.PLY", pos, topo, {255, 0, 0, 0, 255, 0, 0, 0, 255, 9, 9, 9});
  const Mesh c = read_mesh(dir / "c.PLY");
  EXPECT_EQ(c.positions, pos);
  EXPECT_EQ(c.topology, topo);
  EXPECT_NE(tb::read_file(dir / "c.PLY").find("property uchar red"), std::string::npos);
  EXPECT_THROW(write_ply(dir / "bad.ply", pos, topo, {1, 2, 3}), ShapeError);
}

TEST(Mesh, WriteObjRoundTrips) {
  TempDir dir;
  const std::vector<float> pos = {0.1f, 0.2f, 0.3f, 1e-9f, -7.25f, 0, 3, 2, 1};
  const Topology topo(3, {{2, 0, 1}});
  write_obj(dir / "a.obj", pos, topo);
  const Mesh a = read_mesh(dir / "a.obj");
  EXPECT_EQ(a.positions, pos);
  EXPECT_EQ(a.topology, topo);
}

TEST(Mesh, InspectJson) {
  TempDir dir;
  write_ply(dir / "a.ply", {0, 0, 0, 2, -1, 0, 0, 1, 5}, Topology(3, {{0, 1, 2}}));
  const auto j = inspect_mesh(dir / "a.ply");
  EXPECT_EQ(j["format"], "ply");
  EXPECT_EQ(j["vertices"], 3);
  EXPECT_EQ(j["faces"], 1);
  EXPECT_EQ(j["bbox"], nlohmann::json::parse("[[0,-1,0],[2,1,5]]"));
}

void expect_format_error(const std::string& bytes, const std::string& needle, bool obj = false) {
  try {
    if (obj) parse_obj(bytes, "bad.mesh");
    else parse_ply(bytes, "bad.mesh");
    ADD_FAILURE() << "no FormatError for: " << needle;
  } catch (const FormatError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("bad.mesh"), std::string::npos) << what;
    EXPECT_NE(what.find(needle), std::string::npos) << what;
  }
}

TEST(Mesh, HostilePly) {
  const std::string head = "ply\nformat binary_little_endian 1.0\nelement vertex ";
  const std::string props = "\nproperty float x\nproperty float y\nproperty float z\n";
  // 10^12 vertices in a tiny file: refused before allocating.
  expect_format_error(head + "1000000000000" + props + "end_header\n", "need at least");
  expect_format_error("plx\n", "magic");
  expect_format_error(head + "1" + props, "end_header");
  expect_format_error(head + "1" + props + "end_header\n" + std::string(11, '\0'), "need at least");
  // Faces: a list longer than the file, an index out of range, a repeated corner.
  const std::string faces = "element face 1\nproperty list uchar int vertex_indices\nend_header\n";
  const std::string verts(36, '\0');
  expect_format_error(head + "3" + props + faces + verts + std::string("\xff\x00\x00\x00\x00", 5), "runs past");
  std::string f = std::string("\x03", 1) + std::string("\x00\x00\x00\x00\x01\x00\x00\x00\x09\x00\x00\x00", 12);
  // PLY indices are 0-based, and so are the messages (face row 0, vertex 9 of 0..2).
  expect_format_error(head + "3" + props + faces + verts + f, "face 0 (byte ");
  expect_format_error(head + "3" + props + faces + verts + f, "face names vertex 9, outside [0, 3) (PLY indices are 0-based)");
  f = std::string("\x03", 1) + std::string("\x00\x00\x00\x00\x01\x00\x00\x00\x01\x00\x00\x00", 12);
  expect_format_error(head + "3" + props + faces + verts + f, "face repeats a vertex (0, 1, 1)");
  expect_format_error("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 zz\n",
                      "expected a number");
  expect_format_error("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 1e300\n",
                      "finite");
  expect_format_error("ply\nformat ascii 1.0\nelement vertex 1\nproperty fancy x\nend_header\n", "unknown property type");
  expect_format_error("v 0 0 0\nv 1 0 0\nf 1 2 3\n", "line 3: face names vertex 3, but the file has 2 vertices", true);
  expect_format_error("v 0 0 0\nf 1 0 1\n", "expected a vertex index", true);
  expect_format_error("v 0 0\n", "expected 'v x y z'", true);
}

// OBJ indices are 1-based (or negative, counted back from the last vertex
// read): messages show them as the file writes them, with the line.
TEST(Mesh, ObjIndicesInMessagesAreAsWritten) {
  const std::string tri = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
  expect_format_error(tri + "f 1 2 3\nf 1 2 4\n", "line 5: face names vertex 4, but the file has 3 vertices (OBJ indices are 1-based)", true);
  expect_format_error(tri + "f 1/1/1 2/1/1 7/1/1\n", "line 4: face names vertex 7, but the file has 3 vertices", true);
  expect_format_error(tri + "f -1 -2 -4\n",
                      "line 4: face names vertex -4 (counted back from the last vertex), but only 3 vertices come before this line", true);
  // -4 is fine once a fourth vertex precedes it; 3 vertices after the face still count.
  EXPECT_EQ(parse_obj(tri + "v 1 1 0\nf -1 -2 -4\n", "ok.obj").topology.faces()[0], (Topology::Face{3, 2, 0}));
  EXPECT_EQ(parse_obj("f 1 2 3\n" + tri, "ok.obj").topology.faces()[0], (Topology::Face{0, 1, 2}));
  expect_format_error(tri + "f 1 2 1\n", "line 4: face repeats a vertex (1, 2, 1)", true);
  expect_format_error(tri + "f -1 -2 -1\n", "line 4: face repeats a vertex (-1, -2, -1)", true);
  expect_format_error(tri + "v 1 1 0\nf 1 2 3 3\n", "line 5: face repeats a vertex (1, 3, 3)", true);  // fan's 2nd triangle
  // The FLAME size: line 5024 names vertex 5024 of 5023.
  std::string flame;
  for (int k = 0; k < 5023; ++k) flame += "v 0 0 0\n";
  expect_format_error(flame + "f 5021 5022 5024\n", "line 5024: face names vertex 5024, but the file has 5023 vertices", true);
}

// Files written by Python's struct (tests/fixtures/make_format_seeds.py).
TEST(Mesh, PythonWrittenFixturesAgree) {
  const Topology quad(4, {{0, 1, 2}, {0, 2, 3}});
  for (const char* f : {"mesh/bin_le_float_int.ply", "mesh/bin_le_double_u16.ply", "mesh/bin_be_float_uint.ply",
                        "mesh/square_ascii.ply"}) {
    const Mesh m = read_mesh(::tb::testing::fixture(f));
    EXPECT_EQ(m.topology, quad) << f;
    EXPECT_EQ(m.positions, (std::vector<float>{0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0})) << f;
  }
  EXPECT_EQ(read_mesh(::tb::testing::fixture("mesh/forms.obj")).topology.num_faces(), 5);
}

// --- real files (../shared/assets) ---

// Our faces against OpenMesh's, up to the rotation of each face's corners
// (OpenMesh starts each face at its halfedge).
void expect_same_as_openmesh(const std::filesystem::path& path, const Mesh& ours) {
  OpenMesh::TriMesh_ArrayKernelT<> om;
  OpenMesh::IO::Options opt;
  ASSERT_TRUE(OpenMesh::IO::read_mesh(om, path.string(), opt));
  ASSERT_EQ(static_cast<std::int64_t>(om.n_vertices()), ours.num_vertices());
  ASSERT_EQ(static_cast<std::int64_t>(om.n_faces()), ours.topology.num_faces());
  int mismatched = 0;
  for (std::size_t f = 0; f < om.n_faces(); ++f) {
    std::vector<int> c;
    for (auto v : om.fv_range(om.face_handle(static_cast<int>(f)))) c.push_back(v.idx());
    const auto& mine = ours.topology.faces()[f];
    bool same = false;
    for (int r = 0; r < 3; ++r) same |= c[0] == mine[r] && c[1] == mine[(r + 1) % 3] && c[2] == mine[(r + 2) % 3];
    mismatched += !same;
  }
  EXPECT_EQ(mismatched, 0);
  for (std::size_t v = 0; v < om.n_vertices(); v += 997) {
    const auto p = om.point(om.vertex_handle(static_cast<int>(v)));
    EXPECT_FLOAT_EQ(p[0], ours.positions[v * 3]);
  }
}

TEST(MeshAssets, BiwiCodetalkerAndFaceformerAgree) {
  TB_ASSET_OR_SKIP(codetalker, "biwi/BIWI_codetalker.ply");
  TB_ASSET_OR_SKIP(faceformer, "biwi/BIWI_faceformer.ply");
  const Mesh a = read_mesh(codetalker);  // double xyz, uint8 + uint16 faces
  const Mesh b = read_mesh(faceformer);  // float xyz, uchar + int32 faces
  EXPECT_EQ(a.num_vertices(), 23370);
  EXPECT_EQ(a.topology.num_faces(), 46068);
  EXPECT_EQ(b.num_vertices(), 23370);
  EXPECT_EQ(b.topology.num_faces(), 46068);
  EXPECT_EQ(a.topology.faces(), b.topology.faces());
  EXPECT_NE(a.positions, b.positions);  // another normalisation
  expect_same_as_openmesh(codetalker, a);
}

TEST(MeshAssets, FlamePlyAndObjAgree) {
  TB_ASSET_OR_SKIP(ply, "flame/FLAME_sample.ply");
  TB_ASSET_OR_SKIP(obj, "flame/head_template.obj");
  const Mesh a = read_mesh(ply);
  const Mesh b = read_mesh(obj);
  EXPECT_EQ(a.num_vertices(), 5023);
  EXPECT_EQ(a.topology.num_faces(), 9976);
  EXPECT_EQ(b.num_vertices(), 5023);
  EXPECT_EQ(b.topology.num_faces(), 9976);
  EXPECT_EQ(a.topology.faces(), b.topology.faces());
  // The OBJ's first face is "f 4/1 2/2 1/3".
  EXPECT_EQ(b.topology.faces()[0], (Topology::Face{3, 1, 0}));
  expect_same_as_openmesh(ply, a);
  const auto j = inspect_mesh(obj);
  EXPECT_EQ(j["format"], "obj");
  EXPECT_EQ(j["faces"], 9976);
}

TEST(MeshAssets, FlameInnerLipLandmarksAbout1point25mmApart) {
  TB_ASSET_OR_SKIP(ply, "flame/FLAME_sample.ply");
  TB_ASSET_OR_SKIP(lmk, "flame/landmark_embedding_68.txt");
  const Mesh m = read_ply(ply);
  const auto emb = LandmarkEmbedding::read_text(lmk);
  ASSERT_EQ(emb.size(), 68u);
  emb.check_within(m.num_vertices());
  const Eigen::Vector3f a = emb.apply_frame(m.positions.data(), 62);
  const Eigen::Vector3f b = emb.apply_frame(m.positions.data(), 66);
  const double gap_mm = (a - b).norm() * 1000.0;
  EXPECT_NEAR(gap_mm, 1.25, 0.1);
}

}  // namespace
}  // namespace tb
