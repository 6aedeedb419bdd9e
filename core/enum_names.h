#pragma once
// An enum's names, one table both ways: the command line's choices
// (runners/cli.h), a JSON file's values, the name an output records. The
// enum travels as itself; its name is read or written only at those edges.
//
//   const EnumNames<LengthPolicy>& length_policy_names() {
//     static const EnumNames<LengthPolicy> t = {{"min", LengthPolicy::kMin},
//                                               {"pred_to_gt", LengthPolicy::kPredToGt}};
//     return t;
//   }
//   length_policy_names().name(LengthPolicy::kMin)   // "min"
//   length_policy_names().find("pred_to_gt")         // LengthPolicy::kPredToGt; nullopt for another word
//   length_policy_names().choices()                  // "min or pred_to_gt"

#include <initializer_list>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/error.h"

namespace tb {

template <class E>
class EnumNames {
 public:
  struct Entry {
    std::string name;
    E value;
  };
  EnumNames(std::initializer_list<Entry> entries) : entries_(entries) {}
  // `aliases`: other names find() takes (a dataset's own word for a value),
  // never listed nor written.
  EnumNames(std::initializer_list<Entry> entries, std::initializer_list<Entry> aliases)
      : entries_(entries), aliases_(aliases) {}

  // The value's name; InternalError when the table lacks it (a table that
  // misses a value of its enum).
  const std::string& name(const E& value) const {
    for (const auto& e : entries_)
      if (e.value == value) return e.name;
    throw InternalError("EnumNames: a value without a name");
  }
  std::optional<E> find(std::string_view name) const {
    for (const auto* list : {&entries_, &aliases_})
      for (const auto& e : *list)
        if (e.name == name) return e.value;
    return std::nullopt;
  }
  std::vector<std::string> names() const {
    std::vector<std::string> out;
    for (const auto& e : entries_) out.push_back(e.name);
    return out;
  }
  // "a", "a or b", "a, b or c": the names as an error message lists them.
  std::string choices() const {
    std::string out;
    for (std::size_t i = 0; i < entries_.size(); ++i) {
      if (i > 0) out += i + 1 == entries_.size() ? " or " : ", ";
      out += entries_[i].name;
    }
    return out;
  }
  const std::vector<Entry>& entries() const { return entries_; }

 private:
  std::vector<Entry> entries_, aliases_;
};

}  // namespace tb
