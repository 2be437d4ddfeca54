// SIGINT and SIGTERM set a flag that long loops poll, so that completed outputs stay and nothing is
// left half-written (temporary files are removed by their owners' destructors on the way out).
#pragma once
#include <exception>

namespace ve {

void install_interrupt_handlers();
bool interrupted();

class Interrupted : public std::exception {
 public:
  const char* what() const noexcept override { return "interrupted"; }
};

// Throws Interrupted when a signal arrived.
inline void check_interrupted() {
  if (interrupted()) throw Interrupted();
}

}  // namespace ve
