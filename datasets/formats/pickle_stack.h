#pragma once
// PickleStack: the value stack, the MARKs and the memo of a pickle
// interpreter (internal to datasets/formats: pickle_machine.h's).
//
// A MARK records the stack's height; values below the latest MARK are out of
// reach of pop() and top() until pop_mark() takes the values above it. The
// memo maps a key (BINPUT's index) to a value stored with memo_put().
//
// Every malformed use is reported through the `fail` callback given at
// construction, with one of these messages:
//   "stack underflow (an opcode needs a value the stack does not hold)"
//       pop() or top() with no value above the latest MARK
//   "no MARK on the stack"                 pop_mark() with no MARK
//   "memo key N was never stored"          memo_get(N) of an unknown key
// The callback must throw (it adds the place, e.g. the opcode's byte); if it
// returns, the program aborts. Limits (on values pushed, MARKs open) are the
// interpreter's to check before push() and mark().
//
// Example (Node a node type, fail a throwing callback):
//   PickleStack<Node*> s(fail);
//   s.push(a); s.mark(); s.push(b); s.push(c);
//   s.pop_mark() == {b, c}; s.top() == a; s.pop_mark() calls fail("no MARK on the stack")

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <functional>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include <fmt/format.h>

namespace tb {

template <typename NodePtr>
class PickleStack {
 public:
  using Fail = std::function<void(const std::string& what)>;

  explicit PickleStack(Fail fail) : fail_(std::move(fail)) {}

  void push(NodePtr n) { values_.push_back(n); }
  // The top value, removed; fails when none is above the latest MARK.
  NodePtr pop() {
    if (values_.size() <= base()) underflow();
    NodePtr n = values_.back();
    values_.pop_back();
    return n;
  }
  // The top value, kept; fails when none is above the latest MARK.
  NodePtr top() const {
    if (values_.size() <= base()) underflow();
    return values_.back();
  }

  // MARK: the values pushed from now on are taken by the next pop_mark().
  void mark() { marks_.push_back(values_.size()); }
  std::size_t mark_count() const { return marks_.size(); }
  // The values above the latest MARK (bottom first), removed with the MARK.
  std::vector<NodePtr> pop_mark() {
    if (marks_.empty()) failure("no MARK on the stack");
    const std::size_t m = marks_.back();
    marks_.pop_back();
    std::vector<NodePtr> items(values_.begin() + static_cast<std::ptrdiff_t>(m), values_.end());
    values_.resize(m);
    return items;
  }

  // Whether no value is on the stack, MARKs ignored; the top value ignoring
  // MARKs (only when not empty()).
  bool empty() const { return values_.empty(); }
  NodePtr back() const { return values_.back(); }

  // The value stored under `key`; fails when none was.
  NodePtr memo_get(std::uint64_t key) const {
    const auto it = memo_.find(key);
    if (it == memo_.end()) failure(fmt::format("memo key {} was never stored", key));
    return it->second;
  }
  // Stores `n` under `key` (replacing what was there).
  void memo_put(std::uint64_t key, NodePtr n) { memo_[key] = n; }
  // The number of keys stored (MEMOIZE's next key).
  std::size_t memo_size() const { return memo_.size(); }

 private:
  std::size_t base() const { return marks_.empty() ? 0 : marks_.back(); }
  [[noreturn]] void underflow() const {
    failure("stack underflow (an opcode needs a value the stack does not hold)");
  }
  [[noreturn]] void failure(const std::string& what) const {
    fail_(what);
    std::abort();  // the callback must throw
  }

  Fail fail_;
  std::vector<NodePtr> values_;
  std::vector<std::size_t> marks_;
  std::unordered_map<std::uint64_t, NodePtr> memo_;
};

}  // namespace tb
