#include "core/progress.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>

#include <fmt/format.h>

namespace tb {

std::string format_duration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  if (seconds < 60) return fmt::format("{:.1f} s", seconds);
  const auto total = static_cast<long long>(std::llround(seconds));
  if (total < 3600) return fmt::format("{} min {:02d} s", total / 60, static_cast<int>(total % 60));
  return fmt::format("{} h {:02d} min", total / 3600, static_cast<int>((total % 3600) / 60));
}

Progress::Mode Progress::default_mode() {
  if (const char* env = std::getenv("TB_PROGRESS")) {
    if (std::strcmp(env, "off") == 0) return Mode::kOff;
    if (std::strcmp(env, "tty") == 0) return Mode::kLive;
    if (std::strcmp(env, "plain") == 0) return Mode::kPlain;
  }
  return ::isatty(STDERR_FILENO) ? Mode::kLive : Mode::kPlain;
}

Progress::Progress(std::string stage, std::int64_t total, std::string unit)
    : Progress(std::move(stage), total, std::move(unit), default_mode(), stderr) {}

Progress::Progress(std::string stage, std::int64_t total, std::string unit, Mode mode, std::FILE* out)
    : stage_(std::move(stage)),
      total_(std::max<std::int64_t>(total, 0)),
      unit_(std::move(unit)),
      mode_(mode),
      out_(out),
      start_(std::chrono::steady_clock::now()),
      last_draw_(start_) {
  draw(true);
}

Progress::~Progress() {
  if (!finished_) finish();
}

void Progress::tick(std::int64_t n) {
  done_ += n;
  draw(false);
}

std::string Progress::live_line(double elapsed_s) const {
  constexpr int kWidth = 24;
  const double fraction = total_ > 0 ? std::min(1.0, static_cast<double>(done_) / total_) : 0.0;
  const int filled = static_cast<int>(fraction * kWidth);
  std::string bar(static_cast<std::size_t>(filled), '=');
  if (filled < kWidth) bar += '>';
  bar.resize(kWidth, ' ');
  const double rate = elapsed_s > 0 ? done_ / elapsed_s : 0.0;
  const double left = rate > 0 ? (total_ - done_) / rate : NAN;
  return fmt::format("{} [{}] {}/{}  {:.1f} {}/s  ETA {}{}", stage_, bar, done_, total_, rate, unit_,
                     done_ > 0 ? format_duration(left) : std::string("?"), note_.empty() ? "" : "  " + note_);
}

std::string Progress::final_line(double elapsed_s) const {
  const double rate = elapsed_s > 0 ? done_ / elapsed_s : 0.0;
  return fmt::format("{}: {}/{} {} in {} ({:.1f} {}/s){}", stage_, done_, total_, unit_,
                     format_duration(elapsed_s), rate, unit_, note_.empty() ? "" : ", " + note_);
}

void Progress::draw(bool force) {
  if (mode_ != Mode::kLive) return;
  const auto now = std::chrono::steady_clock::now();
  if (!force && now - last_draw_ < std::chrono::milliseconds(100)) return;
  last_draw_ = now;
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  std::fprintf(out_, "\r\033[2K%s", live_line(elapsed).c_str());
  std::fflush(out_);
}

void Progress::finish() {
  if (finished_) return;
  finished_ = true;
  const double elapsed =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  if (mode_ == Mode::kLive) {
    std::fprintf(out_, "\r\033[2K%s\n", final_line(elapsed).c_str());
  } else if (mode_ == Mode::kPlain) {
    std::fprintf(out_, "%s\n", final_line(elapsed).c_str());
  }
  std::fflush(out_);
}

}  // namespace tb
