// The shared front-end skeleton of every tool: CLI11 parsing and the documented exit codes.
#pragma once
#include <CLI/CLI.hpp>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <new>
#include <string>

#include "core/error.h"
#include "core/interrupt.h"

namespace ve {

// CLI::Range lets NaN through (every comparison with it is false), so the tools' floating-point options chain this
// check as well.
inline CLI::Validator finite_number() {
  return CLI::Validator(
      [](std::string& text) -> std::string {
        char* end = nullptr;
        const double v = std::strtod(text.c_str(), &end);
        if (text.empty() || *end != '\0' || !std::isfinite(v)) return "Value " + text + " is not a finite number";
        return {};
      },
      "FINITE");
}

// "X,Y,Z": three finite numbers, or a UsageError naming the option.
inline std::array<double, 3> parse_triple(const std::string& option, const std::string& text) {
  std::array<double, 3> v{};
  const char* p = text.c_str();
  for (int a = 0; a < 3; ++a) {
    char* end = nullptr;
    v[a] = std::strtod(p, &end);
    const bool separator_ok = a < 2 ? *end == ',' : *end == '\0';
    if (end == p || !separator_ok || !std::isfinite(v[a]))
      throw UsageError(option + " " + text + ": expected three finite numbers X,Y,Z");
    p = end + 1;
  }
  return v;
}

// Parses the command line, runs `body`, and maps what it throws to one line on stderr and an exit code:
// 0 success, 1 bad input or I/O (InputError and other runtime errors), 2 usage, 130 interrupted.
template <class Body>
int run_tool(CLI::App& app, int argc, char** argv, Body&& body) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help and --version arrive as "errors" with exit code 0.
    if (e.get_exit_code() == 0) {
      app.exit(e);
      return kExitOk;
    }
    std::fprintf(stderr, "%s: %s (see --help)\n", app.get_name().c_str(), e.what());
    return kExitUsage;
  }
  install_interrupt_handlers();
  try {
    body();
    return kExitOk;
  } catch (const UsageError& e) {
    std::fprintf(stderr, "%s: %s\n", app.get_name().c_str(), e.what());
    return kExitUsage;
  } catch (const Interrupted&) {
    std::fprintf(stderr, "%s: interrupted; completed outputs were kept\n", app.get_name().c_str());
    return kExitInterrupted;
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "%s: out of memory\n", app.get_name().c_str());
    return kExitBadInput;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: %s\n", app.get_name().c_str(), e.what());
    return kExitBadInput;
  }
}

inline void add_version(CLI::App& app) { app.set_version_flag("--version", std::string(VE_VERSION)); }

}  // namespace ve
