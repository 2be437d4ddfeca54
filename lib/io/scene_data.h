// Loading the volume and label inputs that the octree builder and the renderer share, in the types they use:
// the scan keeps its own type where the renderer reads it (8/16-bit integers, float32); labels become uint8 or
// uint16. Both tools convert the same way, so checksums recorded in the octree match at render time.
#pragma once
#include <string>

#include "core/volume.h"

namespace ve {

Volume load_scan(const std::string& path);
// Throws InputError(path, ...) for non-integer or negative labels, labels above 65535, or another grid than `scan`.
Volume load_labels(const std::string& path, const Grid& scan_grid);

}  // namespace ve
