#include "model/phones.h"

#include <set>
#include <string>

#include <gtest/gtest.h>

#include "core/error.h"
#include "speech/g2p.h"

namespace tb {
namespace {

TEST(Phones, VocabularyIsPaddingSilenceThenConsonantsAndThreeStressesPerVowel) {
  int vowels = 0, consonants = 0;
  for (const std::string& p : arpabet_phones()) (is_arpabet_vowel(p) ? vowels : consonants) += 1;
  EXPECT_EQ(vowels, 15);
  EXPECT_EQ(consonants, 24);
  EXPECT_EQ(phone_vocabulary_size(), 71);
  EXPECT_EQ(phone_vocabulary_size(), 2 + consonants + 3 * vowels);
  const auto& labels = phone_labels();
  ASSERT_EQ(static_cast<int>(labels.size()), phone_vocabulary_size());
  EXPECT_EQ(labels[0], "<pad>");
  EXPECT_EQ(labels[1], "<sil>");
  EXPECT_EQ(labels[2], "AA0");
  EXPECT_EQ(labels[3], "AA1");
  EXPECT_EQ(labels[4], "AA2");
  EXPECT_EQ(labels[5], "AE0");
  // AA AE AH AO AW AY (18 ids), then B.
  EXPECT_EQ(labels[20], "B");
  EXPECT_EQ(labels[21], "CH");
  EXPECT_EQ(labels[70], "ZH");
  EXPECT_EQ(std::set<std::string>(labels.begin(), labels.end()).size(), labels.size());
}

TEST(Phones, IdsAndLabelsRoundTrip) {
  for (int id = 0; id < phone_vocabulary_size(); ++id) {
    EXPECT_EQ(phone_id(phone_label(id)), id) << phone_label(id);
  }
  EXPECT_EQ(phone_label(3), "AA1");
  EXPECT_EQ(phone_label(phone_id("b")), "B");
}

TEST(Phones, LabelsAreCaseInsensitiveAndUnstressedVowelsTakeStressOne) {
  EXPECT_EQ(phone_id("aa1"), phone_id("AA1"));
  EXPECT_EQ(phone_id("Ae2"), 7);
  EXPECT_EQ(phone_id("AA"), 3);
  EXPECT_EQ(phone_id("aa"), 3);
  EXPECT_EQ(phone_id("iy"), phone_id("IY1"));
  EXPECT_EQ(phone_id("zh"), 70);
  EXPECT_EQ(phone_id("<PAD>"), kPadPhoneId);
}

TEST(Phones, EverySilenceLabelIsTheSilenceId) {
  for (const char* s : {"", "sil", "SIL", "sp", "spn", "<eps>", "<sil>", "<unk>", " sil "}) {
    EXPECT_EQ(phone_id(s), kSilencePhoneId) << '"' << s << '"';
  }
}

TEST(Phones, UnknownLabelsAreConfigErrorsNamingTheClosest) {
  for (const char* bad : {"XX", "AH3", "B1", "\xC9\x99", "AA1 ", "AA11", "1"}) {
    EXPECT_THROW(phone_id(bad), ConfigError) << bad;
  }
  try {
    phone_id("AH3");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_STREQ(e.what(), "phone label \"AH3\" is not an ARPABET phone (closest: AH0, AH1, AH2)");
  }
  try {
    phone_id("shh");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("\"shh\""), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("(closest: HH, SH, AH0)"), std::string::npos) << e.what();
  }
}

TEST(Phones, IdsOutsideTheVocabularyAreShapeErrors) {
  EXPECT_THROW(phone_label(-1), ShapeError);
  EXPECT_THROW(phone_label(phone_vocabulary_size()), ShapeError);
  try {
    phone_label(71);
    FAIL();
  } catch (const ShapeError& e) {
    EXPECT_STREQ(e.what(), "phone id: 71 is outside [0, 71)");
  }
}

}  // namespace
}  // namespace tb
