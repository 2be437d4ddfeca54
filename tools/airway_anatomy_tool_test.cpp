// `vesegment airway` on scans with gas but no airway, made by `vephantom` (an abdomen, a pelvis, a head): exit 1,
// one line `no trachea found in SCAN: ...`, and nothing written. The chest phantom beside them gives its airway.
#include <algorithm>
#include <filesystem>
#include <string>

#include "tool_testing.h"

namespace fs = std::filesystem;

namespace {

using ve_tool_testing::kTools;
using AirwayAnatomyTool = ve_tool_testing::ToolTest;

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
