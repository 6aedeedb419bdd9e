#include "datasets/formats/pickle.h"

#include <cstdio>
#include <cstdlib>
#include <algorithm>
#include <limits>
#include <set>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/atomic_file.h"
#include "core/error.h"
#include "tests/formats/format_error_of.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

using ::tb::testing::fixture;
using ::tb::testing::format_error_of;
using ::tb::testing::TempDir;

nlohmann::json expected_pickle() {
  return nlohmann::json::parse(read_file(fixture("expected.json")))["pickle"];
}

std::vector<std::string> keys_of(const PyValue& v) {
  std::vector<std::string> keys;
  for (const auto& [k, value] : v.dict()) keys.push_back(k.key_string());
  return keys;
}

void expect_array(const NdArray& a, const nlohmann::json& want) {
  EXPECT_EQ(a.dtype, want["dtype"].get<std::string>());
  EXPECT_EQ(a.shape, want["shape"].get<std::vector<std::int64_t>>());
  const std::vector<double> values = a.to_vector<double>();
  double sum = 0;
  for (const double v : values) sum += v;
  EXPECT_NEAR(sum, want["sum"].get<double>(), 1e-9 * (1 + std::abs(sum)));
  if (want.contains("values")) {
    EXPECT_EQ(values, want["values"].get<std::vector<double>>());
  }
  if (want.contains("fortran_order")) {
    EXPECT_EQ(a.fortran_order, want["fortran_order"].get<bool>());
  }
}

TEST(Pickle, FlameMasksProtocol0Python2) {
  TB_ASSET_OR_SKIP(path, "flame/FLAME_masks.pkl");
  const Pickle p = read_pickle(path);
  EXPECT_EQ(p.protocol, 0);
  ASSERT_TRUE(p.value.is_dict());
  EXPECT_EQ(p.value.dict().size(), 14u);
  const NdArray& lips = p.value.at("lips").array();
  EXPECT_EQ(lips.dtype, "<i8");
  EXPECT_EQ(lips.shape, std::vector<std::int64_t>{254});
  const std::vector<std::int64_t> ids = lips.to_vector<std::int64_t>();
  const std::set<std::int64_t> unique(ids.begin(), ids.end());
  EXPECT_EQ(unique.size(), 250u);
  for (const std::int64_t dup : {1590, 1593, 2726, 2729}) {
    EXPECT_EQ(std::count(ids.begin(), ids.end(), dup), 2) << dup;
  }
  EXPECT_EQ(p.value.at("forehead").array().element_count(), 133);
  EXPECT_EQ(p.value.at("eye_region").array().element_count(), 751);
  EXPECT_EQ(p.value.at("face").array().element_count(), 1787);
}

TEST(Pickle, BiwiLipProtocol5EqualsLveTxt) {
  TB_ASSET_OR_SKIP(pkl, "biwi/BIWI_lip.pkl");
  TB_ASSET_OR_SKIP(txt, "biwi/lve.txt");
  const Pickle p = read_pickle(pkl);
  EXPECT_EQ(p.protocol, 5);
  std::vector<std::int64_t> from_pickle;
  for (const PyValue& v : p.value.list()) from_pickle.push_back(v.integer());
  std::vector<std::int64_t> from_text;
  std::string text = read_file(txt);
  for (char& c : text) {
    if (c == ',') c = ' ';
  }
  std::istringstream in(text);
  for (std::int64_t id; in >> id;) from_text.push_back(id);
  EXPECT_EQ(from_text.size(), 4996u);
  EXPECT_EQ(from_pickle, from_text);
}

TEST(Pickle, VocasetLikeFixturesAtEveryProtocol) {
  const auto expected = expected_pickle();
  for (int protocol = 0; protocol <= 5; ++protocol) {
    SCOPED_TRACE(protocol);
    const Pickle t = read_pickle(fixture(fmt::format("pickle/templates_p{}.pkl", protocol)));
    EXPECT_EQ(t.protocol, protocol < 2 ? 0 : protocol);
    EXPECT_EQ(keys_of(t.value), (std::vector<std::string>{"FaceTalk_170725_00137_TA", "FaceTalk_170904_00128_TA"}));
    for (const auto& [subject, want] : expected["templates"].items()) expect_array(t.value.at(subject).array(), want);

    const Pickle a = read_pickle(fixture(fmt::format("pickle/raw_audio_fixed_p{}.pkl", protocol)));
    for (const auto& [subject, sentences] : expected["raw_audio_fixed"].items()) {
      for (const auto& [sentence, want] : sentences.items()) {
        const PyValue& entry = a.value.at(subject).at(sentence);
        expect_array(entry.at("audio").array(), want["audio"]);
        EXPECT_EQ(entry.at("audio").array().dtype, "<i2");
        EXPECT_EQ(entry.at("sample_rate").integer(), want["sample_rate"].get<std::int64_t>());
      }
    }

    const Pickle s = read_pickle(fixture(fmt::format("pickle/subj_seq_to_idx_p{}.pkl", protocol)));
    std::size_t frames = 0;
    for (const auto& [subject, sentences] : expected["subj_seq_to_idx"].items()) {
      for (const auto& [sentence, want] : sentences.items()) {
        const PyDict& got = s.value.at(subject).at(sentence).dict();
        ASSERT_EQ(got.size(), want.size());
        for (const auto& [frame, index] : got) {
          EXPECT_TRUE(frame.is_int());
          EXPECT_EQ(index.integer(), want[frame.key_string()].get<std::int64_t>());
          ++frames;
        }
      }
    }
    EXPECT_EQ(frames, 22u);
  }
}

TEST(Pickle, TemplateAtTheTrueVocasetSize) {
  const auto expected = expected_pickle()["templates_5023.pkl"];
  const Pickle p = read_pickle(fixture("pickle/templates_5023.pkl"));
  EXPECT_EQ(p.protocol, 4);
  const NdArray& a = p.value.at("FaceTalk_170725_00137_TA").array();
  EXPECT_EQ(a.shape, (std::vector<std::int64_t>{5023, 3}));
  expect_array(a, expected["FaceTalk_170725_00137_TA"]);
}

TEST(Pickle, BytesKeysAtProtocol2) {
  const Pickle p = read_pickle(fixture("pickle/bytes_keys_p2.pkl"));
  std::vector<std::string> hex;
  for (const auto& [k, v] : p.value.dict()) {
    ASSERT_TRUE(std::holds_alternative<PyBytes>(k.v)) << k.type_name();
    std::string h;
    for (const char c : std::get<PyBytes>(k.v).bytes) h += fmt::format("{:02x}", static_cast<unsigned char>(c));
    hex.push_back(h);
  }
  EXPECT_EQ(hex, expected_pickle()["bytes_keys_p2.pkl"]["keys_hex"].get<std::vector<std::string>>());
  EXPECT_EQ(p.value.at("alpha").integer(), 1);
  EXPECT_EQ(p.value.at("").str(), "empty");
  EXPECT_EQ(p.value.at(std::string("\x00\xff\x80", 3)).list().size(), 2u);
}

TEST(Pickle, PlainValuesAndNumpyScalars) {
  for (const int protocol : {0, 2, 3, 4, 5}) {
    SCOPED_TRACE(protocol);
    const PyValue v = read_pickle(fixture(fmt::format("pickle/values_p{}.pkl", protocol))).value;
    EXPECT_TRUE(v.at("none").is_none());
    EXPECT_EQ(std::get<bool>(v.at("t").v), true);
    EXPECT_EQ(std::get<bool>(v.at("f").v), false);
    EXPECT_EQ(v.at("small").integer(), 7);
    EXPECT_EQ(v.at("neg").integer(), -300);
    EXPECT_EQ(v.at("big").integer(), std::int64_t{1} << 62);
    EXPECT_EQ(v.at("bigneg").integer(), -(std::int64_t{1} << 40));
    EXPECT_EQ(v.at("pi").number(), 3.25);
    EXPECT_EQ(v.at("text").str(), "h\xc3\xa9llo \xe2\x98\x83");
    ASSERT_TRUE(v.at("tuple").is_tuple());
    EXPECT_EQ(v.at("tuple").list().at(1).str(), "a");
    EXPECT_EQ(v.at("list").list().at(2).list().at(1).integer(), 2);
    EXPECT_EQ(v.at("np_f8").number(), 2.5);
    EXPECT_EQ(v.at("np_i8").integer(), -9);
    EXPECT_EQ(v.at("np_f4").number(), 0.5);
    EXPECT_EQ(v.at("nested").at("a").at("b").at("c").list().at(1).list().at(0).integer(), 2);
    if (protocol >= 4) {
      std::vector<std::int64_t> set;
      for (const PyValue& x : v.at("s").list()) set.push_back(x.integer());
      std::sort(set.begin(), set.end());
      EXPECT_EQ(set, (std::vector<std::int64_t>{1, 2, 3}));
      EXPECT_EQ(v.at("fs").list().at(0).integer(), 4);
    }
  }
}

TEST(Pickle, ArraysAtProtocols2And5AndNumpy2Spellings) {
  const auto expected = expected_pickle()["arrays"];
  for (const char* file : {"arrays_p2.pkl", "arrays_p5.pkl"}) {
    SCOPED_TRACE(file);
    const PyValue v = read_pickle(fixture(std::string("pickle/") + file)).value;
    for (const auto& [key, want] : expected.items()) {
      SCOPED_TRACE(key);
      expect_array(v.at(key).array(), want);
    }
  }
  for (const char* file : {"array_alone_p5.pkl", "numpy2_reconstruct_p2.pkl", "numpy2_frombuffer_p5.pkl"}) {
    SCOPED_TRACE(file);
    expect_array(read_pickle(fixture(std::string("pickle/") + file)).value.array(), expected["c_f4"]);
  }
  const PyValue obj = read_pickle(fixture("pickle/object_array_p2.pkl")).value;
  ASSERT_EQ(obj.list().size(), 4u);
  EXPECT_EQ(obj.list()[0].integer(), 1);
  EXPECT_EQ(obj.list()[1].str(), "a");
  EXPECT_TRUE(obj.list()[2].is_none());
  EXPECT_EQ(obj.list()[3].number(), 2.5);
  EXPECT_EQ(read_pickle(fixture("pickle/np_scalar_p2.pkl")).value.number(), -1.5);
}

TEST(Pickle, RefusedGlobalsAreNamed) {
  for (const auto& [file, global] : {std::pair<std::string, std::string>{"hostile_os_system.pkl", "os.system"},
                                     {"hostile_eval_p4.pkl", "builtins.eval"},
                                     {"hostile_posix_p2.pkl", "posix.system"}}) {
    const std::string message = format_error_of([&] { read_pickle(fixture("pickle/" + file)); });
    EXPECT_NE(message.find("refused global '" + global + "'"), std::string::npos) << message;
    EXPECT_NE(message.find(file), std::string::npos) << message;
  }
}

TEST(Pickle, MalformedPicklesAreFormatErrors) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"deep_lists.pkl", "nesting deeper than 1000"},
      {"deep_marks.pkl", "nesting deeper than 1000"},
      {"deep_tuples.pkl", "nesting deeper than 1000"},
      {"self_cycle_p2.pkl", "recursive"},
      {"shared_blowup_p2.pkl", "too many values"},
      {"memo_missing.pkl", "memo key 5 was never stored"},
      {"memo_put_empty.pkl", "stack underflow"},
      {"stack_underflow.pkl", "stack underflow"},
      {"truncated.pkl", "truncated"},
      {"no_stop.pkl", "no STOP"},
      {"long_too_big.pkl", "wider than 64 bits"},
      {"binunicode_bad_utf8.pkl", "invalid UTF-8"},
      {"binstring_huge.pkl", "truncated"},
      {"bad_proto.pkl", "protocol 9"},
      {"oob_next_buffer_p5.pkl", "NEXT_BUFFER: protocol 5 out-of-band buffers are not supported"},
      {"oob_readonly_p5.pkl", "out-of-band"},
      {"array_size_mismatch_p2.pkl", "the shape (9, 3) holds 27 elements of '<f4' (4 bytes each), but the payload holds only 24 bytes"},
  };
  for (const auto& [file, expect] : cases) {
    SCOPED_TRACE(file);
    const std::string message = format_error_of([&] { read_pickle(fixture("pickle/" + file)); });
    EXPECT_NE(message.find(expect), std::string::npos) << message;
    EXPECT_NE(message.find("byte "), std::string::npos) << message;
  }
}

// A shape that claims far more than the payload: the message gives the shape,
// its element count and the payload's size (or says it exceeds the limit),
// with the file and the byte offset, however the dimensions are written.
TEST(Pickle, ArrayShapeBeyondItsPayloadSaysBoth) {
  const std::string p2 = read_file(fixture("pickle/array_size_mismatch_p2.pkl"));
  const std::string shape_9_3("K\x09K\x03\x86", 5);
  ASSERT_NE(p2.find(shape_9_3), std::string::npos);
  const auto with_shape = [&](const std::string& ops) {
    std::string out = p2;
    out.replace(out.find(shape_9_3), shape_9_3.size(), ops);
    return out;
  };
  const std::string many = "holds 1000000000000 elements of '<f4' (4 bytes each), but the payload holds only 24 bytes";
  const std::vector<std::pair<std::string, std::string>> cases = {
      // (10^6, 10^6) as BININT, (10^12,) as LONG1 (Python's protocol 2), as LONG (protocol 1) and INT (protocol 0).
      {std::string("J\x40\x42\x0f\x00J\x40\x42\x0f\x00\x86", 11), "the shape (1000000, 1000000) " + many},
      {std::string("\x8a\x06\x00\x10\xa5\xd4\xe8\x00\x85", 9), "the shape (1000000000000) " + many},
      {"L1000000000000L\n\x85", "the shape (1000000000000) " + many},
      {"I1000000000000\n\x85", "the shape (1000000000000) " + many},
      // 2^62 x 2^62 does not fit in 64 bits.
      {std::string("\x8a\x08\x00\x00\x00\x00\x00\x00\x00\x40\x8a\x08\x00\x00\x00\x00\x00\x00\x00\x40\x86", 21),
       "the shape (4611686018427387904, 4611686018427387904) holds more than 2^63 - 1 elements, beyond the limit"},
      // 10^12 in five bytes lacks its sign byte: Python reads -99511627776 too.
      {std::string("\x8a\x05\x00\x10\xa5\xd4\xe8\x85", 8), "ndarray state: dimension 1 of the shape is negative (-99511627776)"},
      {std::string("K\x02G\x40\x08\x00\x00\x00\x00\x00\x00\x86", 12), "ndarray state: dimension 2 of the shape is a float, not an integer"},
  };
  for (const auto& [ops, want] : cases) {
    const std::string message = format_error_of([&] { parse_pickle(with_shape(ops), "huge.pkl"); });
    EXPECT_NE(message.find("huge.pkl: byte "), std::string::npos) << message;
    EXPECT_NE(message.find(want), std::string::npos) << want << "\n" << message;
  }
  // A payload larger than the shape is not called "only".
  const std::string more = format_error_of([&] { parse_pickle(with_shape(std::string("K\x02K\x02\x86", 5)), "more.pkl"); });
  EXPECT_NE(more.find("the shape (2, 2) holds 4 elements of '<f4' (4 bytes each), but the payload holds 24 bytes"), std::string::npos) << more;
}

TEST(Pickle, EveryTruncationIsAFormatError) {
  for (const char* file : {"templates_p0.pkl", "templates_p2.pkl", "values_p5.pkl", "arrays_p5.pkl", "raw_audio_fixed_p1.pkl"}) {
    SCOPED_TRACE(file);
    const std::string bytes = read_file(fixture(std::string("pickle/") + file));
    for (std::size_t n = 0; n < bytes.size(); ++n) {
      EXPECT_THROW(parse_pickle(std::string_view(bytes).substr(0, n), file), FormatError) << n;
    }
    EXPECT_NO_THROW(parse_pickle(bytes, file));
  }
}

TEST(Pickle, PyValueAccessorsNameWhatIsWrong) {
  const PyValue v = read_pickle(fixture("pickle/values_p2.pkl")).value;
  EXPECT_EQ(v.find("missing"), nullptr);
  EXPECT_NE(format_error_of([&] { v.at("missing"); }).find("no key 'missing'"), std::string::npos);
  EXPECT_NE(format_error_of([&] { v.at("list").dict(); }).find("expected a dict, got a list"), std::string::npos);
  EXPECT_NE(format_error_of([&] { v.at("text").integer(); }).find("expected a int, got a str"), std::string::npos);
  EXPECT_THROW(v.at("none").array(), FormatError);
  EXPECT_STREQ(v.at("tuple").type_name(), "tuple");
}


template <typename T>
PyValue py(T x) {
  PyValue v;
  v.v = std::move(x);
  return v;
}

TEST(Pickle, WriterRoundTripsThroughTheReader) {
  PyDict d;
  d.emplace_back(py(std::string("ints")),
                 py(PyList{py(std::int64_t{0}), py(std::int64_t{255}), py(std::int64_t{256}), py(std::int64_t{65536}),
                           py(std::int64_t{-1}), py(std::int64_t{-(std::int64_t{1} << 40)}),
                           py(std::numeric_limits<std::int64_t>::min()), py(std::numeric_limits<std::int64_t>::max())}));
  d.emplace_back(py(std::string("floats")), py(PyTuple{{py(0.1), py(-2.5e300)}}));
  d.emplace_back(py(std::string("misc")), py(PyList{py(PyNone{}), py(true), py(false), py(std::string("\xc3\xa9t\xc3\xa9")),
                                                     py(PyBytes{std::string("\x00\xff", 2)}), py(PyTuple{})}));
  d.emplace_back(py(std::string("arr")), py(NdArray::from_vector<std::uint16_t>({1, 2, 65535, 0, 7, 9}, {2, 3})));
  const PyValue back = parse_pickle(pickle_dumps(py(d)), "mem").value;
  std::vector<std::int64_t> ints;
  for (const PyValue& x : back.at("ints").list()) ints.push_back(x.integer());
  EXPECT_EQ(ints, (std::vector<std::int64_t>{0, 255, 256, 65536, -1, -(std::int64_t{1} << 40),
                                              std::numeric_limits<std::int64_t>::min(),
                                              std::numeric_limits<std::int64_t>::max()}));
  EXPECT_EQ(back.at("floats").list().at(0).number(), 0.1);
  EXPECT_EQ(back.at("floats").list().at(1).number(), -2.5e300);
  const PyList& misc = back.at("misc").list();
  EXPECT_TRUE(misc.at(0).is_none());
  EXPECT_EQ(misc.at(3).str(), "\xc3\xa9t\xc3\xa9");
  EXPECT_EQ(std::get<PyBytes>(misc.at(4).v).bytes, std::string("\x00\xff", 2));
  EXPECT_TRUE(misc.at(5).is_tuple());
  EXPECT_EQ(back.at("arr").array().dtype, "<u2");
  EXPECT_EQ(back.at("arr").array().to_vector<std::uint16_t>(), (std::vector<std::uint16_t>{1, 2, 65535, 0, 7, 9}));
}

bool python_with_numpy() {
  return std::system("/usr/bin/python3 -c 'import numpy' >/dev/null 2>&1") == 0;
}

std::string run_python(const std::string& script) {
  return tb::testing::run_command("/usr/bin/python3 -c '" + script + "'").out;
}

TEST(Pickle, PythonReadsWhatTheWriterWrites) {
  if (!python_with_numpy()) GTEST_SKIP() << "/usr/bin/python3 with numpy absent";
  TempDir dir;
  NdArray fortran = NdArray::from_vector<double>({0, 1, 2, 3, 4, 5}, {2, 3});
  fortran.fortran_order = true;  // C order is 0 2 4 / 1 3 5
  write_pickle_arrays(dir / "t.pkl", {{"template", NdArray::from_vector<float>({1.5f, -2.0f, 3.25f, 0, 0, 1}, {2, 3})},
                                      {"ids", NdArray::from_vector<std::int64_t>({5, -6, 1LL << 40}, {3})},
                                      {"mask", NdArray::from_vector<std::uint8_t>({0, 255}, {2})},
                                      {"fortran", fortran}});
  const std::string out = run_python(
      "import pickle, numpy, json; d = pickle.load(open(\"" + (dir / "t.pkl").string() +
      "\", \"rb\")); print(json.dumps([list(d), {k: [v.dtype.str, list(v.shape), v.ravel().tolist(), "
      "bool(numpy.isfortran(v))] for k, v in d.items()}]))");
  const auto j = nlohmann::json::parse(out, nullptr, false);
  ASSERT_FALSE(j.is_discarded()) << out;
  EXPECT_EQ(j[0], nlohmann::json({"template", "ids", "mask", "fortran"}));
  EXPECT_EQ(j[1]["template"], nlohmann::json({"<f4", {2, 3}, {1.5, -2.0, 3.25, 0, 0, 1}, false}));
  EXPECT_EQ(j[1]["ids"], nlohmann::json({"<i8", {3}, {5, -6, 1LL << 40}, false}));
  EXPECT_EQ(j[1]["mask"], nlohmann::json({"|u1", {2}, {0, 255}, false}));
  EXPECT_EQ(j[1]["fortran"], nlohmann::json({"<f8", {2, 3}, {0, 2, 4, 1, 3, 5}, true}));
}

}  // namespace
}  // namespace tb
