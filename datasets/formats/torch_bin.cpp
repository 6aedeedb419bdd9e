#include "datasets/formats/torch_bin.h"

#include <any>
#include <cstdint>
#include <cstring>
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
#include "datasets/formats/pickle_machine.h"
#include "datasets/formats/zip.h"

namespace tb {

namespace {

// Printable form of untrusted text (names from the file) for messages.
std::string shown_entry(std::string_view s) {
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
// The pickle: the pickle machine with torch 1.13's weights-only allow-list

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

// The globals allowed (a storage class's value: its StorageType), and the objects made.
enum TorchGlobal { kOrderedDict, kRebuildTensorV2, kRebuildTensor, kRebuildParameter, kParameter, kSize, kStorageClass };
enum TorchObject {
  kStorageObject,  // i: the index into the archive's storages
  kTensorObject,   // value: its TensorInfo
};

class TorchWeightsPolicy : public PicklePolicy {
 public:
  // Finds (and checks) the storage of a persistent id (key, type, numel, the
  // place for messages); returns its index.
  using StorageLookup =
      std::function<std::size_t(const std::string&, const StorageType*, std::uint64_t, const std::string&)>;

  explicit TorchWeightsPolicy(StorageLookup lookup) : lookup_(std::move(lookup)) {}

  // Exactly the opcodes of torch 1.13's torch/_weights_only_unpickler.py.
  const PickleRules& rules() const override {
    static const PickleRules kRules = [] {
      PickleRules r;
      r.opcodes = std::string_view(
          "\x80"                            // PROTO (its number is not checked, as torch)
          "c\x81" "Rb"                      // GLOBAL NEWOBJ REDUCE BUILD
          "aesu"                            // APPEND APPENDS SETITEM SETITEMS
          "(t\x85\x86\x87"                  // MARK TUPLE TUPLE1 TUPLE2 TUPLE3
          "N\x88\x89" ")]}\x8f"             // NONE NEWTRUE NEWFALSE EMPTY_TUPLE EMPTY_LIST EMPTY_DICT EMPTY_SET
          "JKM" "XU"                        // BININT BININT1 BININT2 BINUNICODE SHORT_BINSTRING
          "Q" "hjqr" "\x8a");               // BINPERSID BINGET LONG_BINGET BINPUT LONG_BINPUT LONG1
      r.max_protocol = 255;
      r.py2_strings_latin1 = false;  // torch.load's encoding: UTF-8
      r.max_marks = kMaxValues;
      r.max_values = kMaxValues;
      r.values_note = " (a state dict makes about 25 per tensor)";
      r.truncated = "cut short";
      return r;
    }();
    return kRules;
  }

  std::string opcode_refusal(unsigned char op) const override {
    return fmt::format("opcode 0x{:02x} is not one torch.load(weights_only=True) reads", op);
  }

  std::string object_name(const PickleNode& n) const override {
    return n.tag == kTensorObject ? "a tensor" : "a storage";
  }

  PickleNode* global(PickleMachine& m, std::string_view module, std::string_view name) override {
    std::string full = m.utf8(module) + "." + m.utf8(name);
    static const std::unordered_map<std::string, TorchGlobal> kAllowed = {
        {"collections.OrderedDict", kOrderedDict},
        {"torch._utils._rebuild_tensor_v2", kRebuildTensorV2},
        {"torch._utils._rebuild_tensor", kRebuildTensor},
        {"torch._utils._rebuild_parameter", kRebuildParameter},
        {"torch.nn.parameter.Parameter", kParameter},
        {"torch.Size", kSize},
    };
    if (const auto it = kAllowed.find(full); it != kAllowed.end()) return m.global_node(std::move(full), it->second);
    for (const StorageType& t : kStorageTypes) {
      if (full == fmt::format("torch.{}Storage", t.name) || full == fmt::format("torch.cuda.{}Storage", t.name)) {
        PickleNode* n = m.global_node(std::move(full), kStorageClass);
        n->value = &t;
        return n;
      }
    }
    if (on_torch_allow_list(full))
      m.fail(fmt::format("global '{}' is on torch.load(weights_only=True)'s list but not read here: this reader "
                         "takes dense tensors of float, int and bool storages only",
                         shown_entry(full)));
    m.fail(fmt::format("refused global '{}': torch.load(weights_only=True) does not allow it, and a state dict of "
                       "tensors never needs it",
                       shown_entry(full)));
  }

  PickleNode* call(PickleMachine& m, PickleNode* f, const std::vector<PickleNode*>& a, const char* op) override {
    switch (static_cast<TorchGlobal>(f->tag)) {
      case kOrderedDict:
        m.arity(f, a, 0, 0);
        return m.make(PickleType::kDict);
      case kRebuildTensorV2: return rebuild_tensor_v2(m, f, a);
      case kRebuildTensor:
        m.arity(f, a, 4, 4);
        return rebuild_tensor(m, a, "_rebuild_tensor");
      case kRebuildParameter:
        m.arity(f, a, 3, 3);
        if (a[1]->type != PickleType::kBool)
          m.fail(fmt::format("_rebuild_parameter: requires_grad is {}, not a bool", m.a_type(a[1])));
        if (a[2]->type != PickleType::kDict)
          m.fail(fmt::format("_rebuild_parameter: backward_hooks is {}, not a dict", m.a_type(a[2])));
        return tensor_arg(m, a[0], "_rebuild_parameter");
      case kParameter:
        m.arity(f, a, 1, 2);
        if (a.size() == 2 && a[1]->type != PickleType::kBool)
          m.fail(fmt::format("Parameter: requires_grad is {}, not a bool", m.a_type(a[1])));
        return tensor_arg(m, a[0], "Parameter");
      case kSize:
        m.arity(f, a, 1, 1);
        ints_arg(m, a[0], "torch.Size", "its argument");
        return m.make_tuple(a[0]->items);
      case kStorageClass:
        m.fail(fmt::format("{} of {}: a storage is read from a persistent id, never called", op, f->s));
    }
    m.fail("unknown global");
  }

  // NEWOBJ: torch.nn.Parameter(*args) only.
  PickleNode* new_object(PickleMachine& m, PickleNode* cls, PickleNode* args, const char* op) override {
    if (cls->type != PickleType::kGlobal || cls->tag != kParameter)
      m.fail(fmt::format("{} of {}: only torch.nn.Parameter is instantiated",
                         op, cls->type == PickleType::kGlobal ? cls->s : m.a_type(cls)));
    return m.call(cls, args, op);
  }

  // torch: inst.__dict__.update(state) for an OrderedDict (the _metadata of
  // nn.Module.state_dict()); the attributes are not part of the tensors.
  void build(PickleMachine& m, PickleNode* inst, PickleNode* state) override {
    if (inst->type == PickleType::kDict) {
      if (state->type != PickleType::kDict)
        m.fail(fmt::format("BUILD of a dict with a state that is {}, not a dict of attributes", m.a_type(state)));
      return;
    }
    m.fail(fmt::format("BUILD of {}: only a dict's attributes are set (a tensor subclass or a tensor with Python "
                       "attributes is not read)",
                       m.a_type(inst)));
  }

  // ('storage', storage type, key, location, numel): the storage, found by the archive.
  PickleNode* persistent_load(PickleMachine& m, PickleNode* pid) override {
    const char* form = "expected the persistent id ('storage', storage type, key, location, numel)";
    if (pid->type != PickleType::kTuple) m.fail(fmt::format("{}, got {}", form, m.a_type(pid)));
    const auto& t = pid->items;
    if (t.empty() || t[0]->type != PickleType::kStr || t[0]->s != "storage")
      m.fail(fmt::format("only persistent ids of storages are read: {}", form));
    if (t.size() != 5) m.fail(fmt::format("{}, got a tuple of {}", form, t.size()));
    if (t[1]->type != PickleType::kGlobal || t[1]->tag != kStorageClass)
      m.fail(fmt::format("{}: the storage type is {}", form,
                         t[1]->type == PickleType::kGlobal ? t[1]->s : m.a_type(t[1])));
    if (t[2]->type != PickleType::kStr) m.fail(fmt::format("{}: the key is {}", form, m.a_type(t[2])));
    if (t[3]->type != PickleType::kStr) m.fail(fmt::format("{}: the location is {}", form, m.a_type(t[3])));
    if (t[4]->type != PickleType::kInt || t[4]->i < 0)
      m.fail(fmt::format("{}: numel is {}", form,
                         t[4]->type == PickleType::kInt ? std::to_string(t[4]->i) : m.a_type(t[4])));
    PickleNode* n = m.object_node(kStorageObject);
    n->i = static_cast<std::int64_t>(lookup_(t[2]->s, std::any_cast<const StorageType*>(t[1]->value),
                                             static_cast<std::uint64_t>(t[4]->i), m.where()));
    return n;
  }

 private:
  // _rebuild_tensor_v2(storage, storage_offset, size, stride, requires_grad,
  // backward_hooks[, metadata]): metadata None or empty.
  PickleNode* rebuild_tensor_v2(PickleMachine& m, PickleNode* f, const std::vector<PickleNode*>& a) {
    m.arity(f, a, 6, 7);
    const char* fn = "_rebuild_tensor_v2";
    if (a[4]->type != PickleType::kBool) m.fail(fmt::format("{}: requires_grad is {}, not a bool", fn, m.a_type(a[4])));
    if (a[5]->type != PickleType::kDict) m.fail(fmt::format("{}: backward_hooks is {}, not a dict", fn, m.a_type(a[5])));
    if (a.size() == 7 && a[6]->type != PickleType::kNone && !(a[6]->type == PickleType::kDict && a[6]->items.empty())) {
      if (a[6]->type != PickleType::kDict) m.fail(fmt::format("{}: the metadata is {}, not a dict", fn, m.a_type(a[6])));
      std::vector<std::string> keys;
      for (std::size_t k = 0; k < a[6]->items.size(); k += 2) {
        const PickleNode* key = a[6]->items[k];
        keys.push_back(key->type == PickleType::kStr ? shown_entry(key->s) : m.a_type(key));
      }
      m.fail(fmt::format("{}: tensor metadata (keys {}) is not read", fn, fmt::join(keys, ", ")));
    }
    return rebuild_tensor(m, a, fn);
  }

  PickleNode* rebuild_tensor(PickleMachine& m, const std::vector<PickleNode*>& a, const char* fn) {
    if (a[0]->type != PickleType::kObject || a[0]->tag != kStorageObject)
      m.fail(fmt::format("{}: the first argument is {}, not a storage", fn, m.a_type(a[0])));
    const std::int64_t offset = int_arg(m, a[1], fn, "storage_offset");
    if (offset < 0) m.fail(fmt::format("{}: storage_offset {} is negative", fn, offset));
    TensorInfo t;
    t.storage = static_cast<std::size_t>(a[0]->i);
    t.offset = static_cast<std::uint64_t>(offset);
    t.shape = ints_arg(m, a[2], fn, "size");
    t.stride = ints_arg(m, a[3], fn, "stride");
    if (t.shape.size() != t.stride.size())
      m.fail(fmt::format("{}: size ({}) and stride ({}) differ in length", fn, fmt::join(t.shape, ", "),
                         fmt::join(t.stride, ", ")));
    PickleNode* n = m.object_node(kTensorObject);
    n->value = std::move(t);
    return n;
  }

  static std::int64_t int_arg(PickleMachine& m, const PickleNode* n, const char* fn, const char* what) {
    if (n->type == PickleType::kBool) return n->b ? 1 : 0;
    if (n->type != PickleType::kInt) m.fail(fmt::format("{}: {} is {}, not an int", fn, what, m.a_type(n)));
    return n->i;
  }

  static std::vector<std::int64_t> ints_arg(PickleMachine& m, const PickleNode* n, const char* fn, const char* what) {
    if (n->type != PickleType::kTuple && n->type != PickleType::kList)
      m.fail(fmt::format("{}: {} is {}, not a tuple", fn, what, m.a_type(n)));
    if (n->items.size() > 64) m.fail(fmt::format("{}: {} has {} dimensions (torch allows 64)", fn, what, n->items.size()));
    std::vector<std::int64_t> out;
    for (const PickleNode* x : n->items) {
      const std::int64_t v = int_arg(m, x, fn, what);
      if (v < 0) {
        std::vector<std::int64_t> shown_ints;
        for (const PickleNode* y : n->items) shown_ints.push_back(y->type == PickleType::kInt ? y->i : 0);
        m.fail(fmt::format("{}: {} ({}) holds a negative number", fn, what, fmt::join(shown_ints, ", ")));
      }
      out.push_back(v);
    }
    return out;
  }

  static PickleNode* tensor_arg(PickleMachine& m, PickleNode* n, const char* fn) {
    if (n->type != PickleType::kObject || n->tag != kTensorObject)
      m.fail(fmt::format("{}: the data is {}, not a tensor", fn, m.a_type(n)));
    return n;
  }

  StorageLookup lookup_;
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
                                                shown_entry(first)));
    prefix_ = first.substr(0, slash + 1);

    const ZipEntry* version = find("version");
    if (version == nullptr) version = find(".data/version");
    if (version == nullptr)
      throw format_error(file_, "", fmt::format("no {}version entry: not a torch.save archive", shown_entry(prefix_)));
    check_version(*version);
    if (const ZipEntry* order = find("byteorder")) check_byteorder(*order);
    const ZipEntry* pkl = find("data.pkl");
    if (pkl == nullptr)
      throw format_error(file_, "", fmt::format("no {}data.pkl entry: not a torch.save archive of tensors (a "
                                                "TorchScript archive holds code/ and constants.pkl instead)",
                                                shown_entry(prefix_)));
    return state_dict(*pkl);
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

  // data.pkl's flat dict of name -> tensor, each tensor's elements.
  std::vector<std::pair<std::string, NdArray>> state_dict(const ZipEntry& pkl) {
    TorchWeightsPolicy policy([this](const std::string& key, const StorageType* type, std::uint64_t numel,
                                     const std::string& where) { return storage(key, type, numel, where); });
    PickleMachine m(zip_->contents(pkl), file_, fmt::format("entry {} ", shown_entry(pkl.name)), policy);
    const PickleNode* root = m.run();
    if (root->type != PickleType::kDict)
      m.fail_end(fmt::format("the pickle holds {}, not a state dict (a dict of name -> tensor)", m.a_type(root)));
    std::vector<std::pair<std::string, NdArray>> out;
    out.reserve(root->items.size() / 2);
    budget_ = 4 * static_cast<std::uint64_t>(b_.size()) + (std::uint64_t{64} << 20);
    for (std::size_t k = 0; k + 1 < root->items.size(); k += 2) {
      const PickleNode* key = root->items[k];
      const PickleNode* value = root->items[k + 1];
      if (key->type != PickleType::kStr)
        m.fail_end(fmt::format("state dict key {} is {}, not a str", k / 2, m.a_type(key)));
      if (value->type != PickleType::kObject || value->tag != kTensorObject)
        throw format_error(file_, fmt::format("key \"{}\"", shown_entry(key->s)),
                           fmt::format("the value is {}, not a tensor: this reader takes a flat state dict of name "
                                       "-> tensor (a training checkpoint's nested dicts are not read)",
                                       m.a_type(value)));
      out.emplace_back(key->s, materialise(key->s, std::any_cast<const TensorInfo&>(value->value)));
    }
    return out;
  }

  void check_version(const ZipEntry& e) const {
    std::string_view v = zip_->contents(e);
    const std::string where = fmt::format("entry {}", shown_entry(e.name));
    if (!v.empty() && v.back() == '\n') v.remove_suffix(1);
    const std::string text = shown_entry(v);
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
    const std::string_view v = zip_->contents(e);
    if (v == "little") return;
    const std::string where = fmt::format("entry {}", shown_entry(e.name));
    if (v == "big")
      throw format_error(file_, where,
                         "the storages are big-endian (byteorder \"big\"): only little-endian files are read; load "
                         "and save it again on a little-endian machine");
    throw format_error(file_, where, fmt::format("expected \"little\" or \"big\", got \"{}\"", shown_entry(v)));
  }

  std::size_t storage(const std::string& key, const StorageType* type, std::uint64_t numel, const std::string& where) {
    const std::string what = fmt::format("storage '{}'", shown_entry(key));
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
      throw format_error(file_, where, fmt::format("{}: no entry {}data/{}", what, shown_entry(prefix_), shown_entry(key)));
    if (numel > std::numeric_limits<std::uint64_t>::max() / type->size || numel * type->size != e->size)
      throw format_error(file_, fmt::format("entry {}", shown_entry(e->name)),
                         fmt::format("{} of {} elements of {}Storage needs {} bytes, the entry holds {}", what, numel,
                                     type->name,
                                     numel > std::numeric_limits<std::uint64_t>::max() / type->size
                                         ? std::string("more than 2^64")
                                         : std::to_string(numel * type->size),
                                     e->size));
    zip_->contents(*e);  // method and CRC-32
    storages_.push_back({key, type, numel, e});
    storage_index_.emplace(key, storages_.size() - 1);
    return storages_.size() - 1;
  }

  // The tensor's elements in C order: a view into the file when contiguous
  // and not widened, else a copy (charged to budget_).
  NdArray materialise(const std::string& name, const TensorInfo& t) {
    const Storage& s = storages_[t.storage];
    const StorageType& type = *s.type;
    const std::uint64_t count = element_count(name, t, s);
    NdArray a;
    a.dtype = type.dtype;
    a.shape = t.shape;
    if (count == 0) {
      a.owner = owner_;
      a.data = reinterpret_cast<const std::byte*>(b_.data());
      a.nbytes = 0;
      return a;
    }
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
    const std::size_t out_item = type.widen ? 4 : type.size;
    if (count > budget_ / out_item)
      throw format_error(file_, fmt::format("tensor \"{}\"", shown_entry(name)),
                         fmt::format("copying out its {} elements ({}) would take more than the {} bytes left for "
                                     "copies (4 x the file's size + 64 MiB in all)",
                                     count, contiguous ? "widened" : "strided", budget_));
    budget_ -= count * out_item;
    auto buffer = std::make_shared<std::vector<std::byte>>(static_cast<std::size_t>(count * out_item));
    copy_out(t, type, base, count, buffer->data());
    a.data = buffer->data();
    a.nbytes = buffer->size();
    a.owner = std::move(buffer);
    return a;
  }

  // The number of elements; checks that the last one, storage_offset + sum
  // (size_i - 1) stride_i, lies within the storage (for a non-empty tensor).
  std::uint64_t element_count(const std::string& name, const TensorInfo& t, const Storage& s) const {
    const std::string where = fmt::format("tensor \"{}\"", shown_entry(name));
    std::uint64_t count = 1;
    for (const std::int64_t d : t.shape) {
      if (__builtin_mul_overflow(count, static_cast<std::uint64_t>(d), &count))
        throw format_error(file_, where, fmt::format("size ({}) overflows 2^64 elements", fmt::join(t.shape, ", ")));
    }
    if (count == 0) return 0;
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
      throw format_error(file_, where,
                         fmt::format("size ({}) with stride ({}) from storage_offset {} reaches past the {} elements "
                                     "of storage '{}'",
                                     fmt::join(t.shape, ", "), fmt::join(t.stride, ", "), t.offset, s.numel,
                                     shown_entry(s.key)));
    return count;
  }

  // The `count` elements of `t` from the storage at `base` into `out` in C
  // order, float16 and bfloat16 widened to float32.
  static void copy_out(const TensorInfo& t, const StorageType& type, const std::byte* base, std::uint64_t count,
                       std::byte* out) {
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
