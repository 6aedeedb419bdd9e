#include "datasets/formats/zip.h"

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "core/atomic_file.h"
#include "core/error.h"
#include "tests/formats/format_error_of.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

using ::tb::testing::fixture;
using ::tb::testing::format_error_of;

std::string zip_le(std::uint64_t v, int n) {
  std::string out;
  for (int k = 0; k < n; ++k) out += static_cast<char>((v >> (8 * k)) & 0xFF);
  return out;
}

struct Entry {
  std::string name;
  std::string data;
  std::uint16_t method = 0;  // the data are stored as given whatever the method says
  std::uint16_t flags = 0;
  std::uint32_t crc = 0;     // used when `own_crc`
  bool own_crc = false;
};

// A zip archive laid out as Python's zipfile writes one (CRC and sizes in the
// local headers), with `comment` after the end record.
std::string zip_test_archive(const std::vector<Entry>& entries, const std::string& comment = "") {
  std::string out, cd;
  for (const Entry& e : entries) {
    const std::uint32_t crc = e.own_crc ? e.crc : zip_crc32(e.data);
    const std::string sizes = zip_le(crc, 4) + zip_le(e.data.size(), 4) + zip_le(e.data.size(), 4);
    const std::size_t at = out.size();
    out += "PK\x03\x04" + zip_le(20, 2) + zip_le(e.flags, 2) + zip_le(e.method, 2) + zip_le(0, 4) + sizes + zip_le(e.name.size(), 2) +
           zip_le(0, 2) + e.name + e.data;
    cd += "PK\x01\x02" + zip_le(20, 2) + zip_le(20, 2) + zip_le(e.flags, 2) + zip_le(e.method, 2) + zip_le(0, 4) + sizes +
          zip_le(e.name.size(), 2) + zip_le(0, 2) + zip_le(0, 2) + zip_le(0, 2) + zip_le(0, 2) + zip_le(0, 4) + zip_le(at, 4) + e.name;
  }
  const std::size_t cd_at = out.size();
  out += cd;
  out += "PK\x05\x06" + zip_le(0, 2) + zip_le(0, 2) + zip_le(entries.size(), 2) + zip_le(entries.size(), 2) + zip_le(cd.size(), 4) +
         zip_le(cd_at, 4) + zip_le(comment.size(), 2) + comment;
  return out;
}

const std::vector<Entry> kTwo = {{"top/x.txt", "hello"}, {"top/empty", ""}};

TEST(Zip, Crc32OfTheCheckString) {
  EXPECT_EQ(zip_crc32("123456789"), 0xCBF43926u);
  EXPECT_EQ(zip_crc32(""), 0u);
  // Longer than the 8-byte slices.
  const std::string text = "The quick brown fox jumps over the lazy dog";
  EXPECT_EQ(zip_crc32(text), 0x414FA339u);
  EXPECT_EQ(zip_method_name(8), std::string("DEFLATE"));
  EXPECT_EQ(zip_method_name(77), std::string("an unknown method"));
}

TEST(Zip, ListsFindsAndReadsStoredEntries) {
  const std::string bytes = zip_test_archive(kTwo, "a comment");
  const ZipArchive zip(bytes, "two.zip");
  ASSERT_EQ(zip.entries().size(), 2u);
  EXPECT_EQ(zip.entries()[0].name, "top/x.txt");
  EXPECT_EQ(zip.entries()[1].name, "top/empty");
  EXPECT_EQ(zip.entries()[0].size, 5u);
  EXPECT_EQ(zip.entries()[0].data_at, 30u + 9u);  // after the local header and its name
  ASSERT_NE(zip.find("top/x.txt"), nullptr);
  EXPECT_EQ(zip.find("top/x.txt"), &zip.entries()[0]);
  EXPECT_EQ(zip.find("top/x"), nullptr);
  EXPECT_EQ(zip.find("x.txt"), nullptr);
  EXPECT_EQ(zip.contents(*zip.find("top/x.txt")), "hello");
  EXPECT_EQ(zip.contents(*zip.find("top/empty")), "");
  // The contents view the archive's bytes.
  EXPECT_EQ(zip.contents(zip.entries()[0]).data(), bytes.data() + 39);
}

// torch.save's layout: ZIP64 end records, data aligned to 64 bytes by padding
// in the local headers' extra fields.
TEST(Zip, ReadsATorchSaveArchiveWithZip64Records) {
  const std::string bytes = read_file(fixture("torch_bin/state_dict.bin"));
  ASSERT_NE(bytes.find(std::string("PK\x06\x06", 4)), std::string::npos);  // a ZIP64 end record
  const ZipArchive zip(bytes, "state_dict.bin");
  ASSERT_NE(zip.find("state_dict/version"), nullptr);
  EXPECT_EQ(zip.contents(*zip.find("state_dict/version")), "3\n");
  ASSERT_NE(zip.find("state_dict/data.pkl"), nullptr);
  EXPECT_EQ(zip.contents(*zip.find("state_dict/data.pkl")).substr(0, 2), "\x80\x02");
  for (const ZipEntry& e : zip.entries()) {
    if (e.name.rfind("state_dict/data/", 0) == 0) {
      EXPECT_EQ(e.data_at % 64, 0u) << e.name;
    }
  }
}

TEST(Zip, ACrcOfZeroIsNotComputedAndAnotherCrcIsChecked) {
  std::vector<Entry> entries = kTwo;
  entries[0].own_crc = true;  // crc 0: not computed
  const std::string zero = zip_test_archive(entries);
  const ZipArchive unchecked(zero, "z.zip");
  EXPECT_EQ(unchecked.contents(unchecked.entries()[0]), "hello");
  entries[0].crc = 0x12345678;
  const std::string bytes = zip_test_archive(entries);
  const ZipArchive zip(bytes, "z.zip");
  EXPECT_EQ(format_error_of([&] { zip.contents(zip.entries()[0]); }),
            "z.zip: entry top/x.txt: CRC-32 3610a686 of its 5 bytes differs from the recorded 12345678 (the file is "
            "damaged)");
  // A damaged byte of the data.
  std::string damaged = zip_test_archive(kTwo);
  damaged[39] = 'j';
  const ZipArchive zd(damaged, "d.zip");
  EXPECT_NE(format_error_of([&] { zd.contents(zd.entries()[0]); }).find("d.zip: entry top/x.txt: CRC-32 "),
            std::string::npos);
}

TEST(Zip, OtherMethodsAreListedButRefusedWhenReadNamingTheMethod) {
  std::vector<Entry> entries = kTwo;
  entries[0].method = 8;
  const std::string bytes = zip_test_archive(entries);
  const ZipArchive zip(bytes, "d.zip");
  EXPECT_EQ(zip.entries()[0].method, 8);
  EXPECT_EQ(format_error_of([&] { zip.contents(zip.entries()[0]); }),
            "d.zip: entry top/x.txt: compressed with DEFLATE (method 8): only STORED (uncompressed) entries are read");
  const ZipArchive noted(bytes, "d.zip", ZipNotes{"", "only stored entries, please"});
  EXPECT_EQ(format_error_of([&] { noted.contents(noted.entries()[0]); }),
            "d.zip: entry top/x.txt: compressed with DEFLATE (method 8): only stored entries, please");
  // Python's zipfile with ZIP_DEFLATED.
  const std::string deflated = read_file(fixture("torch_bin/deflated.bin"));
  const ZipArchive real(deflated, "deflated.bin");
  ASSERT_NE(real.find("tiny/data.pkl"), nullptr);
  EXPECT_EQ(format_error_of([&] { real.contents(*real.find("tiny/data.pkl")); })
                .rfind("deflated.bin: entry tiny/data.pkl: compressed with DEFLATE (method 8)", 0),
            0u);
}

TEST(Zip, NotAZipOrCutShortSaysSo) {
  EXPECT_EQ(format_error_of([] { ZipArchive("", "e.zip"); }),
            "e.zip: 0 bytes: not a zip archive (no end-of-central-directory record)");
  EXPECT_EQ(format_error_of([] { ZipArchive("hello world, not a zip at all", "t.txt", ZipNotes{", as x is", ""}); }),
            "t.txt: 29 bytes: not a zip archive (no end-of-central-directory record), as x is");
  const std::string bytes = zip_test_archive(kTwo);
  EXPECT_EQ(format_error_of([&] { ZipArchive(bytes.substr(0, 60), "cut.zip"); }),
            "cut.zip: 60 bytes: a zip archive cut short: no end-of-central-directory record in its last 65557 bytes");
  // Every truncation is a FormatError naming the file; the whole archive reads.
  for (std::size_t n = 0; n < bytes.size(); ++n) {
    const std::string msg = format_error_of([&] { ZipArchive(std::string_view(bytes).substr(0, n), "cut.zip"); });
    EXPECT_EQ(msg.rfind("cut.zip: ", 0), 0u) << n << ": " << msg;
  }
  // A comment that claims more bytes than follow hides the end record.
  std::string long_comment = zip_test_archive(kTwo, "abc");
  long_comment.resize(long_comment.size() - 1);
  EXPECT_NE(format_error_of([&] { ZipArchive(long_comment, "c.zip"); }).find("a zip archive cut short"),
            std::string::npos);
}

TEST(Zip, HostileDirectoriesAreFormatErrorsNamingTheRecord) {
  EXPECT_EQ(format_error_of([] { ZipArchive(zip_test_archive({}), "none.zip"); }), "none.zip: the zip archive holds no entries");
  EXPECT_EQ(format_error_of([] { ZipArchive(zip_test_archive({{"a", "1"}, {"a", "2"}}), "twice.zip"); }),
            "twice.zip: central directory entry 1: the name a is there twice");
  EXPECT_EQ(format_error_of([] { ZipArchive(zip_test_archive({{"a", "1", 0, 0x0001}}), "enc.zip"); }),
            "enc.zip: entry a: it is encrypted");
  const std::string good = zip_test_archive(kTwo);
  const std::size_t end = good.size() - 22;
  const std::size_t cd = good.find(std::string("PK\x01\x02", 4));
  {  // the central directory offset past its end
    std::string b = good;
    b.replace(end + 16, 4, zip_le(end, 4));
    EXPECT_NE(format_error_of([&] { ZipArchive(b, "off.zip"); })
                  .find("off.zip: byte " + std::to_string(end) + ": the central directory (offset"),
              std::string::npos);
  }
  {  // more entries than the directory can hold
    std::string b = good;
    b.replace(end + 8, 4, zip_le(9, 2) + zip_le(9, 2));
    EXPECT_EQ(format_error_of([&] { ZipArchive(b, "n.zip"); }),
              "n.zip: byte " + std::to_string(end) + ": 9 entries cannot fit in a central directory of " +
                  std::to_string(end - cd) + " bytes");
  }
  {  // a local header that names another entry
    std::string b = good;
    b[30] = 'X';
    EXPECT_EQ(format_error_of([&] { ZipArchive(b, "l.zip"); }),
              "l.zip: entry top/x.txt (local header at byte 0): the local header names Xop/x.txt");
  }
  {  // a STORED entry whose two sizes differ
    std::string b = good;
    b.replace(cd + 24, 4, zip_le(6, 4));
    EXPECT_EQ(format_error_of([&] { ZipArchive(b, "s.zip"); }),
              "s.zip: entry top/x.txt: a STORED entry with a compressed size of 5 and an uncompressed size of 6");
  }
  {  // a saturated size without its ZIP64 extra field
    std::string b = good;
    b.replace(cd + 20, 8, zip_le(0xFFFFFFFF, 4) + zip_le(0xFFFFFFFF, 4));
    EXPECT_EQ(format_error_of([&] { ZipArchive(b, "z.zip"); }),
              "z.zip: entry top/x.txt: a size or offset defers to a ZIP64 extra field that is not there");
  }
  {  // the end record's counts saturated without a ZIP64 locator
    std::string b = good;
    b.replace(end + 10, 2, zip_le(0xFFFF, 2));
    EXPECT_NE(format_error_of([&] { ZipArchive(b, "z64.zip"); })
                  .find("defers to a ZIP64 end record that is not there"),
              std::string::npos);
  }
}

}  // namespace
}  // namespace tb
