#include "core/interrupt.h"

#include <csignal>
#include <cstring>

#include <fmt/format.h>

namespace tb {

namespace {
volatile std::sig_atomic_t g_signal = 0;

void on_signal(int sig) {
  if (g_signal != 0) {  // the second one: stop now
    std::signal(sig, SIG_DFL);
    std::raise(sig);
    return;
  }
  g_signal = sig;
}
}  // namespace

void install_interrupt_handlers() {
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = SA_RESTART;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  std::signal(SIGPIPE, SIG_IGN);
}

bool interrupted() { return g_signal != 0; }

void throw_if_interrupted(const std::string& what) {
  if (g_signal == 0) return;
  throw Interrupted(fmt::format("{}: interrupted ({}); what was finished is kept: run the same command again to resume",
                                what, g_signal == SIGINT ? "Ctrl-C" : sigabbrev_np(g_signal)));
}

}  // namespace tb
