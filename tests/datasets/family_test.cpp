// The family table: every layer's per-family facts (datasets/family.h).
#include "datasets/family.h"

#include <gtest/gtest.h>

#include "core/error.h"

namespace tb {
namespace {

TEST(Family, LayoutsMapToTheirFamily) {
  EXPECT_EQ(family_of_layout("vocaset-original")->name, "vocaset");
  EXPECT_EQ(family_of_layout("biwi-raw")->name, "biwi");
  EXPECT_EQ(family_of_layout("esd"), nullptr);
  EXPECT_EQ(family_of_layout("BIWI"), nullptr);  // names are exact
  EXPECT_EQ(find_family("biwi").paper_name, "BIWI");
  EXPECT_EQ(find_family("vocaset").paper_name, "VOCAset");
  EXPECT_THROW(find_family("voca"), ConfigError);
}

TEST(Family, NamesAreTheProcessedLayouts) {
  EXPECT_TRUE(is_family_name("vocaset"));
  EXPECT_TRUE(is_family_name("biwi"));
  EXPECT_FALSE(is_family_name("biwi-raw"));
  EXPECT_FALSE(is_family_name(""));
  EXPECT_EQ(family_names_or(), "vocaset or biwi");
  for (const DatasetFamily& f : dataset_families()) {
    ASSERT_FALSE(f.layouts.empty());
    EXPECT_EQ(f.layouts.front(), f.name);
  }
}

TEST(Family, MaskLevelsAreThePapers) {
  const std::vector<double> otherwise = {7.0};
  EXPECT_EQ(family_mask_levels("vocaset", otherwise), (std::vector<double>{0.5, 1.5}));
  EXPECT_EQ(family_mask_levels("biwi-raw", otherwise), (std::vector<double>{0.5, 1, 2, 4}));
  EXPECT_EQ(family_mask_levels("ljspeech", otherwise), otherwise);
  EXPECT_EQ(family_mask_levels("", otherwise), otherwise);
}

}  // namespace
}  // namespace tb
