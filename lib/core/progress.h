// Progress on stderr when it is a terminal; silent in scripts and CI.
#pragma once
#include <chrono>
#include <cstdint>
#include <string>

namespace ve {

class Progress {
 public:
  Progress(std::string label, int64_t total);
  ~Progress();  // ends the line if anything was printed
  void update(int64_t done);
  static bool enabled();  // stderr is a terminal

 private:
  std::string label_;
  int64_t total_;
  bool enabled_;
  bool printed_ = false;
  std::chrono::steady_clock::time_point last_;
};

}  // namespace ve
