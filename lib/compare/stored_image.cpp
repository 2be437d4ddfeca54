// StoredImage: an image as stored (8-, 16-bit, half or float samples), read once, at its data window.
#include "compare/image_compare.h"

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cstring>
#include <string>

#include "compare/samples.h"
#include "core/error.h"

namespace ve {

using namespace compare_internal;

StoredImage StoredImage::read(const std::string& path) {
  auto in = OIIO::ImageInput::open(path);
  if (!in) throw InputError(path, one_line(OIIO::geterror()));
  const OIIO::ImageSpec spec = in->spec();
  if (spec.depth > 1) throw InputError(path, "is a volume image (depth " + std::to_string(spec.depth) + "), not 2D");
  if (spec.width <= 0 || spec.height <= 0 || spec.nchannels <= 0) throw InputError(path, "has no pixels");
  StoredImage img;
  img.width_ = spec.width;
  img.height_ = spec.height;
  img.channels_ = spec.nchannels;
  img.origin_x_ = spec.x;
  img.origin_y_ = spec.y;
  img.channel_names_ = spec.channelnames;
  OIIO::TypeDesc as = OIIO::TypeFloat;
  img.type_ = Type::Float32;
  if (spec.channelformats.empty()) {
    if (spec.format == OIIO::TypeDesc::UINT8) {
      as = OIIO::TypeDesc::UINT8;
      img.type_ = Type::UInt8;
    } else if (spec.format == OIIO::TypeDesc::UINT16) {
      as = OIIO::TypeDesc::UINT16;
      img.type_ = Type::UInt16;
    } else if (spec.format == OIIO::TypeDesc::HALF) {
      as = OIIO::TypeDesc::HALF;
      img.type_ = Type::Half;
    }
  }
  const std::size_t count = static_cast<std::size_t>(spec.width) * static_cast<std::size_t>(spec.height) *
                            static_cast<std::size_t>(spec.nchannels);
  if (count > std::numeric_limits<std::size_t>::max() / 8) throw InputError(path, "is too large");
  img.owned_ = allocate_samples(count * as.size());
  if (!in->read_image(0, 0, 0, spec.nchannels, as, img.owned_.get())) throw InputError(path, one_line(in->geterror()));
  // Counted for idiff's note that only the first was compared (multi-part OpenEXR, multi-page TIFF).
  while (in->seek_subimage(img.subimages_, 0)) ++img.subimages_;
  in->close();
  img.data_ = img.owned_.get();
  return img;
}

StoredImage StoredImage::wrap(const Image& image, int origin_x, int origin_y) {
  StoredImage img;
  img.width_ = image.width;
  img.height_ = image.height;
  img.channels_ = image.channels;
  img.origin_x_ = origin_x;
  img.origin_y_ = origin_y;
  img.type_ = Type::Float32;
  img.data_ = image.pixels.data();
  return img;
}

std::string StoredImage::channel_name(int c) const {
  if (c >= 0 && static_cast<std::size_t>(c) < channel_names_.size() &&
      !channel_names_[static_cast<std::size_t>(c)].empty())
    return channel_names_[static_cast<std::size_t>(c)];
  static const char* const rgba[] = {"R", "G", "B", "A"};
  if (channels_ <= 2 && c == 0) return "Y";
  if (channels_ == 2 && c == 1) return "A";
  if (channels_ >= 3 && c >= 0 && c < 4) return rgba[c];
  return "channel " + std::to_string(c);
}

float StoredImage::value(int x, int y, int c) const {
  const std::size_t i = (static_cast<std::size_t>(y) * static_cast<std::size_t>(width_) + static_cast<std::size_t>(x)) *
                            static_cast<std::size_t>(channels_) +
                        static_cast<std::size_t>(c);
  switch (type_) {
    case Type::UInt8: return to_float_table<uint8_t>()[static_cast<const uint8_t*>(data_)[i]];
    case Type::UInt16: return to_float_table<uint16_t>()[static_cast<const uint16_t*>(data_)[i]];
    case Type::Half: return to_float_table<Half>()[static_cast<const uint16_t*>(data_)[i]];
    case Type::Float32: break;
  }
  return static_cast<const float*>(data_)[i];
}

float StoredImage::value_or_zero(int x, int y, int c) const {
  const int64_t local_x = int64_t{x} - origin_x_, local_y = int64_t{y} - origin_y_;
  if (local_x < 0 || local_x >= width_ || local_y < 0 || local_y >= height_ || c < 0 || c >= channels_) return 0.0f;
  return value(static_cast<int>(local_x), static_cast<int>(local_y), c);
}

StoredImage StoredImage::padded_to(const ImageWindow& w) const {
  StoredImage out;
  out.width_ = w.width;
  out.height_ = w.height;
  out.channels_ = w.channels;
  out.origin_x_ = w.x;
  out.origin_y_ = w.y;
  out.type_ = type_;
  out.channel_names_ = channel_names_;
  const std::size_t sample = type_ == Type::UInt8 ? 1 : type_ == Type::Float32 ? 4 : 2;
  const std::size_t pixels = static_cast<std::size_t>(w.width) * static_cast<std::size_t>(w.height);
  const std::size_t out_pixel = static_cast<std::size_t>(w.channels) * sample;
  // calloc: the zero padding costs no memory until written, so far-apart windows cost only the time to scan them.
  // Code 0 of every stored type reads as 0.0.
  void* p = std::calloc(std::max<std::size_t>(1, pixels * out_pixel), 1);
  if (!p) throw std::bad_alloc();
  out.owned_ = std::shared_ptr<unsigned char[]>(static_cast<unsigned char*>(p), [](unsigned char* q) { std::free(q); });
  out.data_ = out.owned_.get();
  const std::size_t in_pixel = static_cast<std::size_t>(channels_) * sample;
  const std::size_t copied = static_cast<std::size_t>(std::min(channels_, w.channels)) * sample;
  const auto* src = static_cast<const unsigned char*>(data_);
  for (int y = 0; y < height_; ++y) {
    const std::size_t out_row = static_cast<std::size_t>(y + origin_y_ - w.y) * static_cast<std::size_t>(w.width);
    for (int x = 0; x < width_; ++x) {
      const std::size_t in = (static_cast<std::size_t>(y) * static_cast<std::size_t>(width_) +
                              static_cast<std::size_t>(x)) * in_pixel;
      const std::size_t at = (out_row + static_cast<std::size_t>(x + origin_x_ - w.x)) * out_pixel;
      std::memcpy(out.owned_.get() + at, src + in, copied);
    }
  }
  return out;
}

Image StoredImage::to_image() const {
  Image out;
  out.width = width_;
  out.height = height_;
  out.channels = channels_;
  const std::size_t n =
      static_cast<std::size_t>(width_) * static_cast<std::size_t>(height_) * static_cast<std::size_t>(channels_);
  out.pixels.resize(n);
  auto convert = [&](const float* table, const auto* d) {
    for (std::size_t i = 0; i < n; ++i) out.pixels[i] = table[d[i]];
  };
  switch (type_) {
    case Type::UInt8: convert(to_float_table<uint8_t>(), static_cast<const uint8_t*>(data_)); break;
    case Type::UInt16: convert(to_float_table<uint16_t>(), static_cast<const uint16_t*>(data_)); break;
    case Type::Half: convert(to_float_table<Half>(), static_cast<const uint16_t*>(data_)); break;
    case Type::Float32:
      if (n) std::memcpy(out.pixels.data(), data_, n * sizeof(float));
      break;
  }
  return out;
}

}  // namespace ve
