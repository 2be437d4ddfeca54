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

// Runs `read`, which reads `given` (the file or folder the user named) and the files it refers to: a header's
// data file, a series folder's slices, a JSON file's volumes. An InputError about one of those other files comes
// out naming `given` first, "<given>: <role> <other>: <problem>" (the other shown relative to `given` when it lies
// inside that folder), so the user learns which of the inputs they typed to look at. Nested references chain:
// "fields.json: objects[0].file f.nhdr: its data file f.raw: no such file".
template <class F>
decltype(auto) naming_the_referring_file(const std::string& given, const std::string& role, F&& read) {
  try {
    return read();
  } catch (const InputError& e) {
    if (e.file().empty() || e.file() == given) throw;
    std::string other = e.file();
    const bool inside = !given.empty() && other.size() > given.size() && other.compare(0, given.size(), given) == 0 &&
                        (given.back() == '/' || other[given.size()] == '/');
    if (inside) other.erase(0, given.size() + (given.back() == '/' ? 0 : 1));
    throw InputError(given, role + " " + other + ": " + e.problem());
  }
}

// A request that is well-formed on the command line but cannot be honoured (e.g. thresholds in the wrong order).
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace ve
