// A display-windowed scan whose air lies above the window's floor (a lung window, W1500 L-600: air at 55 of 255,
// lung near 85, soft tissue near 236) still tells air, lung, wall and tissue apart: only the scale is lost. It is
// read back as Hounsfield units through two anchors, the air's peak (-1000 HU) and the body tissue's (fat to
// muscle, 0 HU give or take 100), so that the airway is found and grown as on any Hounsfield scan. A soft-tissue
// window (air, lung and fat all clamped at its floor) cannot be inverted and is left to the windowed path.
#pragma once
#include <optional>

#include "core/volume.h"

namespace ve {

// A window clamps the air when this share of the voxels or more sits at its lowest value (a soft-tissue window: the
// lungs, the air and the fat, 40 % and more of a chest) with less than a quarter of that just above it.
inline constexpr double kClampedFloorShare = 0.05;
// The anchors: the air's peak lies in the lowest third of the value range, the tissue's in the range above it less
// its top value (saturated bone and contrast); each peak holds at least this share of the voxels.
inline constexpr double kMinPeakShare = 0.01;
inline constexpr double kAirHounsfield = -1000;
inline constexpr double kBodyTissueHounsfield = 0;

struct WindowInversion {
  double air_value = 0, tissue_value = 0;  // the scan's values at the two anchors
  Volume hounsfield;                       // int16, on the scan's grid
};

// Nothing when the scan's air is clamped at its floor, or either peak is missing.
std::optional<WindowInversion> window_as_hounsfield(const Volume& windowed, double lo, double hi);

}  // namespace ve
