// Which units a scan's values are in, so that a level known in Hounsfield units can be put into the scan's own:
// Hounsfield units, CT numbers stored without their rescale (HU + 1024), or a display-windowed scan (air, lung and fat
// at its lowest value), where no Hounsfield unit is known and levels are fractions of the value range.
#pragma once
#include <nlohmann/json.hpp>

#include "core/volume.h"

namespace ve {

struct ScanUnits {
  bool hounsfield = true;
  double hounsfield_offset = 0;  // stored value = HU + this (1024 for CT numbers stored without their rescale)
  double lo = 0, hi = 0;         // the scan's value range
  // `hu` on a Hounsfield scan (moved by the offset); lo + windowed_fraction (hi - lo) on a display-windowed one.
  double level(double hu, double windowed_fraction) const;
  nlohmann::json json() const;  // {"hounsfield", "hounsfield_offset", "value_range"}
};

// The rule segment_airway uses (airway.h): values down to -500 or below are Hounsfield units; otherwise
// stored_hounsfield_offset tells CT numbers stored without their rescale; anything else is display-windowed.
ScanUnits scan_units(const Volume& ct);

}  // namespace ve
