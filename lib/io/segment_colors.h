// Display colours for segments whose source gives none: 3D Slicer's GenericAnatomyColors for the structures
// TotalSegmentator names (aorta, heart, liver, ribs, vertebrae, ...), matched by name; any other name gets a colour
// of its own from a hash of the name, so that the same name always looks the same.
#pragma once
#include <array>
#include <string_view>

namespace ve {

// RGB in [0, 1]. Names are compared in lower case with spaces and hyphens as underscores ("Aorta", "left-lung").
std::array<float, 3> segment_color(std::string_view name);

// The colour a name gets when no rule of the anatomy table matches it (exposed for the tests).
std::array<float, 3> hashed_color(std::string_view name);

}  // namespace ve
