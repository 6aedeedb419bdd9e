#pragma once
// A reader of zip archives held in memory: the central directory and the
// STORED (uncompressed) entries, as torch.save writes them (torch_bin.h).
//
// ZIP64 records are read (torch writes the ZIP64 end records for every file,
// and ZIP64 extra fields once an entry or offset passes 4 GiB). Everything is
// checked, and each violation is a FormatError naming the file and then the
// byte, the central directory entry or the entry:
//   an end-of-central-directory record in the last 64 KiB + 22 bytes (its
//     comment within the file); one disk; the ZIP64 locator and end record
//     where the end record defers to them, their counts, size and offset
//     agreeing with the end record's unsaturated fields;
//   the central directory within the file and before the end records,
//     exactly its stated size, holding its stated count of entries (at least
//     one), each entry's name, extra field and comment inside it, its ZIP64
//     extra field holding each saturated field, no encryption, no name twice;
//   each local header within the file before the central directory, its
//     signature, name and method equal to the central directory's (and its
//     CRC-32 and sizes, unless a data descriptor follows the data), its data
//     ending before the central directory; a STORED entry's two sizes equal.
// Reading an entry (contents) refuses any method but STORED (DEFLATE and
// others, naming the method) and checks its CRC-32; a CRC-32 of 0 on a
// non-empty entry means "not computed", as torch.save with compute_crc32 off
// writes it, and is not checked.
//
// Example (a Python zipfile.ZipFile("a.zip", "w") holding "x/y" = b"hi"):
//   const std::string bytes = read_file("a.zip");
//   const ZipArchive zip(bytes, "a.zip");
//   zip.entries().size() == 1;  zip.contents(*zip.find("x/y")) == "hi"
//   zip.find("z") == nullptr

#include <cstdint>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

namespace tb {

struct ZipEntry {
  std::string name;
  std::uint16_t method = 0;   // 0 STORED, 8 DEFLATE, ...
  std::uint32_t crc = 0;      // as the central directory records it
  std::uint64_t size = 0;     // compressed (== uncompressed when STORED)
  std::uint64_t data_at = 0;  // the first byte of its data in the archive
};

// What messages add for the kind of archive expected (torch_bin.cpp: a
// torch.save file).
struct ZipNotes {
  // After "not a zip archive (no end-of-central-directory record)": ", as a torch.save file is".
  std::string not_a_zip;
  // After "compressed with DEFLATE (method 8): ".
  std::string stored_only = "only STORED (uncompressed) entries are read";
};

class ZipArchive {
 public:
  // Reads and checks the central directory and every local header of
  // `bytes`, which must outlive the archive. `file` names it in messages.
  // Throws FormatError as above.
  ZipArchive(std::string_view bytes, std::string file, ZipNotes notes = {});

  // In the central directory's order; never empty.
  const std::vector<ZipEntry>& entries() const { return entries_; }
  // The entry of that exact name; nullptr when there is none.
  const ZipEntry* find(std::string_view name) const;
  // The bytes of a STORED entry (a view into the archive's bytes), its
  // CRC-32 checked. Throws FormatError naming the entry for another method
  // ("compressed with DEFLATE (method 8): ...") or a CRC-32 that differs.
  std::string_view contents(const ZipEntry& e) const;
  std::string_view bytes() const { return b_; }

 private:
  std::string_view b_;
  std::string file_;
  ZipNotes notes_;
  std::vector<ZipEntry> entries_;
  std::unordered_map<std::string_view, std::size_t> by_name_;  // views into entries_' names
};

// CRC-32 as zip computes it (ISO-HDLC: reflected polynomial 0xEDB88320).
// Example: zip_crc32("123456789") == 0xCBF43926.
std::uint32_t zip_crc32(std::string_view data);
// "DEFLATE" for 8, "STORED" for 0, ...; "an unknown method" otherwise.
const char* zip_method_name(std::uint16_t method);

}  // namespace tb
