#include "datasets/formats/zip.h"

#include <array>

#include <fmt/format.h>

#include "core/error.h"
#include "core/strings.h"

namespace tb {

namespace {

std::uint64_t le(std::string_view b, std::size_t at, std::size_t n) {
  std::uint64_t v = 0;
  for (std::size_t k = n; k-- > 0;) v = (v << 8) | static_cast<unsigned char>(b[at + k]);
  return v;
}
std::uint16_t le16(std::string_view b, std::size_t at) { return static_cast<std::uint16_t>(le(b, at, 2)); }
std::uint32_t le32(std::string_view b, std::size_t at) { return static_cast<std::uint32_t>(le(b, at, 4)); }
std::uint64_t le64(std::string_view b, std::size_t at) { return le(b, at, 8); }

// Printable form of untrusted text (names from the file) for messages.
std::string shown_zip_name(std::string_view s) {
  if (s.size() > 200) return printable_utf8(s.substr(0, 200)) + "...";
  return printable_utf8(s);
}

// CRC-32, slicing by 8.
class Crc32 {
 public:
  Crc32() {
    for (std::uint32_t i = 0; i < 256; ++i) {
      std::uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t_[0][i] = c;
    }
    for (std::uint32_t i = 0; i < 256; ++i)
      for (std::size_t s = 1; s < 8; ++s) t_[s][i] = (t_[s - 1][i] >> 8) ^ t_[0][t_[s - 1][i] & 0xFF];
  }
  std::uint32_t operator()(std::string_view data) const {
    std::uint32_t c = 0xFFFFFFFFu;
    const auto* p = reinterpret_cast<const unsigned char*>(data.data());
    std::size_t n = data.size();
    while (n >= 8) {
      const std::uint32_t lo = c ^ (std::uint32_t{p[0]} | std::uint32_t{p[1]} << 8 | std::uint32_t{p[2]} << 16 |
                                    std::uint32_t{p[3]} << 24);
      c = t_[7][lo & 0xFF] ^ t_[6][(lo >> 8) & 0xFF] ^ t_[5][(lo >> 16) & 0xFF] ^ t_[4][lo >> 24] ^ t_[3][p[4]] ^
          t_[2][p[5]] ^ t_[1][p[6]] ^ t_[0][p[7]];
      p += 8;
      n -= 8;
    }
    while (n-- > 0) c = t_[0][(c ^ *p++) & 0xFF] ^ (c >> 8);
    return c ^ 0xFFFFFFFFu;
  }

 private:
  std::array<std::array<std::uint32_t, 256>, 8> t_{};
};

constexpr std::uint32_t kLocalSig = 0x04034b50, kCentralSig = 0x02014b50, kEndSig = 0x06054b50,
                        kZip64EndSig = 0x06064b50, kZip64LocatorSig = 0x07064b50;
constexpr std::size_t kEndBytes = 22, kCentralBytes = 46, kLocalBytes = 30, kZip64EndBytes = 56,
                      kZip64LocatorBytes = 20;
constexpr std::size_t kMaxCommentBytes = 0xFFFF;

// Where the central directory lies, from the end records.
struct Directory {
  std::uint64_t count = 0;
  std::uint64_t size = 0;
  std::uint64_t at = 0;
  std::uint64_t limit = 0;  // the directory ends at or before this byte
};

// A central directory record's fields, ZIP64 extra field applied.
struct CentralRecord {
  std::uint16_t flags = 0, method = 0;
  std::uint32_t crc = 0;
  std::uint64_t comp = 0, uncomp = 0, disk = 0, local_at = 0;
};

// The checks of ZipArchive's constructor, over the archive's bytes.
class DirectoryReader {
 public:
  DirectoryReader(std::string_view bytes, const std::string& file, const ZipNotes& notes)
      : b_(bytes), file_(file), notes_(notes) {}

  std::vector<ZipEntry> entries() {
    const Directory d = directory(find_end());
    std::vector<ZipEntry> out;
    out.reserve(static_cast<std::size_t>(d.count));
    std::unordered_map<std::string, std::size_t> seen;
    std::size_t p = static_cast<std::size_t>(d.at);
    const std::size_t cd_end = static_cast<std::size_t>(d.at + d.size);
    for (std::uint64_t i = 0; i < d.count; ++i) {
      out.push_back(central_entry(p, cd_end, static_cast<std::size_t>(d.at), i));
      if (!seen.emplace(out.back().name, i).second)
        fail(fmt::format("central directory entry {}", i),
             fmt::format("the name {} is there twice", shown_zip_name(out.back().name)));
    }
    if (p != cd_end)
      fail(fmt::format("byte {}", p),
           fmt::format("the central directory holds {} bytes after its {} entries", cd_end - p, d.count));
    return out;
  }

 private:
  [[noreturn]] void fail(const std::string& where, const std::string& what) const {
    throw format_error(file_, where, what);
  }

  // The end-of-central-directory record: the last one whose comment ends within the file.
  std::size_t find_end() const {
    const std::size_t n = b_.size();
    const bool zip_start = n >= 4 && le32(b_, 0) == kLocalSig;
    if (n >= kEndBytes) {
      const std::size_t lowest = n - kEndBytes > kMaxCommentBytes ? n - kEndBytes - kMaxCommentBytes : 0;
      for (std::size_t at = n - kEndBytes + 1; at-- > lowest;) {
        if (le32(b_, at) == kEndSig && kEndBytes + le16(b_, at + 20) <= n - at) return at;
      }
    }
    if (zip_start)
      fail("", fmt::format("{} bytes: a zip archive cut short: no end-of-central-directory record in its last {} bytes",
                           n, kEndBytes + kMaxCommentBytes));
    fail("", fmt::format("{} bytes: not a zip archive (no end-of-central-directory record){}", n, notes_.not_a_zip));
  }

  Directory directory(std::size_t end_at) const {
    Directory d{le16(b_, end_at + 10), le32(b_, end_at + 12), le32(b_, end_at + 16), end_at};
    const std::uint16_t disk = le16(b_, end_at + 4), cd_disk = le16(b_, end_at + 6);
    const std::uint16_t count_here = le16(b_, end_at + 8);
    if (end_at >= kZip64LocatorBytes && le32(b_, end_at - kZip64LocatorBytes) == kZip64LocatorSig) {
      zip64(end_at, count_here, d);
    } else {
      if (d.count == 0xFFFF || d.size == 0xFFFFFFFF || d.at == 0xFFFFFFFF)
        fail(fmt::format("byte {}", end_at),
             "the end record defers to a ZIP64 end record that is not there (no ZIP64 locator before it)");
      if (disk != 0 || cd_disk != 0 || count_here != d.count)
        fail(fmt::format("byte {}", end_at), "the archive spans several disks (multi-disk archives are not read)");
    }
    if (d.at > d.limit || d.size > d.limit - d.at)
      fail(fmt::format("byte {}", end_at),
           fmt::format("the central directory (offset {}, {} bytes) runs past its end at byte {}", d.at, d.size,
                       d.limit));
    if (d.count > d.size / kCentralBytes)
      fail(fmt::format("byte {}", end_at),
           fmt::format("{} entries cannot fit in a central directory of {} bytes", d.count, d.size));
    if (d.count == 0) fail("", "the zip archive holds no entries");
    return d;
  }

  // The ZIP64 locator before the end record at `end_at`, and the ZIP64 end record it names, into `d`.
  void zip64(std::size_t end_at, std::uint16_t count_here, Directory& d) const {
    const std::size_t loc = end_at - kZip64LocatorBytes;
    const std::uint64_t z_at = le64(b_, loc + 8);
    if (le32(b_, loc + 4) != 0 || le32(b_, loc + 16) > 1)
      fail(fmt::format("byte {}", loc), "the ZIP64 locator names another disk (multi-disk archives are not read)");
    if (z_at > loc || loc - z_at < kZip64EndBytes)
      fail(fmt::format("byte {}", loc),
           fmt::format("the ZIP64 end record's offset {} does not leave its {} bytes before the locator", z_at,
                       kZip64EndBytes));
    const std::size_t z = static_cast<std::size_t>(z_at);
    if (le32(b_, z) != kZip64EndSig)
      fail(fmt::format("byte {}", z), "expected the ZIP64 end-of-central-directory signature PK\\x06\\x06");
    if (le32(b_, z + 16) != 0 || le32(b_, z + 20) != 0)
      fail(fmt::format("byte {}", z), "the ZIP64 end record names another disk (multi-disk archives are not read)");
    const std::uint64_t z_count_here = le64(b_, z + 24), z_count = le64(b_, z + 32);
    const std::uint64_t z_cd_size = le64(b_, z + 40), z_cd_at = le64(b_, z + 48);
    agree(count_here, 0xFFFF, z_count_here, "entries on this disk", end_at);
    agree(d.count, 0xFFFF, z_count, "entry count", end_at);
    agree(d.size, 0xFFFFFFFF, z_cd_size, "central directory size", end_at);
    agree(d.at, 0xFFFFFFFF, z_cd_at, "central directory offset", end_at);
    if (z_count_here != z_count)
      fail(fmt::format("byte {}", z), "the entry counts of this disk and of the archive differ (multi-disk?)");
    d = Directory{z_count, z_cd_size, z_cd_at, z};
  }

  void agree(std::uint64_t v32, std::uint64_t saturated, std::uint64_t v64, const char* what, std::size_t at) const {
    if (v32 != saturated && v32 != v64)
      fail(fmt::format("byte {}", at),
           fmt::format("the end record's {} ({}) and the ZIP64 end record's ({}) differ", what, v32, v64));
  }

  // The central directory entry at `p` (moved past it) and its local header.
  ZipEntry central_entry(std::size_t& p, std::size_t cd_end, std::size_t cd_at, std::uint64_t index) const {
    const std::string where = fmt::format("central directory entry {} (byte {})", index, p);
    if (cd_end - p < kCentralBytes) fail(where, "cut short by the end of the central directory");
    if (le32(b_, p) != kCentralSig) fail(where, "expected the central directory signature PK\\x01\\x02");
    CentralRecord r;
    r.flags = le16(b_, p + 8);
    r.method = le16(b_, p + 10);
    r.crc = le32(b_, p + 16);
    r.comp = le32(b_, p + 20);
    r.uncomp = le32(b_, p + 24);
    const std::size_t name_len = le16(b_, p + 28), extra_len = le16(b_, p + 30), comment_len = le16(b_, p + 32);
    r.disk = le16(b_, p + 34);
    r.local_at = le32(b_, p + 42);
    if (cd_end - p - kCentralBytes < name_len + extra_len + comment_len)
      fail(where, "its name, extra field and comment run past the end of the central directory");
    ZipEntry e;
    e.name = std::string(b_.substr(p + kCentralBytes, name_len));
    const std::string entry_where = fmt::format("entry {}", shown_zip_name(e.name));
    zip64_extra(b_.substr(p + kCentralBytes + name_len, extra_len), entry_where, r);
    if (r.uncomp == 0xFFFFFFFF || r.comp == 0xFFFFFFFF || r.local_at == 0xFFFFFFFF)
      fail(entry_where, "a size or offset defers to a ZIP64 extra field that is not there");
    if (r.disk != 0) fail(entry_where, "it lies on another disk (multi-disk archives are not read)");
    if (r.flags & 0x0001) fail(entry_where, "it is encrypted");
    if (r.method == 0 && r.comp != r.uncomp)
      fail(entry_where, fmt::format("a STORED entry with a compressed size of {} and an uncompressed size of {}",
                                    r.comp, r.uncomp));
    p += kCentralBytes + name_len + extra_len + comment_len;
    e.method = r.method;
    e.crc = r.crc;
    e.size = r.comp;
    e.data_at = local_header(e.name, r, cd_at);
    return e;
  }

  // ZIP64 extended information (block 0x0001): the saturated fields, in this order.
  void zip64_extra(std::string_view extra, const std::string& where, CentralRecord& r) const {
    bool zip64_seen = false;
    for (std::size_t x = 0; x < extra.size();) {
      if (extra.size() - x < 4) fail(where, "its extra field ends inside a block header");
      const std::uint16_t id = le16(extra, x), len = le16(extra, x + 2);
      if (extra.size() - x - 4 < len) fail(where, fmt::format("extra block 0x{:04x} runs past the extra field", id));
      if (id == 0x0001 && !zip64_seen) {
        zip64_seen = true;
        std::size_t f = x + 4;
        const std::size_t f_end = f + len;
        auto take64 = [&](std::uint64_t& v, std::uint64_t saturated, const char* what) {
          if (v != saturated) return;
          if (f_end - f < 8) fail(where, fmt::format("its ZIP64 extra field lacks the {}", what));
          v = le64(extra, f);
          f += 8;
        };
        take64(r.uncomp, 0xFFFFFFFF, "uncompressed size");
        take64(r.comp, 0xFFFFFFFF, "compressed size");
        take64(r.local_at, 0xFFFFFFFF, "local header offset");
        if (r.disk == 0xFFFF) {
          if (f_end - f < 4) fail(where, "its ZIP64 extra field lacks the disk number");
          r.disk = le32(extra, f);
        }
      }
      x += 4 + len;
    }
  }

  // Checks the local header of `name` against its central record; the first
  // byte of its data (which follow the header's own name and extra field,
  // where torch pads to align the data to 64 bytes).
  std::uint64_t local_header(const std::string& name, const CentralRecord& r, std::size_t cd_at) const {
    const std::string where = fmt::format("entry {} (local header at byte {})", shown_zip_name(name), r.local_at);
    if (r.local_at > cd_at || cd_at - r.local_at < kLocalBytes)
      fail(where, fmt::format("the local header does not fit before the central directory at byte {}", cd_at));
    const std::size_t l = static_cast<std::size_t>(r.local_at);
    if (le32(b_, l) != kLocalSig) fail(where, "expected the local header signature PK\\x03\\x04");
    const std::uint16_t l_flags = le16(b_, l + 6), l_method = le16(b_, l + 8);
    const std::size_t l_name = le16(b_, l + 26), l_extra = le16(b_, l + 28);
    if (cd_at - l - kLocalBytes < l_name + l_extra) fail(where, "its name and extra field run into the central directory");
    if (b_.substr(l + kLocalBytes, l_name) != name)
      fail(where, fmt::format("the local header names {}", shown_zip_name(b_.substr(l + kLocalBytes, l_name))));
    if (l_method != r.method)
      fail(where, fmt::format("the local header's method {} differs from the central directory's {}", l_method,
                              r.method));
    if (!(l_flags & 0x0008)) {  // no data descriptor: the local header holds the CRC and sizes
      const std::uint32_t l_crc = le32(b_, l + 14);
      const std::uint64_t l_comp = le32(b_, l + 18), l_uncomp = le32(b_, l + 22);
      if (l_crc != r.crc || (l_comp != 0xFFFFFFFF && l_comp != r.comp) ||
          (l_uncomp != 0xFFFFFFFF && l_uncomp != r.uncomp))
        fail(where, "the local header's CRC-32 or sizes differ from the central directory's");
    }
    const std::uint64_t data_at = r.local_at + kLocalBytes + l_name + l_extra;
    if (r.comp > cd_at - data_at)
      fail(where, fmt::format("its {} bytes of data run past the central directory at byte {}", r.comp, cd_at));
    return data_at;
  }

  std::string_view b_;
  const std::string& file_;
  const ZipNotes& notes_;
};

}  // namespace

std::uint32_t zip_crc32(std::string_view data) {
  static const Crc32 kCrc;
  return kCrc(data);
}

const char* zip_method_name(std::uint16_t method) {
  switch (method) {
    case 0: return "STORED";
    case 1: return "Shrink";
    case 6: return "Implode";
    case 8: return "DEFLATE";
    case 9: return "DEFLATE64";
    case 12: return "BZIP2";
    case 14: return "LZMA";
    case 93: return "Zstandard";
    case 95: return "XZ";
    default: return "an unknown method";
  }
}

ZipArchive::ZipArchive(std::string_view bytes, std::string file, ZipNotes notes)
    : b_(bytes), file_(std::move(file)), notes_(std::move(notes)) {
  entries_ = DirectoryReader(b_, file_, notes_).entries();
  for (std::size_t i = 0; i < entries_.size(); ++i) by_name_.emplace(entries_[i].name, i);
}

const ZipEntry* ZipArchive::find(std::string_view name) const {
  const auto it = by_name_.find(name);
  return it == by_name_.end() ? nullptr : &entries_[it->second];
}

std::string_view ZipArchive::contents(const ZipEntry& e) const {
  const std::string where = fmt::format("entry {}", shown_zip_name(e.name));
  if (e.method != 0)
    throw format_error(file_, where,
                       fmt::format("compressed with {} (method {}): {}", zip_method_name(e.method), e.method,
                                   notes_.stored_only));
  const std::string_view data = b_.substr(static_cast<std::size_t>(e.data_at), static_cast<std::size_t>(e.size));
  if (e.crc != 0 || data.empty()) {
    const std::uint32_t got = zip_crc32(data);
    if (got != e.crc)
      throw format_error(file_, where,
                         fmt::format("CRC-32 {:08x} of its {} bytes differs from the recorded {:08x} (the file is "
                                     "damaged)",
                                     got, data.size(), e.crc));
  }
  return data;
}

}  // namespace tb
