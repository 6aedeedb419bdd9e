#include "datasets/formats/npy.h"

#include <fcntl.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <random>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/atomic_file.h"
#include "core/error.h"
#include "datasets/formats/ndarray.h"
#include "tests/formats/format_error_of.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

using ::tb::testing::fixture;
using ::tb::testing::format_error_of;
using ::tb::testing::TempDir;
using ::tb::testing::write_bytes;

nlohmann::json expected_npy() {
  return nlohmann::json::parse(read_file(fixture("expected.json")))["npy"];
}

// The npy bytes for a header dict text (padded as given) and raw data.
std::string npy_bytes(int major, const std::string& dict, const std::string& data) {
  std::string out("\x93NUMPY", 6);
  out += static_cast<char>(major);
  out += '\0';
  const std::size_t n = dict.size();
  out += static_cast<char>(n & 0xFF);
  out += static_cast<char>((n >> 8) & 0xFF);
  if (major >= 2) {
    out += static_cast<char>((n >> 16) & 0xFF);
    out += static_cast<char>((n >> 24) & 0xFF);
  }
  return out + dict + data;
}

TEST(Npy, ReadsEveryFileNumpyWrote) {
  const auto expected = expected_npy();
  int checked = 0;
  for (const auto& [name, want] : expected.items()) {
    if (!want.contains("sum") || want["dtype"] == "|O") continue;
    SCOPED_TRACE(name);
    const NdArray a = read_npy(fixture("npy/" + name));
    EXPECT_EQ(a.dtype, want["dtype"].get<std::string>());
    EXPECT_EQ(a.shape, want["shape"].get<std::vector<std::int64_t>>());
    EXPECT_EQ(a.fortran_order, want["fortran_order"].get<bool>());
    const std::vector<double> values = a.to_vector<double>();
    double sum = 0;
    for (const double v : values) sum += v;
    EXPECT_DOUBLE_EQ(sum, want["sum"].get<double>());
    if (want.contains("values")) {
      EXPECT_EQ(values, want["values"].get<std::vector<double>>());
    }
    const NpyHeader h = read_npy_header(fixture("npy/" + name));
    EXPECT_EQ(fmt::format("{}.{}", h.major, h.minor), want["version"].get<std::string>());
    EXPECT_EQ(h.data_offset % 64, 0u);
    // Read by rows, a C-order file gives the same elements (Fortran order is refused).
    if (h.fortran_order && h.shape.size() > 1) {
      EXPECT_THROW(NpyRowReader(fixture("npy/" + name)), FormatError);
    } else if (!h.shape.empty()) {
      const NpyRowReader rows(fixture("npy/" + name));
      std::vector<std::byte> bytes(static_cast<std::size_t>(rows.rows()) * rows.row_bytes() + 1);
      Xxh3 hash;
      rows.read_rows(0, rows.rows(), bytes.data(), &hash);
      NdArray all;
      all.dtype = h.dtype;
      all.shape = h.shape;
      all.data = bytes.data();
      all.nbytes = bytes.size() - 1;
      EXPECT_EQ(all.to_vector<double>(), values);
      EXPECT_EQ(hash.value(), xxh3_64(bytes.data(), all.nbytes));
    }
    ++checked;
  }
  EXPECT_EQ(checked, 17);
}

TEST(Npy, FortranOrderIsConvertedToRowMajor) {
  // numpy: np.asfortranarray(np.arange(12).reshape(3, 4) - 5); C order is 0..11 - 5.
  const NdArray a = read_npy(fixture("npy/i4_fortran.npy"));
  ASSERT_TRUE(a.fortran_order);
  std::vector<std::int32_t> want(12);
  for (int i = 0; i < 12; ++i) want[static_cast<std::size_t>(i)] = i - 5;
  EXPECT_EQ(a.to_vector<std::int32_t>(), want);
  // The bytes in the file are column-major: the second element is row 1, column 0.
  std::int32_t second = 0;
  std::memcpy(&second, a.data + 4, 4);
  EXPECT_EQ(second, 4 - 5);
}

TEST(Npy, RefusesOtherDtypesNamingThem) {
  for (const auto& [file, dtype] : {std::pair<std::string, std::string>{"unsupported_c16.npy", "<c16"},
                                    {"unsupported_be_f4.npy", ">f4"},
                                    {"unsupported_u3.npy", "<U3"}}) {
    const std::string message = format_error_of([&] { read_npy(fixture("npy/" + file)); });
    EXPECT_NE(message.find("unsupported dtype '" + dtype + "'"), std::string::npos) << message;
    EXPECT_NE(message.find(file), std::string::npos) << message;
    EXPECT_THROW(NpyRowReader(fixture("npy/" + file)), FormatError);
  }
}

TEST(Npy, WritesTheBytesNumpyWrites) {
  // Same header text, padded to 64 bytes: the file is byte-identical to numpy's.
  TempDir dir;
  for (const char* name : {"f4_c.npy", "f8_c.npy", "i8_c.npy", "f8_fortran.npy", "i8_vector.npy", "f8_scalar.npy"}) {
    SCOPED_TRACE(name);
    write_npy(dir / name, read_npy(fixture(std::string("npy/") + name)));
    EXPECT_EQ(read_file(dir / name), read_file(fixture(std::string("npy/") + name)));
  }
}

TEST(Npy, RoundTripsItsOwnFiles) {
  TempDir dir;
  std::mt19937 rng(42);
  std::normal_distribution<double> normal;
  std::vector<float> f(5 * 7 * 3);
  for (auto& v : f) v = static_cast<float>(normal(rng));
  write_npy(dir / "f.npy", f.data(), {5, 7, 3});
  const NdArray rf = read_npy(dir / "f.npy");
  EXPECT_EQ(rf.dtype, "<f4");
  EXPECT_EQ(rf.shape, (std::vector<std::int64_t>{5, 7, 3}));
  EXPECT_EQ(rf.to_vector<float>(), f);

  std::vector<double> d(11);
  for (auto& v : d) v = normal(rng);
  write_npy(dir / "d.npy", NdArray::from_vector(d, {11}));
  EXPECT_EQ(read_npy(dir / "d.npy").to_vector<double>(), d);

  std::vector<std::int64_t> i = {-(std::int64_t{1} << 62), -1, 0, 1, std::int64_t{1} << 62};
  write_npy(dir / "i.npy", NdArray::from_vector(i, {5, 1}));
  EXPECT_EQ(read_npy(dir / "i.npy").to_vector<std::int64_t>(), i);

  std::vector<std::uint16_t> u = {0, 1, 65535};
  write_npy(dir / "u.npy", NdArray::from_vector(u, {3}));
  EXPECT_EQ(read_npy(dir / "u.npy").dtype, "<u2");
  EXPECT_EQ(read_npy(dir / "u.npy").to_vector<std::uint16_t>(), u);
}

TEST(Npy, LongHeaderUsesVersion2) {
  TempDir dir;
  std::vector<std::int64_t> shape(64, 1);
  shape[0] = 2;
  NdArray a = NdArray::from_vector<float>({1.5f, -2.0f}, shape);
  write_npy(dir / "v1.npy", a);
  EXPECT_EQ(read_npy_header(dir / "v1.npy").major, 1);
  // A header over 65535 bytes needs 2.0: fake one by hand (padding spaces).
  std::string dict = "{'descr': '<f4', 'fortran_order': False, 'shape': (2,), }";
  dict += std::string(70000 - dict.size() - 12 - 1, ' ') + "\n";
  std::string data(8, '\0');
  std::memcpy(data.data(), a.data, 8);
  write_bytes(dir / "v2.npy", npy_bytes(2, dict, data));
  const NdArray b = read_npy(dir / "v2.npy");
  EXPECT_EQ(b.to_vector<float>(), (std::vector<float>{1.5f, -2.0f}));
  EXPECT_EQ(read_npy_header(dir / "v2.npy").data_offset, 70000u);
}

TEST(Npy, Version3AcceptsUtf8AndRefusesInvalidUtf8) {
  TempDir dir;
  const std::string data(4, '\0');
  write_bytes(dir / "ok.npy", npy_bytes(3, "{'descr': '<f4', 'fortran_order': False, 'shape': (1,), }   \n", data));
  EXPECT_EQ(read_npy(dir / "ok.npy").shape, std::vector<std::int64_t>{1});
  write_bytes(dir / "bad3.npy", npy_bytes(3, "{'descr': '<f4', 'fortran_order': False, 'shape': (1,), }\xc3\x28\n", data));
  EXPECT_NE(format_error_of([&] { read_npy(dir / "bad3.npy"); }).find("invalid UTF-8"), std::string::npos);
  write_bytes(dir / "bad1.npy", npy_bytes(1, "{'descr': '<f4', 'fortran_order': False, 'shape': (1,), }\xff\n", data));
  EXPECT_NE(format_error_of([&] { read_npy(dir / "bad1.npy"); }).find("non-ASCII byte 0xff"), std::string::npos);
}

TEST(Npy, HostileHeadersAreFormatErrors) {
  TempDir dir;
  const std::string good = read_file(fixture("npy/f4_c.npy"));
  struct Case {
    std::string name, bytes, expect;
  };
  const std::string pad(20, ' ');
  const std::vector<Case> cases = {
      {"empty", "", "magic"},
      {"magic", "\x93NUMPZ" + good.substr(6), "magic"},
      {"version", good.substr(0, 6) + "\x04" + good.substr(7), "version 4.0"},
      {"truncated_header", good.substr(0, 50), "truncated"},
      {"truncated_data", good.substr(0, good.size() - 1), "needs 96 data bytes, the file holds 95"},
      {"extra_data", good + "x", "needs 96 data bytes, the file holds 97"},
      {"absurd", npy_bytes(1, "{'descr': '<f8', 'fortran_order': False, 'shape': (1000000, 1000000), }\n", "abcd"),
       "needs 8000000000000 data bytes"},
      {"overflow", npy_bytes(1, "{'descr': '<f8', 'fortran_order': False, 'shape': (4294967296, 4294967296), }\n", ""),
       "overflows"},
      {"bytes_overflow", npy_bytes(1, "{'descr': '<f8', 'fortran_order': False, 'shape': (3074457345618258603,), }\n", ""),
       "overflows"},
      {"dim_overflow", npy_bytes(1, "{'descr': '<f8', 'fortran_order': False, 'shape': (99999999999999999999,), }\n", ""),
       "overflows"},
      {"negative", npy_bytes(1, "{'descr': '<f8', 'fortran_order': False, 'shape': (-1,), }\n", ""), "non-negative"},
      {"missing_key", npy_bytes(1, "{'descr': '<f8', 'shape': (1,), }\n", std::string(8, '\0')), "needs the keys"},
      {"extra_key", npy_bytes(1, "{'descr': '<f8', 'fortran_order': False, 'shape': (1,), 'x': 1}\n", std::string(8, '\0')),
       "unexpected header key 'x'"},
      {"structured", npy_bytes(1, "{'descr': [('a', '<f4')], 'fortran_order': False, 'shape': (1,), }\n", std::string(4, '\0')),
       "structured"},
      {"bad_bool", npy_bytes(1, "{'descr': '<f8', 'fortran_order': 0, 'shape': (1,), }\n", std::string(8, '\0')), "True or False"},
      {"unterminated", npy_bytes(1, "{'descr': '<f8, 'fortran_order': False}\n", ""), "expected"},
      {"trailing", npy_bytes(1, "{'descr': '<f8', 'fortran_order': False, 'shape': (1,), } x\n", std::string(8, '\0')),
       "after the header"},
      {"huge_header_len", std::string("\x93NUMPY\x02\x00\xff\xff\xff\xff", 12) + "{}", "exceeds the limit"},
      {"header_len_past_end", std::string("\x93NUMPY\x01\x00\xff\x7f", 10) + "{}", "truncated"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const auto path = dir / (c.name + ".npy");
    write_bytes(path, c.bytes);
    const std::string message = format_error_of([&] { read_npy(path); });
    EXPECT_NE(message.find(c.expect), std::string::npos) << message;
    EXPECT_NE(message.find(c.name + ".npy"), std::string::npos) << message;
    EXPECT_THROW(NpyRowReader{path}, FormatError);
    EXPECT_THROW(parse_npy(c.bytes, c.name), FormatError);
  }
}

TEST(Npy, RowReaderReadsOnlyTheRowsAskedOfALargeFile) {
  // 300 MB of float32 (sparse on disk): reading a few rows must not make the
  // file resident.
  TempDir dir;
  const auto path = dir / "large.npy";
  const std::int64_t frames = 1000, width = 75000;  // 75e6 floats = 300 MB
  std::string dict = fmt::format("{{'descr': '<f4', 'fortran_order': False, 'shape': ({}, {}), }}", frames, width);
  dict += std::string(128 - 10 - dict.size() - 1, ' ') + "\n";
  write_bytes(path, npy_bytes(1, dict, ""));
  const std::uint64_t file_size = 128 + static_cast<std::uint64_t>(frames * width) * 4;
  ASSERT_EQ(::truncate(path.c_str(), static_cast<off_t>(file_size)), 0);
  {  // a few known values at the end of the file
    std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
    const float v = 7.5f;
    f.seekp(static_cast<std::streamoff>(file_size - 4));
    f.write(reinterpret_cast<const char*>(&v), 4);
  }
  const std::size_t before = ::tb::testing::resident_bytes();
  const NpyRowReader rows(path);
  ASSERT_EQ(rows.rows(), frames);
  ASSERT_EQ(rows.row_bytes(), static_cast<std::size_t>(width) * 4);
  std::vector<float> row(static_cast<std::size_t>(width));
  double touched = 0;
  for (std::int64_t t = 0; t < frames; t += 100) {
    rows.read_rows(t, 1, reinterpret_cast<std::byte*>(row.data()));
    touched += row[5];
  }
  EXPECT_EQ(touched, 0.0);
  rows.read_rows(frames - 1, 1, reinterpret_cast<std::byte*>(row.data()));
  EXPECT_EQ(row.back(), 7.5f);
  EXPECT_THROW(rows.read_rows(frames - 1, 2, reinterpret_cast<std::byte*>(row.data())), ShapeError);
  const std::size_t after = ::tb::testing::resident_bytes();
  EXPECT_LT(after, before + (32u << 20)) << "resident grew by " << (after - before) << " bytes for a " << file_size
                                          << "-byte file";
}

TEST(Npy, VertexSequenceIsAZeroCopyView) {
  for (const char* name : {"seq_t_3v.npy", "seq_t_v_3.npy"}) {
    SCOPED_TRACE(name);
    const NdArray a = read_npy(fixture(std::string("npy/") + name));
    const VertexSequence s = to_vertex_sequence(a, 30.0, "m", name);
    EXPECT_TRUE(s.is_view());
    EXPECT_EQ(reinterpret_cast<const std::byte*>(s.data()), a.data);
    EXPECT_EQ(s.frames(), 4);
    EXPECT_EQ(s.vertices(), 3);
    EXPECT_EQ(s.at(2, 1, 2), (2 * 9 + 1 * 3 + 2) * 0.125f);
  }
}

TEST(Npy, VertexSequenceConvertsOtherArrays) {
  // (2, 3, 4) has no axis of 3 at the end and 4 % 3 != 0: a ShapeError naming it.
  const NdArray bad = read_npy(fixture("npy/f4_c.npy"));
  try {
    to_vertex_sequence(bad, 30.0, "m", "pred.npy");
    FAIL() << "no ShapeError";
  } catch (const ShapeError& e) {
    EXPECT_NE(std::string(e.what()).find("pred.npy"), std::string::npos);
  }
  // float64 (4, 3, 3) and Fortran-order float32 are copied, values kept.
  std::vector<double> d(4 * 9);
  for (std::size_t i = 0; i < d.size(); ++i) d[i] = static_cast<double>(i) * 0.5;
  const VertexSequence s = to_vertex_sequence(NdArray::from_vector(d, {4, 3, 3}), 25.0, "m", "d");
  EXPECT_FALSE(s.is_view());
  EXPECT_EQ(s.at(3, 2, 1), 34 * 0.5f);
  const NdArray f = read_npy(fixture("npy/f8_fortran.npy"));  // (3, 5): 5 % 3 != 0
  EXPECT_THROW(to_vertex_sequence(f, 25.0, "m", "f"), ShapeError);
  NdArray fortran = NdArray::from_vector<float>({0, 1, 2, 3, 4, 5}, {2, 3});
  fortran.fortran_order = true;  // memory is column-major: C order is 0 2 4 1 3 5
  const VertexSequence fs = to_vertex_sequence(fortran, 25.0, "m", "f");
  EXPECT_FALSE(fs.is_view());
  EXPECT_EQ(fs.at(0, 0, 1), 2.0f);
  EXPECT_EQ(fs.at(1, 0, 0), 1.0f);
}

TEST(Npy, ObjectArraysGoThroughTheSafePickleReader) {
  const Pickle p = read_npy_object(fixture("npy/object_dict.npy"));
  EXPECT_EQ(p.value.at("name").str(), "lips");
  EXPECT_EQ(p.value.at("ids").array().to_vector<std::int64_t>(), (std::vector<std::int64_t>{5, 6, 7}));
}

// What a user is told: what the file holds and what talkbench reads, in their
// terms (no function names), with the file and the payload's byte offset.
TEST(Npy, ObjectArraysReadAsNumbersSayWhatTheFileHolds) {
  const std::string path = fixture("npy/object_dict.npy").string();
  const std::size_t offset = read_npy_header(path).data_offset;
  const std::string want = fmt::format("object_dict.npy: byte {}: holds Python objects (dtype '|O'), not a numeric array; "
                                       "talkbench reads numeric arrays only: save it with numpy as a float array",
                                       offset);
  for (const std::string& message : {format_error_of([&] { read_npy(path); }), format_error_of([&] { NpyRowReader{path}; }),
                                     format_error_of([&] { parse_npy(read_file(path), path); })}) {
    EXPECT_NE(message.find(want), std::string::npos) << message;
    EXPECT_EQ(message.find("read_npy"), std::string::npos) << message;
  }
  // The other way round: a numeric array where the pickled objects are expected.
  const std::string numeric = format_error_of([] { read_npy_object(fixture("npy/f4_c.npy")); });
  EXPECT_NE(numeric.find("f4_c.npy: byte 128: holds a numeric array (dtype '<f4', shape (2, 3, 4)), not the pickled "
                         "Python objects (dtype '|O'"),
            std::string::npos)
      << numeric;
  EXPECT_EQ(numeric.find("read_npy"), std::string::npos) << numeric;
}

// A refused global in the payload is what read_npy and NpyRowReader name.
TEST(Npy, ObjectArrayWithARefusedGlobalNamesIt) {
  TempDir dir;
  const std::string dict = "{'descr': '|O', 'fortran_order': False, 'shape': (), }" + std::string(10, ' ') + "\n";
  write_bytes(dir / "hostile.npy", npy_bytes(1, dict, "cos\nsystem\n(S'echo owned'\ntR."));
  for (const std::string& message : {format_error_of([&] { read_npy(dir / "hostile.npy"); }),
                                     format_error_of([&] { NpyRowReader{dir / "hostile.npy"}; }),
                                     format_error_of([&] { read_npy_object(dir / "hostile.npy"); })}) {
    EXPECT_NE(message.find(fmt::format("hostile.npy (object payload at byte {})", 10 + dict.size())), std::string::npos) << message;
    EXPECT_NE(message.find("refused global 'os.system'"), std::string::npos) << message;
  }
}

TEST(Npy, LandmarkEmbeddingNamesTheTorchGlobal) {
  TB_ASSET_OR_SKIP(path, "flame/landmark_embedding.npy");
  const std::string message = format_error_of([&] { read_npy(path); });
  EXPECT_NE(message.find("torch._utils._rebuild_tensor_v2"), std::string::npos) << message;
  EXPECT_NE(message.find("landmark_embedding.npy"), std::string::npos) << message;
  EXPECT_THROW(read_npy_object(path), FormatError);
}

}  // namespace
}  // namespace tb

namespace tb {
namespace {

// A prediction rewritten while it is read (np.save truncates, then writes):
// the reader sees fewer bytes than the header promised and says so, never SIGBUS.
TEST(Npy, AFileThatShrinksWhileRowsAreReadIsAFormatErrorNotASignal) {
  ::tb::testing::TempDir dir;
  const auto path = dir / "shrinks.npy";
  std::vector<float> v(100 * 30, 1.0f);
  write_npy(path, v.data(), {100, 30});
  const NpyRowReader rows(path);
  ASSERT_EQ(::truncate(path.c_str(), 128 + 50 * 30 * 4), 0);  // half of it gone after the header was read
  std::vector<float> out(100 * 30);
  rows.read_rows(0, 10, reinterpret_cast<std::byte*>(out.data()));  // still there
  const std::string message = format_error_of([&] { rows.read_rows(40, 20, reinterpret_cast<std::byte*>(out.data())); });
  EXPECT_NE(message.find("shrinks.npy"), std::string::npos) << message;
  EXPECT_NE(message.find("the file shrank while rows 40..59 were read"), std::string::npos) << message;
}

TEST(Npy, ReadNpyDigestsWhatItRead) {
  FileDigest d;
  const NdArray a = read_npy(fixture("npy/f4_c.npy"), &d);
  EXPECT_EQ(d, digest_file(fixture("npy/f4_c.npy")));
  EXPECT_EQ(d.bytes, std::filesystem::file_size(fixture("npy/f4_c.npy")));
  EXPECT_EQ(d.path, fixture("npy/f4_c.npy").string());
}

TEST(NdArray, HalfToFloatIsExact) {
  // Values as numpy reads them: np.array([h], np.uint16).view(np.float16).
  EXPECT_EQ(half_to_float(0x0000), 0.0f);
  EXPECT_FALSE(std::signbit(half_to_float(0x0000)));
  EXPECT_EQ(half_to_float(0x8000), 0.0f);
  EXPECT_TRUE(std::signbit(half_to_float(0x8000)));                       // -0
  EXPECT_EQ(half_to_float(0x0001), 5.9604644775390625e-08f);              // 2^-24, the smallest subnormal
  EXPECT_EQ(half_to_float(0x03FF), 6.097555160522461e-05f);               // 1023 * 2^-24, the largest
  EXPECT_EQ(half_to_float(0x0400), 6.103515625e-05f);                     // 2^-14, the smallest normal
  EXPECT_EQ(half_to_float(0x3C00), 1.0f);
  EXPECT_EQ(half_to_float(0x3555), 0.333251953125f);                      // float16(1/3)
  EXPECT_EQ(half_to_float(0x7BFF), 65504.0f);                             // the largest finite
  EXPECT_EQ(half_to_float(0xFBFF), -65504.0f);
  EXPECT_EQ(half_to_float(0xC000), -2.0f);
  EXPECT_EQ(half_to_float(0x7C00), std::numeric_limits<float>::infinity());
  EXPECT_EQ(half_to_float(0xFC00), -std::numeric_limits<float>::infinity());
  EXPECT_TRUE(std::isnan(half_to_float(0x7E00)));
  EXPECT_TRUE(std::isnan(half_to_float(0x7C01)));                         // any mantissa with exponent 31
}

TEST(NdArray, Bf16ToFloatIsTheTopHalfOfAFloat) {
  // Values as torch reads them: torch.tensor([b], dtype=torch.int16).view(torch.bfloat16).
  EXPECT_EQ(bf16_to_float(0x3F80), 1.0f);
  EXPECT_EQ(bf16_to_float(0xC040), -3.0f);
  EXPECT_EQ(bf16_to_float(0x4049), 3.140625f);
  EXPECT_EQ(bf16_to_float(0x7F80), std::numeric_limits<float>::infinity());
}

}  // namespace
}  // namespace tb
