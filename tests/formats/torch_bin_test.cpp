#include "datasets/formats/torch_bin.h"

#include <cstdint>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/atomic_file.h"
#include "core/error.h"
#include "datasets/formats/npy.h"
#include "tests/formats/format_error_of.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

using ::tb::testing::fixture;
using ::tb::testing::format_error_of;
using StateDict = std::vector<std::pair<std::string, NdArray>>;
using namespace std::string_literals;

std::vector<std::string> lines_of(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::vector<std::string> out;
  for (std::string line; std::getline(in, line);) out.push_back(line);
  return out;
}

// Every tensor of torch_bin/<name>.bin against what torch.load gave
// (torch_bin/<name>/<key>.npy, written by make_torch_bin_fixtures.py): the
// keys in order, then each tensor's dtype, shape and bytes (C order).
// `name` is the expected values' name as well, unless `bin` is given.
void expect_as_torch_loads(const std::string& name, const std::string& bin = "") {
  const StateDict sd = read_torch_state_dict(fixture("torch_bin/" + (bin.empty() ? name : bin) + ".bin"));
  const std::vector<std::string> keys = lines_of(fixture("torch_bin/" + name + ".keys.txt"));
  ASSERT_EQ(sd.size(), keys.size()) << name;
  for (std::size_t i = 0; i < sd.size(); ++i) {
    const auto& [key, got] = sd[i];
    EXPECT_EQ(key, keys[i]) << name << ": the dict's order";
    const NdArray want = read_npy(fixture("torch_bin/" + name + "/" + keys[i] + ".npy"));
    EXPECT_EQ(got.dtype, want.dtype) << key;
    EXPECT_EQ(got.shape, want.shape) << key;
    EXPECT_FALSE(got.fortran_order) << key;
    ASSERT_EQ(got.nbytes, want.nbytes) << key;
    ASSERT_TRUE(got.nbytes == 0 || std::memcmp(got.data, want.data, got.nbytes) == 0) << key << ": the values";
  }
}

const NdArray& tensor(const StateDict& sd, const std::string& key) {
  for (const auto& [k, a] : sd)
    if (k == key) return a;
  throw std::runtime_error("no tensor " + key);
}

// Every storage type, a 0-d and an empty tensor, a transpose saved as is,
// two views into one storage at offsets 6 and 1 (one with stride 3), and a
// stride-0 expand: value by value as torch.load(weights_only=True) gives them.
TEST(TorchBin, ReadsEveryStorageTypeAsTorchLoadDoes) {
  expect_as_torch_loads("state_dict");
  const StateDict sd = read_torch_state_dict(fixture("torch_bin/state_dict.bin"));
  EXPECT_EQ(tensor(sd, "f16").dtype, "<f4");   // widened
  EXPECT_EQ(tensor(sd, "bf16").dtype, "<f4");  // widened
  EXPECT_EQ(tensor(sd, "bf16").to_vector<float>(),
            (std::vector<float>{1.0f, -3.140625f, 256.0f, 0.00099945068359375f}));
  EXPECT_EQ(tensor(sd, "f16").to_vector<float>()[3], 65504.0f);
  EXPECT_EQ(tensor(sd, "i64").to_vector<std::int64_t>()[0], -(std::int64_t{1} << 62));
  EXPECT_EQ(tensor(sd, "scalar").shape, std::vector<std::int64_t>{});
  EXPECT_EQ(tensor(sd, "scalar").to_vector<float>(), std::vector<float>{3.5f});
  EXPECT_EQ(tensor(sd, "empty").shape, (std::vector<std::int64_t>{0, 3}));
  EXPECT_EQ(tensor(sd, "position_ids").to_vector<std::int64_t>(), (std::vector<std::int64_t>{0, 1, 2, 3, 0, 1, 2, 3}));
  const std::vector<float> base = tensor(sd, "shared.base").to_vector<float>();  // 4 x 3
  EXPECT_EQ(tensor(sd, "shared.row").to_vector<float>(), (std::vector<float>{base[6], base[7], base[8]}));
  EXPECT_EQ(tensor(sd, "shared.col").to_vector<float>(), (std::vector<float>{base[1], base[4], base[7], base[10]}));
}

// Contiguous tensors view the file's bytes (one owner); strided ones are copies.
TEST(TorchBin, ContiguousTensorsViewTheFileAndStridedOnesAreCopies) {
  const StateDict sd = read_torch_state_dict(fixture("torch_bin/state_dict.bin"));
  EXPECT_EQ(tensor(sd, "shared.base").owner.get(), tensor(sd, "f32").owner.get());
  EXPECT_EQ(tensor(sd, "shared.row").owner.get(), tensor(sd, "f32").owner.get());
  EXPECT_NE(tensor(sd, "shared.col").owner.get(), tensor(sd, "f32").owner.get());
  EXPECT_NE(tensor(sd, "transposed").owner.get(), tensor(sd, "f32").owner.get());
  // The row views the shared storage 6 elements after the base's start.
  EXPECT_EQ(tensor(sd, "shared.row").data, tensor(sd, "shared.base").data + 6 * 4);
}

// torch.save(module.state_dict()): an OrderedDict with the module's _metadata
// (set by BUILD, skipped), a 0-d int64 num_batches_tracked.
TEST(TorchBin, ReadsAModuleStateDictWithItsMetadata) {
  expect_as_torch_loads("module");
  const StateDict sd = read_torch_state_dict(fixture("torch_bin/module.bin"));
  EXPECT_EQ(tensor(sd, "norm.running_mean").to_vector<float>(), (std::vector<float>{0.25f, 0.25f}));
  EXPECT_EQ(tensor(sd, "norm.num_batches_tracked").dtype, "<i8");
  EXPECT_EQ(tensor(sd, "norm.num_batches_tracked").shape, std::vector<std::int64_t>{});
}

// A plain dict of nn.Parameter values (torch._utils._rebuild_parameter),
// with and without requires_grad, beside a plain tensor.
TEST(TorchBin, ReadsParametersAsTensors) {
  expect_as_torch_loads("params");
  const StateDict sd = read_torch_state_dict(fixture("torch_bin/params.bin"));
  EXPECT_EQ(tensor(sd, "frozen").to_vector<float>(), (std::vector<float>{0, 1, 2}));
}

// The header's example, and a byteorder "little" entry in an archive that
// Python's zipfile wrote (CRC and sizes in the local headers, no ZIP64 end
// records, no 64-byte alignment).
TEST(TorchBin, HeaderExampleAndAPlainZipLayout) {
  const StateDict sd = read_torch_state_dict(fixture("torch_bin/example.bin"));
  ASSERT_EQ(sd.size(), 1u);
  EXPECT_EQ(sd[0].first, "w");
  EXPECT_EQ(sd[0].second.shape, (std::vector<std::int64_t>{3, 2}));
  EXPECT_EQ(sd[0].second.dtype, "<f4");
  EXPECT_EQ(sd[0].second.to_vector<float>(), (std::vector<float>{0, 3, 1, 4, 2, 5}));
  expect_as_torch_loads("example");
  expect_as_torch_loads("byteorder_little");
}

// Every CRC-32 field 0, as torch >= 2.5 writes with set_crc32_options(False):
// "not computed", so not checked (torch.load checks none).
TEST(TorchBin, ACrcOfZeroIsNotComputedAndNotChecked) {
  ASSERT_NE(read_file(fixture("torch_bin/state_dict_crc0.bin")), read_file(fixture("torch_bin/state_dict.bin")));
  expect_as_torch_loads("state_dict", "state_dict_crc0");
}

// -- refusals of real files

TEST(TorchBin, RefusesGlobalsOutsideTheAllowListNamingThem) {
  const std::string evil = fixture("torch_bin/evil.bin").string();
  const std::string msg = format_error_of([&] { read_torch_state_dict(evil); });
  EXPECT_EQ(msg.rfind(evil + ": entry archive/data.pkl byte ", 0), 0u) << msg;
  EXPECT_NE(msg.find("refused global 'posix.system'"), std::string::npos) << msg;
  // On torch's own list, but not a dense tensor.
  const std::string sparse = fixture("torch_bin/sparse.bin").string();
  const std::string smsg = format_error_of([&] { read_torch_state_dict(sparse); });
  EXPECT_EQ(smsg.rfind(sparse + ": ", 0), 0u) << smsg;
  EXPECT_NE(smsg.find("global 'torch._utils._rebuild_sparse_tensor' is on torch.load(weights_only=True)'s list but "
                      "not read here"),
            std::string::npos)
      << smsg;
}

TEST(TorchBin, RefusesTheLegacyFormatSayingHowToConvert) {
  const std::string legacy = fixture("torch_bin/legacy.bin").string();
  const std::string msg = format_error_of([&] { read_torch_state_dict(legacy); });
  EXPECT_EQ(msg.rfind(legacy + ": byte 0: the legacy torch.save format (torch < 1.6", 0), 0u) << msg;
  EXPECT_NE(msg.find("torch.save(torch.load(f), f2)"), std::string::npos) << msg;
  // Some other pickle.
  const std::string other =
      format_error_of([&] { parse_torch_state_dict(std::string("\x80\x02}q\x00.", 6), "x.pkl"); });
  EXPECT_EQ(other.rfind("x.pkl: byte 0: a pickle, not a torch.save zip archive", 0), 0u) << other;
}

TEST(TorchBin, RefusesAStorageShorterThanItsTensor) {
  const std::string f = fixture("torch_bin/short_storage.bin").string();
  EXPECT_EQ(format_error_of([&] { read_torch_state_dict(f); }),
            f + ": tensor \"w\": size (8) with stride (1) from storage_offset 0 reaches past the 4 elements of storage "
                "'0'");
  const std::string e = fixture("torch_bin/short_entry.bin").string();
  EXPECT_EQ(format_error_of([&] { read_torch_state_dict(e); }),
            e + ": entry tiny/data/0: storage '0' of 4 elements of FloatStorage needs 16 bytes, the entry holds 12");
}

TEST(TorchBin, RefusesBigEndianStorages) {
  const std::string f = fixture("torch_bin/byteorder_big.bin").string();
  const std::string msg = format_error_of([&] { read_torch_state_dict(f); });
  EXPECT_EQ(msg.rfind(f + ": entry tiny/byteorder: the storages are big-endian (byteorder \"big\")", 0), 0u) << msg;
}

TEST(TorchBin, RefusesCompressedEntriesNamingTheMethod) {
  const std::string f = fixture("torch_bin/deflated.bin").string();
  const std::string msg = format_error_of([&] { read_torch_state_dict(f); });
  EXPECT_EQ(msg.rfind(f + ": entry tiny/data.pkl: compressed with DEFLATE (method 8)", 0), 0u) << msg;
}

TEST(TorchBin, RefusesANestedCheckpointNamingTheKey) {
  const std::string f = fixture("torch_bin/nested.bin").string();
  const std::string msg = format_error_of([&] { read_torch_state_dict(f); });
  EXPECT_EQ(msg.rfind(f + ": key \"model\": the value is a dict, not a tensor", 0), 0u) << msg;
}

// -- damaged copies of a real file

std::string real_file() { return read_file(fixture("torch_bin/state_dict.bin")); }

std::uint32_t u32_at(const std::string& b, std::size_t at) {
  std::uint32_t v = 0;
  for (int k = 3; k >= 0; --k) v = (v << 8) | static_cast<unsigned char>(b[at + static_cast<std::size_t>(k)]);
  return v;
}
void put_u32(std::string& b, std::size_t at, std::uint32_t v) {
  for (std::size_t k = 0; k < 4; ++k) b[at + k] = static_cast<char>((v >> (8 * k)) & 0xFF);
}

TEST(TorchBin, EveryTruncationIsAFormatError) {
  const std::string bytes = real_file();
  ASSERT_NO_THROW(parse_torch_state_dict(bytes, "cut.bin"));
  for (std::size_t n = 0; n < bytes.size(); ++n) {
    const std::string msg = format_error_of([&] { parse_torch_state_dict(bytes.substr(0, n), "cut.bin"); });
    ASSERT_EQ(msg.rfind("cut.bin: ", 0), 0u) << n << " bytes: " << msg;
  }
  EXPECT_EQ(format_error_of([&] { parse_torch_state_dict(bytes.substr(0, bytes.size() / 2), "cut.bin"); }),
            "cut.bin: " + std::to_string(bytes.size() / 2) +
                " bytes: a zip archive cut short: no end-of-central-directory record in its last 65557 bytes");
  EXPECT_EQ(format_error_of([&] { parse_torch_state_dict("", "empty.bin"); }),
            "empty.bin: 0 bytes: not a zip archive (no end-of-central-directory record), as a torch.save file is");
}

TEST(TorchBin, CorruptedCentralDirectoryIsAFormatError) {
  const std::string good = real_file();
  const std::size_t end = good.rfind(std::string("PK\x05\x06", 4));
  const std::size_t cd = u32_at(good, end + 16);
  ASSERT_EQ(good.substr(cd, 4), std::string("PK\x01\x02", 4));
  {  // the first entry's signature
    std::string b = good;
    b[cd + 3] = '\x03';
    EXPECT_EQ(format_error_of([&] { parse_torch_state_dict(b, "cd.bin"); }),
              "cd.bin: central directory entry 0 (byte " + std::to_string(cd) +
                  "): expected the central directory signature PK\\x01\\x02");
  }
  {  // the end record's directory offset, which the ZIP64 end record also holds
    std::string b = good;
    put_u32(b, end + 16, static_cast<std::uint32_t>(cd + 1));
    EXPECT_EQ(format_error_of([&] { parse_torch_state_dict(b, "cd.bin"); }),
              "cd.bin: byte " + std::to_string(end) + ": the end record's central directory offset (" +
                  std::to_string(cd + 1) + ") and the ZIP64 end record's (" + std::to_string(cd) + ") differ");
  }
  {  // the first entry's local header offset
    std::string b = good;
    put_u32(b, cd + 42, 5);
    const std::string msg = format_error_of([&] { parse_torch_state_dict(b, "cd.bin"); });
    EXPECT_EQ(msg, "cd.bin: entry state_dict/data.pkl (local header at byte 5): expected the local header signature "
                   "PK\\x03\\x04");
  }
  {  // a name length that runs the entry past the directory
    std::string b = good;
    b[cd + 28] = '\xff';
    b[cd + 29] = '\xff';
    const std::string msg = format_error_of([&] { parse_torch_state_dict(b, "cd.bin"); });
    EXPECT_NE(msg.find("cd.bin: central directory entry 0"), std::string::npos) << msg;
    EXPECT_NE(msg.find("run past the end of the central directory"), std::string::npos) << msg;
  }
  {  // a local header whose name differs from the central directory's
    std::string b = good;
    const std::size_t local_name = u32_at(good, cd + 42) + 30;
    b[local_name] = 'X';
    const std::string msg = format_error_of([&] { parse_torch_state_dict(b, "cd.bin"); });
    EXPECT_NE(msg.find("the local header names Xtate_dict/data.pkl"), std::string::npos) << msg;
  }
}

TEST(TorchBin, DamagedStorageBytesFailTheirCrc) {
  std::string b = real_file();
  const StateDict sd = parse_torch_state_dict(b, "crc.bin");
  // The first byte of "f32"'s storage, found through the view into the file.
  const NdArray& f32 = tensor(sd, "f32");
  const std::string* owner = static_cast<const std::string*>(f32.owner.get());
  const std::size_t at = static_cast<std::size_t>(reinterpret_cast<const char*>(f32.data) - owner->data());
  b[at] = static_cast<char>(b[at] ^ 0x40);
  const std::string msg = format_error_of([&] { parse_torch_state_dict(b, "crc.bin"); });
  EXPECT_EQ(msg.rfind("crc.bin: entry state_dict/data/0: CRC-32 ", 0), 0u) << msg;
  EXPECT_NE(msg.find("(the file is damaged)"), std::string::npos) << msg;
}

// -- hand-made archives: a STORED zip (Python's zipfile layout) of a pickle
// written opcode by opcode, to reach each refusal of the pickle.

std::uint32_t bitwise_crc32(const std::string& s) {
  std::uint32_t c = 0xFFFFFFFFu;
  for (const char ch : s) {
    c ^= static_cast<unsigned char>(ch);
    for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
  }
  return ~c;
}

std::string le(std::uint64_t v, int n) {
  std::string out;
  for (int k = 0; k < n; ++k) out += static_cast<char>((v >> (8 * k)) & 0xFF);
  return out;
}

// A zip archive of STORED entries; `zero_crc` writes a CRC-32 of 0 ("not computed").
std::string zip_of(const std::vector<std::pair<std::string, std::string>>& entries, bool zero_crc = false) {
  std::string out, cd;
  for (const auto& [name, data] : entries) {
    const std::uint32_t crc = zero_crc ? 0 : bitwise_crc32(data);
    const std::size_t at = out.size();
    out += "PK\x03\x04" + le(20, 2) + le(0, 2) + le(0, 2) + le(0, 4) + le(crc, 4) + le(data.size(), 4) +
           le(data.size(), 4) + le(name.size(), 2) + le(0, 2) + name + data;
    cd += "PK\x01\x02" + le(20, 2) + le(20, 2) + le(0, 2) + le(0, 2) + le(0, 4) + le(crc, 4) + le(data.size(), 4) +
          le(data.size(), 4) + le(name.size(), 2) + le(0, 2) + le(0, 2) + le(0, 2) + le(0, 2) + le(0, 4) +
          le(at, 4) + name;
  }
  const std::size_t cd_at = out.size();
  out += cd;
  out += "PK\x05\x06" + le(0, 2) + le(0, 2) + le(entries.size(), 2) + le(entries.size(), 2) + le(cd.size(), 4) +
         le(cd_at, 4) + le(0, 2);
  return out;
}

// Pickle pieces, protocol 2, as torch.save writes them.
std::string str(const std::string& s) { return "X" + le(s.size(), 4) + s; }
std::string num(std::int64_t v) {
  if (v >= 0 && v < 256) return "K" + le(static_cast<std::uint64_t>(v), 1);
  return "\x8a\x08" + le(static_cast<std::uint64_t>(v), 8);
}
std::string ints(const std::vector<std::int64_t>& v) {
  std::string out = "(";
  for (const std::int64_t x : v) out += num(x);
  return out + "t";
}
const std::string kOrderedDict = "ccollections\nOrderedDict\n)R";
std::string pid(const std::string& type, const std::string& key, std::int64_t numel) {
  return "(" + str("storage") + "ctorch\n" + type + "\n" + str(key) + str("cpu") + num(numel) + "tQ";
}
std::string tensor_v2(const std::string& storage, std::int64_t offset, const std::vector<std::int64_t>& size,
                      const std::vector<std::int64_t>& stride, const std::string& extra = "") {
  return "ctorch._utils\n_rebuild_tensor_v2\n(" + storage + num(offset) + ints(size) + ints(stride) + "\x89" +
         kOrderedDict + extra + "tR";
}
std::string state_dict(const std::string& items) { return "\x80\x02" + kOrderedDict + "(" + items + "u."; }

const std::string kFour = le(0x3f800000, 4) + le(0x40000000, 4) + le(0x40400000, 4) + le(0x40800000, 4);  // 1 2 3 4

std::string archive(const std::string& pickle, const std::string& data0 = kFour) {
  return zip_of({{"archive/data.pkl", pickle}, {"archive/data/0", data0}, {"archive/version", "3\n"}});
}

StateDict parse(const std::string& bytes) { return parse_torch_state_dict(bytes, "hand.bin"); }

TEST(TorchBin, HandMadeArchivesReadAsTorchWouldReadThem) {
  const std::string w = tensor_v2(pid("FloatStorage", "0", 4), 0, {2, 2}, {2, 1});
  StateDict sd = parse(archive(state_dict(str("w") + w)));
  ASSERT_EQ(sd.size(), 1u);
  EXPECT_EQ(sd[0].second.to_vector<float>(), (std::vector<float>{1, 2, 3, 4}));
  // A CRC-32 of 0 is "not computed" (torch.save with compute_crc32 off).
  sd = parse(zip_of({{"archive/data.pkl", state_dict(str("w") + w)}, {"archive/data/0", kFour},
                     {"archive/version", "3\n"}},
                    /*zero_crc=*/true));
  EXPECT_EQ(sd[0].second.to_vector<float>(), (std::vector<float>{1, 2, 3, 4}));
  // A key given twice keeps its first place and takes the last value, as a Python dict does.
  sd = parse(archive(state_dict(str("a") + w + str("b") + w +
                                str("a") + tensor_v2(pid("FloatStorage", "0", 4), 3, {1}, {1}))));
  ASSERT_EQ(sd.size(), 2u);
  EXPECT_EQ(sd[0].first, "a");
  EXPECT_EQ(sd[0].second.to_vector<float>(), std::vector<float>{4});
  // _rebuild_parameter, torch.Size, cuda storages, a 7th argument of an empty metadata dict.
  sd = parse(archive(state_dict(
      str("p") + "ctorch._utils\n_rebuild_parameter\n(" +
      tensor_v2(pid("FloatStorage", "0", 4), 1, {3}, {1}, "}") + "\x88" + kOrderedDict + "tR" +
      str("q") + tensor_v2(pid("FloatStorage", "0", 4), 0, {}, {}) + str("r") + "ctorch._utils\n_rebuild_tensor\n(" +
      pid("FloatStorage", "0", 4) + num(0) + "ctorch\nSize\n(" + ints({2}) + "tR" + ints({1}) + "tR")));
  ASSERT_EQ(sd.size(), 3u);
  EXPECT_EQ(sd[0].second.to_vector<float>(), (std::vector<float>{2, 3, 4}));
  EXPECT_EQ(sd[1].second.to_vector<float>(), std::vector<float>{1});
  EXPECT_EQ(sd[2].second.to_vector<float>(), (std::vector<float>{1, 2}));
}

TEST(TorchBin, MalformedPicklesAreFormatErrorsNamingTheFileAndWhat) {
  const std::string w = tensor_v2(pid("FloatStorage", "0", 4), 0, {4}, {1});
  const auto refusal = [](const std::string& bytes) { return format_error_of([&] { parse(bytes); }); };
  const struct {
    std::string pickle;
    std::string what;
  } kCases[] = {
      {state_dict(str("w") + w).substr(0, 40), "cut short"},
      {"\x80\x02\x85.", "stack underflow"},
      {"\x80\x02h\x07.", "memo key 7 was never stored"},
      {"\x80\x02\x95\x00\x00\x00\x00\x00\x00\x00\x00."s, "opcode 0x95 is not one torch.load(weights_only=True) reads"},
      {"\x80\x02" "cbuiltins\neval\n.", "refused global 'builtins.eval'"},
      {"\x80\x02" "ccollections\nOrderedDict\n)\x81.", "NEWOBJ of collections.OrderedDict: only torch.nn.Parameter"},
      {"\x80\x02]N\x81.", "NEWOBJ of a list"},
      {state_dict(str("w") + w + str("x") + w + "}b"), "BUILD of a tensor"},
      {state_dict(str("w") + "(" + str("file") + "tQ"), "only persistent ids of storages are read"},
      {state_dict(str("w") + tensor_v2(pid("FloatStorage", "7", 4), 0, {4}, {1})),
       "storage '7': no entry archive/data/7"},
      {state_dict(str("w") + w + str("h") + tensor_v2(pid("HalfStorage", "0", 8), 0, {8}, {1})),
       "storage '0' is named as FloatStorage of 4 elements and as HalfStorage of 8"},
      {state_dict(str("w") + tensor_v2(pid("FloatStorage", "0", 4), 0, {2, 2}, {1})),
       "size (2, 2) and stride (1) differ in length"},
      {state_dict(str("w") + tensor_v2(pid("FloatStorage", "0", 4), 0, {2}, {-1})), "stride (-1) holds a negative"},
      {state_dict(str("w") + tensor_v2(pid("FloatStorage", "0", 4), 4, {1}, {1})),
       "size (1) with stride (1) from storage_offset 4 reaches past the 4 elements"},
      {state_dict(str("w") + tensor_v2(pid("FloatStorage", "0", 4), 0, {1 << 30, 1 << 30}, {0, 0})),
       "copying out its 1152921504606846976 elements (strided) would take more than"},
      {state_dict(str("w") + tensor_v2(pid("FloatStorage", "0", 4), 0, {std::int64_t{1} << 62, 8}, {0, 0})),
       "overflows 2^64 elements"},
      {state_dict(str("w") + tensor_v2(pid("FloatStorage", "0", 4), 0, {4}, {1}, "}" + str("conj") + "\x88s")),
       "tensor metadata (keys conj) is not read"},
      {state_dict(num(3) + w), "state dict key 0 is an int, not a str"},
      {"\x80\x02](" + w + "e.", "the pickle holds a list, not a state dict"},
      {state_dict(str("w") + num(3)), "key \"w\": the value is an int, not a tensor"},
      {state_dict(str("w") + "ctorch\nComplexFloatStorage\n"), "global 'torch.ComplexFloatStorage' is on"},
      {state_dict(str("w") + "ctorch\nFloatStorage\n)R"), "REDUCE of torch.FloatStorage: a storage is read"},
      {state_dict(str("w") + "ctorch._utils\n_rebuild_tensor_v2\n(" + num(1) + "tR"),
       "torch._utils._rebuild_tensor_v2() called with 1 arguments, expected 6 to 7"},
      {"\x80\x02X\x02\x00\x00\x00\xc3\x28."s, "invalid UTF-8"},
      {"\x80\x02\x8a\x09\x00\x00\x00\x00\x00\x00\x00\x00\x01."s, "an integer wider than 64 bits"},
  };
  for (const auto& c : kCases) {
    const std::string msg = refusal(archive(c.pickle));
    EXPECT_EQ(msg.rfind("hand.bin: ", 0), 0u) << c.what << ": " << msg;
    EXPECT_NE(msg.find(c.what), std::string::npos) << "expected \"" << c.what << "\" in: " << msg;
  }
  // The archive around the pickle.
  EXPECT_EQ(refusal(zip_of({{"data.pkl", "\x80\x02}."}, {"version", "3\n"}})),
            "hand.bin: the first entry data.pkl is not in a folder: a torch.save archive keeps its entries under one "
            "top folder");
  EXPECT_EQ(refusal(zip_of({{"archive/data.pkl", "\x80\x02}."}})),
            "hand.bin: no archive/version entry: not a torch.save archive");
  EXPECT_EQ(refusal(zip_of({{"archive/version", "3\n"}})).rfind("hand.bin: no archive/data.pkl entry", 0), 0u);
  EXPECT_EQ(refusal(zip_of({{"archive/data.pkl", "\x80\x02}."}, {"archive/version", "three\n"}})),
            "hand.bin: entry archive/version: expected a positive decimal format version, got \"three\"");
  EXPECT_EQ(refusal(zip_of(
                {{"archive/data.pkl", "\x80\x02}."}, {"archive/version", "3\n"}, {"archive/byteorder", "middle"}})),
            "hand.bin: entry archive/byteorder: expected \"little\" or \"big\", got \"middle\"");
  EXPECT_EQ(refusal(zip_of({{"archive/data.pkl", "\x80\x02}."}, {"archive/data.pkl", "\x80\x02}."}})),
            "hand.bin: central directory entry 1: the name archive/data.pkl is there twice");
  // An empty state dict is read as empty.
  EXPECT_TRUE(parse(zip_of({{"archive/data.pkl", "\x80\x02}."}, {"archive/version", "3\n"}})).empty());
}

}  // namespace
}  // namespace tb
