#include <string>
#include <vector>

#include "core/interrupt.h"
#include "runners/commands.h"

int main(int argc, char** argv) {
  tb::install_interrupt_handlers();
  std::vector<std::string> args(argv + 1, argv + argc);
  return tb::run_main(args);
}
