#include "compare/contact_sheet.h"

#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <filesystem>
#include <stdexcept>

namespace ve {

namespace {

namespace OIIO = OIIO_NAMESPACE;

constexpr int kGutter = 4;
constexpr float kGutterGrey = 0.5f;
constexpr float kTextGrey = 0.02f;

// Debian's fonts-dejavu-core (installed by `make deps`); without it OpenImageIO looks for a font of its own choice.
std::string caption_font() {
  const char* path = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";
  std::error_code ec;
  return std::filesystem::is_regular_file(path, ec) ? path : "";
}

// The tile as a 3-channel float buffer with display values: grey repeated, alpha dropped, clamped to [0, 1], NaN
// and infinities black.
OIIO::ImageBuf display_rgb(const Image& tile) {
  OIIO::ImageSpec spec(tile.width, tile.height, tile.channels, OIIO::TypeDesc::FLOAT);
  OIIO::ImageBuf src(spec, const_cast<float*>(tile.pixels.data()));  // wraps; read only below
  const int grey[3] = {0, 0, 0}, colour[3] = {0, 1, 2};
  OIIO::ImageBuf rgb = OIIO::ImageBufAlgo::channels(src, 3, tile.channels >= 3 ? colour : grey);
  OIIO::ImageBufAlgo::fixNonFinite(rgb, rgb, OIIO::ImageBufAlgo::NONFINITE_BLACK);
  return OIIO::ImageBufAlgo::clamp(rgb, 0.0f, 1.0f);
}

}  // namespace

Image make_contact_sheet(const std::vector<Image>& tiles, int columns, int tile_width,
                         const std::vector<std::string>& captions) {
  if (tiles.empty()) throw std::invalid_argument("contact sheet: no tiles");
  if (columns < 1) throw std::invalid_argument("contact sheet: columns must be at least 1");
  if (tile_width < 1) throw std::invalid_argument("contact sheet: tile width must be at least 1");

  std::vector<int> heights;
  int cell_h = 1;
  for (const Image& t : tiles) {
    int h = 0;
    if (t.width > 0 && t.height > 0 && t.channels > 0)
      h = std::max(1, static_cast<int>(std::lround(static_cast<double>(t.height) * tile_width / t.width)));
    heights.push_back(h);
    cell_h = std::max(cell_h, h);
  }
  const bool any_caption =
      std::any_of(captions.begin(), captions.end(), [](const std::string& s) { return !s.empty(); });
  const int font_size = tile_width >= 256 ? 20 : 12;
  const std::string font = caption_font();
  const int caption_h = any_caption ? font_size + 2 * kGutter : 0;

  const int n = static_cast<int>(tiles.size());
  const int cols = std::min(columns, n);
  const int rows = (n + cols - 1) / cols;
  const int width = cols * tile_width + (cols + 1) * kGutter;
  const int height = rows * (cell_h + caption_h) + (rows + 1) * kGutter;
  OIIO::ImageBuf sheet(OIIO::ImageSpec(width, height, 3, OIIO::TypeDesc::FLOAT));
  OIIO::ImageBufAlgo::fill(sheet, {kGutterGrey, kGutterGrey, kGutterGrey});
  const float ink[3] = {kTextGrey, kTextGrey, kTextGrey};

  for (int i = 0; i < n; ++i) {
    const int col = i % cols, row = i / cols;
    const int x0 = kGutter + col * (tile_width + kGutter);
    const int y0 = kGutter + row * (cell_h + caption_h + kGutter);
    const int h = heights[static_cast<std::size_t>(i)];
    if (h > 0) {
      // A box filter as wide as the shrink factor: each thumbnail pixel is the average of the pixels it covers.
      const Image& tile = tiles[static_cast<std::size_t>(i)];
      const float box = std::max(1.0f, static_cast<float>(tile.width) / static_cast<float>(tile_width));
      OIIO::ImageBuf thumb =
          OIIO::ImageBufAlgo::resize(display_rgb(tile), "box", box, OIIO::ROI(0, tile_width, 0, h, 0, 1, 0, 3));
      OIIO::ImageBufAlgo::clamp(thumb, thumb, 0.0f, 1.0f);
      OIIO::ImageBufAlgo::paste(sheet, x0, y0, 0, 0, thumb);
    }
    if (static_cast<std::size_t>(i) < captions.size() && !captions[static_cast<std::size_t>(i)].empty()) {
      // Cut to the tile's width: the caption's own region of interest.
      const OIIO::ROI cell(x0, x0 + tile_width, y0 + cell_h, y0 + cell_h + caption_h, 0, 1, 0, 3);
      OIIO::ImageBufAlgo::render_text(sheet, x0, y0 + cell_h + kGutter, captions[static_cast<std::size_t>(i)],
                                      font_size, font, ink, OIIO::ImageBufAlgo::TextAlignX::Left,
                                      OIIO::ImageBufAlgo::TextAlignY::Top, 0, cell);
    }
  }
  Image out;
  out.width = width;
  out.height = height;
  out.channels = 3;
  out.pixels.resize(static_cast<std::size_t>(width) * static_cast<std::size_t>(height) * 3);
  sheet.get_pixels(OIIO::ROI(0, width, 0, height, 0, 1, 0, 3), OIIO::TypeDesc::FLOAT, out.pixels.data());
  return out;
}

}  // namespace ve
