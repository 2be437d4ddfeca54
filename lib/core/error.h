// Errors and exit codes shared by every tool.
#pragma once
#include <stdexcept>
#include <string>

namespace ve {

// Documented exit codes (README "Exit codes"); vecompare keeps idiff's own codes.
enum ExitCode : int {
  kExitOk = 0,
  kExitBadInput = 1,    // bad input data or an I/O failure
  kExitUsage = 2,       // wrong command line
  kExitInterrupted = 130,  // SIGINT/SIGTERM: completed outputs kept, nothing half-written
};

// Bad input data or an I/O failure. what() is one line: "<file>: <problem>".
class InputError : public std::runtime_error {
 public:
  InputError(const std::string& file, const std::string& problem)
      : std::runtime_error(file.empty() ? problem : file + ": " + problem), file_(file), problem_(problem) {}
  const std::string& file() const { return file_; }
  const std::string& problem() const { return problem_; }

 private:
  std::string file_;
  std::string problem_;
};

// A request that is well-formed on the command line but cannot be honoured (e.g. thresholds in the wrong order).
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace ve
