#include "datasets/formats/pickle.h"

#include <any>
#include <cstring>
#include <cstdint>
#include <unordered_map>

#include <fmt/ranges.h>

#include "core/atomic_file.h"
#include "core/error.h"
#include "datasets/formats/pickle_machine.h"
#include "datasets/formats/text_encoding.h"

namespace tb {

// ---------------------------------------------------------------------------
// PyValue accessors

PyValue::PyValue() = default;
PyValue::~PyValue() = default;
PyValue::PyValue(const PyValue&) = default;
PyValue::PyValue(PyValue&&) noexcept = default;
PyValue& PyValue::operator=(const PyValue&) = default;
PyValue& PyValue::operator=(PyValue&&) noexcept = default;

const char* PyValue::type_name() const {
  switch (v.index()) {
    case 0: return "None";
    case 1: return "bool";
    case 2: return "int";
    case 3: return "float";
    case 4: return "str";
    case 5: return "bytes";
    case 6: return "list";
    case 7: return "tuple";
    case 8: return "dict";
    case 9: return "ndarray";
  }
  return "?";
}

namespace {
[[noreturn]] void wrong_type(const char* want, const PyValue& got) {
  throw FormatError(fmt::format("expected a {}, got a {}", want, got.type_name()));
}
}  // namespace

const PyDict& PyValue::dict() const {
  if (const auto* d = std::get_if<PyDict>(&v)) return *d;
  wrong_type("dict", *this);
}
const PyList& PyValue::list() const {
  if (const auto* l = std::get_if<PyList>(&v)) return *l;
  if (const auto* t = std::get_if<PyTuple>(&v)) return t->items;
  wrong_type("list", *this);
}
const NdArray& PyValue::array() const {
  if (const auto* a = std::get_if<NdArray>(&v)) return *a;
  wrong_type("numpy array", *this);
}
const std::string& PyValue::str() const {
  if (const auto* s = std::get_if<std::string>(&v)) return *s;
  wrong_type("str", *this);
}
std::int64_t PyValue::integer() const {
  if (const auto* i = std::get_if<std::int64_t>(&v)) return *i;
  if (const auto* b = std::get_if<bool>(&v)) return *b ? 1 : 0;
  wrong_type("int", *this);
}
double PyValue::number() const {
  if (const auto* d = std::get_if<double>(&v)) return *d;
  if (const auto* i = std::get_if<std::int64_t>(&v)) return static_cast<double>(*i);
  if (const auto* b = std::get_if<bool>(&v)) return *b ? 1.0 : 0.0;
  wrong_type("number", *this);
}
const PyValue* PyValue::find(std::string_view key) const {
  for (const auto& [k, value] : dict()) {
    if (const auto* s = std::get_if<std::string>(&k.v)) {
      if (*s == key) return &value;
    } else if (const auto* b = std::get_if<PyBytes>(&k.v)) {
      if (b->bytes == key) return &value;
    }
  }
  return nullptr;
}
const PyValue& PyValue::at(std::string_view key) const {
  if (const PyValue* value = find(key)) return *value;
  throw FormatError(fmt::format("no key '{}' in the dict", key));
}
std::string PyValue::key_string() const {
  if (const auto* s = std::get_if<std::string>(&v)) return *s;
  if (const auto* b = std::get_if<PyBytes>(&v)) return latin1_to_utf8(b->bytes);
  if (const auto* i = std::get_if<std::int64_t>(&v)) return std::to_string(*i);
  if (const auto* b = std::get_if<bool>(&v)) return *b ? "True" : "False";
  if (const auto* d = std::get_if<double>(&v)) return fmt::format("{}", *d);
  if (is_none()) return "None";
  throw FormatError(fmt::format("a dict key of type {} has no text form", type_name()));
}

// ---------------------------------------------------------------------------
// The reader: the pickle machine with the safe reader's allow-list

namespace {

constexpr std::size_t kMaxDepth = 1000;

// The globals allowed, and the objects calling them makes.
enum Global { kReconstruct, kNdarray, kDtype, kFrombuffer, kScalar, kCodecsEncode, kBytes };
enum Object {
  kDtypeObject,  // s: the type code; i: the byte order ('=' until BUILD sets it)
  kArrayProto,   // _reconstruct's result, awaiting BUILD
  kArray,        // value: the NdArray
  kObjectArray,  // items: the objects in memory order; value: the shape
};

class SafeReaderPolicy : public PicklePolicy {
 public:
  PickleNode* global(PickleMachine& m, std::string_view module, std::string_view name) override {
    static const std::unordered_map<std::string, Global> kAllowed = {
        {"numpy.core.multiarray._reconstruct", kReconstruct}, {"numpy._core.multiarray._reconstruct", kReconstruct},
        {"numpy.ndarray", kNdarray},
        {"numpy.dtype", kDtype},
        {"numpy.core.numeric._frombuffer", kFrombuffer},      {"numpy._core.numeric._frombuffer", kFrombuffer},
        {"numpy.core.multiarray.scalar", kScalar},            {"numpy._core.multiarray.scalar", kScalar},
        {"_codecs.encode", kCodecsEncode},
        {"__builtin__.bytes", kBytes},                        {"builtins.bytes", kBytes},
    };
    std::string full = fmt::format("{}.{}", module, name);
    const auto it = kAllowed.find(full);
    if (it == kAllowed.end()) {
      m.fail(fmt::format("refused global '{}': the safe reader accepts only numpy arrays and plain Python values",
                         pickle_printable(full)));
    }
    return m.global_node(std::move(full), it->second);
  }

  PickleNode* call(PickleMachine& m, PickleNode* callable, const std::vector<PickleNode*>& a, const char*) override {
    switch (static_cast<Global>(callable->tag)) {
      case kReconstruct:
        m.arity(callable, a, 3, 3);
        if (a[0]->type != PickleType::kGlobal || a[0]->tag != kNdarray) {
          m.fail("_reconstruct: the first argument must be numpy.ndarray");
        }
        return m.object_node(kArrayProto);
      case kNdarray: m.fail("numpy.ndarray called directly is not supported");
      case kDtype: {
        m.arity(callable, a, 1, 3);
        if (a[0]->type != PickleType::kStr) m.fail("numpy.dtype: expected a type code string");
        if (a[0]->s.size() > 16) m.fail("numpy.dtype: type code too long");
        PickleNode* d = m.object_node(kDtypeObject);
        d->s = a[0]->s;
        d->i = '=';
        return d;
      }
      case kFrombuffer: return frombuffer(m, callable, a);
      case kScalar: return scalar(m, callable, a);
      case kCodecsEncode: return codecs_encode(m, callable, a);
      case kBytes:
        if (!a.empty()) m.fail("bytes() with arguments is not supported");
        return m.make_bytes("");
    }
    m.fail("unknown global");
  }

  void build(PickleMachine& m, PickleNode* target, PickleNode* state) override {
    if (target->type == PickleType::kObject && target->tag == kDtypeObject) return build_dtype(m, target, state);
    if (target->type == PickleType::kObject && target->tag == kArrayProto) return build_array(m, target, state);
    PicklePolicy::build(m, target, state);
  }

  std::string object_name(const PickleNode& n) const override {
    switch (n.tag) {
      case kDtypeObject: return "a numpy.dtype";
      case kArrayProto: return "an ndarray without state";
      case kArray: return "an ndarray";
      case kObjectArray: return "an object ndarray";
    }
    return "an object";
  }

 private:
  // _frombuffer(bytes, dtype, shape, order) (numpy >= 1.16 at protocol 5).
  PickleNode* frombuffer(PickleMachine& m, PickleNode* callable, const std::vector<PickleNode*>& a) {
    m.arity(callable, a, 4, 4);
    const std::string descr = dtype_descr(m, a[1], "_frombuffer");
    const std::vector<std::int64_t> shape = shape_of(m, a[2], "_frombuffer");
    if (a[3]->type != PickleType::kStr || (a[3]->s != "C" && a[3]->s != "F" && a[3]->s != "A")) {
      m.fail("_frombuffer: the order must be 'C' or 'F'");
    }
    if (a[0]->type != PickleType::kBytes) m.fail(fmt::format("_frombuffer: expected the array's bytes, got {}", m.a_type(a[0])));
    PickleNode* n = m.object_node(kArrayProto);
    make_array(m, n, descr, shape, a[3]->s == "F", a[0]->blob, "_frombuffer");
    return n;
  }

  // scalar(dtype, bytes): a numpy scalar, as a Python number (or the object itself).
  PickleNode* scalar(PickleMachine& m, PickleNode* callable, const std::vector<PickleNode*>& a) {
    m.arity(callable, a, 1, 2);
    const std::string descr = dtype_descr(m, a[0], "scalar");
    if (descr == "|O") {
      if (a.size() < 2) m.fail("scalar: an object scalar without its value");
      return a[1];
    }
    if (a.size() < 2) m.fail("scalar: no data");
    PickleNode* n = m.object_node(kArrayProto);
    make_array(m, n, descr, {}, false, raw_data(m, a[1], "scalar"), "scalar");
    const NdArray& arr = std::any_cast<const NdArray&>(n->value);
    if (descr[1] == 'f') {
      PickleNode* out = m.make(PickleType::kFloat);
      out->f = arr.to_vector<double>()[0];
      return out;
    }
    if (descr == "|b1") {
      PickleNode* out = m.make(PickleType::kBool);
      out->b = arr.to_vector<std::int64_t>()[0] != 0;
      return out;
    }
    if (descr == "<u8") {
      std::uint64_t u = 0;
      std::memcpy(&u, arr.data, 8);
      if (u > static_cast<std::uint64_t>(INT64_MAX)) m.fail("scalar: a uint64 beyond the int64 range");
    }
    return m.make_int(arr.to_vector<std::int64_t>()[0]);
  }

  // _codecs.encode(str, encoding): bytes, as Python 3 writes them at protocol <= 2.
  PickleNode* codecs_encode(PickleMachine& m, PickleNode* callable, const std::vector<PickleNode*>& a) {
    m.arity(callable, a, 1, 2);
    if (a[0]->type != PickleType::kStr) m.fail("_codecs.encode: expected a str");
    const std::string encoding = a.size() > 1 && a[1]->type == PickleType::kStr ? a[1]->s : "utf-8";
    if (encoding == "latin1" || encoding == "latin-1" || encoding == "iso-8859-1") {
      auto out = m.latin1_of(a[0]);
      if (!out) m.fail("_codecs.encode: a character above U+00FF for latin-1");
      return m.make_blob(std::move(out));
    }
    if (encoding == "utf-8" || encoding == "utf8") return m.make_bytes(a[0]->s);
    m.fail(fmt::format("_codecs.encode: unsupported encoding '{}'", pickle_printable(encoding)));
  }

  // numpy.dtype's state: (version, byte order, subdescr, names, fields, ...).
  void build_dtype(PickleMachine& m, PickleNode* target, PickleNode* state) {
    if (state->type != PickleType::kTuple || state->items.size() < 2 || state->items[1]->type != PickleType::kStr) {
      m.fail("numpy.dtype state: expected (version, byte order, ...)");
    }
    const auto& st = state->items;
    const std::string& order = st[1]->s;
    if (order != "<" && order != ">" && order != "|" && order != "=") {
      m.fail(fmt::format("numpy.dtype: byte order '{}'", pickle_printable(order)));
    }
    for (std::size_t k = 2; k < std::min<std::size_t>(st.size(), 5); ++k) {
      if (st[k]->type != PickleType::kNone) m.fail("structured or sub-array dtypes are not supported");
    }
    target->i = order[0];
  }

  // ndarray's state: ([version,] shape, dtype, is_fortran, data).
  void build_array(PickleMachine& m, PickleNode* target, PickleNode* state) {
    if (state->type != PickleType::kTuple || (state->items.size() != 5 && state->items.size() != 4)) {
      m.fail("ndarray state: expected (version, shape, dtype, is_fortran, data)");
    }
    const auto& st = state->items;
    const std::size_t o = st.size() == 5 ? 1 : 0;
    std::vector<std::int64_t> shape = shape_of(m, st[o], "ndarray state");
    const std::string descr = dtype_descr(m, st[o + 1], "ndarray state");
    const PickleNode* isf = st[o + 2];
    if (isf->type != PickleType::kBool && isf->type != PickleType::kInt) m.fail("ndarray state: is_fortran must be a bool");
    const bool fortran = isf->type == PickleType::kBool ? isf->b : isf->i != 0;
    PickleNode* payload = st[o + 3];
    if (descr != "|O") {
      make_array(m, target, descr, std::move(shape), fortran, raw_data(m, payload, "ndarray state"), "ndarray state");
      return;
    }
    if (payload->type != PickleType::kList) m.fail("object ndarray state: expected a list of objects");
    const std::int64_t count = element_count(m, shape, "object ndarray");
    if (static_cast<std::uint64_t>(count) != payload->items.size()) {
      m.fail(fmt::format("object ndarray: shape holds {} elements, the list {}", count, payload->items.size()));
    }
    target->tag = kObjectArray;
    target->items = payload->items;
    target->value = std::move(shape);
  }

  std::vector<std::int64_t> shape_of(PickleMachine& m, const PickleNode* n, const char* what) {
    if (n->type != PickleType::kTuple && n->type != PickleType::kList) {
      m.fail(fmt::format("{}: expected a shape tuple, got {}", what, m.a_type(n)));
    }
    std::vector<std::int64_t> shape;
    for (const PickleNode* d : n->items) {
      if (d->type != PickleType::kInt) {
        m.fail(fmt::format("{}: dimension {} of the shape is {}, not an integer", what, shape.size() + 1, m.a_type(d)));
      }
      if (d->i < 0) m.fail(fmt::format("{}: dimension {} of the shape is negative ({})", what, shape.size() + 1, d->i));
      shape.push_back(d->i);
    }
    return shape;
  }

  std::int64_t element_count(PickleMachine& m, const std::vector<std::int64_t>& shape, const char* what) {
    NdArray probe;
    probe.shape = shape;
    try {
      return probe.element_count();
    } catch (const FormatError&) {
      m.fail(fmt::format("{}: the shape ({}) holds more than 2^63 - 1 elements, beyond the limit of an array", what,
                         fmt::join(shape, ", ")));
    }
  }

  std::string dtype_descr(PickleMachine& m, const PickleNode* d, const char* what) {
    if (d->type != PickleType::kObject || d->tag != kDtypeObject) {
      m.fail(fmt::format("{}: expected a numpy.dtype, got {}", what, m.a_type(d)));
    }
    if (d->s == "O" || d->s == "O8" || d->s == "O4") return "|O";
    return normalise_dtype(std::string(1, static_cast<char>(d->i)) + d->s);
  }

  // The bytes of an array's data: bytes, bytearray, or a latin-1 str (Python 2).
  std::shared_ptr<const std::string> raw_data(PickleMachine& m, PickleNode* n, const char* what) {
    if (n->type == PickleType::kBytes) return n->blob;
    if (n->type == PickleType::kStr) {
      auto out = m.latin1_of(n);
      if (!out) m.fail(fmt::format("{}: array data in a str with characters above U+00FF", what));
      return out;
    }
    m.fail(fmt::format("{}: expected the array's bytes, got {}", what, m.a_type(n)));
  }

  // Makes `target` the array of `blob`'s bytes, which must be exactly what the shape holds.
  void make_array(PickleMachine& m, PickleNode* target, const std::string& descr, std::vector<std::int64_t> shape,
                  bool fortran, std::shared_ptr<const std::string> blob, const char* what) {
    const std::string& bytes = *blob;
    if (!is_supported_dtype(descr)) m.fail(fmt::format("{}: unsupported array dtype '{}'", what, pickle_printable(descr)));
    NdArray a;
    a.dtype = descr;
    a.fortran_order = fortran;
    const std::int64_t count = element_count(m, shape, what);
    a.shape = std::move(shape);
    const std::size_t item = a.item_size();
    if (static_cast<std::uint64_t>(count) > bytes.size() / item || static_cast<std::size_t>(count) * item != bytes.size()) {
      const bool fewer = static_cast<std::uint64_t>(count) > bytes.size() / item;
      m.fail(fmt::format("{}: the shape ({}) holds {} elements of '{}' ({} bytes each), but the payload holds {}{} bytes",
                         what, fmt::join(a.shape, ", "), count, descr, item, fewer ? "only " : "", bytes.size()));
    }
    a.data = reinterpret_cast<const std::byte*>(bytes.data());
    a.nbytes = bytes.size();
    a.owner = std::move(blob);
    target->type = PickleType::kObject;
    target->tag = kArray;
    target->value = std::move(a);
  }
};

// The Python value of the machine's graph, bounded: at most 16 x the input's
// size + 1024 values and 16 x + 1 MiB bytes of str and bytes (shared,
// memoised parts count each time they are used), nesting at most 1000.
class ValueBuilder {
 public:
  explicit ValueBuilder(const PickleMachine& m, std::size_t input_bytes)
      : m_(m), budget_(16 * input_bytes + 1024), byte_budget_(16 * input_bytes + (1 << 20)) {}

  PyValue convert(const PickleNode* n, std::size_t depth) {
    if (depth > kMaxDepth) m_.fail_end(fmt::format("nesting deeper than {} (or a recursive structure)", kMaxDepth));
    if (budget_ == 0) m_.fail_end("the pickle expands to too many values through shared references");
    --budget_;
    PyValue out;
    switch (n->type) {
      case PickleType::kNone: break;
      case PickleType::kBool: out.v = n->b; break;
      case PickleType::kInt: out.v = n->i; break;
      case PickleType::kFloat: out.v = n->f; break;
      case PickleType::kStr:
        charge_bytes(n->s.size());
        out.v = n->s;
        break;
      case PickleType::kBytes:
        charge_bytes(n->blob->size());
        out.v = PyBytes{*n->blob};
        break;
      case PickleType::kList:
      case PickleType::kSet: out.v = items(n, depth); break;
      case PickleType::kTuple: out.v = PyTuple{items(n, depth)}; break;
      case PickleType::kDict: {
        PyDict d;
        d.reserve(n->items.size() / 2);
        for (std::size_t k = 0; k + 1 < n->items.size(); k += 2) {
          d.emplace_back(convert(n->items[k], depth + 1), convert(n->items[k + 1], depth + 1));
        }
        out.v = std::move(d);
        break;
      }
      case PickleType::kObject:
        if (n->tag == kArray) return PyValue{std::any_cast<const NdArray&>(n->value)};
        if (n->tag == kObjectArray) {
          if (std::any_cast<const std::vector<std::int64_t>&>(n->value).empty()) return convert(n->items.at(0), depth + 1);
          out.v = items(n, depth);
          break;
        }
        [[fallthrough]];
      case PickleType::kGlobal:
        m_.fail_end(fmt::format("the pickle's value holds {} that is not data", m_.a_type(n)));
    }
    return out;
  }

 private:
  PyList items(const PickleNode* n, std::size_t depth) {
    PyList list;
    list.reserve(n->items.size());
    for (const PickleNode* item : n->items) list.push_back(convert(item, depth + 1));
    return list;
  }
  void charge_bytes(std::size_t n) {
    if (n > byte_budget_) m_.fail_end("the pickle expands to too many bytes through shared references");
    byte_budget_ -= n;
  }

  const PickleMachine& m_;
  std::size_t budget_;
  std::size_t byte_budget_;
};

// ---------------------------------------------------------------------------
// The writer (protocol 2, as Python 3 writes numpy arrays)

class Pickler {
 public:
  std::string run(const PyValue& v) {
    out_ = "\x80\x02";
    save(v, 0);
    out_ += '.';
    return std::move(out_);
  }

 private:
  void u32(std::uint32_t n) {
    for (int k = 0; k < 4; ++k) out_ += static_cast<char>((n >> (8 * k)) & 0xFF);
  }
  void str(std::string_view s) {
    TB_CHECK(s.size() <= 0xFFFFFFFFu, FormatError, "pickle_dumps: a str of {} bytes is too long", s.size());
    out_ += 'X';
    u32(static_cast<std::uint32_t>(s.size()));
    out_ += s;
  }
  void integer(std::int64_t v) {
    if (v >= 0 && v < 256) {
      out_ += 'K';
      out_ += static_cast<char>(v);
    } else if (v >= 0 && v < 65536) {
      out_ += 'M';
      out_ += static_cast<char>(v & 0xFF);
      out_ += static_cast<char>(v >> 8);
    } else if (v >= INT32_MIN && v <= INT32_MAX) {
      out_ += 'J';
      u32(static_cast<std::uint32_t>(static_cast<std::int32_t>(v)));
    } else {
      out_ += '\x8a';
      std::string bytes;
      auto u = static_cast<std::uint64_t>(v);
      for (int k = 0; k < 8; ++k) bytes += static_cast<char>((u >> (8 * k)) & 0xFF);
      // Drop redundant sign bytes, keeping the sign bit right.
      while (bytes.size() > 1) {
        const auto last = static_cast<unsigned char>(bytes.back());
        const auto prev = static_cast<unsigned char>(bytes[bytes.size() - 2]);
        if ((last == 0x00 && !(prev & 0x80)) || (last == 0xFF && (prev & 0x80))) {
          bytes.pop_back();
        } else {
          break;
        }
      }
      out_ += static_cast<char>(bytes.size());
      out_ += bytes;
    }
  }
  // bytes as Python 3 writes them at protocol 2: _codecs.encode(latin-1 text, 'latin1').
  void bytes(std::string_view b) {
    out_ += "c_codecs\nencode\n";
    str(latin1_to_utf8(b));
    str("latin1");
    out_ += "\x86R";
  }
  void array(const NdArray& a) {
    TB_CHECK(is_supported_dtype(a.dtype), FormatError, "pickle_dumps: unsupported dtype '{}'", a.dtype);
    TB_CHECK(static_cast<std::size_t>(a.element_count()) * a.item_size() == a.nbytes, ShapeError,
             "pickle_dumps: array shape needs {} bytes, holds {}", static_cast<std::size_t>(a.element_count()) * a.item_size(), a.nbytes);
    out_ += std::string_view("cnumpy.core.multiarray\n_reconstruct\ncnumpy\nndarray\nK\x00\x85", 54);
    bytes("b");
    out_ += "\x87R(K\x01";
    out_ += '(';
    for (const std::int64_t d : a.shape) integer(d);
    out_ += 't';
    out_ += "cnumpy\ndtype\n";
    str(a.dtype.substr(1));
    out_ += "\x89\x88\x87R(K\x03";
    str(a.dtype.substr(0, 1));
    out_ += std::string_view("NNNJ\xff\xff\xff\xffJ\xff\xff\xff\xffK\x00tb", 17);
    out_ += a.fortran_order ? '\x88' : '\x89';
    bytes(std::string_view(reinterpret_cast<const char*>(a.data), a.nbytes));
    out_ += "tb";
  }
  void save(const PyValue& v, std::size_t depth) {
    TB_CHECK(depth <= kMaxDepth, FormatError, "pickle_dumps: nesting deeper than {}", kMaxDepth);
    std::visit(
        [&](const auto& x) {
          using X = std::decay_t<decltype(x)>;
          if constexpr (std::is_same_v<X, PyNone>) {
            out_ += 'N';
          } else if constexpr (std::is_same_v<X, bool>) {
            out_ += x ? '\x88' : '\x89';
          } else if constexpr (std::is_same_v<X, std::int64_t>) {
            integer(x);
          } else if constexpr (std::is_same_v<X, double>) {
            std::uint64_t bits = 0;
            std::memcpy(&bits, &x, 8);
            out_ += 'G';
            for (int k = 7; k >= 0; --k) out_ += static_cast<char>((bits >> (8 * k)) & 0xFF);
          } else if constexpr (std::is_same_v<X, std::string>) {
            str(x);
          } else if constexpr (std::is_same_v<X, PyBytes>) {
            bytes(x.bytes);
          } else if constexpr (std::is_same_v<X, PyList>) {
            out_ += "](";
            for (const PyValue& item : x) save(item, depth + 1);
            out_ += 'e';
          } else if constexpr (std::is_same_v<X, PyTuple>) {
            out_ += '(';
            for (const PyValue& item : x.items) save(item, depth + 1);
            out_ += 't';
          } else if constexpr (std::is_same_v<X, PyDict>) {
            out_ += "}(";
            for (const auto& [k, value] : x) {
              save(k, depth + 1);
              save(value, depth + 1);
            }
            out_ += 'u';
          } else if constexpr (std::is_same_v<X, NdArray>) {
            array(x);
          }
        },
        v.v);
  }

  std::string out_;
};

}  // namespace

Pickle parse_pickle(std::string_view bytes, const std::string& name) {
  SafeReaderPolicy policy;
  PickleMachine machine(bytes, name, "", policy);
  const PickleNode* root = machine.run();
  Pickle result;
  result.protocol = machine.protocol();
  result.value = ValueBuilder(machine, bytes.size()).convert(root, 0);
  return result;
}

Pickle read_pickle(const std::filesystem::path& path, FileDigest* digest) {
  const std::string bytes = read_file(path, digest);
  return parse_pickle(bytes, path.string());
}

std::string pickle_dumps(const PyValue& value) { return Pickler().run(value); }

void write_pickle(const std::filesystem::path& path, const PyValue& value) {
  write_file_atomic(path, pickle_dumps(value));
}

void write_pickle_arrays(const std::filesystem::path& path,
                         const std::vector<std::pair<std::string, NdArray>>& arrays) {
  PyDict dict;
  dict.reserve(arrays.size());
  for (const auto& [key, array] : arrays) {
    PyValue k;
    k.v = key;
    PyValue v;
    v.v = array;
    dict.emplace_back(std::move(k), std::move(v));
  }
  PyValue value;
  value.v = std::move(dict);
  write_pickle(path, value);
}

}  // namespace tb
