#pragma once
// PickleMachine: the one interpreter of pickle opcodes (protocols 0 to 5)
// behind the safe pickle reader (pickle.h) and the torch.save reader
// (torch_bin.h); internal to datasets/formats.
//
// It builds a graph of PickleNodes and never executes anything. What a
// reader allows beyond plain values is its PicklePolicy: which opcodes are
// read (PickleRules::opcodes), which globals (module, name) are loaded and
// what calling each one makes (REDUCE, INST, OBJ, NEWOBJ), what BUILD does,
// and what a persistent id names. The plain values are the machine's own:
// None, bool, int (64 bits), float, str (UTF-8), bytes and bytearray, list,
// tuple, dict (insertion order kept, a key given twice keeps its place and
// takes the last value, as Python's dict), set and frozenset.
//
// Every violation is a FormatError naming the file, the place and the byte
// of the opcode ("a.pkl: byte 12: ..."; the place is given, "entry
// archive/data.pkl " for a pickle inside a zip): input that ends early (the
// word PickleRules::truncated, "truncated" or "cut short"), memo or stack
// misuse (pickle_stack.h), an integer wider than 64 bits, invalid UTF-8 in a
// str, a protocol above PickleRules::max_protocol, more MARKs open or values
// pushed than the rules allow, an opcode outside the policy's set or unknown,
// a global or call the policy refuses.
//
// Example (a policy that reads plain values only):
//   struct Plain : PicklePolicy {
//     PickleNode* global(PickleMachine& m, std::string_view, std::string_view) override { m.fail("no globals"); }
//     PickleNode* call(PickleMachine& m, PickleNode*, const std::vector<PickleNode*>&, const char*) override {
//       m.fail("no calls");
//     }
//     std::string object_name(const PickleNode&) const override { return "an object"; }
//   } plain;
//   PickleMachine m("\x80\x02]K\x07" "a.", "x.pkl", "", plain);  // [7]
//   m.run()->items[0]->i == 7;  m.protocol() == 2

#include <any>
#include <array>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <memory>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "datasets/formats/pickle_stack.h"

namespace tb {

enum class PickleType { kNone, kBool, kInt, kFloat, kStr, kBytes, kList, kTuple, kDict, kSet, kGlobal, kObject };

struct PickleNode {
  PickleType type = PickleType::kNone;
  bool b = false;      // kBool
  std::int64_t i = 0;  // kInt; kGlobal, kObject: as the policy uses it
  double f = 0;        // kFloat
  std::string s;       // kStr (UTF-8); kGlobal: "module.name"; kObject: as the policy uses it
  // kBytes: the bytes; kStr: its latin-1 bytes once asked for (latin1_of).
  // Shared, so memoised data used many times is never copied.
  std::shared_ptr<const std::string> blob;
  std::vector<PickleNode*> items;  // kList kTuple kSet; kDict: k0 v0 k1 v1 ...; kObject: as the policy uses it
  int tag = 0;                     // kGlobal, kObject: which one, in the policy's numbering
  std::any value;                  // kGlobal, kObject: the policy's data
  std::string key;                 // the canonical dict-key text, once computed
  std::unique_ptr<std::unordered_map<std::string, std::size_t>> index;  // kDict: key text -> pair
};

// What the machine enforces for a reader, besides the policy's hooks.
struct PickleRules {
  // The opcodes read, one byte each; empty: all of protocols 0 to 5. Others
  // are refused with PicklePolicy::opcode_refusal.
  std::string_view opcodes;
  int max_protocol = 5;  // a PROTO above it is refused
  // STRING, BINSTRING and SHORT_BINSTRING (Python 2 byte strings) decoded as
  // latin-1 (numpy's encoding='latin1' loading), or else as UTF-8 (torch.load).
  bool py2_strings_latin1 = true;
  std::size_t max_marks = 1000;  // MARKs open at once ("nesting deeper than N marks")
  std::size_t max_values = 0;    // values pushed, memo references too; 0: no limit
  const char* values_note = "";  // after "the pickle makes more than N values"
  const char* truncated = "truncated";  // the word for input that ends early
};

class PickleMachine;

// A reader's allow-list. The hooks make nodes with the machine's make_*
// functions and refuse with m.fail(what), which names the file and the byte.
class PicklePolicy {
 public:
  virtual ~PicklePolicy() = default;

  virtual const PickleRules& rules() const;
  // GLOBAL, STACK_GLOBAL, INST: the node of module.name (m.global_node), or
  // a refusal naming it. `module` and `name` are the file's bytes, unchecked.
  virtual PickleNode* global(PickleMachine& m, std::string_view module, std::string_view name) = 0;
  // REDUCE, INST, OBJ (and NEWOBJ through PickleMachine::call): `callable`,
  // a kGlobal this policy made, called with `args` (a tuple's items).
  virtual PickleNode* call(PickleMachine& m, PickleNode* callable, const std::vector<PickleNode*>& args,
                           const char* op) = 0;
  // NEWOBJ, NEWOBJ_EX (`op`): cls.__new__(cls, *args). Refused by default.
  virtual PickleNode* new_object(PickleMachine& m, PickleNode* cls, PickleNode* args, const char* op);
  // BUILD: `state` set on `target`. Refused by default.
  virtual void build(PickleMachine& m, PickleNode* target, PickleNode* state);
  // PERSID, BINPERSID: what the persistent id `pid` names. Refused by default.
  virtual PickleNode* persistent_load(PickleMachine& m, PickleNode* pid);
  // A kObject's name with its article, for messages: "a tensor".
  virtual std::string object_name(const PickleNode& n) const = 0;
  // The message for an opcode outside rules().opcodes.
  virtual std::string opcode_refusal(unsigned char op) const;
};

class PickleMachine {
 public:
  // `data` and `file` must outlive the machine, `policy` too. `place` comes
  // before "byte N" in messages ("" or "entry archive/data.pkl ").
  PickleMachine(std::string_view data, const std::string& file, std::string place, PicklePolicy& policy);
  PickleMachine(const PickleMachine&) = delete;  // the stack's callback holds `this`
  PickleMachine& operator=(const PickleMachine&) = delete;

  // Runs to STOP; its value, which lives as long as the machine.
  PickleNode* run();
  int protocol() const { return protocol_; }  // from PROTO; 0 when absent

  // -- for policies
  [[noreturn]] void fail(const std::string& what) const;      // at the current opcode
  [[noreturn]] void fail_end(const std::string& what) const;  // at the end of the data (the value as a whole)
  std::string where() const;                                  // "<place>byte N" of the current opcode
  // The node's kind with its article: "an int", "None", "a dict", the policy's object_name.
  std::string a_type(const PickleNode* n) const;
  // Fails unless lo <= args.size() <= hi: "numpy.dtype() called with 4 arguments, expected 1 to 3".
  void arity(const PickleNode* callable, const std::vector<PickleNode*>& args, std::size_t lo, std::size_t hi) const;
  // `callable` called with `args`: both checked (a kGlobal, a tuple), then the policy's call().
  PickleNode* call(PickleNode* callable, PickleNode* args, const char* op);
  // `bytes` as a str, failing on invalid UTF-8.
  std::string utf8(std::string_view bytes) const;
  // The latin-1 bytes of a kStr (cached), or null when a character is above U+00FF.
  std::shared_ptr<const std::string> latin1_of(PickleNode* n);

  PickleNode* make(PickleType t);
  PickleNode* make_int(std::int64_t v);
  PickleNode* make_str(std::string s);  // UTF-8, not checked
  PickleNode* make_bytes(std::string bytes);
  PickleNode* make_blob(std::shared_ptr<const std::string> bytes);  // kBytes
  PickleNode* make_tuple(std::vector<PickleNode*> items);
  PickleNode* global_node(std::string name, int tag);
  PickleNode* object_node(int tag);

 private:
  enum class Family : std::uint8_t { kUnknown, kStack, kMemo, kNumber, kText, kContainer, kObject };
  static const std::array<Family, 256>& families();

  void step(unsigned char op);
  void step_stack(unsigned char op);
  void step_memo(unsigned char op);
  void step_number(unsigned char op);
  void step_text(unsigned char op);
  void step_container(unsigned char op);
  void step_object(unsigned char op);

  // -- input
  std::string_view take(std::size_t n);
  std::uint64_t uint_le(std::size_t n);
  std::size_t length(std::size_t n);  // a length of n bytes that must fit in what is left
  std::string_view line();
  std::int64_t parse_decimal(std::string_view text) const;
  std::int64_t long_bytes(std::string_view b) const;
  double parse_float(std::string_view text) const;
  std::string py2_string_literal(std::string_view text) const;
  std::string raw_unicode_escape(std::string_view text) const;
  PickleNode* py2_string(std::string_view bytes);

  // -- values
  void push(PickleNode* n);
  PickleNode* make_utf8(std::string_view bytes);
  bool key_text(const PickleNode* k, std::string* out, int depth = 0) const;
  void set_item(PickleNode* dict, PickleNode* key, PickleNode* value);
  void set_items(PickleNode* dict, const std::vector<PickleNode*>& items);  // k0 v0 k1 v1 ...
  void extend(PickleNode* target, PickleType want, const std::vector<PickleNode*>& items, const char* op);

  std::string_view data_;
  const std::string& file_;
  std::string place_;
  PicklePolicy& policy_;
  const PickleRules& rules_;
  std::array<bool, 256> reads_{};
  std::size_t pos_ = 0;
  std::size_t op_at_ = 0;
  std::size_t pushed_ = 0;
  int protocol_ = 0;
  std::deque<PickleNode> nodes_;
  PickleStack<PickleNode*> stack_{[this](const std::string& what) { fail(what); }};
};

// Printable form of untrusted bytes for messages: ASCII kept, other bytes as
// \xHH, at most 200 of them ("..." after).
std::string pickle_printable(std::string_view s);

}  // namespace tb
