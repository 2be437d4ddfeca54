// 2D images in and out, in any format OpenImageIO handles; the format is chosen by the file extension.
#pragma once
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace ve {

enum class PixelFormat { UInt8, UInt16, Float32 };

struct Image {
  int width = 0, height = 0, channels = 0;
  std::vector<float> pixels;  // interleaved, row 0 at top

  float& at(int x, int y, int c) { return pixels[index(x, y, c)]; }
  float at(int x, int y, int c) const { return pixels[index(x, y, c)]; }

 private:
  std::size_t index(int x, int y, int c) const {
    return (static_cast<std::size_t>(y) * static_cast<std::size_t>(width) + static_cast<std::size_t>(x)) *
               static_cast<std::size_t>(channels) +
           static_cast<std::size_t>(c);
  }
};

// First subimage, top MIP level. Integer formats come back normalised to [0,1] exactly as OpenImageIO converts
// them, and with OpenImageIO's default handling of alpha (PNG colour is associated with its alpha on reading),
// so values agree with idiff and oiiotool. Throws InputError(path, problem).
Image read_image(const std::string& path);

// Writes through AtomicFile: nothing appears at `path` unless the whole image was written. Values outside
// the range of an integer format are clamped; a format that cannot hold the request (JPEG and float, say)
// gets the nearest it can. Throws InputError naming `path`.
void write_image(const std::string& path, const Image& image, PixelFormat format);
// `png_compression` 0 (none) .. 9 (smallest) sets zlib's level for PNG files; -1 keeps OpenImageIO's default (6).
// Other formats ignore it. The pixels are the same at every level: only file size and writing time change.
void write_image_u8(const std::string& path, int width, int height, int channels, const uint8_t* data,
                    int png_compression = -1);
void write_image_u16(const std::string& path, int width, int height, int channels, const uint16_t* data,
                     int png_compression = -1);
void write_image_f32(const std::string& path, int width, int height, int channels, const float* data);

}  // namespace ve
