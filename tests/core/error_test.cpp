#include "core/error.h"

#include <gtest/gtest.h>

namespace tb {
namespace {

TEST(Error, CheckEqCarriesBothValuesAndKeepsThePlaceApart) {
  try {
    TB_CHECK_EQ(5022, 5023, ShapeError, "vertex count");
    FAIL() << "no throw";
  } catch (const ShapeError& e) {
    EXPECT_STREQ(e.what(), "vertex count: expected 5023, got 5022");  // no "(file.cpp:NN)" for the user
    EXPECT_EQ(e.place().rfind("tests/core/error_test.cpp:", 0), 0u) << e.place();
  }
  try {
    TB_CHECK(false, InternalError, "broken invariant {}", 7);
    FAIL() << "no throw";
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "broken invariant 7");
    EXPECT_NE(e.place().find("error_test.cpp:"), std::string::npos);
  }
  EXPECT_EQ(ConfigError("x").place(), "");
}

TEST(Error, HierarchyIsRootedAtError) {
  EXPECT_THROW(TB_CHECK(false, FormatError, "x {}", 1), Error);
  EXPECT_THROW(TB_CHECK(false, DatasetError, "x"), Error);
  EXPECT_NO_THROW(TB_CHECK(true, ConfigError, "never"));
}

TEST(Error, RangeCheck) {
  EXPECT_THROW(TB_CHECK_RANGE(5, 0, 5, ShapeError, "id"), ShapeError);
  EXPECT_NO_THROW(TB_CHECK_RANGE(4, 0, 5, ShapeError, "id"));
  EXPECT_THROW(TB_CHECK_RANGE(-1, 0, 5, ShapeError, "id"), ShapeError);
}

TEST(Error, FormatErrorNamesFileAndPlace) {
  EXPECT_STREQ(format_error("a.npy", "byte 6", "expected version 1, 2 or 3").what(),
               "a.npy: byte 6: expected version 1, 2 or 3");
  EXPECT_STREQ(format_error("a.npy", "", "empty file").what(), "a.npy: empty file");
}

}  // namespace
}  // namespace tb
