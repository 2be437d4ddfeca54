// The sample tables and buffers the comparison and StoredImage share: 8- and 16-bit integers and half floats turned
// into floats exactly as OpenImageIO turns them, and sample buffers that do not pay for page faults twice.
#pragma once
#include <OpenImageIO/imageio.h>
#include <sys/mman.h>

#include <cctype>
#include <cstdint>
#include <cstdlib>
#include <memory>
#include <new>
#include <string>
#include <type_traits>
#include <vector>

namespace ve::compare_internal {

inline std::string one_line(std::string text) {
  while (!text.empty() && (text.back() == '\n' || text.back() == ' ')) text.pop_back();
  for (char& ch : text)
    if (ch == '\n' || ch == '\t') ch = ' ';
  return text.empty() ? "unknown OpenImageIO error" : text;
}

// Half-float samples, kept as their bits.
struct Half {
  uint16_t bits;
};

// Integer and half samples become floats through tables that OpenImageIO itself filled, so every value is bit
// for bit the one its own conversion (and so idiff) produces.
inline std::vector<float> make_table(OIIO::TypeDesc from, std::size_t n) {
  std::vector<uint16_t> codes(n);
  for (std::size_t i = 0; i < n; ++i) codes[i] = static_cast<uint16_t>(i);
  std::vector<uint8_t> bytes(n);
  for (std::size_t i = 0; i < n; ++i) bytes[i] = static_cast<uint8_t>(i);
  std::vector<float> values(n);
  const void* src = from == OIIO::TypeDesc::UINT8 ? static_cast<const void*>(bytes.data()) : codes.data();
  OIIO::convert_pixel_values(from, src, OIIO::TypeFloat, values.data(), static_cast<int>(n));
  return values;
}

template <class T>
inline const float* to_float_table() {
  if constexpr (std::is_same_v<T, uint8_t>) {
    static const std::vector<float> t = make_table(OIIO::TypeDesc::UINT8, 256);
    return t.data();
  } else if constexpr (std::is_same_v<T, uint16_t>) {
    static const std::vector<float> t = make_table(OIIO::TypeDesc::UINT16, 65536);
    return t.data();
  } else if constexpr (std::is_same_v<T, Half>) {
    static const std::vector<float> t = make_table(OIIO::TypeDesc::HALF, 65536);
    return t.data();
  } else {
    return nullptr;
  }
}


// Frame-sized buffers on transparent huge pages where the kernel offers them: on these virtual machines the
// page faults of filling a fresh buffer cost more than decoding into it. Left uninitialised on purpose, since
// the reader overwrites every byte.
inline std::shared_ptr<unsigned char[]> allocate_samples(std::size_t bytes) {
  constexpr std::size_t kHuge = std::size_t{2} << 20;
  if (bytes < 2 * kHuge) return std::shared_ptr<unsigned char[]>(new unsigned char[bytes]);
  const std::size_t rounded = (bytes + kHuge - 1) / kHuge * kHuge;
  void* p = std::aligned_alloc(kHuge, rounded);
  if (!p) throw std::bad_alloc();
  ::madvise(p, rounded, MADV_HUGEPAGE);  // advice only: failure just means ordinary pages
  return std::shared_ptr<unsigned char[]>(static_cast<unsigned char*>(p), [](unsigned char* q) { std::free(q); });
}


}  // namespace ve::compare_internal
