#include "core/interrupt.h"

#include <csignal>

namespace ve {

static volatile std::sig_atomic_t g_interrupted = 0;

extern "C" void ve_on_signal(int) { g_interrupted = 1; }

void install_interrupt_handlers() {
  struct sigaction sa {};
  sa.sa_handler = ve_on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

bool interrupted() { return g_interrupted != 0; }

}  // namespace ve
