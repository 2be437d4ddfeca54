// `vesegment airway` on scans with gas but no airway, made by `vephantom` (an abdomen, a pelvis, a head): exit 1,
// one line `no trachea found in SCAN: ...`, and nothing written. The chest phantom beside them gives its airway.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace fs = std::filesystem;

namespace {

const std::string kTools = VE_TOOLS_DIR;

class AirwayAnatomyTool : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("airway_anatomy_tool_test_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  int run(const std::string& command, std::string* err = nullptr) const {
    const std::string e = path("stderr.txt");
    const int status = std::system((command + " > /dev/null 2> " + e).c_str());
    if (err) {
      std::ifstream f(e);
      std::stringstream s;
      s << f.rdbuf();
      *err = s.str();
    }
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  fs::path dir_;
};

TEST_F(AirwayAnatomyTool, GasPhantomsGetExitOneOneLineAndNoOutput) {
  for (const std::string part : {"abdomen", "pelvis", "head"}) {
    ASSERT_EQ(run(kTools + "/vephantom " + part + " --threads 2 --output " + path(part)), 0) << part;
    const std::string scan = path(part + "/ct.nrrd");
    std::string err;
    EXPECT_EQ(run(kTools + "/vesegment airway --threads 2 --input " + scan + " --output " + path(part + "-airway.nrrd") +
                      " --report " + path(part + "-airway.json"),
                  &err),
              1)
        << part << ": " << err;
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
    EXPECT_NE(err.find("no trachea found in " + scan + ": "), std::string::npos) << err;
    EXPECT_FALSE(fs::exists(path(part + "-airway.nrrd"))) << part;
    EXPECT_FALSE(fs::exists(path(part + "-airway.json"))) << part;
  }
}

TEST_F(AirwayAnatomyTool, TheChestPhantomGivesItsAirway) {
  ASSERT_EQ(run(kTools + "/vephantom chest --threads 2 --output " + path("chest")), 0);
  std::string err;
  EXPECT_EQ(run(kTools + "/vesegment airway --threads 2 --input " + path("chest/ct.nrrd") + " --output " +
                    path("airway.nrrd"),
                &err),
            0)
      << err;
  EXPECT_TRUE(fs::exists(path("airway.nrrd")));
}

}  // namespace
