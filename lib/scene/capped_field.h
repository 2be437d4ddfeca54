// An object's field where its mask was made elsewhere (issue 38): the scan's own iso-surface wherever the scan shows
// the object's edge, and the mask's smooth surface where it does not, as where a segment is cut off inside bright
// tissue (an aorta ending at the heart, a vessel cut where the segmentation stopped). There a masked field draws the
// mask's voxel steps; this field draws a smooth cap instead:
//     field = min(scan, level + slope (d + kCapOffsetVoxels voxels))
// with d the mask's smoothed signed distance in mm (artificial_field.h, positive inside). Near the scan's edge the
// capped term lies far above the level, so the surface is the scan's; where the scan stays above the level past the
// mask, the surface is the smooth distance's, a voxel outside the mask. Stored on the object's box only.
#pragma once
#include <cstdint>
#include <vector>

#include "core/volume.h"
#include "segment/artificial_field.h"

namespace ve {

struct CappedField {
  SdfField field;         // the capped field on the object's box (its `outside` as the sdf's)
  int64_t surface_cells = 0;  // cells of the box whose corners straddle the level
  int64_t capped_cells = 0;   // of those, the ones the cap makes (the scan alone is at or above the level there)
  double capped_share() const { return surface_cells ? double(capped_cells) / double(surface_cells) : 0.0; }
};

// `labels` is the scene's label volume (uint8 or uint16) on the scan's grid. Throws InputError(file, ...) when the
// label is absent.
CappedField capped_field(const Volume& ct, const Volume& labels, uint32_t label, double level,
                         const std::string& file);

}  // namespace ve
