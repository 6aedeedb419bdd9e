#pragma once
// An item a reader, loader or adapter left out, and why: the expected
// outcome that every layer reports as data (a run's summary lists them),
// never a silent drop.
//
//   SkippedItem{"vertices_npy/F2_e37.npy", "unreadable npy: ...", "F2_e37"}

#include <string>
#include <utility>

namespace tb {

struct SkippedItem {
  SkippedItem() = default;
  SkippedItem(std::string item_, std::string reason_, std::string sequence_ = "")
      : item(std::move(item_)), reason(std::move(reason_)), sequence(std::move(sequence_)) {}
  std::string item;      // a file, a folder or a sample id, as the reader names it
  std::string reason;    // one line
  std::string sequence;  // the sample id the item would have been, when its name says ("" otherwise)
};

}  // namespace tb
