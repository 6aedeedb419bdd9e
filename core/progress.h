#pragma once
// Progress: items done, rate and time left for one stage of long work.
//
// On a terminal (stderr is a tty) it redraws one live line at most 10 times a
// second: "score faceformer [=====>    ] 21/40  13.2 seq/s  ETA 1.4 s".
// Otherwise (CI logs, pipes) it prints one line when the stage finishes:
// "score faceformer: 40/40 seq in 3.0 s (13.3 seq/s)".
// TB_PROGRESS=off silences it; TB_PROGRESS=tty or plain forces a mode.
//
// Example:
//   Progress p("score faceformer", sequences.size(), "seq");
//   for (...) { ...; p.tick(); }
//   p.finish();

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <string>

namespace tb {

class Progress {
 public:
  enum class Mode { kLive, kPlain, kOff };

  Progress(std::string stage, std::int64_t total, std::string unit = "items");
  Progress(std::string stage, std::int64_t total, std::string unit, Mode mode, std::FILE* out);
  ~Progress();  // finishes if finish() was not called
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  void tick(std::int64_t n = 1);
  void finish();

  std::int64_t done() const { return done_; }
  // Text shown after the counts ("loss 0.0123"), live and in the final line.
  void set_note(std::string note) { note_ = std::move(note); }
  // The mode chosen from the environment and whether stderr is a terminal.
  static Mode default_mode();
  // "[=====>    ] 21/40  13.2 seq/s  ETA 1.4 s", exposed for tests.
  std::string live_line(double elapsed_s) const;
  std::string final_line(double elapsed_s) const;

 private:
  void draw(bool force);
  std::string stage_;
  std::int64_t total_;
  std::string unit_;
  std::string note_;
  Mode mode_;
  std::FILE* out_;
  std::int64_t done_ = 0;
  bool finished_ = false;
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_draw_;
};

// "1.4 s", "2 min 05 s", "1 h 02 min".
std::string format_duration(double seconds);

// Seconds of the steady clock since t0.
inline double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace tb
