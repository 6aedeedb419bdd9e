#pragma once
// Ctrl-C and kill (SIGINT, SIGTERM) stop long work between two items, never
// inside an atomic write: install_interrupt_handlers() (main does it) makes
// the signals set a flag, and the loops of long work call
// throw_if_interrupted() between items. What was written stays, so the same
// command resumes. A second signal ends the process at once.
//
//   for (const auto& item : items) { throw_if_interrupted("score"); work(item); }
//
// main turns Interrupted into one line and exit code 130 (128 + SIGINT).
// SIGPIPE is ignored, so a closed stdout (talkbench ... | head -1) is an
// error on write, not a silent death halfway.

#include <string>

#include "core/error.h"

namespace tb {

class Interrupted : public Error {
 public:
  using Error::Error;
};

void install_interrupt_handlers();
// True once SIGINT or SIGTERM arrived.
bool interrupted();
// Throws Interrupted("<what>: interrupted (<signal>); ...") when interrupted().
void throw_if_interrupted(const std::string& what);

}  // namespace tb
