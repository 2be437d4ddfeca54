// A grid of thumbnails in one picture, for previews of frame sequences and their difference images.
#pragma once
#include <string>
#include <vector>

#include "io/image_io.h"

namespace ve {

// Lays `tiles` out left to right, top to bottom, `columns` a row, with OpenImageIO's ImageBufAlgo. Each tile is
// resized with a box filter as wide as the shrink factor (an area average) to `tile_width` pixels wide keeping its
// aspect; every cell is as tall as the tallest tile, with grey gutters between cells. Captions, when given, are
// drawn under their tile with render_text in DejaVu Sans (Debian's fonts-dejavu-core) and cut to the tile's width.
// The result is 3-channel RGB in [0,1]: grey tiles are repeated into three channels, alpha is dropped, values are
// clamped to [0,1] and NaN shows as black. Throws std::invalid_argument for no tiles, columns < 1 or tile_width < 1.
Image make_contact_sheet(const std::vector<Image>& tiles, int columns, int tile_width,
                         const std::vector<std::string>& captions = {});

}  // namespace ve
