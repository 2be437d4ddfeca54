// Exact Euclidean distance transform of a binary mask, in millimetres, for centring paths inside a lumen.
#pragma once
#include <cstdint>
#include <vector>

#include "core/volume.h"

namespace ve {

// Squared distance (mm^2) from every voxel centre to the nearest centre of a voxel where `inside` is 0, with each
// axis weighted by its spacing (the direction matrix is a rotation, so it does not change distances). Voxels with
// inside == 0 get 0. Space beyond the grid counts as neither: a lumen cut by the edge of the scan is taken to go
// on, so its distances near the edge are not shortened. Where the grid holds no background at all the result is
// +infinity. Exact, not a chamfer approximation: three separable passes of the lower envelope of parabolas
// (linear time). `inside` has grid.voxel_count() entries in the grid's linear order.
std::vector<float> squared_distance_transform(const std::vector<uint8_t>& inside, const Grid& grid);

}  // namespace ve
