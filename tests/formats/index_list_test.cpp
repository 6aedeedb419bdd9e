#include "datasets/formats/index_list.h"

#include <string>

#include <gtest/gtest.h>

#include "core/atomic_file.h"
#include "core/digest.h"
#include "core/error.h"
#include "datasets/formats/pickle.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

using ::tb::testing::TempDir;
using ::tb::testing::write_bytes;

TEST(IndexList, SeparatorsAndLines) {
  EXPECT_EQ(parse_index_list("0, 1,2\n3\n", "a.txt"), (std::vector<std::int64_t>{0, 1, 2, 3}));
  EXPECT_EQ(parse_index_list("[5, 7]\r\n", "a.txt"), (std::vector<std::int64_t>{5, 7}));
  EXPECT_EQ(parse_index_list("", "a.txt"), std::vector<std::int64_t>{});
  EXPECT_EQ(parse_float_mask("0.5\n1e-3\n0\n", "m.txt"), (std::vector<float>{0.5f, 1e-3f, 0.0f}));
}

void expect_list_error(const std::string& text, const std::string& needle, bool mask = false) {
  try {
    if (mask) parse_float_mask(text, "bad.txt");
    else parse_index_list(text, "bad.txt");
    ADD_FAILURE() << needle;
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.txt"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(IndexList, HostileText) {
  expect_list_error("1, 2\n3, x\n", "line 2");
  expect_list_error("1, -2", "outside");
  expect_list_error("99999999999999999999", "outside");
  expect_list_error("12abc", "expected a vertex id");
  expect_list_error("4294967296", "outside");
  expect_list_error("0.25\n0.5\n", "threshold");
  expect_list_error("1\n\xff\xfe\n", "line 2");
  expect_list_error("0.5\nnan\n", "finite", true);
  expect_list_error("0.5\n1e999\n", "finite", true);
}

TEST(IndexList, WriteRoundTripsAndSpecs) {
  TempDir dir;
  write_index_list(dir / "a.txt", {3, 1, 2});
  EXPECT_EQ(tb::read_file(dir / "a.txt"), "3, 1, 2\n");
  EXPECT_EQ(read_index_list(dir / "a.txt"), (std::vector<std::int64_t>{3, 1, 2}));
  write_bytes(dir / "b.txt", "2,9,9\n");
  write_bytes(dir / "m.txt", "0.0\n0.2\n0.1\n0.7\n");
  const VertexSet u = vertex_set_from_spec((dir / "a.txt").string() + "+" + (dir / "b.txt").string(), "lips");
  EXPECT_EQ(u.name(), "lips");
  EXPECT_EQ(u.ids(), (std::vector<std::int32_t>{1, 2, 3, 9}));
  EXPECT_EQ(u.duplicates(), 2u);
  const VertexSet m = vertex_set_from_spec((dir / "m.txt").string() + "@0.1", "mouth");
  EXPECT_EQ(m.ids(), (std::vector<std::int32_t>{1, 3}));  // strictly above 0.1
  EXPECT_THROW(vertex_set_from_spec((dir / "m.txt").string(), "m"), FormatError);  // a mask needs a threshold
  EXPECT_THROW(vertex_set_from_spec((dir / "m.txt").string() + "@x", "m"), ConfigError);
  EXPECT_THROW(vertex_set_from_spec((dir / "a.txt").string() + "+", "m"), ConfigError);
  EXPECT_THROW(vertex_set_from_spec("", "m"), ConfigError);
}

TEST(IndexList, PickledIdsAndKeys) {
  TempDir dir;
  PyValue list{PyList{PyValue{std::int64_t{4}}, PyValue{std::int64_t{2}}}};
  write_pickle(dir / "l.pkl", list);
  EXPECT_EQ(read_pickled_ids(dir / "l.pkl"), (std::vector<std::int64_t>{4, 2}));
  write_pickle_arrays(dir / "d.pkl", {{"lips", NdArray::from_vector<std::int64_t>({7, 5, 7}, {3})},
                                      {"w", NdArray::from_vector<float>({0.5f}, {1})}});
  EXPECT_EQ(read_pickled_ids(dir / "d.pkl", "lips"), (std::vector<std::int64_t>{7, 5, 7}));
  EXPECT_THROW(read_pickled_ids(dir / "d.pkl", "w"), FormatError);  // floats are not ids
  try {
    read_pickled_ids(dir / "d.pkl", "nose");
    ADD_FAILURE();
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("lips, w"), std::string::npos) << e.what();
  }
  const VertexSet s = vertex_set_from_spec((dir / "d.pkl").string() + ":lips+" + (dir / "l.pkl").string(), "x");
  EXPECT_EQ(s.ids(), (std::vector<std::int32_t>{2, 4, 5, 7}));
}

// A spec names files; what a run records is each file once, with its
// digest, never the spec's text opened as a path (which once failed every
// FILE.pkl:KEY and A+B on the command line).
TEST(IndexList, ASpecReportsTheDigestOfEveryFileItReadOnce) {
  TempDir dir;
  write_pickle_arrays(dir / "m.pkl", {{"forehead", NdArray::from_vector<std::int64_t>({1, 2}, {2})},
                                      {"eye_region", NdArray::from_vector<std::int64_t>({5}, {1})}});
  write_bytes(dir / "mask.txt", "0.0\n0.3\n");
  const std::string pkl = (dir / "m.pkl").string(), mask = (dir / "mask.txt").string();
  const auto parts = parse_vertex_set_spec(pkl + ":forehead+" + pkl + ":eye_region+" + mask + "@0.25", "upper_face");
  ASSERT_EQ(parts.size(), 3u);
  EXPECT_EQ(parts[0].file, pkl);
  EXPECT_EQ(parts[0].key, "forehead");
  EXPECT_EQ(parts[1].key, "eye_region");
  EXPECT_FALSE(parts[1].has_threshold);
  EXPECT_EQ(parts[2].file, mask);
  EXPECT_TRUE(parts[2].has_threshold);
  EXPECT_EQ(parts[2].threshold, 0.25f);
  FileDigests read;
  const VertexSet s = vertex_set_from_spec(pkl + ":forehead+" + pkl + ":eye_region+" + mask + "@0.25", "u", &read);
  EXPECT_EQ(s.ids(), (std::vector<std::int32_t>{1, 2, 5}));
  ASSERT_EQ(read.size(), 2u);  // m.pkl once
  EXPECT_EQ(read[0].path, pkl);
  EXPECT_EQ(read[0].xxh3, digest_file(dir / "m.pkl").xxh3);
  EXPECT_EQ(read[1].path, mask);
  EXPECT_EQ(read[1].bytes, 8u);
  // A file read as a spec part is a regular file: a device is refused before any read.
  try {
    vertex_set_from_spec("/dev/zero", "lips");
    ADD_FAILURE();
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("/dev/zero: is a character device"), std::string::npos) << e.what();
  }
}

// --- real files ---

TEST(IndexListAssets, BiwiAndFlameLists) {
  TB_ASSET_OR_SKIP(lve, "biwi/lve.txt");
  TB_ASSET_OR_SKIP(fdd, "biwi/fdd.txt");
  TB_ASSET_OR_SKIP(flve, "flame/facediffuser_lve.txt");
  TB_ASSET_OR_SKIP(ffdd, "flame/facediffuser_fdd.txt");
  EXPECT_EQ(read_index_list(lve).size(), 4996u);
  EXPECT_EQ(read_index_list(fdd).size(), 7784u);
  EXPECT_EQ(read_index_list(flve).size(), 428u);
  EXPECT_EQ(read_index_list(ffdd).size(), 1501u);
  const VertexSet s = vertex_set_from_spec(lve.string(), "lips");
  EXPECT_EQ(s.size(), 4996u);
  s.check_within(23370);
}

TEST(IndexListAssets, MultifaceMasks) {
  TB_ASSET_OR_SKIP(mouth, "multiface/weighted_mouth_mask.txt");
  TB_ASSET_OR_SKIP(forehead, "multiface/forehead_mask.txt");
  EXPECT_EQ(read_float_mask(mouth).size(), 6172u);
  const VertexSet lips = vertex_set_from_spec(mouth.string() + "@0.1", "lips");
  const VertexSet upper = vertex_set_from_spec(forehead.string() + "@0.4", "upper");
  EXPECT_FALSE(lips.empty());
  EXPECT_FALSE(upper.empty());
  EXPECT_LT(lips.ids().back(), 6172);
  EXPECT_LT(upper.ids().back(), 6172);
  EXPECT_LT(lips.size(), 6172u);
}

TEST(IndexListAssets, PickledFlameLipsAndBiwiLip) {
  TB_ASSET_OR_SKIP(masks, "flame/FLAME_masks.pkl");
  TB_ASSET_OR_SKIP(biwi_pkl, "biwi/BIWI_lip.pkl");
  TB_ASSET_OR_SKIP(lve, "biwi/lve.txt");
  const VertexSet lips = vertex_set_from_spec(masks.string() + ":lips", "lips");
  EXPECT_EQ(lips.size(), 250u);
  EXPECT_EQ(lips.duplicates(), 4u);
  EXPECT_EQ(read_pickled_ids(masks, "lips").size(), 254u);
  EXPECT_EQ(read_pickled_ids(biwi_pkl), read_index_list(lve));
  const VertexSet both = vertex_set_from_spec(masks.string() + ":forehead+" + masks.string() + ":lips", "both");
  EXPECT_EQ(both.size(), 250u + 133u);  // disjoint regions
}

}  // namespace
}  // namespace tb
