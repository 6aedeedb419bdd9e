#include "datasets/formats/pickle.h"

#include <charconv>
#include <cstring>
#include <cstdint>
#include <deque>
#include <limits>
#include <unordered_map>

#include <fmt/ranges.h>

#include "core/atomic_file.h"
#include "core/error.h"
#include "datasets/formats/pickle_stack.h"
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
// The reader

namespace {

constexpr std::size_t kMaxDepth = 1000;

enum class NodeType {
  kNone, kBool, kInt, kFloat, kStr, kBytes, kList, kTuple, kDict, kSet,
  kArray, kObjectArray, kDtype, kGlobal, kArrayProto,
};

enum class GlobalKind { kReconstruct, kNdarray, kDtype, kFrombuffer, kScalar, kCodecsEncode, kBytes };

struct NodeExtra {
  NdArray array;                                    // kArray
  std::vector<std::int64_t> shape;                  // kObjectArray
  std::unordered_map<std::string, std::size_t> index;  // kDict: key -> pair position
};

struct Node {
  NodeType type = NodeType::kNone;
  bool b = false;
  std::int64_t i = 0;                 // kInt; GlobalKind for kGlobal
  double f = 0;
  std::string s;                      // kStr (UTF-8), kGlobal name, kDtype code
  // kBytes: the bytes; kStr: its latin-1 bytes once asked for (array data,
  // _codecs.encode). Shared, so memoised data used many times is never copied.
  std::shared_ptr<const std::string> blob;
  std::string key;                    // canonical dict-key text, once computed
  char endian = '=';                  // kDtype
  std::vector<Node*> items;           // kList kTuple kSet kObjectArray; kDict: k0 v0 k1 v1 ...
  std::unique_ptr<NodeExtra> extra;

  NodeExtra& x() {
    if (!extra) extra = std::make_unique<NodeExtra>();
    return *extra;
  }
};

const char* node_type_name(NodeType t) {
  switch (t) {
    case NodeType::kNone: return "None";
    case NodeType::kBool: return "bool";
    case NodeType::kInt: return "int";
    case NodeType::kFloat: return "float";
    case NodeType::kStr: return "str";
    case NodeType::kBytes: return "bytes";
    case NodeType::kList: return "list";
    case NodeType::kTuple: return "tuple";
    case NodeType::kDict: return "dict";
    case NodeType::kSet: return "set";
    case NodeType::kArray: return "ndarray";
    case NodeType::kObjectArray: return "object ndarray";
    case NodeType::kDtype: return "numpy.dtype";
    case NodeType::kGlobal: return "global";
    case NodeType::kArrayProto: return "ndarray without state";
  }
  return "?";
}

// Printable form of untrusted text for error messages.
std::string printable(std::string_view s) {
  std::string out;
  for (const char ch : s.substr(0, 200)) {
    const auto c = static_cast<unsigned char>(ch);
    if (c >= 0x20 && c < 0x7F) {
      out += ch;
    } else {
      out += fmt::format("\\x{:02x}", c);
    }
  }
  if (s.size() > 200) out += "...";
  return out;
}

class Unpickler {
 public:
  Unpickler(std::string_view data, const std::string& name) : data_(data), name_(name) {}
  Unpickler(const Unpickler&) = delete;  // stack_'s callback holds `this`
  Unpickler& operator=(const Unpickler&) = delete;

  Pickle run() {
    Pickle result;
    while (true) {
      if (pos_ >= data_.size()) fail(pos_, "truncated: no STOP opcode");
      op_at_ = pos_;
      const auto op = static_cast<unsigned char>(data_[pos_++]);
      if (op == '.') {
        if (stack_.empty()) fail(op_at_, "STOP with an empty stack");
        Node* top = stack_.back();
        result.protocol = protocol_;
        budget_ = 16 * data_.size() + 1024;
        byte_budget_ = 16 * data_.size() + (1 << 20);
        result.value = convert(top, 0);
        return result;
      }
      step(op);
    }
  }

 private:
  // -- errors and input
  [[noreturn]] void fail(std::size_t at, const std::string& what) const {
    throw format_error(name_, fmt::format("byte {}", at), what);
  }
  void need(std::size_t n) const {
    if (n > data_.size() - pos_) {
      fail(op_at_, fmt::format("truncated: opcode 0x{:02x} needs {} more bytes, {} left",
                               static_cast<unsigned char>(data_[op_at_]), n, data_.size() - pos_));
    }
  }
  std::string_view take(std::size_t n) {
    need(n);
    const std::string_view out = data_.substr(pos_, n);
    pos_ += n;
    return out;
  }
  std::uint64_t uint_le(std::size_t n) {
    const std::string_view b = take(n);
    std::uint64_t v = 0;
    for (std::size_t k = n; k-- > 0;) v = (v << 8) | static_cast<unsigned char>(b[k]);
    return v;
  }
  std::size_t length(std::size_t n) {
    const std::uint64_t len = uint_le(n);
    if (len > data_.size() - pos_) {
      fail(op_at_, fmt::format("truncated: a length of {} bytes with {} left", len, data_.size() - pos_));
    }
    return static_cast<std::size_t>(len);
  }
  std::string_view line() {
    const std::size_t end = data_.find('\n', pos_);
    if (end == std::string_view::npos) fail(op_at_, "truncated: a text argument without its newline");
    const std::string_view out = data_.substr(pos_, end - pos_);
    pos_ = end + 1;
    return out;
  }

  // -- nodes and the stack
  Node* make(NodeType t) {
    nodes_.emplace_back();
    nodes_.back().type = t;
    return &nodes_.back();
  }
  // PUT, BINPUT, LONG_BINPUT, MEMOIZE: the key (read first), then the top value.
  void memo_put(std::uint64_t key) { stack_.memo_put(key, stack_.top()); }

  Node* int_node(std::int64_t v) {
    Node* n = make(NodeType::kInt);
    n->i = v;
    return n;
  }
  Node* str_node(std::string s) {
    Node* n = make(NodeType::kStr);
    n->s = std::move(s);
    return n;
  }
  Node* utf8_node(std::string_view bytes) {
    const std::size_t bad = invalid_utf8_at(bytes);
    if (bad != std::string_view::npos) fail(op_at_, fmt::format("invalid UTF-8 in a str at offset {} of it", bad));
    return str_node(std::string(bytes));
  }
  Node* bytes_node(std::string s) { return blob_node(std::make_shared<const std::string>(std::move(s))); }
  Node* blob_node(std::shared_ptr<const std::string> blob) {
    Node* n = make(NodeType::kBytes);
    n->blob = std::move(blob);
    return n;
  }
  // The latin-1 bytes of a str node (cached), or null when a character is above U+00FF.
  std::shared_ptr<const std::string> latin1_of(Node* n) {
    if (!n->blob) {
      std::string out;
      if (!utf8_to_latin1(n->s, &out)) return nullptr;
      n->blob = std::make_shared<const std::string>(std::move(out));
    }
    return n->blob;
  }
  Node* tuple_node(std::vector<Node*> items) {
    Node* n = make(NodeType::kTuple);
    n->items = std::move(items);
    return n;
  }

  std::int64_t parse_decimal(std::string_view text) {
    std::string_view t = text;
    while (!t.empty() && (t.back() == ' ' || t.back() == '\r')) t.remove_suffix(1);
    if (!t.empty() && t.back() == 'L') t.remove_suffix(1);
    if (!t.empty() && t.front() == '+') t.remove_prefix(1);
    std::int64_t v = 0;
    const auto [ptr, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
    if (ec == std::errc::result_out_of_range) fail(op_at_, fmt::format("integer {} is wider than 64 bits", printable(text)));
    if (ec != std::errc() || ptr != t.data() + t.size() || t.empty()) {
      fail(op_at_, fmt::format("expected a decimal integer, got '{}'", printable(text)));
    }
    return v;
  }

  // Two's complement little-endian integer of n bytes.
  std::int64_t long_bytes(std::string_view b) {
    if (b.empty()) return 0;
    const bool negative = static_cast<unsigned char>(b.back()) & 0x80;
    for (std::size_t k = 8; k < b.size(); ++k) {
      if (static_cast<unsigned char>(b[k]) != (negative ? 0xFF : 0x00)) fail(op_at_, "integer wider than 64 bits");
    }
    std::uint64_t v = negative ? ~std::uint64_t{0} : 0;
    const std::size_t n = std::min<std::size_t>(b.size(), 8);
    for (std::size_t k = n; k-- > 0;) {
      v = (v << 8) | static_cast<unsigned char>(b[k]);
    }
    if (n < 8 && negative) v |= ~std::uint64_t{0} << (8 * n);
    const auto result = static_cast<std::int64_t>(v);
    if (b.size() > 8 && ((result < 0) != negative)) fail(op_at_, "integer wider than 64 bits");
    return result;
  }

  // Python 2 repr of a byte string: 'abc' with \\ \' \n \xhh \ooo escapes.
  std::string py2_string_literal(std::string_view text) {
    while (!text.empty() && (text.back() == '\r' || text.back() == ' ')) text.remove_suffix(1);
    if (text.size() < 2 || (text.front() != '\'' && text.front() != '"') || text.back() != text.front()) {
      fail(op_at_, "STRING argument is not a quoted literal");
    }
    text = text.substr(1, text.size() - 2);
    std::string out;
    out.reserve(text.size());
    for (std::size_t i = 0; i < text.size(); ++i) {
      if (text[i] != '\\') {
        out += text[i];
        continue;
      }
      if (++i >= text.size()) fail(op_at_, "STRING ends in a lone backslash");
      const char c = text[i];
      switch (c) {
        case '\\': out += '\\'; break;
        case '\'': out += '\''; break;
        case '"': out += '"'; break;
        case 'n': out += '\n'; break;
        case 'r': out += '\r'; break;
        case 't': out += '\t'; break;
        case 'a': out += '\a'; break;
        case 'b': out += '\b'; break;
        case 'f': out += '\f'; break;
        case 'v': out += '\v'; break;
        case '\n': break;
        case 'x': {
          if (i + 2 >= text.size()) fail(op_at_, "STRING: truncated \\x escape");
          unsigned v = 0;
          const auto [p, ec] = std::from_chars(text.data() + i + 1, text.data() + i + 3, v, 16);
          if (ec != std::errc() || p != text.data() + i + 3) fail(op_at_, "STRING: bad \\x escape");
          out += static_cast<char>(v);
          i += 2;
          break;
        }
        default:
          if (c >= '0' && c <= '7') {
            unsigned v = 0;
            std::size_t k = 0;
            while (k < 3 && i + k < text.size() && text[i + k] >= '0' && text[i + k] <= '7') {
              v = v * 8 + static_cast<unsigned>(text[i + k] - '0');
              ++k;
            }
            out += static_cast<char>(v & 0xFF);
            i += k - 1;
          } else {
            out += '\\';
            out += c;
          }
      }
    }
    return out;
  }

  // Python's raw-unicode-escape (UNICODE opcode): latin-1 bytes with \uXXXX
  // and \UXXXXXXXX escapes after an odd number of backslashes.
  std::string raw_unicode_escape(std::string_view text) {
    std::string out;
    out.reserve(text.size());
    std::size_t i = 0;
    while (i < text.size()) {
      const auto c = static_cast<unsigned char>(text[i]);
      if (c != '\\') {
        append_utf8(out, c);
        ++i;
        continue;
      }
      std::size_t run = 0;
      while (i < text.size() && text[i] == '\\') {
        out += '\\';
        ++run;
        ++i;
      }
      if (run % 2 == 0 || i >= text.size() || (text[i] != 'u' && text[i] != 'U')) continue;
      out.pop_back();
      const std::size_t digits = text[i] == 'u' ? 4 : 8;
      ++i;
      if (text.size() - i < digits) fail(op_at_, "UNICODE: truncated \\u escape");
      std::uint32_t cp = 0;
      const auto [p, ec] = std::from_chars(text.data() + i, text.data() + i + digits, cp, 16);
      if (ec != std::errc() || p != text.data() + i + digits) fail(op_at_, "UNICODE: bad \\u escape");
      if (cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF)) {
        fail(op_at_, fmt::format("UNICODE: code point U+{:04X} is not a character", cp));
      }
      append_utf8(out, cp);
      i += digits;
    }
    return out;
  }

  // -- globals
  Node* global(const std::string& module, const std::string& name) {
    static const std::unordered_map<std::string, GlobalKind> kAllowed = {
        {"numpy.core.multiarray._reconstruct", GlobalKind::kReconstruct},
        {"numpy._core.multiarray._reconstruct", GlobalKind::kReconstruct},
        {"numpy.ndarray", GlobalKind::kNdarray},
        {"numpy.dtype", GlobalKind::kDtype},
        {"numpy.core.numeric._frombuffer", GlobalKind::kFrombuffer},
        {"numpy._core.numeric._frombuffer", GlobalKind::kFrombuffer},
        {"numpy.core.multiarray.scalar", GlobalKind::kScalar},
        {"numpy._core.multiarray.scalar", GlobalKind::kScalar},
        {"_codecs.encode", GlobalKind::kCodecsEncode},
        {"__builtin__.bytes", GlobalKind::kBytes},
        {"builtins.bytes", GlobalKind::kBytes},
    };
    const std::string full = module + "." + name;
    const auto it = kAllowed.find(full);
    if (it == kAllowed.end()) {
      fail(op_at_, fmt::format("refused global '{}': the safe reader accepts only numpy arrays and plain Python values",
                               printable(full)));
    }
    Node* n = make(NodeType::kGlobal);
    n->i = static_cast<std::int64_t>(it->second);
    n->s = full;
    return n;
  }

  std::vector<std::int64_t> shape_of(Node* n, const char* what) {
    if (n->type != NodeType::kTuple && n->type != NodeType::kList) {
      fail(op_at_, fmt::format("{}: expected a shape tuple, got a {}", what, node_type_name(n->type)));
    }
    std::vector<std::int64_t> shape;
    for (Node* d : n->items) {
      if (d->type != NodeType::kInt) {
        fail(op_at_, fmt::format("{}: dimension {} of the shape is a {}, not an integer", what, shape.size() + 1, node_type_name(d->type)));
      }
      if (d->i < 0) fail(op_at_, fmt::format("{}: dimension {} of the shape is negative ({})", what, shape.size() + 1, d->i));
      shape.push_back(d->i);
    }
    return shape;
  }

  std::string dtype_descr(Node* d, const char* what) {
    if (d->type != NodeType::kDtype) fail(op_at_, fmt::format("{}: expected a numpy.dtype, got a {}", what, node_type_name(d->type)));
    if (d->s == "O" || d->s == "O8" || d->s == "O4") return "|O";
    return normalise_dtype(std::string(1, d->endian) + d->s);
  }

  // The bytes of an array's data: bytes, bytearray, or a latin-1 str (Python 2).
  std::shared_ptr<const std::string> raw_data(Node* n, const char* what) {
    if (n->type == NodeType::kBytes) return n->blob;
    if (n->type == NodeType::kStr) {
      auto out = latin1_of(n);
      if (!out) fail(op_at_, fmt::format("{}: array data in a str with characters above U+00FF", what));
      return out;
    }
    fail(op_at_, fmt::format("{}: expected the array's bytes, got a {}", what, node_type_name(n->type)));
  }

  void make_array(Node* target, const std::string& descr, std::vector<std::int64_t> shape, bool fortran,
                  std::shared_ptr<const std::string> blob, const char* what) {
    const std::string& bytes = *blob;
    if (!is_supported_dtype(descr)) fail(op_at_, fmt::format("{}: unsupported array dtype '{}'", what, printable(descr)));
    NdArray a;
    a.dtype = descr;
    a.shape = std::move(shape);
    a.fortran_order = fortran;
    std::int64_t count = 0;
    try {
      count = a.element_count();
    } catch (const FormatError&) {
      fail(op_at_, fmt::format("{}: the shape ({}) holds more than 2^63 - 1 elements, beyond the limit of an array", what,
                               fmt::join(a.shape, ", ")));
    }
    const std::size_t item = a.item_size();
    if (static_cast<std::uint64_t>(count) > bytes.size() / item || static_cast<std::size_t>(count) * item != bytes.size()) {
      const bool fewer = static_cast<std::uint64_t>(count) > bytes.size() / item;
      fail(op_at_, fmt::format("{}: the shape ({}) holds {} elements of '{}' ({} bytes each), but the payload holds {}{} bytes", what,
                               fmt::join(a.shape, ", "), count, descr, item, fewer ? "only " : "", bytes.size()));
    }
    a.data = reinterpret_cast<const std::byte*>(bytes.data());
    a.nbytes = bytes.size();
    a.owner = std::move(blob);
    target->type = NodeType::kArray;
    target->x().array = std::move(a);
  }

  Node* call(Node* callable, Node* args, const char* opname) {
    if (callable->type != NodeType::kGlobal) fail(op_at_, fmt::format("{} of a {}, which is not callable", opname, node_type_name(callable->type)));
    if (args->type != NodeType::kTuple) fail(op_at_, fmt::format("{}: arguments are a {}, not a tuple", opname, node_type_name(args->type)));
    const auto& a = args->items;
    const auto want = [&](std::size_t lo, std::size_t hi) {
      if (a.size() < lo || a.size() > hi) {
        fail(op_at_, fmt::format("{}() called with {} arguments", callable->s, a.size()));
      }
    };
    switch (static_cast<GlobalKind>(callable->i)) {
      case GlobalKind::kReconstruct: {
        want(3, 3);
        if (a[0]->type != NodeType::kGlobal || static_cast<GlobalKind>(a[0]->i) != GlobalKind::kNdarray) {
          fail(op_at_, "_reconstruct: the first argument must be numpy.ndarray");
        }
        return make(NodeType::kArrayProto);
      }
      case GlobalKind::kNdarray:
        fail(op_at_, "numpy.ndarray called directly is not supported");
      case GlobalKind::kDtype: {
        want(1, 3);
        if (a[0]->type != NodeType::kStr) fail(op_at_, "numpy.dtype: expected a type code string");
        Node* d = make(NodeType::kDtype);
        d->s = a[0]->s;
        if (d->s.size() > 16) fail(op_at_, "numpy.dtype: type code too long");
        return d;
      }
      case GlobalKind::kFrombuffer: {
        want(4, 4);
        const std::string descr = dtype_descr(a[1], "_frombuffer");
        const std::vector<std::int64_t> shape = shape_of(a[2], "_frombuffer");
        if (a[3]->type != NodeType::kStr || (a[3]->s != "C" && a[3]->s != "F" && a[3]->s != "A")) {
          fail(op_at_, "_frombuffer: the order must be 'C' or 'F'");
        }
        if (a[0]->type != NodeType::kBytes) fail(op_at_, fmt::format("_frombuffer: expected the array's bytes, got a {}", node_type_name(a[0]->type)));
        Node* n = make(NodeType::kArrayProto);
        make_array(n, descr, shape, a[3]->s == "F", a[0]->blob, "_frombuffer");
        return n;
      }
      case GlobalKind::kScalar: {
        want(1, 2);
        const std::string descr = dtype_descr(a[0], "scalar");
        if (descr == "|O") {
          if (a.size() < 2) fail(op_at_, "scalar: an object scalar without its value");
          return a[1];
        }
        if (a.size() < 2) fail(op_at_, "scalar: no data");
        Node* n = make(NodeType::kArrayProto);
        make_array(n, descr, {}, false, raw_data(a[1], "scalar"), "scalar");
        const NdArray& arr = n->x().array;
        if (descr[1] == 'f') {
          Node* out = make(NodeType::kFloat);
          out->f = arr.to_vector<double>()[0];
          return out;
        }
        if (descr == "|b1") {
          Node* out = make(NodeType::kBool);
          out->b = arr.to_vector<std::int64_t>()[0] != 0;
          return out;
        }
        if (descr == "<u8") {
          std::uint64_t u = 0;
          std::memcpy(&u, arr.data, 8);
          if (u > static_cast<std::uint64_t>(INT64_MAX)) fail(op_at_, "scalar: a uint64 beyond the int64 range");
        }
        return int_node(arr.to_vector<std::int64_t>()[0]);
      }
      case GlobalKind::kCodecsEncode: {
        want(1, 2);
        if (a[0]->type != NodeType::kStr) fail(op_at_, "_codecs.encode: expected a str");
        const std::string encoding = a.size() > 1 && a[1]->type == NodeType::kStr ? a[1]->s : "utf-8";
        if (encoding == "latin1" || encoding == "latin-1" || encoding == "iso-8859-1") {
          auto out = latin1_of(a[0]);
          if (!out) fail(op_at_, "_codecs.encode: a character above U+00FF for latin-1");
          return blob_node(std::move(out));
        }
        if (encoding == "utf-8" || encoding == "utf8") return bytes_node(a[0]->s);
        fail(op_at_, fmt::format("_codecs.encode: unsupported encoding '{}'", printable(encoding)));
      }
      case GlobalKind::kBytes:
        if (!a.empty()) fail(op_at_, "bytes() with arguments is not supported");
        return bytes_node("");
    }
    fail(op_at_, "unknown global");
  }

  void build(Node* target, Node* state) {
    if (target->type == NodeType::kDtype) {
      if (state->type != NodeType::kTuple || state->items.size() < 2 || state->items[1]->type != NodeType::kStr) {
        fail(op_at_, "numpy.dtype state: expected (version, byte order, ...)");
      }
      const auto& st = state->items;
      const std::string& order = st[1]->s;
      if (order != "<" && order != ">" && order != "|" && order != "=") fail(op_at_, fmt::format("numpy.dtype: byte order '{}'", printable(order)));
      for (std::size_t k = 2; k < std::min<std::size_t>(st.size(), 5); ++k) {
        if (st[k]->type != NodeType::kNone) fail(op_at_, "structured or sub-array dtypes are not supported");
      }
      target->endian = order[0];
      return;
    }
    if (target->type == NodeType::kArrayProto) {
      if (state->type != NodeType::kTuple || (state->items.size() != 5 && state->items.size() != 4)) {
        fail(op_at_, "ndarray state: expected (version, shape, dtype, is_fortran, data)");
      }
      const auto& st = state->items;
      const std::size_t o = st.size() == 5 ? 1 : 0;
      std::vector<std::int64_t> shape = shape_of(st[o], "ndarray state");
      const std::string descr = dtype_descr(st[o + 1], "ndarray state");
      Node* isf = st[o + 2];
      if (isf->type != NodeType::kBool && isf->type != NodeType::kInt) fail(op_at_, "ndarray state: is_fortran must be a bool");
      const bool fortran = isf->type == NodeType::kBool ? isf->b : isf->i != 0;
      Node* payload = st[o + 3];
      if (descr == "|O") {
        if (payload->type != NodeType::kList) fail(op_at_, "object ndarray state: expected a list of objects");
        NdArray probe;
        probe.shape = shape;
        std::int64_t count = 0;
        try {
          count = probe.element_count();
        } catch (const FormatError&) {
          fail(op_at_, fmt::format("object ndarray: the shape ({}) holds more than 2^63 - 1 elements, beyond the limit of an array",
                                   fmt::join(shape, ", ")));
        }
        if (static_cast<std::uint64_t>(count) != payload->items.size()) {
          fail(op_at_, fmt::format("object ndarray: shape holds {} elements, the list {}", count, payload->items.size()));
        }
        target->type = NodeType::kObjectArray;
        target->items = payload->items;
        target->x().shape = std::move(shape);
        return;
      }
      make_array(target, descr, std::move(shape), fortran, raw_data(payload, "ndarray state"), "ndarray state");
      return;
    }
    fail(op_at_, fmt::format("BUILD on a {} is not supported", node_type_name(target->type)));
  }

  // A canonical text for a hashable key (dict keys), or false.
  bool key_text(Node* k, std::string* out, int depth = 0) {
    switch (k->type) {
      case NodeType::kStr: *out += "s" + std::to_string(k->s.size()) + ":" + k->s; return true;
      case NodeType::kBytes: *out += "b" + std::to_string(k->blob->size()) + ":" + *k->blob; return true;
      case NodeType::kInt: *out += "i" + std::to_string(k->i) + ";"; return true;
      case NodeType::kBool: *out += k->b ? "i1;" : "i0;"; return true;
      case NodeType::kFloat: *out += fmt::format("f{};", k->f); return true;
      case NodeType::kNone: *out += "n;"; return true;
      case NodeType::kTuple:
        if (depth > 32) return false;
        *out += "t(";
        for (Node* item : k->items) {
          if (!key_text(item, out, depth + 1)) return false;
        }
        *out += ")";
        return true;
      default: return false;
    }
  }

  void set_item(Node* dict, Node* key, Node* value) {
    if (dict->type != NodeType::kDict) fail(op_at_, fmt::format("SETITEM on a {}, not a dict", node_type_name(dict->type)));
    if (key->key.empty() && !key_text(key, &key->key)) {
      fail(op_at_, fmt::format("a dict key of type {} is not hashable", node_type_name(key->type)));
    }
    auto& index = dict->x().index;
    const auto it = index.find(key->key);
    if (it != index.end()) {
      dict->items[2 * it->second + 1] = value;
      return;
    }
    index.emplace(key->key, dict->items.size() / 2);
    dict->items.push_back(key);
    dict->items.push_back(value);
  }

  void step(unsigned char op) {
    switch (op) {
      case 0x80: {  // PROTO
        protocol_ = static_cast<int>(uint_le(1));
        if (protocol_ > 5) fail(op_at_, fmt::format("unsupported pickle protocol {} (expected 0 to 5)", protocol_));
        return;
      }
      case 0x95:  // FRAME
        length(8);
        return;
      case '(':  // MARK
        if (stack_.mark_count() >= kMaxDepth) fail(op_at_, fmt::format("nesting deeper than {} marks", kMaxDepth));
        stack_.mark();
        return;
      case '0': stack_.pop(); return;                // POP
      case '1': stack_.pop_mark(); return;           // POP_MARK
      case '2': stack_.push(stack_.top()); return;   // DUP
      case 'N': stack_.push(make(NodeType::kNone)); return;
      case 0x88:
      case 0x89: {
        Node* n = make(NodeType::kBool);
        n->b = op == 0x88;
        stack_.push(n);
        return;
      }
      case 'I': {  // INT
        const std::string_view text = line();
        if (text == "00" || text == "01") {
          Node* n = make(NodeType::kBool);
          n->b = text == "01";
          stack_.push(n);
        } else {
          stack_.push(int_node(parse_decimal(text)));
        }
        return;
      }
      case 'J': stack_.push(int_node(static_cast<std::int32_t>(static_cast<std::uint32_t>(uint_le(4))))); return;
      case 'K': stack_.push(int_node(static_cast<std::int64_t>(uint_le(1)))); return;
      case 'M': stack_.push(int_node(static_cast<std::int64_t>(uint_le(2)))); return;
      case 'L': stack_.push(int_node(parse_decimal(line()))); return;
      case 0x8a: stack_.push(int_node(long_bytes(take(length(1))))); return;
      case 0x8b: stack_.push(int_node(long_bytes(take(length(4))))); return;
      case 'F': {
        std::string_view text = line();
        while (!text.empty() && (text.back() == ' ' || text.back() == '\r')) text.remove_suffix(1);
        Node* n = make(NodeType::kFloat);
        const auto [p, ec] = std::from_chars(text.data(), text.data() + text.size(), n->f);
        if (ec != std::errc() || p != text.data() + text.size()) {
          if (text == "nan" || text == "inf" || text == "-inf") {
            n->f = text == "nan" ? std::numeric_limits<double>::quiet_NaN()
                                 : (text == "inf" ? 1 : -1) * std::numeric_limits<double>::infinity();
          } else {
            fail(op_at_, fmt::format("FLOAT: expected a number, got '{}'", printable(text)));
          }
        }
        stack_.push(n);
        return;
      }
      case 'G': {
        const std::string_view b = take(8);
        std::uint64_t bits = 0;
        for (const char c : b) bits = (bits << 8) | static_cast<unsigned char>(c);
        Node* n = make(NodeType::kFloat);
        std::memcpy(&n->f, &bits, 8);
        stack_.push(n);
        return;
      }
      case 'S': stack_.push(str_node(latin1_to_utf8(py2_string_literal(line())))); return;
      case 'T': stack_.push(str_node(latin1_to_utf8(take(length(4))))); return;
      case 'U': stack_.push(str_node(latin1_to_utf8(take(length(1))))); return;
      case 'V': stack_.push(str_node(raw_unicode_escape(line()))); return;
      case 'X': stack_.push(utf8_node(take(length(4)))); return;
      case 0x8c: stack_.push(utf8_node(take(length(1)))); return;
      case 0x8d: stack_.push(utf8_node(take(length(8)))); return;
      case 'B': stack_.push(bytes_node(std::string(take(length(4))))); return;
      case 'C': stack_.push(bytes_node(std::string(take(length(1))))); return;
      case 0x8e: stack_.push(bytes_node(std::string(take(length(8))))); return;
      case 0x96: stack_.push(bytes_node(std::string(take(length(8))))); return;  // BYTEARRAY8
      case 0x97:
        fail(op_at_, "NEXT_BUFFER: protocol 5 out-of-band buffers are not supported (none are supplied)");
      case 0x98:
        fail(op_at_, "READONLY_BUFFER: protocol 5 out-of-band buffers are not supported (none are supplied)");
      case ']': stack_.push(make(NodeType::kList)); return;
      case '}': stack_.push(make(NodeType::kDict)); return;
      case ')': stack_.push(tuple_node({})); return;
      case 0x8f: stack_.push(make(NodeType::kSet)); return;
      case 'l': {
        Node* n = make(NodeType::kList);
        n->items = stack_.pop_mark();
        stack_.push(n);
        return;
      }
      case 't': stack_.push(tuple_node(stack_.pop_mark())); return;
      case 0x85: {
        Node* a = stack_.pop();
        stack_.push(tuple_node({a}));
        return;
      }
      case 0x86: {
        Node* b = stack_.pop();
        Node* a = stack_.pop();
        stack_.push(tuple_node({a, b}));
        return;
      }
      case 0x87: {
        Node* c = stack_.pop();
        Node* b = stack_.pop();
        Node* a = stack_.pop();
        stack_.push(tuple_node({a, b, c}));
        return;
      }
      case 'd': {
        std::vector<Node*> items = stack_.pop_mark();
        if (items.size() % 2) fail(op_at_, "DICT with an odd number of items");
        Node* d = make(NodeType::kDict);
        for (std::size_t k = 0; k < items.size(); k += 2) set_item(d, items[k], items[k + 1]);
        stack_.push(d);
        return;
      }
      case 0x91: {
        Node* n = make(NodeType::kSet);
        n->items = stack_.pop_mark();
        stack_.push(n);
        return;
      }
      case 'a': {
        Node* v = stack_.pop();
        Node* list = stack_.top();
        if (list->type != NodeType::kList) fail(op_at_, fmt::format("APPEND to a {}, not a list", node_type_name(list->type)));
        list->items.push_back(v);
        return;
      }
      case 'e': {
        std::vector<Node*> items = stack_.pop_mark();
        Node* list = stack_.top();
        if (list->type != NodeType::kList) fail(op_at_, fmt::format("APPENDS to a {}, not a list", node_type_name(list->type)));
        list->items.insert(list->items.end(), items.begin(), items.end());
        return;
      }
      case 0x90: {
        std::vector<Node*> items = stack_.pop_mark();
        Node* set = stack_.top();
        if (set->type != NodeType::kSet) fail(op_at_, fmt::format("ADDITEMS to a {}, not a set", node_type_name(set->type)));
        set->items.insert(set->items.end(), items.begin(), items.end());
        return;
      }
      case 's': {
        Node* v = stack_.pop();
        Node* k = stack_.pop();
        set_item(stack_.top(), k, v);
        return;
      }
      case 'u': {
        std::vector<Node*> items = stack_.pop_mark();
        if (items.size() % 2) fail(op_at_, "SETITEMS with an odd number of items");
        Node* d = stack_.top();
        for (std::size_t k = 0; k < items.size(); k += 2) set_item(d, items[k], items[k + 1]);
        return;
      }
      case 'g': memo_get_push(static_cast<std::uint64_t>(parse_decimal(line()))); return;
      case 'h': memo_get_push(uint_le(1)); return;
      case 'j': memo_get_push(uint_le(4)); return;
      case 'p': memo_put(static_cast<std::uint64_t>(parse_decimal(line()))); return;
      case 'q': memo_put(uint_le(1)); return;
      case 'r': memo_put(uint_le(4)); return;
      case 0x94: memo_put(stack_.memo_size()); return;
      case 'c': {
        const std::string module(line());
        const std::string name(line());
        stack_.push(global(module, name));
        return;
      }
      case 0x93: {
        Node* name = stack_.pop();
        Node* module = stack_.pop();
        if (name->type != NodeType::kStr || module->type != NodeType::kStr) fail(op_at_, "STACK_GLOBAL needs two str");
        stack_.push(global(module->s, name->s));
        return;
      }
      case 'R': {
        Node* args = stack_.pop();
        Node* callable = stack_.pop();
        stack_.push(call(callable, args, "REDUCE"));
        return;
      }
      case 'b': {
        Node* state = stack_.pop();
        build(stack_.top(), state);
        return;
      }
      case 'i': {
        const std::string module(line());
        const std::string name(line());
        Node* callable = global(module, name);
        stack_.push(call(callable, tuple_node(stack_.pop_mark()), "INST"));
        return;
      }
      case 'o': {
        std::vector<Node*> items = stack_.pop_mark();
        if (items.empty()) fail(op_at_, "OBJ without a class");
        Node* callable = items.front();
        items.erase(items.begin());
        stack_.push(call(callable, tuple_node(std::move(items)), "OBJ"));
        return;
      }
      case 0x81:
      case 0x92: {
        if (op == 0x92) stack_.pop();  // kwargs
        stack_.pop();
        Node* cls = stack_.pop();
        fail(op_at_, fmt::format("NEWOBJ of {} is not supported", cls->type == NodeType::kGlobal ? cls->s : node_type_name(cls->type)));
      }
      case 'P':
      case 'Q':
        fail(op_at_, "persistent ids (PERSID) are not supported");
      case 0x82:
      case 0x83:
      case 0x84:
        fail(op_at_, "extension codes (EXT1/EXT2/EXT4) are not supported");
      default:
        fail(op_at_, fmt::format("unknown opcode 0x{:02x}", op));
    }
  }

  void memo_get_push(std::uint64_t key) { stack_.push(stack_.memo_get(key)); }

  // -- the Python value
  void charge_bytes(std::size_t n) {
    if (n > byte_budget_) fail(data_.size(), "the pickle expands to too many bytes through shared references");
    byte_budget_ -= n;
  }
  PyValue convert(Node* n, std::size_t depth) {
    if (depth > kMaxDepth) fail(data_.size(), fmt::format("nesting deeper than {} (or a recursive structure)", kMaxDepth));
    if (budget_ == 0) fail(data_.size(), "the pickle expands to too many values through shared references");
    --budget_;
    PyValue out;
    switch (n->type) {
      case NodeType::kNone: break;
      case NodeType::kBool: out.v = n->b; break;
      case NodeType::kInt: out.v = n->i; break;
      case NodeType::kFloat: out.v = n->f; break;
      case NodeType::kStr:
        charge_bytes(n->s.size());
        out.v = n->s;
        break;
      case NodeType::kBytes:
        charge_bytes(n->blob->size());
        out.v = PyBytes{*n->blob};
        break;
      case NodeType::kList:
      case NodeType::kSet: {
        PyList list;
        list.reserve(n->items.size());
        for (Node* item : n->items) list.push_back(convert(item, depth + 1));
        out.v = std::move(list);
        break;
      }
      case NodeType::kTuple: {
        PyTuple t;
        t.items.reserve(n->items.size());
        for (Node* item : n->items) t.items.push_back(convert(item, depth + 1));
        out.v = std::move(t);
        break;
      }
      case NodeType::kDict: {
        PyDict d;
        d.reserve(n->items.size() / 2);
        for (std::size_t k = 0; k + 1 < n->items.size(); k += 2) {
          d.emplace_back(convert(n->items[k], depth + 1), convert(n->items[k + 1], depth + 1));
        }
        out.v = std::move(d);
        break;
      }
      case NodeType::kArray: out.v = n->extra->array; break;
      case NodeType::kObjectArray:
        if (n->extra->shape.empty()) return convert(n->items.at(0), depth + 1);
        {
          PyList list;
          for (Node* item : n->items) list.push_back(convert(item, depth + 1));
          out.v = std::move(list);
        }
        break;
      case NodeType::kDtype:
      case NodeType::kGlobal:
      case NodeType::kArrayProto:
        fail(data_.size(), fmt::format("the pickle's value holds a {} that is not data", node_type_name(n->type)));
    }
    return out;
  }

  std::string_view data_;
  const std::string& name_;
  std::size_t pos_ = 0;
  std::size_t op_at_ = 0;
  int protocol_ = 0;
  std::deque<Node> nodes_;
  PickleStack<Node*> stack_{[this](const std::string& what) { fail(op_at_, what); }};
  std::size_t budget_ = 0;
  std::size_t byte_budget_ = 0;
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
  Unpickler u(bytes, name);
  return u.run();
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
