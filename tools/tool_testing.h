// The end-to-end tests' fixture: a temporary folder of the test's own (named by suite, process and test, removed
// after),
// and running a tool's command line there with its exit code and standard error.
#pragma once
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace ve_tool_testing {

inline const std::string kTools = VE_TOOLS_DIR;

inline std::string slurp(const std::filesystem::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

class ToolTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = std::filesystem::temp_directory_path() /
           (std::string(info->test_suite_name()) + "_" + std::to_string(::getpid()) + "_" + info->name());
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  // VE_KEEP set in the environment keeps the folder, to look at what a failing test wrote.
  void TearDown() override {
    if (!std::getenv("VE_KEEP")) std::filesystem::remove_all(dir_);
  }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  // The command's exit code (-1 when it did not exit), its standard output thrown away, its standard error in *err.
  int run(const std::string& command, std::string* err = nullptr) const {
    const std::string e = path("stderr.txt");
    const int status = std::system((command + " > /dev/null 2> " + e).c_str());
    if (err) *err = slurp(e);
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  std::filesystem::path dir_;
};

}  // namespace ve_tool_testing
