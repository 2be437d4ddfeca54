// The default object of a chest CT without contrast (issue 38): the lung vessels, found as the tissue inside the
// lungs that lies above a level between lung and soft tissue. What a physician planning a trans-bronchial biopsy
// wants to see behind the airway wall when no segmentation is given and no contrast shows the blood pool.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "core/volume.h"
#include "scene/scan_units.h"

namespace ve {

struct LungVessels {
  std::vector<uint8_t> mask;  // 0/1 on the scan's grid; empty when no lung was found
  int64_t voxels = 0;
  double lung_ml = 0;          // the lungs' air
  double lung_median = 0;      // the scan's median over the lungs' air
  double level = 0;            // half way between lung_median and blood
  int lungs = 0;               // air components taken for lungs
  std::vector<std::string> warnings;
};

// The lungs are the components of air (below kLungAirHU, 6-connected) that reach no side of an axial slice (the
// air around the body does) and hold at least kLungMinMl. Their holes in each axial, coronal and sagittal slice are
// the tissue within them: vessels, bronchial walls, nodules. Of those, the voxels at or above the level are kept, less the airway's
// wall (within kAirwayWallMm of `airway_lumen`, when given) and components smaller than kMinVesselComponentMm3.
LungVessels find_lung_vessels(const Volume& ct, const ScanUnits& units, const std::vector<uint8_t>* airway_lumen);

}  // namespace ve
