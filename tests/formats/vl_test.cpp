#include "datasets/formats/vl.h"

#include <string>

#include <gtest/gtest.h>

#include "core/atomic_file.h"
#include "core/error.h"
#include "datasets/formats/inspect.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

using ::tb::testing::TempDir;

TEST(Vl, BothHeaderWidthsRoundTrip) {
  TempDir dir;
  const std::vector<float> pos = {0.5f, -1.0f, 2.0f, 3.25f, 4.0f, -5.5f};
  write_vl(dir / "a32.vl", pos);
  write_vl(dir / "a64.vl", pos, true);
  EXPECT_EQ(std::filesystem::file_size(dir / "a32.vl"), 4u + 24u);
  EXPECT_EQ(std::filesystem::file_size(dir / "a64.vl"), 8u + 24u);
  EXPECT_EQ(read_vl(dir / "a32.vl"), pos);
  EXPECT_EQ(read_vl(dir / "a64.vl"), pos);
  EXPECT_EQ(inspect_vl(dir / "a64.vl"), nlohmann::json::parse(R"({"format":"vl","vertices":2,"bbox":[[0.5,-1.0,-5.5],[3.25,4.0,2.0]]})"));
}

TEST(Vl, HandMadeBytes) {
  // uint32 header 1, then (1, 2, 3) as float32 little-endian.
  const std::string one = std::string("\x01\x00\x00\x00", 4) + std::string("\x00\x00\x80\x3f\x00\x00\x00\x40\x00\x00\x40\x40", 12);
  EXPECT_EQ(parse_vl(one, "one.vl"), (std::vector<float>{1, 2, 3}));
  const std::string one64 = std::string("\x01\x00\x00\x00\x00\x00\x00\x00", 8) + one.substr(4);
  EXPECT_EQ(parse_vl(one64, "one64.vl"), (std::vector<float>{1, 2, 3}));
  EXPECT_EQ(parse_vl(std::string(4, '\0'), "empty.vl"), std::vector<float>{});
}

void expect_vl_error(const std::string& bytes, const std::string& needle) {
  try {
    parse_vl(bytes, "bad.vl");
    ADD_FAILURE() << needle;
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.vl"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

// Files written by Python's struct (tests/fixtures/make_format_seeds.py).
TEST(Vl, PythonWrittenFixtures) {
  EXPECT_EQ(read_vl(::tb::testing::fixture("vl/header_u32.vl")), (std::vector<float>{0, 1, 2, 3, 4, 5, 6, 7, 8}));
  EXPECT_EQ(read_vl(::tb::testing::fixture("vl/header_u64.vl")), (std::vector<float>{0, 1, 2, 3, 4, 5}));
}

TEST(Vl, HostileFiles) {
  expect_vl_error("", "neither");
  expect_vl_error(std::string(21, '\0'), "neither");
  // Right size for a uint32 header, but it claims 10^9 vertices.
  expect_vl_error(std::string("\x00\xca\x9a\x3b", 4) + std::string(12, '\0'), "says 1000000000 vertices");
  // A NaN coordinate.
  expect_vl_error(std::string("\x01\x00\x00\x00", 4) + std::string("\x00\x00\xc0\x7f", 4) + std::string(8, '\0'), "non-finite");
  EXPECT_THROW(read_vl("/nonexistent/x.vl"), IoError);
}

}  // namespace
}  // namespace tb
