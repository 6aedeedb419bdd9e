#pragma once
// One writer per run folder: an advisory lock (flock) on OUT/.talkbench.lock,
// held for the life of the RunLock. A second run on the same folder (score,
// demo or render) is refused at once with one line naming the holder's pid,
// so two runs never leave a folder mixed from both. The lock dies with its
// process (kill -9 included): a stale lock file never blocks a later run.
//
//   RunLock lock(out, "score");   // creates OUT; throws IoError when held or not writable
//
// The file holds "pid <N> <what>" of the current holder.

#include <filesystem>
#include <string>

namespace tb {

class RunLock {
 public:
  // Creates `run_dir` when needed. Throws IoError: "OUT: in use by another
  // talkbench run (pid 1234, score); wait for it to end or give another
  // --out", or naming the folder and the reason when it cannot be created or
  // written (a read-only folder, a full disk).
  RunLock(const std::filesystem::path& run_dir, const std::string& what);
  ~RunLock();
  RunLock(const RunLock&) = delete;
  RunLock& operator=(const RunLock&) = delete;

 private:
  int fd_ = -1;
};

}  // namespace tb
