#include "datasets/formats/torch_bin.h"

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <deque>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <string_view>
#include <unordered_map>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "core/atomic_file.h"
#include "core/error.h"
#include "core/strings.h"
#include "datasets/formats/ndarray.h"
#include "datasets/formats/pickle_stack.h"
#include "datasets/formats/zip.h"

namespace tb {

namespace {

// ---------------------------------------------------------------------------
// Bytes

std::uint64_t le(std::string_view b, std::size_t at, std::size_t n) {
  std::uint64_t v = 0;
  for (std::size_t k = n; k-- > 0;) v = (v << 8) | static_cast<unsigned char>(b[at + k]);
  return v;
}

// Printable form of untrusted text (names from the file) for messages.
std::string shown(std::string_view s) {
  if (s.size() > 200) return printable_utf8(s.substr(0, 200)) + "...";
  return printable_utf8(s);
}

// ---------------------------------------------------------------------------
// Storages

struct StorageType {
  const char* name;   // "Float" for torch.FloatStorage
  const char* dtype;  // the NdArray's ("<f4" also for Half and BFloat16, widened)
  std::size_t size;   // bytes per element in the file
  int widen;          // 0 none, 1 float16, 2 bfloat16
};

constexpr StorageType kStorageTypes[] = {
    {"Float", "<f4", 4, 0}, {"Double", "<f8", 8, 0}, {"Half", "<f4", 2, 1},  {"BFloat16", "<f4", 2, 2},
    {"Long", "<i8", 8, 0},  {"Int", "<i4", 4, 0},    {"Short", "<i2", 2, 0}, {"Char", "|i1", 1, 0},
    {"Byte", "|u1", 1, 0},  {"Bool", "|b1", 1, 0},
};

struct Storage {
  std::string key;
  const StorageType* type = nullptr;
  std::uint64_t numel = 0;
  const ZipEntry* entry = nullptr;
};

struct TensorInfo {
  std::size_t storage = 0;
  std::uint64_t offset = 0;  // in elements
  std::vector<std::int64_t> shape, stride;
};

// ---------------------------------------------------------------------------
// The pickle, as torch 1.13's weights-only unpickler reads it

enum class Kind { kNone, kBool, kInt, kStr, kTuple, kList, kDict, kSet, kGlobal, kStorage, kTensor };

// The kind with its article, for messages: "an int", "a dict", "None".
const char* kind_name(Kind k) {
  switch (k) {
    case Kind::kNone: return "None";
    case Kind::kBool: return "a bool";
    case Kind::kInt: return "an int";
    case Kind::kStr: return "a str";
    case Kind::kTuple: return "a tuple";
    case Kind::kList: return "a list";
    case Kind::kDict: return "a dict";
    case Kind::kSet: return "a set";
    case Kind::kGlobal: return "a class or function";
    case Kind::kStorage: return "a storage";
    case Kind::kTensor: return "a tensor";
  }
  return "?";
}

enum class Global { kOrderedDict, kRebuildTensorV2, kRebuildTensor, kRebuildParameter, kParameter, kSize, kStorage };

struct Node {
  Kind kind = Kind::kNone;
  bool flag = false;                  // kBool
  std::int64_t i = 0;                 // kInt; kGlobal: Global; kStorage: index into the archive's storages
  std::string s;                      // kStr; kGlobal: "module.name"
  const StorageType* type = nullptr;  // kGlobal of a storage class: its type
  std::vector<Node*> items;           // kTuple kList kSet; kDict: k0 v0 k1 v1 ...
  std::unique_ptr<std::unordered_map<std::string, std::size_t>> index;  // kDict: key text -> pair
  std::unique_ptr<TensorInfo> tensor;                                   // kTensor
};

// The globals of torch 1.13's weights-only allow list that this reader does
// not take (named as such when refused); a dense state dict uses none.
bool on_torch_allow_list(const std::string& g) {
  static const char* const kNames[] = {
      "torch.serialization._get_layout", "torch.Tensor",        "torch._utils._rebuild_sparse_tensor",
      "torch._utils._rebuild_meta_tensor_no_storage",           "torch._utils._rebuild_sparse_csr_tensor",
      "torch.storage.UntypedStorage",    "torch.storage.TypedStorage",
      "torch.complex32", "torch.complex64", "torch.complex128", "torch.float16", "torch.float32", "torch.float64",
      "torch.int8", "torch.int16", "torch.int32", "torch.int64",
  };
  for (const char* n : kNames)
    if (g == n) return true;
  static const char* const kTypes[] = {"Double", "Float", "Long", "Int",  "Short",
                                       "Char",   "Byte",  "Half", "Bool", "BFloat16"};
  for (const char* prefix : {"torch.", "torch.cuda.", "torch.sparse.", "torch.cuda.sparse."})
    for (const char* t : kTypes)
      if (g == fmt::format("{}{}Tensor", prefix, t)) return true;
  for (const char* prefix : {"torch.", "torch.cuda."})
    for (const char* t : {"ComplexFloat", "ComplexDouble"})
      if (g == fmt::format("{}{}Storage", prefix, t)) return true;
  for (const char* t : {"QUInt8", "QInt8", "QInt32", "QUInt4x2", "QUInt2x4"})
    if (g == fmt::format("torch.{}Storage", t)) return true;
  return false;
}

constexpr std::size_t kMaxValues = std::size_t{1} << 23;

class WeightsUnpickler {
 public:
  // Finds (and checks) the storage of a persistent id (key, type, numel,
  // the place for messages); returns its index.
  using StorageLookup =
      std::function<std::size_t(const std::string&, const StorageType*, std::uint64_t, const std::string&)>;

  WeightsUnpickler(std::string_view data, const std::string& file, const std::string& entry, StorageLookup lookup)
      : d_(data), file_(file), entry_(entry), lookup_(std::move(lookup)) {}
  WeightsUnpickler(const WeightsUnpickler&) = delete;  // stack_'s callback holds `this`
  WeightsUnpickler& operator=(const WeightsUnpickler&) = delete;

  // The value STOP returns.
  Node* run() {
    while (true) {
      if (pos_ >= d_.size()) fail(pos_, "cut short: no STOP opcode");
      at_ = pos_;
      const auto op = static_cast<unsigned char>(d_[pos_++]);
      if (op == '.') return stack_.pop();
      step(op);
    }
  }

  [[noreturn]] void fail(std::size_t at, const std::string& what) const {
    throw format_error(file_, fmt::format("{} byte {}", entry_, at), what);
  }
  [[noreturn]] void fail_end(const std::string& what) const { fail(d_.size(), what); }

 private:
  // -- input
  std::string_view take(std::size_t n) {
    if (n > d_.size() - pos_)
      fail(at_, fmt::format("cut short: opcode 0x{:02x} needs {} more bytes, {} are left",
                            static_cast<unsigned char>(d_[at_]), n, d_.size() - pos_));
    const std::string_view out = d_.substr(pos_, n);
    pos_ += n;
    return out;
  }
  std::uint64_t uint(std::size_t n) { return le(take(n), 0, n); }
  std::string_view line() {
    const std::size_t end = d_.find('\n', pos_);
    if (end == std::string_view::npos) fail(at_, "cut short: GLOBAL's text has no newline");
    const std::string_view out = d_.substr(pos_, end - pos_);
    pos_ = end + 1;
    return out;
  }
  std::string utf8(std::string_view bytes) {
    const std::size_t bad = invalid_utf8_at(bytes);
    if (bad != std::string_view::npos) fail(at_, fmt::format("invalid UTF-8 at byte {} of a str", bad));
    return std::string(bytes);
  }

  // -- values and the stack
  Node* make(Kind k) {
    nodes_.emplace_back();
    nodes_.back().kind = k;
    return &nodes_.back();
  }
  // Every value pushed counts (a memo reference too), which bounds the memory.
  void push(Node* n) {
    if (++pushed_ > kMaxValues)
      fail(at_, fmt::format("the pickle makes more than {} values (a state dict makes about 25 per tensor)",
                            kMaxValues));
    stack_.push(n);
  }
  Node* int_node(std::int64_t v) {
    Node* n = make(Kind::kInt);
    n->i = v;
    return n;
  }
  Node* str_node(std::string s) {
    Node* n = make(Kind::kStr);
    n->s = std::move(s);
    return n;
  }
  Node* tuple_node(std::vector<Node*> items) {
    Node* n = make(Kind::kTuple);
    n->items = std::move(items);
    return n;
  }
  Node* dict_node() {
    Node* n = make(Kind::kDict);
    n->index = std::make_unique<std::unordered_map<std::string, std::size_t>>();
    return n;
  }

  // Python's d[k] = v: a key seen before keeps its place and takes the new value.
  void set_item(Node* dict, Node* key, Node* value) {
    if (dict->kind != Kind::kDict) fail(at_, fmt::format("SETITEM on {}, not a dict", kind_name(dict->kind)));
    std::string text;
    switch (key->kind) {
      case Kind::kStr: text = "s" + key->s; break;
      case Kind::kInt: text = "i" + std::to_string(key->i); break;
      case Kind::kBool: text = key->flag ? "i1" : "i0"; break;
      case Kind::kNone: text = "n"; break;
      case Kind::kTuple: break;  // hashable; not indexed (no state dict has such keys)
      default: fail(at_, fmt::format("{} is not hashable as a dict key", kind_name(key->kind)));
    }
    if (!text.empty()) {
      const auto [it, added] = dict->index->emplace(text, dict->items.size() / 2);
      if (!added) {
        dict->items[2 * it->second + 1] = value;
        return;
      }
    }
    dict->items.push_back(key);
    dict->items.push_back(value);
  }

  // -- globals
  Node* global(std::string_view module, std::string_view name) {
    const std::string full = utf8(module) + "." + utf8(name);
    Node* n = make(Kind::kGlobal);
    n->s = full;
    static const std::unordered_map<std::string, Global> kAllowed = {
        {"collections.OrderedDict", Global::kOrderedDict},
        {"torch._utils._rebuild_tensor_v2", Global::kRebuildTensorV2},
        {"torch._utils._rebuild_tensor", Global::kRebuildTensor},
        {"torch._utils._rebuild_parameter", Global::kRebuildParameter},
        {"torch.nn.parameter.Parameter", Global::kParameter},
        {"torch.Size", Global::kSize},
    };
    if (const auto it = kAllowed.find(full); it != kAllowed.end()) {
      n->i = static_cast<std::int64_t>(it->second);
      return n;
    }
    for (const StorageType& t : kStorageTypes) {
      if (full == fmt::format("torch.{}Storage", t.name) || full == fmt::format("torch.cuda.{}Storage", t.name)) {
        n->i = static_cast<std::int64_t>(Global::kStorage);
        n->type = &t;
        return n;
      }
    }
    if (on_torch_allow_list(full))
      fail(at_, fmt::format("global '{}' is on torch.load(weights_only=True)'s list but not read here: this reader "
                            "takes dense tensors of float, int and bool storages only",
                            shown(full)));
    fail(at_, fmt::format("refused global '{}': torch.load(weights_only=True) does not allow it, and a state dict of "
                          "tensors never needs it",
                          shown(full)));
  }

  // -- argument checks
  std::int64_t int_arg(Node* n, const char* fn, const char* what) {
    if (n->kind == Kind::kBool) return n->flag ? 1 : 0;
    if (n->kind != Kind::kInt) fail(at_, fmt::format("{}: {} is {}, not an int", fn, what, kind_name(n->kind)));
    return n->i;
  }
  std::vector<std::int64_t> ints_arg(Node* n, const char* fn, const char* what) {
    if (n->kind != Kind::kTuple && n->kind != Kind::kList)
      fail(at_, fmt::format("{}: {} is {}, not a tuple", fn, what, kind_name(n->kind)));
    if (n->items.size() > 64)
      fail(at_, fmt::format("{}: {} has {} dimensions (torch allows 64)", fn, what, n->items.size()));
    std::vector<std::int64_t> out;
    for (Node* x : n->items) {
      const std::int64_t v = int_arg(x, fn, what);
      if (v < 0) fail(at_, fmt::format("{}: {} ({}) holds a negative number", fn, what, fmt::join(ints_of(n), ", ")));
      out.push_back(v);
    }
    return out;
  }
  std::vector<std::int64_t> ints_of(Node* n) {
    std::vector<std::int64_t> out;
    for (Node* x : n->items) out.push_back(x->kind == Kind::kInt ? x->i : 0);
    return out;
  }
  void count(const std::vector<Node*>& a, std::size_t lo, std::size_t hi, const std::string& fn) {
    if (a.size() < lo || a.size() > hi)
      fail(at_, lo == hi ? fmt::format("{}() called with {} arguments, expected {}", fn, a.size(), lo)
                         : fmt::format("{}() called with {} arguments, expected {} to {}", fn, a.size(), lo, hi));
  }
  Node* tensor_arg(Node* n, const char* fn) {
    if (n->kind != Kind::kTensor) fail(at_, fmt::format("{}: the data is {}, not a tensor", fn, kind_name(n->kind)));
    return n;
  }

  Node* rebuild_tensor(const std::vector<Node*>& a, const char* fn) {
    if (a[0]->kind != Kind::kStorage)
      fail(at_, fmt::format("{}: the first argument is {}, not a storage", fn, kind_name(a[0]->kind)));
    const std::int64_t offset = int_arg(a[1], fn, "storage_offset");
    if (offset < 0) fail(at_, fmt::format("{}: storage_offset {} is negative", fn, offset));
    Node* n = make(Kind::kTensor);
    n->tensor = std::make_unique<TensorInfo>();
    n->tensor->storage = static_cast<std::size_t>(a[0]->i);
    n->tensor->offset = static_cast<std::uint64_t>(offset);
    n->tensor->shape = ints_arg(a[2], fn, "size");
    n->tensor->stride = ints_arg(a[3], fn, "stride");
    if (n->tensor->shape.size() != n->tensor->stride.size())
      fail(at_, fmt::format("{}: size ({}) and stride ({}) differ in length", fn, fmt::join(n->tensor->shape, ", "),
                            fmt::join(n->tensor->stride, ", ")));
    return n;
  }

  Node* call(Node* f, Node* args, const char* op) {
    if (f->kind != Kind::kGlobal) fail(at_, fmt::format("{} of {}, which is not callable", op, kind_name(f->kind)));
    if (args->kind != Kind::kTuple)
      fail(at_, fmt::format("{} of {}: the arguments are {}, not a tuple", op, f->s, kind_name(args->kind)));
    const std::vector<Node*>& a = args->items;
    switch (static_cast<Global>(f->i)) {
      case Global::kOrderedDict:
        count(a, 0, 0, f->s);
        return dict_node();
      case Global::kRebuildTensorV2: {
        count(a, 6, 7, f->s);
        const char* fn = "_rebuild_tensor_v2";
        if (a[4]->kind != Kind::kBool)
          fail(at_, fmt::format("{}: requires_grad is {}, not a bool", fn, kind_name(a[4]->kind)));
        if (a[5]->kind != Kind::kDict)
          fail(at_, fmt::format("{}: backward_hooks is {}, not a dict", fn, kind_name(a[5]->kind)));
        if (a.size() == 7 && a[6]->kind != Kind::kNone && !(a[6]->kind == Kind::kDict && a[6]->items.empty())) {
          std::vector<std::string> keys;
          for (std::size_t k = 0; k < a[6]->items.size(); k += 2)
            keys.push_back(a[6]->items[k]->kind == Kind::kStr ? shown(a[6]->items[k]->s)
                                                              : kind_name(a[6]->items[k]->kind));
          fail(at_, a[6]->kind == Kind::kDict
                        ? fmt::format("{}: tensor metadata (keys {}) is not read", fn, fmt::join(keys, ", "))
                        : fmt::format("{}: the metadata is {}, not a dict", fn, kind_name(a[6]->kind)));
        }
        return rebuild_tensor(a, fn);
      }
      case Global::kRebuildTensor:
        count(a, 4, 4, f->s);
        return rebuild_tensor(a, "_rebuild_tensor");
      case Global::kRebuildParameter:
        count(a, 3, 3, f->s);
        if (a[1]->kind != Kind::kBool)
          fail(at_, fmt::format("_rebuild_parameter: requires_grad is {}, not a bool", kind_name(a[1]->kind)));
        if (a[2]->kind != Kind::kDict)
          fail(at_, fmt::format("_rebuild_parameter: backward_hooks is {}, not a dict", kind_name(a[2]->kind)));
        return tensor_arg(a[0], "_rebuild_parameter");
      case Global::kParameter:
        count(a, 1, 2, f->s);
        if (a.size() == 2 && a[1]->kind != Kind::kBool)
          fail(at_, fmt::format("Parameter: requires_grad is {}, not a bool", kind_name(a[1]->kind)));
        return tensor_arg(a[0], "Parameter");
      case Global::kSize: {
        count(a, 1, 1, f->s);
        ints_arg(a[0], "torch.Size", "its argument");
        return tuple_node(a[0]->items);
      }
      case Global::kStorage:
        fail(at_, fmt::format("{} of {}: a storage is read from a persistent id, never called", op, f->s));
    }
    fail(at_, "unknown global");
  }

  Node* persistent_load(Node* pid) {
    const char* form = "expected the persistent id ('storage', storage type, key, location, numel)";
    if (pid->kind != Kind::kTuple) fail(at_, fmt::format("{}, got {}", form, kind_name(pid->kind)));
    const auto& t = pid->items;
    if (t.empty() || t[0]->kind != Kind::kStr || t[0]->s != "storage")
      fail(at_, fmt::format("only persistent ids of storages are read: {}", form));
    if (t.size() != 5) fail(at_, fmt::format("{}, got a tuple of {}", form, t.size()));
    if (t[1]->kind != Kind::kGlobal || static_cast<Global>(t[1]->i) != Global::kStorage)
      fail(at_, fmt::format("{}: the storage type is {}", form,
                            t[1]->kind == Kind::kGlobal ? t[1]->s : kind_name(t[1]->kind)));
    if (t[2]->kind != Kind::kStr) fail(at_, fmt::format("{}: the key is {}", form, kind_name(t[2]->kind)));
    if (t[3]->kind != Kind::kStr) fail(at_, fmt::format("{}: the location is {}", form, kind_name(t[3]->kind)));
    if (t[4]->kind != Kind::kInt || t[4]->i < 0)
      fail(at_, fmt::format("{}: numel is {}", form,
                            t[4]->kind == Kind::kInt ? std::to_string(t[4]->i) : kind_name(t[4]->kind)));
    Node* n = make(Kind::kStorage);
    n->i = static_cast<std::int64_t>(
        lookup_(t[2]->s, t[1]->type, static_cast<std::uint64_t>(t[4]->i), fmt::format("{} byte {}", entry_, at_)));
    return n;
  }

  void build(Node* inst, Node* state) {
    // torch: inst.__dict__.update(state) for an OrderedDict (the _metadata of
    // nn.Module.state_dict()); the attributes are not part of the tensors.
    if (inst->kind == Kind::kDict) {
      if (state->kind != Kind::kDict)
        fail(at_,
             fmt::format("BUILD of a dict with a state that is {}, not a dict of attributes", kind_name(state->kind)));
      return;
    }
    fail(at_, fmt::format("BUILD of {}: only a dict's attributes are set (a tensor subclass or a tensor with Python "
                          "attributes is not read)",
                          kind_name(inst->kind)));
  }

  void step(unsigned char op) {
    switch (op) {
      case 0x80: uint(1); return;  // PROTO: its number is not checked (as torch)
      case 'c': {
        const std::string_view module = line();
        const std::string_view name = line();
        push(global(module, name));
        return;
      }
      case 0x81: {  // NEWOBJ: torch.nn.Parameter(*args) only
        Node* args = stack_.pop();
        Node* cls = stack_.pop();
        if (cls->kind != Kind::kGlobal || static_cast<Global>(cls->i) != Global::kParameter)
          fail(at_, fmt::format("NEWOBJ of {}: only torch.nn.Parameter is instantiated",
                                cls->kind == Kind::kGlobal ? cls->s : kind_name(cls->kind)));
        push(call(cls, args, "NEWOBJ"));
        return;
      }
      case 'R': {
        Node* args = stack_.pop();
        Node* f = stack_.pop();
        push(call(f, args, "REDUCE"));
        return;
      }
      case 'b': {
        Node* state = stack_.pop();
        build(stack_.top(), state);
        return;
      }
      case 'a': {
        Node* item = stack_.pop();
        Node* list = stack_.top();
        if (list->kind != Kind::kList) fail(at_, fmt::format("APPEND to {}, not a list", kind_name(list->kind)));
        list->items.push_back(item);
        return;
      }
      case 'e': {
        std::vector<Node*> items = stack_.pop_mark();
        Node* list = stack_.top();
        if (list->kind != Kind::kList) fail(at_, fmt::format("APPENDS to {}, not a list", kind_name(list->kind)));
        list->items.insert(list->items.end(), items.begin(), items.end());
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
        if (items.size() % 2) fail(at_, "SETITEMS with an odd number of items");
        Node* d = stack_.top();
        for (std::size_t k = 0; k < items.size(); k += 2) set_item(d, items[k], items[k + 1]);
        return;
      }
      case '(':
        if (stack_.mark_count() >= kMaxValues) fail(at_, fmt::format("more than {} MARKs open", kMaxValues));
        stack_.mark();
        return;
      case 't': push(tuple_node(stack_.pop_mark())); return;
      case 0x85: {
        Node* a = stack_.pop();
        push(tuple_node({a}));
        return;
      }
      case 0x86: {
        Node* b = stack_.pop();
        Node* a = stack_.pop();
        push(tuple_node({a, b}));
        return;
      }
      case 0x87: {
        Node* c = stack_.pop();
        Node* b = stack_.pop();
        Node* a = stack_.pop();
        push(tuple_node({a, b, c}));
        return;
      }
      case 'N': push(make(Kind::kNone)); return;
      case 0x88:
      case 0x89: {
        Node* n = make(Kind::kBool);
        n->flag = op == 0x88;
        push(n);
        return;
      }
      case ')': push(tuple_node({})); return;
      case ']': push(make(Kind::kList)); return;
      case '}': push(dict_node()); return;
      case 0x8f: push(make(Kind::kSet)); return;
      case 'J': push(int_node(static_cast<std::int32_t>(static_cast<std::uint32_t>(uint(4))))); return;
      case 'K': push(int_node(static_cast<std::int64_t>(uint(1)))); return;
      case 'M': push(int_node(static_cast<std::int64_t>(uint(2)))); return;
      case 'X': {
        const std::size_t n = static_cast<std::size_t>(uint(4));
        push(str_node(utf8(take(n))));
        return;
      }
      case 'U': {  // SHORT_BINSTRING, decoded as UTF-8 (torch.load's encoding)
        const std::size_t n = static_cast<std::size_t>(uint(1));
        push(str_node(utf8(take(n))));
        return;
      }
      case 'Q': push(persistent_load(stack_.pop())); return;
      case 'h': push(stack_.memo_get(uint(1))); return;
      case 'j': push(stack_.memo_get(uint(4))); return;
      case 'q':
      case 'r': {  // the top value first: an empty stack is named before a cut-short key
        Node* n = stack_.top();
        stack_.memo_put(uint(op == 'q' ? 1 : 4), n);
        return;
      }
      case 0x8a: {  // LONG1
        const std::size_t n = static_cast<std::size_t>(uint(1));
        push(int_node(long_bytes(take(n))));
        return;
      }
      default:
        fail(at_, fmt::format("opcode 0x{:02x} is not one torch.load(weights_only=True) reads", op));
    }
  }

  // Two's complement little-endian, at most 64 bits.
  std::int64_t long_bytes(std::string_view b) {
    if (b.empty()) return 0;
    const bool negative = static_cast<unsigned char>(b.back()) & 0x80;
    for (std::size_t k = 8; k < b.size(); ++k)
      if (static_cast<unsigned char>(b[k]) != (negative ? 0xFF : 0x00)) fail(at_, "an integer wider than 64 bits");
    const std::size_t n = std::min<std::size_t>(b.size(), 8);
    std::uint64_t v = le(b, 0, n);
    if (n < 8 && negative) v |= ~std::uint64_t{0} << (8 * n);
    const auto out = static_cast<std::int64_t>(v);
    if (b.size() > 8 && (out < 0) != negative) fail(at_, "an integer wider than 64 bits");
    return out;
  }

  std::string_view d_;
  const std::string& file_;
  const std::string& entry_;
  StorageLookup lookup_;
  std::size_t pos_ = 0, at_ = 0, pushed_ = 0;
  std::deque<Node> nodes_;
  PickleStack<Node*> stack_{[this](const std::string& what) { fail(at_, what); }};
};

// ---------------------------------------------------------------------------
// The archive

// The first bytes of torch.save's legacy format: the pickled magic number
// 0x1950a86a20f9469cfc6c (protocol 2, LONG1 of 10 bytes).
constexpr std::string_view kLegacyMagic("\x80\x02\x8a\x0a\x6c\xfc\x9c\x46\xf9\x20\x6a\xa8\x50\x19", 14);

class Archive {
 public:
  Archive(std::shared_ptr<const std::string> bytes, const std::string& file)
      : owner_(std::move(bytes)), b_(*owner_), file_(file) {}

  std::vector<std::pair<std::string, NdArray>> read() {
    sniff();
    zip_.emplace(b_, file_,
                 ZipNotes{", as a torch.save file is",
                          "torch.save writes STORED (uncompressed) entries, and only those are read"});
    const std::string& first = zip_->entries().front().name;
    const std::size_t slash = first.find('/');
    if (slash == std::string::npos || slash == 0)
      throw format_error(file_, "", fmt::format("the first entry {} is not in a folder: a torch.save archive keeps its "
                                                "entries under one top folder",
                                                shown(first)));
    prefix_ = first.substr(0, slash + 1);

    const ZipEntry* version = find("version");
    if (version == nullptr) version = find(".data/version");
    if (version == nullptr)
      throw format_error(file_, "", fmt::format("no {}version entry: not a torch.save archive", shown(prefix_)));
    check_version(*version);
    if (const ZipEntry* order = find("byteorder")) check_byteorder(*order);
    const ZipEntry* pkl = find("data.pkl");
    if (pkl == nullptr)
      throw format_error(file_, "", fmt::format("no {}data.pkl entry: not a torch.save archive of tensors (a "
                                                "TorchScript archive holds code/ and constants.pkl instead)",
                                                shown(prefix_)));
    const std::string pkl_where = fmt::format("entry {}", shown(pkl->name));
    WeightsUnpickler u(contents(*pkl), file_, pkl_where,
                       [this](const std::string& key, const StorageType* type, std::uint64_t numel,
                              const std::string& where) { return storage(key, type, numel, where); });
    Node* root = u.run();
    if (root->kind != Kind::kDict)
      u.fail_end(
          fmt::format("the pickle holds {}, not a state dict (a dict of name -> tensor)", kind_name(root->kind)));
    std::vector<std::pair<std::string, NdArray>> out;
    out.reserve(root->items.size() / 2);
    budget_ = 4 * static_cast<std::uint64_t>(b_.size()) + (std::uint64_t{64} << 20);
    for (std::size_t k = 0; k + 1 < root->items.size(); k += 2) {
      Node* key = root->items[k];
      Node* value = root->items[k + 1];
      if (key->kind != Kind::kStr)
        u.fail_end(fmt::format("state dict key {} is {}, not a str", k / 2, kind_name(key->kind)));
      if (value->kind != Kind::kTensor)
        throw format_error(file_, fmt::format("key \"{}\"", shown(key->s)),
                           fmt::format("the value is {}, not a tensor: this reader takes a flat state dict of name "
                                       "-> tensor (a training checkpoint's nested dicts are not read)",
                                       kind_name(value->kind)));
      out.emplace_back(key->s, materialise(key->s, *value->tensor));
    }
    return out;
  }

 private:
  void sniff() const {
    static const std::string kConvert =
        "convert it in Python with torch.save(torch.load(f), f2), which writes the zip format";
    if (b_.substr(0, kLegacyMagic.size()) == kLegacyMagic)
      throw format_error(file_, "byte 0",
                         "the legacy torch.save format (torch < 1.6, or _use_new_zipfile_serialization=False) is not "
                         "read; " + kConvert);
    if (b_.size() >= 2 && static_cast<unsigned char>(b_[0]) == 0x80 && b_[1] >= 2 && b_[1] <= 5)
      throw format_error(file_, "byte 0",
                         "a pickle, not a torch.save zip archive (if torch.save wrote it, it is the legacy format of "
                         "torch < 1.6); " + kConvert);
    if (b_.substr(0, 8) == "PYTORCH1")
      throw format_error(file_, "byte 0", "the preview-release TorchScript format (PYTORCH1) is not read");
  }

  const ZipEntry* find(const std::string& name) const { return zip_->find(prefix_ + name); }

  // The bytes of an entry, STORED and matching its CRC-32.
  std::string_view contents(const ZipEntry& e) const { return zip_->contents(e); }

  void check_version(const ZipEntry& e) const {
    std::string_view v = contents(e);
    const std::string where = fmt::format("entry {}", shown(e.name));
    if (!v.empty() && v.back() == '\n') v.remove_suffix(1);
    const std::string text = shown(v);
    std::uint64_t n = 0;
    bool ok = !v.empty() && v.size() <= 18;
    for (const char c : v) {
      if (c < '0' || c > '9') ok = false;
      n = n * 10 + static_cast<std::uint64_t>(c - '0');
    }
    if (!ok || n == 0)
      throw format_error(file_, where, fmt::format("expected a positive decimal format version, got \"{}\"", text));
  }

  void check_byteorder(const ZipEntry& e) const {
    const std::string_view v = contents(e);
    if (v == "little") return;
    const std::string where = fmt::format("entry {}", shown(e.name));
    if (v == "big")
      throw format_error(file_, where,
                         "the storages are big-endian (byteorder \"big\"): only little-endian files are read; load "
                         "and save it again on a little-endian machine");
    throw format_error(file_, where, fmt::format("expected \"little\" or \"big\", got \"{}\"", shown(v)));
  }

  std::size_t storage(const std::string& key, const StorageType* type, std::uint64_t numel, const std::string& where) {
    const std::string what = fmt::format("storage '{}'", shown(key));
    if (const auto it = storage_index_.find(key); it != storage_index_.end()) {
      const Storage& s = storages_[it->second];
      if (s.type != type || s.numel != numel)
        throw format_error(file_, where,
                           fmt::format("{} is named as {}Storage of {} elements and as {}Storage of {}", what,
                                       s.type->name, s.numel, type->name, numel));
      return it->second;
    }
    const ZipEntry* e = find("data/" + key);
    if (e == nullptr)
      throw format_error(file_, where, fmt::format("{}: no entry {}data/{}", what, shown(prefix_), shown(key)));
    if (numel > std::numeric_limits<std::uint64_t>::max() / type->size || numel * type->size != e->size)
      throw format_error(file_, fmt::format("entry {}", shown(e->name)),
                         fmt::format("{} of {} elements of {}Storage needs {} bytes, the entry holds {}", what, numel,
                                     type->name,
                                     numel > std::numeric_limits<std::uint64_t>::max() / type->size
                                         ? std::string("more than 2^64")
                                         : std::to_string(numel * type->size),
                                     e->size));
    contents(*e);  // method and CRC-32
    storages_.push_back({key, type, numel, e});
    storage_index_.emplace(key, storages_.size() - 1);
    return storages_.size() - 1;
  }

  NdArray materialise(const std::string& name, const TensorInfo& t) {
    const Storage& s = storages_[t.storage];
    const StorageType& type = *s.type;
    auto bad = [&](const std::string& what) {
      return format_error(file_, fmt::format("tensor \"{}\"", shown(name)), what);
    };
    std::uint64_t count = 1;
    for (const std::int64_t d : t.shape) {
      if (__builtin_mul_overflow(count, static_cast<std::uint64_t>(d), &count))
        throw bad(fmt::format("size ({}) overflows 2^64 elements", fmt::join(t.shape, ", ")));
    }
    NdArray a;
    a.dtype = type.dtype;
    a.shape = t.shape;
    const std::size_t out_item = type.widen ? 4 : type.size;
    if (count == 0) {
      a.owner = owner_;
      a.data = reinterpret_cast<const std::byte*>(b_.data());
      a.nbytes = 0;
      return a;
    }
    // The last element's index: storage_offset + sum (size_i - 1) stride_i.
    std::uint64_t last = t.offset;
    bool in_bounds = last < s.numel;
    for (std::size_t d = 0; d < t.shape.size() && in_bounds; ++d) {
      std::uint64_t step = 0;
      if (__builtin_mul_overflow(static_cast<std::uint64_t>(t.shape[d] - 1), static_cast<std::uint64_t>(t.stride[d]),
                                 &step) ||
          step >= s.numel - last)
        in_bounds = false;
      else
        last += step;
    }
    if (!in_bounds)
      throw bad(fmt::format("size ({}) with stride ({}) from storage_offset {} reaches past the {} elements of storage "
                            "'{}'",
                            fmt::join(t.shape, ", "), fmt::join(t.stride, ", "), t.offset, s.numel, shown(s.key)));
    const std::byte* base = reinterpret_cast<const std::byte*>(b_.data()) + s.entry->data_at;
    // C-contiguous (sizes of 1 may have any stride, as torch's is_contiguous).
    bool contiguous = true;
    std::uint64_t expect = 1;
    for (std::size_t d = t.shape.size(); d-- > 0;) {
      if (t.shape[d] == 1) continue;
      if (static_cast<std::uint64_t>(t.stride[d]) != expect) contiguous = false;
      expect *= static_cast<std::uint64_t>(t.shape[d]);
    }
    if (contiguous && !type.widen) {
      a.owner = owner_;
      a.data = base + t.offset * type.size;
      a.nbytes = static_cast<std::size_t>(count * type.size);
      return a;
    }
    if (count > budget_ / out_item)
      throw bad(fmt::format("copying out its {} elements ({}) would take more than the {} bytes left for copies (4 x "
                            "the file's size + 64 MiB in all)",
                            count, contiguous ? "widened" : "strided", budget_));
    budget_ -= count * out_item;
    auto buffer = std::make_shared<std::vector<std::byte>>(static_cast<std::size_t>(count * out_item));
    std::byte* out = buffer->data();
    const std::size_t rank = t.shape.size();
    std::vector<std::int64_t> idx(rank, 0);
    std::uint64_t src = t.offset;  // element index in the storage
    for (std::uint64_t k = 0; k < count; ++k) {
      const std::byte* p = base + src * type.size;
      if (type.widen) {
        std::uint16_t h;
        std::memcpy(&h, p, 2);
        const float f = type.widen == 1 ? half_to_float(h) : bf16_to_float(h);
        std::memcpy(out + k * 4, &f, 4);
      } else {
        std::memcpy(out + k * type.size, p, type.size);
      }
      for (std::size_t d = rank; d-- > 0;) {  // the odometer, last dimension fastest
        if (++idx[d] < t.shape[d]) {
          src += static_cast<std::uint64_t>(t.stride[d]);
          break;
        }
        src -= static_cast<std::uint64_t>(t.stride[d]) * static_cast<std::uint64_t>(t.shape[d] - 1);
        idx[d] = 0;
      }
    }
    a.data = buffer->data();
    a.nbytes = buffer->size();
    a.owner = std::move(buffer);
    return a;
  }

  std::shared_ptr<const std::string> owner_;
  std::string_view b_;
  const std::string& file_;
  std::optional<ZipArchive> zip_;
  std::string prefix_;
  std::vector<Storage> storages_;
  std::unordered_map<std::string, std::size_t> storage_index_;
  std::uint64_t budget_ = 0;
};

}  // namespace

std::vector<std::pair<std::string, NdArray>> parse_torch_state_dict(std::string bytes, const std::string& name) {
  Archive archive(std::make_shared<const std::string>(std::move(bytes)), name);
  return archive.read();
}

std::vector<std::pair<std::string, NdArray>> read_torch_state_dict(const std::filesystem::path& path) {
  return parse_torch_state_dict(read_file(path), path.string());
}

}  // namespace tb
