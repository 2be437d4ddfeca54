#include "io/image_io.h"

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <limits>

#include "io/atomic_file.h"
#include "core/error.h"

namespace ve {

namespace {

// OpenImageIO's messages name the file it was handed, which for writes is AtomicFile's hidden temporary.
std::string replace_all(std::string text, const std::string& from, const std::string& to) {
  if (from.empty()) return text;
  for (std::size_t at = text.find(from); at != std::string::npos; at = text.find(from, at + to.size()))
    text.replace(at, from.size(), to);
  return text;
}

std::string one_line(std::string text) {
  while (!text.empty() && (text.back() == '\n' || text.back() == ' ')) text.pop_back();
  for (char& ch : text)
    if (ch == '\n' || ch == '\t') ch = ' ';
  return text.empty() ? "unknown OpenImageIO error" : text;
}

void check_geometry(const std::string& path, int width, int height, int channels) {
  if (width <= 0 || height <= 0 || channels <= 0)
    throw InputError(path, "cannot write an image of " + std::to_string(width) + " x " + std::to_string(height) +
                               " x " + std::to_string(channels) + " values");
}

void write_pixels(const std::string& path, int width, int height, int channels, OIIO::TypeDesc stored,
                  OIIO::TypeDesc given, const void* data, int png_compression = -1) {
  check_geometry(path, width, height, channels);
  AtomicFile file(path);
  const std::string& temp = file.temp_path();
  auto out = OIIO::ImageOutput::create(temp);
  if (!out) throw InputError(path, "no image format for this file extension: " + one_line(OIIO::geterror()));
  OIIO::ImageSpec spec(width, height, channels, stored);
  if (png_compression >= 0) spec.attribute("png:compressionLevel", std::min(png_compression, 9));
  // OpenEXR and TIFF otherwise stamp the time of writing into the header (capDate, DateTime), so that two runs, or
  // the shards of one run, would write different files for the same pixels. An empty date keeps outputs a pure
  // function of the pixels, comparable with cmp.
  spec.attribute("DateTime", "");
  if (!out->open(temp, spec)) throw InputError(path, one_line(replace_all(out->geterror(), temp, path)));
  const bool wrote = out->write_image(given, data);
  const bool closed = out->close();
  if (!wrote || !closed) throw InputError(path, one_line(replace_all(out->geterror(), temp, path)));
  out.reset();
  file.commit();
}

}  // namespace

Image read_image(const std::string& path) {
  auto in = OIIO::ImageInput::open(path);
  if (!in) throw InputError(path, one_line(OIIO::geterror()));
  const OIIO::ImageSpec& spec = in->spec();
  if (spec.depth > 1) throw InputError(path, "is a volume image (depth " + std::to_string(spec.depth) + "), not 2D");
  if (spec.width <= 0 || spec.height <= 0 || spec.nchannels <= 0) throw InputError(path, "has no pixels");
  const std::size_t count = static_cast<std::size_t>(spec.width) * static_cast<std::size_t>(spec.height) *
                            static_cast<std::size_t>(spec.nchannels);
  if (count > std::numeric_limits<std::size_t>::max() / sizeof(float) / 2) throw InputError(path, "is too large");
  Image image;
  image.width = spec.width;
  image.height = spec.height;
  image.channels = spec.nchannels;
  image.pixels.resize(count);
  if (!in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeFloat, image.pixels.data()))
    throw InputError(path, one_line(in->geterror()));
  in->close();
  return image;
}

void write_image(const std::string& path, const Image& image, PixelFormat format) {
  check_geometry(path, image.width, image.height, image.channels);
  const std::size_t expected = static_cast<std::size_t>(image.width) * static_cast<std::size_t>(image.height) *
                               static_cast<std::size_t>(image.channels);
  if (image.pixels.size() != expected)
    throw InputError(path, "image holds " + std::to_string(image.pixels.size()) + " values, its size needs " +
                               std::to_string(expected));
  const OIIO::TypeDesc stored = format == PixelFormat::UInt8    ? OIIO::TypeDesc::UINT8
                                : format == PixelFormat::UInt16 ? OIIO::TypeDesc::UINT16
                                                                : OIIO::TypeDesc::FLOAT;
  write_pixels(path, image.width, image.height, image.channels, stored, OIIO::TypeFloat, image.pixels.data());
}

void write_image_u8(const std::string& path, int width, int height, int channels, const uint8_t* data,
                    int png_compression) {
  write_pixels(path, width, height, channels, OIIO::TypeDesc::UINT8, OIIO::TypeDesc::UINT8, data, png_compression);
}

void write_image_u16(const std::string& path, int width, int height, int channels, const uint16_t* data,
                     int png_compression) {
  write_pixels(path, width, height, channels, OIIO::TypeDesc::UINT16, OIIO::TypeDesc::UINT16, data, png_compression);
}

void write_image_f32(const std::string& path, int width, int height, int channels, const float* data) {
  write_pixels(path, width, height, channels, OIIO::TypeDesc::FLOAT, OIIO::TypeDesc::FLOAT, data);
}

}  // namespace ve
