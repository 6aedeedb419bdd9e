#include "datasets/formats/pickle_machine.h"

#include <algorithm>
#include <charconv>
#include <cstring>
#include <limits>

#include <fmt/format.h>

#include "core/error.h"
#include "core/strings.h"
#include "datasets/formats/text_encoding.h"

namespace tb {

std::string pickle_printable(std::string_view s) {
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

// ---------------------------------------------------------------------------
// PicklePolicy: the defaults

const PickleRules& PicklePolicy::rules() const {
  static const PickleRules kRules;
  return kRules;
}

PickleNode* PicklePolicy::new_object(PickleMachine& m, PickleNode* cls, PickleNode*, const char* op) {
  m.fail(fmt::format("{} of {} is not supported", op, cls->type == PickleType::kGlobal ? cls->s : m.a_type(cls)));
}

void PicklePolicy::build(PickleMachine& m, PickleNode* target, PickleNode*) {
  m.fail(fmt::format("BUILD on {} is not supported", m.a_type(target)));
}

PickleNode* PicklePolicy::persistent_load(PickleMachine& m, PickleNode*) {
  m.fail("persistent ids (PERSID) are not supported");
}

std::string PicklePolicy::opcode_refusal(unsigned char op) const {
  return fmt::format("opcode 0x{:02x} is not read here", op);
}

// ---------------------------------------------------------------------------
// The machine: construction, errors, nodes

PickleMachine::PickleMachine(std::string_view data, const std::string& file, std::string place, PicklePolicy& policy)
    : data_(data), file_(file), place_(std::move(place)), policy_(policy), rules_(policy.rules()) {
  if (rules_.opcodes.empty()) {
    reads_.fill(true);
  } else {
    for (const char op : rules_.opcodes) reads_[static_cast<unsigned char>(op)] = true;
  }
}

PickleNode* PickleMachine::run() {
  while (true) {
    if (pos_ >= data_.size()) {
      op_at_ = pos_;
      fail(fmt::format("{}: no STOP opcode", rules_.truncated));
    }
    op_at_ = pos_;
    const auto op = static_cast<unsigned char>(data_[pos_++]);
    if (op == '.') {
      if (stack_.empty()) fail("STOP with an empty stack");
      return stack_.pop();
    }
    step(op);
  }
}

void PickleMachine::fail(const std::string& what) const {
  throw format_error(file_, where(), what);
}

void PickleMachine::fail_end(const std::string& what) const {
  throw format_error(file_, fmt::format("{}byte {}", place_, data_.size()), what);
}

std::string PickleMachine::where() const { return fmt::format("{}byte {}", place_, op_at_); }

std::string PickleMachine::a_type(const PickleNode* n) const {
  switch (n->type) {
    case PickleType::kNone: return "None";
    case PickleType::kBool: return "a bool";
    case PickleType::kInt: return "an int";
    case PickleType::kFloat: return "a float";
    case PickleType::kStr: return "a str";
    case PickleType::kBytes: return "a bytes";
    case PickleType::kList: return "a list";
    case PickleType::kTuple: return "a tuple";
    case PickleType::kDict: return "a dict";
    case PickleType::kSet: return "a set";
    case PickleType::kGlobal: return "a class or function";
    case PickleType::kObject: return policy_.object_name(*n);
  }
  return "?";
}

void PickleMachine::arity(const PickleNode* callable, const std::vector<PickleNode*>& args, std::size_t lo,
                          std::size_t hi) const {
  if (args.size() >= lo && args.size() <= hi) return;
  fail(lo == hi ? fmt::format("{}() called with {} arguments, expected {}", callable->s, args.size(), lo)
                : fmt::format("{}() called with {} arguments, expected {} to {}", callable->s, args.size(), lo, hi));
}

PickleNode* PickleMachine::call(PickleNode* callable, PickleNode* args, const char* op) {
  if (callable->type != PickleType::kGlobal) fail(fmt::format("{} of {}, which is not callable", op, a_type(callable)));
  if (args->type != PickleType::kTuple) {
    fail(fmt::format("{} of {}: the arguments are {}, not a tuple", op, callable->s, a_type(args)));
  }
  return policy_.call(*this, callable, args->items, op);
}

std::string PickleMachine::utf8(std::string_view bytes) const {
  const std::size_t bad = invalid_utf8_at(bytes);
  if (bad != std::string_view::npos) fail(fmt::format("invalid UTF-8 at byte {} of a str", bad));
  return std::string(bytes);
}

std::shared_ptr<const std::string> PickleMachine::latin1_of(PickleNode* n) {
  if (!n->blob) {
    std::string out;
    if (!utf8_to_latin1(n->s, &out)) return nullptr;
    n->blob = std::make_shared<const std::string>(std::move(out));
  }
  return n->blob;
}

PickleNode* PickleMachine::make(PickleType t) {
  nodes_.emplace_back();
  nodes_.back().type = t;
  return &nodes_.back();
}
PickleNode* PickleMachine::make_int(std::int64_t v) {
  PickleNode* n = make(PickleType::kInt);
  n->i = v;
  return n;
}
PickleNode* PickleMachine::make_str(std::string s) {
  PickleNode* n = make(PickleType::kStr);
  n->s = std::move(s);
  return n;
}
PickleNode* PickleMachine::make_utf8(std::string_view bytes) { return make_str(utf8(bytes)); }
PickleNode* PickleMachine::make_bytes(std::string bytes) {
  return make_blob(std::make_shared<const std::string>(std::move(bytes)));
}
PickleNode* PickleMachine::make_blob(std::shared_ptr<const std::string> bytes) {
  PickleNode* n = make(PickleType::kBytes);
  n->blob = std::move(bytes);
  return n;
}
PickleNode* PickleMachine::make_tuple(std::vector<PickleNode*> items) {
  PickleNode* n = make(PickleType::kTuple);
  n->items = std::move(items);
  return n;
}
PickleNode* PickleMachine::global_node(std::string name, int tag) {
  PickleNode* n = make(PickleType::kGlobal);
  n->s = std::move(name);
  n->tag = tag;
  return n;
}
PickleNode* PickleMachine::object_node(int tag) {
  PickleNode* n = make(PickleType::kObject);
  n->tag = tag;
  return n;
}

void PickleMachine::push(PickleNode* n) {
  if (rules_.max_values != 0 && ++pushed_ > rules_.max_values) {
    fail(fmt::format("the pickle makes more than {} values{}", rules_.max_values, rules_.values_note));
  }
  stack_.push(n);
}

// ---------------------------------------------------------------------------
// Input

std::string_view PickleMachine::take(std::size_t n) {
  if (n > data_.size() - pos_) {
    fail(fmt::format("{}: opcode 0x{:02x} needs {} more bytes, {} left", rules_.truncated,
                     static_cast<unsigned char>(data_[op_at_]), n, data_.size() - pos_));
  }
  const std::string_view out = data_.substr(pos_, n);
  pos_ += n;
  return out;
}

std::uint64_t PickleMachine::uint_le(std::size_t n) {
  const std::string_view b = take(n);
  std::uint64_t v = 0;
  for (std::size_t k = n; k-- > 0;) v = (v << 8) | static_cast<unsigned char>(b[k]);
  return v;
}

std::size_t PickleMachine::length(std::size_t n) {
  const std::uint64_t len = uint_le(n);
  if (len > data_.size() - pos_) {
    fail(fmt::format("{}: a length of {} bytes with {} left", rules_.truncated, len, data_.size() - pos_));
  }
  return static_cast<std::size_t>(len);
}

std::string_view PickleMachine::line() {
  const std::size_t end = data_.find('\n', pos_);
  if (end == std::string_view::npos) fail(fmt::format("{}: a text argument without its newline", rules_.truncated));
  const std::string_view out = data_.substr(pos_, end - pos_);
  pos_ = end + 1;
  return out;
}

std::int64_t PickleMachine::parse_decimal(std::string_view text) const {
  std::string_view t = text;
  while (!t.empty() && (t.back() == ' ' || t.back() == '\r')) t.remove_suffix(1);
  if (!t.empty() && t.back() == 'L') t.remove_suffix(1);
  if (!t.empty() && t.front() == '+') t.remove_prefix(1);
  std::int64_t v = 0;
  const auto [ptr, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
  if (ec == std::errc::result_out_of_range) fail(fmt::format("integer {} is wider than 64 bits", pickle_printable(text)));
  if (ec != std::errc() || ptr != t.data() + t.size() || t.empty()) {
    fail(fmt::format("expected a decimal integer, got '{}'", pickle_printable(text)));
  }
  return v;
}

// Two's complement little-endian integer of n bytes (LONG1, LONG4).
std::int64_t PickleMachine::long_bytes(std::string_view b) const {
  if (b.empty()) return 0;
  const bool negative = static_cast<unsigned char>(b.back()) & 0x80;
  for (std::size_t k = 8; k < b.size(); ++k) {
    if (static_cast<unsigned char>(b[k]) != (negative ? 0xFF : 0x00)) fail("an integer wider than 64 bits");
  }
  std::uint64_t v = 0;
  const std::size_t n = std::min<std::size_t>(b.size(), 8);
  for (std::size_t k = n; k-- > 0;) v = (v << 8) | static_cast<unsigned char>(b[k]);
  if (n < 8 && negative) v |= ~std::uint64_t{0} << (8 * n);
  const auto result = static_cast<std::int64_t>(v);
  if (b.size() > 8 && ((result < 0) != negative)) fail("an integer wider than 64 bits");
  return result;
}

// FLOAT's text: a decimal number, nan, inf or -inf.
double PickleMachine::parse_float(std::string_view text) const {
  while (!text.empty() && (text.back() == ' ' || text.back() == '\r')) text.remove_suffix(1);
  double f = 0;
  const auto [p, ec] = std::from_chars(text.data(), text.data() + text.size(), f);
  if (ec == std::errc() && p == text.data() + text.size()) return f;
  if (text == "nan") return std::numeric_limits<double>::quiet_NaN();
  if (text == "inf" || text == "-inf") return (text == "inf" ? 1 : -1) * std::numeric_limits<double>::infinity();
  fail(fmt::format("FLOAT: expected a number, got '{}'", pickle_printable(text)));
}

// Python 2 repr of a byte string: 'abc' with \\ \' \n \xhh \ooo escapes.
std::string PickleMachine::py2_string_literal(std::string_view text) const {
  while (!text.empty() && (text.back() == '\r' || text.back() == ' ')) text.remove_suffix(1);
  if (text.size() < 2 || (text.front() != '\'' && text.front() != '"') || text.back() != text.front()) {
    fail("STRING argument is not a quoted literal");
  }
  text = text.substr(1, text.size() - 2);
  std::string out;
  out.reserve(text.size());
  for (std::size_t i = 0; i < text.size(); ++i) {
    if (text[i] != '\\') {
      out += text[i];
      continue;
    }
    if (++i >= text.size()) fail("STRING ends in a lone backslash");
    const char c = text[i];
    static constexpr std::string_view kFrom = "\\'\"nrtabfv", kTo = "\\'\"\n\r\t\a\b\f\v";
    if (const std::size_t k = kFrom.find(c); k != std::string_view::npos) {
      out += kTo[k];
    } else if (c == '\n') {
      // a line continuation: nothing
    } else if (c == 'x') {
      if (i + 2 >= text.size()) fail("STRING: truncated \\x escape");
      unsigned v = 0;
      const auto [p, ec] = std::from_chars(text.data() + i + 1, text.data() + i + 3, v, 16);
      if (ec != std::errc() || p != text.data() + i + 3) fail("STRING: bad \\x escape");
      out += static_cast<char>(v);
      i += 2;
    } else if (c >= '0' && c <= '7') {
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
  return out;
}

// Python's raw-unicode-escape (UNICODE opcode): latin-1 bytes with \uXXXX
// and \UXXXXXXXX escapes after an odd number of backslashes.
std::string PickleMachine::raw_unicode_escape(std::string_view text) const {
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
    if (text.size() - i < digits) fail("UNICODE: truncated \\u escape");
    std::uint32_t cp = 0;
    const auto [p, ec] = std::from_chars(text.data() + i, text.data() + i + digits, cp, 16);
    if (ec != std::errc() || p != text.data() + i + digits) fail("UNICODE: bad \\u escape");
    if (cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF)) {
      fail(fmt::format("UNICODE: code point U+{:04X} is not a character", cp));
    }
    append_utf8(out, cp);
    i += digits;
  }
  return out;
}

// A Python 2 byte string (STRING, BINSTRING, SHORT_BINSTRING) as a str.
PickleNode* PickleMachine::py2_string(std::string_view bytes) {
  return rules_.py2_strings_latin1 ? make_str(latin1_to_utf8(bytes)) : make_utf8(bytes);
}

// ---------------------------------------------------------------------------
// Dicts, lists and sets

// A canonical text for a hashable key (dict keys), or false.
bool PickleMachine::key_text(const PickleNode* k, std::string* out, int depth) const {
  switch (k->type) {
    case PickleType::kStr: *out += "s" + std::to_string(k->s.size()) + ":" + k->s; return true;
    case PickleType::kBytes: *out += "b" + std::to_string(k->blob->size()) + ":" + *k->blob; return true;
    case PickleType::kInt: *out += "i" + std::to_string(k->i) + ";"; return true;
    case PickleType::kBool: *out += k->b ? "i1;" : "i0;"; return true;
    case PickleType::kFloat: *out += fmt::format("f{};", k->f); return true;
    case PickleType::kNone: *out += "n;"; return true;
    case PickleType::kTuple:
      if (depth > 32) return false;
      *out += "t(";
      for (const PickleNode* item : k->items) {
        if (!key_text(item, out, depth + 1)) return false;
      }
      *out += ")";
      return true;
    default: return false;
  }
}

// Python's d[k] = v: a key seen before keeps its place and takes the new value.
void PickleMachine::set_item(PickleNode* dict, PickleNode* key, PickleNode* value) {
  if (dict->type != PickleType::kDict) fail(fmt::format("SETITEM on {}, not a dict", a_type(dict)));
  if (key->key.empty() && !key_text(key, &key->key)) fail(fmt::format("{} is not hashable as a dict key", a_type(key)));
  if (!dict->index) dict->index = std::make_unique<std::unordered_map<std::string, std::size_t>>();
  const auto [it, added] = dict->index->emplace(key->key, dict->items.size() / 2);
  if (!added) {
    dict->items[2 * it->second + 1] = value;
    return;
  }
  dict->items.push_back(key);
  dict->items.push_back(value);
}

void PickleMachine::set_items(PickleNode* dict, const std::vector<PickleNode*>& items) {
  for (std::size_t k = 0; k < items.size(); k += 2) set_item(dict, items[k], items[k + 1]);
}

void PickleMachine::extend(PickleNode* target, PickleType want, const std::vector<PickleNode*>& items,
                           const char* op) {
  if (target->type != want) {
    fail(fmt::format("{} to {}, not a {}", op, a_type(target), want == PickleType::kSet ? "set" : "list"));
  }
  target->items.insert(target->items.end(), items.begin(), items.end());
}

// ---------------------------------------------------------------------------
// The opcodes, by family

const std::array<PickleMachine::Family, 256>& PickleMachine::families() {
  static const std::array<Family, 256> kFamilies = [] {
    std::array<Family, 256> f{};
    const auto set = [&f](std::string_view ops, Family family) {
      for (const char op : ops) f[static_cast<unsigned char>(op)] = family;
    };
    set("\x80\x95(012", Family::kStack);                     // PROTO FRAME MARK POP POP_MARK DUP
    set("ghjpqr\x94", Family::kMemo);                        // GET BINGET LONG_BINGET PUT BINPUT LONG_BINPUT MEMOIZE
    set("N\x88\x89IJKML\x8a\x8b" "FG", Family::kNumber);     // NONE bools ints longs floats
    set("STUVX\x8c\x8d" "BC\x8e\x96\x97\x98", Family::kText);  // strings, bytes, buffers
    set("]})\x8fltd\x91\x85\x86\x87" "ae\x90su", Family::kContainer);
    set("c\x93RbioP" "Q\x81\x92\x82\x83\x84", Family::kObject);
    return f;
  }();
  return kFamilies;
}

void PickleMachine::step(unsigned char op) {
  if (!reads_[op]) fail(policy_.opcode_refusal(op));
  switch (families()[op]) {
    case Family::kStack: return step_stack(op);
    case Family::kMemo: return step_memo(op);
    case Family::kNumber: return step_number(op);
    case Family::kText: return step_text(op);
    case Family::kContainer: return step_container(op);
    case Family::kObject: return step_object(op);
    case Family::kUnknown: break;
  }
  fail(fmt::format("unknown opcode 0x{:02x}", op));
}

// PROTO, FRAME and the stack itself.
void PickleMachine::step_stack(unsigned char op) {
  switch (op) {
    case 0x80:  // PROTO
      protocol_ = static_cast<int>(uint_le(1));
      if (protocol_ > rules_.max_protocol) {
        fail(fmt::format("unsupported pickle protocol {} (expected 0 to {})", protocol_, rules_.max_protocol));
      }
      return;
    case 0x95: length(8); return;  // FRAME: its length is only checked
    case '(':                      // MARK
      if (stack_.mark_count() >= rules_.max_marks) fail(fmt::format("nesting deeper than {} marks", rules_.max_marks));
      stack_.mark();
      return;
    case '0': stack_.pop(); return;           // POP
    case '1': stack_.pop_mark(); return;      // POP_MARK
    case '2': push(stack_.top()); return;     // DUP
  }
}

// The memo: the top value is taken before the key is read, so an empty stack
// is named before a key cut short.
void PickleMachine::step_memo(unsigned char op) {
  switch (op) {
    case 'g': push(stack_.memo_get(static_cast<std::uint64_t>(parse_decimal(line())))); return;
    case 'h': push(stack_.memo_get(uint_le(1))); return;
    case 'j': push(stack_.memo_get(uint_le(4))); return;
  }
  PickleNode* top = stack_.top();
  switch (op) {
    case 'p': stack_.memo_put(static_cast<std::uint64_t>(parse_decimal(line())), top); return;
    case 'q': stack_.memo_put(uint_le(1), top); return;
    case 'r': stack_.memo_put(uint_le(4), top); return;
    case 0x94: stack_.memo_put(stack_.memo_size(), top); return;  // MEMOIZE
  }
}

// None, bool, int and float.
void PickleMachine::step_number(unsigned char op) {
  PickleNode* n = nullptr;
  switch (op) {
    case 'N': n = make(PickleType::kNone); break;
    case 0x88:
    case 0x89:
      n = make(PickleType::kBool);
      n->b = op == 0x88;
      break;
    case 'I': {  // INT: "00" and "01" are Python 2's False and True
      const std::string_view text = line();
      if (text == "00" || text == "01") {
        n = make(PickleType::kBool);
        n->b = text == "01";
      } else {
        n = make_int(parse_decimal(text));
      }
      break;
    }
    case 'J': n = make_int(static_cast<std::int32_t>(static_cast<std::uint32_t>(uint_le(4)))); break;
    case 'K': n = make_int(static_cast<std::int64_t>(uint_le(1))); break;
    case 'M': n = make_int(static_cast<std::int64_t>(uint_le(2))); break;
    case 'L': n = make_int(parse_decimal(line())); break;
    case 0x8a: n = make_int(long_bytes(take(length(1)))); break;
    case 0x8b: n = make_int(long_bytes(take(length(4)))); break;
    case 'F':
      n = make(PickleType::kFloat);
      n->f = parse_float(line());
      break;
    case 'G': {  // BINFLOAT: big-endian
      const std::string_view b = take(8);
      std::uint64_t bits = 0;
      for (const char c : b) bits = (bits << 8) | static_cast<unsigned char>(c);
      n = make(PickleType::kFloat);
      std::memcpy(&n->f, &bits, 8);
      break;
    }
  }
  push(n);
}

// str, bytes and bytearray; protocol 5's out-of-band buffers are refused.
void PickleMachine::step_text(unsigned char op) {
  switch (op) {
    case 'S': push(py2_string(py2_string_literal(line()))); return;
    case 'T': push(py2_string(take(length(4)))); return;
    case 'U': push(py2_string(take(length(1)))); return;
    case 'V': push(make_str(raw_unicode_escape(line()))); return;
    case 'X': push(make_utf8(take(length(4)))); return;
    case 0x8c: push(make_utf8(take(length(1)))); return;
    case 0x8d: push(make_utf8(take(length(8)))); return;
    case 'B': push(make_bytes(std::string(take(length(4))))); return;
    case 'C': push(make_bytes(std::string(take(length(1))))); return;
    case 0x8e: push(make_bytes(std::string(take(length(8))))); return;
    case 0x96: push(make_bytes(std::string(take(length(8))))); return;  // BYTEARRAY8
    case 0x97: fail("NEXT_BUFFER: protocol 5 out-of-band buffers are not supported (none are supplied)");
    case 0x98: fail("READONLY_BUFFER: protocol 5 out-of-band buffers are not supported (none are supplied)");
  }
}

// Lists, tuples, dicts and sets: made empty or from the values above a MARK,
// and filled.
void PickleMachine::step_container(unsigned char op) {
  switch (op) {
    case ']': push(make(PickleType::kList)); return;
    case '}': push(make(PickleType::kDict)); return;
    case ')': push(make_tuple({})); return;
    case 0x8f: push(make(PickleType::kSet)); return;
    case 'l':
    case 0x91: {  // LIST, FROZENSET
      PickleNode* n = make(op == 'l' ? PickleType::kList : PickleType::kSet);
      n->items = stack_.pop_mark();
      push(n);
      return;
    }
    case 't': push(make_tuple(stack_.pop_mark())); return;
    case 0x85:
    case 0x86:
    case 0x87: {  // TUPLE1, TUPLE2, TUPLE3
      std::vector<PickleNode*> items(static_cast<std::size_t>(op - 0x84));
      for (std::size_t k = items.size(); k-- > 0;) items[k] = stack_.pop();
      push(make_tuple(std::move(items)));
      return;
    }
    case 'd': {
      std::vector<PickleNode*> items = stack_.pop_mark();
      if (items.size() % 2) fail("DICT with an odd number of items");
      PickleNode* d = make(PickleType::kDict);
      set_items(d, items);
      push(d);
      return;
    }
    case 'a': {
      PickleNode* v = stack_.pop();
      extend(stack_.top(), PickleType::kList, {v}, "APPEND");
      return;
    }
    case 'e': {
      std::vector<PickleNode*> items = stack_.pop_mark();
      extend(stack_.top(), PickleType::kList, items, "APPENDS");
      return;
    }
    case 0x90: {
      std::vector<PickleNode*> items = stack_.pop_mark();
      extend(stack_.top(), PickleType::kSet, items, "ADDITEMS");
      return;
    }
    case 's': {
      PickleNode* v = stack_.pop();
      PickleNode* k = stack_.pop();
      set_item(stack_.top(), k, v);
      return;
    }
    case 'u': {
      std::vector<PickleNode*> items = stack_.pop_mark();
      if (items.size() % 2) fail("SETITEMS with an odd number of items");
      set_items(stack_.top(), items);
      return;
    }
  }
}

// Globals, calls, BUILD and persistent ids: the policy's.
void PickleMachine::step_object(unsigned char op) {
  switch (op) {
    case 'c': {  // GLOBAL
      const std::string_view module = line();
      const std::string_view name = line();
      push(policy_.global(*this, module, name));
      return;
    }
    case 0x93: {  // STACK_GLOBAL
      PickleNode* name = stack_.pop();
      PickleNode* module = stack_.pop();
      if (name->type != PickleType::kStr || module->type != PickleType::kStr) fail("STACK_GLOBAL needs two str");
      push(policy_.global(*this, module->s, name->s));
      return;
    }
    case 'R': {  // REDUCE
      PickleNode* args = stack_.pop();
      PickleNode* callable = stack_.pop();
      push(call(callable, args, "REDUCE"));
      return;
    }
    case 'b': {  // BUILD
      PickleNode* state = stack_.pop();
      policy_.build(*this, stack_.top(), state);
      return;
    }
    case 'i': {  // INST
      const std::string_view module = line();
      const std::string_view name = line();
      PickleNode* callable = policy_.global(*this, module, name);
      push(call(callable, make_tuple(stack_.pop_mark()), "INST"));
      return;
    }
    case 'o': {  // OBJ
      std::vector<PickleNode*> items = stack_.pop_mark();
      if (items.empty()) fail("OBJ without a class");
      PickleNode* callable = items.front();
      items.erase(items.begin());
      push(call(callable, make_tuple(std::move(items)), "OBJ"));
      return;
    }
    case 0x81:
    case 0x92: {  // NEWOBJ, NEWOBJ_EX (its kwargs dropped)
      if (op == 0x92) stack_.pop();
      PickleNode* args = stack_.pop();
      PickleNode* cls = stack_.pop();
      push(policy_.new_object(*this, cls, args, op == 0x81 ? "NEWOBJ" : "NEWOBJ_EX"));
      return;
    }
    case 'P': push(policy_.persistent_load(*this, make_str(std::string(line())))); return;  // PERSID
    case 'Q': push(policy_.persistent_load(*this, stack_.pop())); return;                   // BINPERSID
    case 0x82:
    case 0x83:
    case 0x84: fail("extension codes (EXT1/EXT2/EXT4) are not supported");
  }
}

}  // namespace tb
