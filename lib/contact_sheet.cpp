#include "contact_sheet.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstddef>
#include <stdexcept>

namespace ve {

namespace {

constexpr int kGutter = 4;
constexpr float kGutterGrey = 0.5f;
constexpr float kTextGrey = 0.02f;
constexpr int kGlyphWidth = 5;
constexpr int kGlyphHeight = 7;

struct Glyph {
  char ch;
  std::array<const char*, kGlyphHeight> rows;
};

// Drawn for this sheet on a 5 x 7 grid; '#' is ink.
constexpr Glyph kFont[] = {
    {' ', {".....", ".....", ".....", ".....", ".....", ".....", "....."}},
    {'0', {".###.", "#...#", "#..##", "#.#.#", "##..#", "#...#", ".###."}},
    {'1', {"..#..", ".##..", "..#..", "..#..", "..#..", "..#..", ".###."}},
    {'2', {".###.", "#...#", "....#", "...#.", "..#..", ".#...", "#####"}},
    {'3', {"####.", "....#", "....#", ".###.", "....#", "....#", "####."}},
    {'4', {"...#.", "..##.", ".#.#.", "#..#.", "#####", "...#.", "...#."}},
    {'5', {"#####", "#....", "####.", "....#", "....#", "#...#", ".###."}},
    {'6', {"..##.", ".#...", "#....", "####.", "#...#", "#...#", ".###."}},
    {'7', {"#####", "....#", "...#.", "..#..", ".#...", ".#...", ".#..."}},
    {'8', {".###.", "#...#", "#...#", ".###.", "#...#", "#...#", ".###."}},
    {'9', {".###.", "#...#", "#...#", ".####", "....#", "...#.", ".##.."}},
    {'A', {".###.", "#...#", "#...#", "#####", "#...#", "#...#", "#...#"}},
    {'B', {"####.", "#...#", "#...#", "####.", "#...#", "#...#", "####."}},
    {'C', {".###.", "#...#", "#....", "#....", "#....", "#...#", ".###."}},
    {'D', {"###..", "#..#.", "#...#", "#...#", "#...#", "#..#.", "###.."}},
    {'E', {"#####", "#....", "#....", "####.", "#....", "#....", "#####"}},
    {'F', {"#####", "#....", "#....", "####.", "#....", "#....", "#...."}},
    {'G', {".###.", "#...#", "#....", "#.###", "#...#", "#...#", ".####"}},
    {'H', {"#...#", "#...#", "#...#", "#####", "#...#", "#...#", "#...#"}},
    {'I', {".###.", "..#..", "..#..", "..#..", "..#..", "..#..", ".###."}},
    {'J', {"..###", "...#.", "...#.", "...#.", "...#.", "#..#.", ".##.."}},
    {'K', {"#...#", "#..#.", "#.#..", "##...", "#.#..", "#..#.", "#...#"}},
    {'L', {"#....", "#....", "#....", "#....", "#....", "#....", "#####"}},
    {'M', {"#...#", "##.##", "#.#.#", "#.#.#", "#...#", "#...#", "#...#"}},
    {'N', {"#...#", "#...#", "##..#", "#.#.#", "#..##", "#...#", "#...#"}},
    {'O', {".###.", "#...#", "#...#", "#...#", "#...#", "#...#", ".###."}},
    {'P', {"####.", "#...#", "#...#", "####.", "#....", "#....", "#...."}},
    {'Q', {".###.", "#...#", "#...#", "#...#", "#.#.#", "#..#.", ".##.#"}},
    {'R', {"####.", "#...#", "#...#", "####.", "#.#..", "#..#.", "#...#"}},
    {'S', {".####", "#....", "#....", ".###.", "....#", "....#", "####."}},
    {'T', {"#####", "..#..", "..#..", "..#..", "..#..", "..#..", "..#.."}},
    {'U', {"#...#", "#...#", "#...#", "#...#", "#...#", "#...#", ".###."}},
    {'V', {"#...#", "#...#", "#...#", "#...#", "#...#", ".#.#.", "..#.."}},
    {'W', {"#...#", "#...#", "#...#", "#.#.#", "#.#.#", "#.#.#", ".#.#."}},
    {'X', {"#...#", "#...#", ".#.#.", "..#..", ".#.#.", "#...#", "#...#"}},
    {'Y', {"#...#", "#...#", ".#.#.", "..#..", "..#..", "..#..", "..#.."}},
    {'Z', {"#####", "....#", "...#.", "..#..", ".#...", "#....", "#####"}},
    {'.', {".....", ".....", ".....", ".....", ".....", ".##..", ".##.."}},
    {',', {".....", ".....", ".....", ".....", ".##..", "..#..", ".#..."}},
    {'-', {".....", ".....", ".....", ".###.", ".....", ".....", "....."}},
    {'_', {".....", ".....", ".....", ".....", ".....", ".....", "#####"}},
    {':', {".....", ".##..", ".##..", ".....", ".##..", ".##..", "....."}},
    {'%', {"##...", "##..#", "...#.", "..#..", ".#...", "#..##", "...##"}},
    {'/', {".....", "....#", "...#.", "..#..", ".#...", "#....", "....."}},
    {'=', {".....", ".....", "#####", ".....", "#####", ".....", "....."}},
    {'+', {".....", "..#..", "..#..", "#####", "..#..", "..#..", "....."}},
    {'(', {"...#.", "..#..", ".#...", ".#...", ".#...", "..#..", "...#."}},
    {')', {".#...", "..#..", "...#.", "...#.", "...#.", "..#..", ".#..."}},
    {'?', {".###.", "#...#", "....#", "...#.", "..#..", ".....", "..#.."}},
};

const Glyph& glyph_for(char ch) {
  const char up = static_cast<char>(std::toupper(static_cast<unsigned char>(ch)));
  for (const Glyph& g : kFont)
    if (g.ch == up) return g;
  return kFont[sizeof(kFont) / sizeof(kFont[0]) - 1];
}

float display_value(float v) {
  if (!(v >= 0.0f)) return 0.0f;  // also NaN
  return v > 1.0f ? 1.0f : v;
}

// Source samples and weights that cover one output sample when `src` samples shrink or stretch to `dst`.
struct Tap {
  int index;
  float weight;
};

std::vector<std::vector<Tap>> area_taps(int src, int dst) {
  std::vector<std::vector<Tap>> taps(static_cast<std::size_t>(dst));
  const double scale = static_cast<double>(src) / static_cast<double>(dst);
  for (int o = 0; o < dst; ++o) {
    const double lo = o * scale, hi = (o + 1) * scale;
    auto& list = taps[static_cast<std::size_t>(o)];
    for (int i = static_cast<int>(std::floor(lo)); i < src && i < hi; ++i) {
      const double w = std::min(hi, i + 1.0) - std::max(lo, static_cast<double>(i));
      if (w > 1e-12) list.push_back({i, static_cast<float>(w / scale)});
    }
  }
  return taps;
}

// The tile as RGB, resampled to out_w x out_h.
std::vector<float> resample_rgb(const Image& tile, int out_w, int out_h) {
  const int w = tile.width, h = tile.height, nc = tile.channels;
  const auto xt = area_taps(w, out_w);
  const auto yt = area_taps(h, out_h);
  auto source = [&](int x, int y, int c) {
    const int ch = nc >= 3 ? c : 0;
    return display_value(tile.at(x, y, ch));
  };
  std::vector<float> rows(static_cast<std::size_t>(out_w) * static_cast<std::size_t>(h) * 3, 0.0f);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < out_w; ++x)
      for (int c = 0; c < 3; ++c) {
        float sum = 0.0f;
        for (const Tap& t : xt[static_cast<std::size_t>(x)]) sum += t.weight * source(t.index, y, c);
        rows[(static_cast<std::size_t>(y) * static_cast<std::size_t>(out_w) + static_cast<std::size_t>(x)) * 3 +
             static_cast<std::size_t>(c)] = sum;
      }
  std::vector<float> out(static_cast<std::size_t>(out_w) * static_cast<std::size_t>(out_h) * 3, 0.0f);
  for (int y = 0; y < out_h; ++y)
    for (const Tap& t : yt[static_cast<std::size_t>(y)]) {
      const float* src = &rows[static_cast<std::size_t>(t.index) * static_cast<std::size_t>(out_w) * 3];
      float* dst = &out[static_cast<std::size_t>(y) * static_cast<std::size_t>(out_w) * 3];
      for (int i = 0; i < out_w * 3; ++i) dst[i] += t.weight * src[i];
    }
  for (float& v : out) v = display_value(v);
  return out;
}

void draw_text(Image& sheet, int x0, int y0, int max_width, int scale, const std::string& text) {
  const int advance = (kGlyphWidth + 1) * scale;
  int x = x0;
  for (char ch : text) {
    if (x + kGlyphWidth * scale > x0 + max_width) break;
    const Glyph& g = glyph_for(ch);
    for (int gy = 0; gy < kGlyphHeight; ++gy)
      for (int gx = 0; gx < kGlyphWidth; ++gx) {
        if (g.rows[static_cast<std::size_t>(gy)][gx] != '#') continue;
        for (int sy = 0; sy < scale; ++sy)
          for (int sx = 0; sx < scale; ++sx) {
            const int px = x + gx * scale + sx, py = y0 + gy * scale + sy;
            if (px < 0 || py < 0 || px >= sheet.width || py >= sheet.height) continue;
            for (int c = 0; c < 3; ++c) sheet.at(px, py, c) = kTextGrey;
          }
      }
    x += advance;
  }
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
  const int text_scale = tile_width >= 256 ? 2 : 1;
  const int caption_h = any_caption ? kGlyphHeight * text_scale + 2 * kGutter : 0;

  const int n = static_cast<int>(tiles.size());
  const int cols = std::min(columns, n);
  const int rows = (n + cols - 1) / cols;
  Image sheet;
  sheet.width = cols * tile_width + (cols + 1) * kGutter;
  sheet.height = rows * (cell_h + caption_h) + (rows + 1) * kGutter;
  sheet.channels = 3;
  sheet.pixels.assign(static_cast<std::size_t>(sheet.width) * static_cast<std::size_t>(sheet.height) * 3, kGutterGrey);

  for (int i = 0; i < n; ++i) {
    const int col = i % cols, row = i / cols;
    const int x0 = kGutter + col * (tile_width + kGutter);
    const int y0 = kGutter + row * (cell_h + caption_h + kGutter);
    const Image& tile = tiles[static_cast<std::size_t>(i)];
    const int h = heights[static_cast<std::size_t>(i)];
    if (h > 0) {
      const std::vector<float> rgb = resample_rgb(tile, tile_width, h);
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < tile_width; ++x)
          for (int c = 0; c < 3; ++c)
            sheet.at(x0 + x, y0 + y, c) =
                rgb[(static_cast<std::size_t>(y) * static_cast<std::size_t>(tile_width) + static_cast<std::size_t>(x)) *
                        3 +
                    static_cast<std::size_t>(c)];
    }
    if (static_cast<std::size_t>(i) < captions.size() && !captions[static_cast<std::size_t>(i)].empty())
      draw_text(sheet, x0, y0 + cell_h + kGutter, tile_width, text_scale, captions[static_cast<std::size_t>(i)]);
  }
  return sheet;
}

}  // namespace ve
