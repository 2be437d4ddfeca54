#include "core/volume.h"

#include "core/huge_pages.h"
#include "core/parallel.h"

#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>

namespace ve {

std::size_t scalar_size(ScalarType t) {
  switch (t) {
    case ScalarType::UInt8:
    case ScalarType::Int8: return 1;
    case ScalarType::UInt16:
    case ScalarType::Int16: return 2;
    case ScalarType::Int32:
    case ScalarType::Float32: return 4;
    case ScalarType::Float64: return 8;
  }
  return 1;
}

const char* scalar_name(ScalarType t) {
  switch (t) {
    case ScalarType::UInt8: return "uint8";
    case ScalarType::Int8: return "int8";
    case ScalarType::UInt16: return "uint16";
    case ScalarType::Int16: return "int16";
    case ScalarType::Int32: return "int32";
    case ScalarType::Float32: return "float32";
    case ScalarType::Float64: return "float64";
  }
  return "?";
}

bool is_float(ScalarType t) { return t == ScalarType::Float32 || t == ScalarType::Float64; }

bool Grid::contains_index(const Vec3& ijk) const {
  for (int a = 0; a < 3; ++a)
    if (!(ijk[a] >= 0.0 && ijk[a] <= static_cast<double>(size[a] - 1))) return false;
  return true;
}

Mat3 Grid::index_to_world_linear() const {
  Mat3 m{};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m[r * 3 + c] = direction[r * 3 + c] * spacing[c];
  return m;
}

static Mat3 invert3(const Mat3& m) {
  const double a = m[0], b = m[1], c = m[2], d = m[3], e = m[4], f = m[5], g = m[6], h = m[7], i = m[8];
  const double A = e * i - f * h, B = -(d * i - f * g), C = d * h - e * g;
  const double det = a * A + b * B + c * C;
  if (det == 0.0 || !std::isfinite(det)) throw std::runtime_error("singular index-to-world matrix");
  const double s = 1.0 / det;
  return {A * s, -(b * i - c * h) * s, (b * f - c * e) * s,
          B * s, (a * i - c * g) * s,  -(a * f - c * d) * s,
          C * s, -(a * h - b * g) * s, (a * e - b * d) * s};
}

Mat3 Grid::world_to_index_linear() const { return invert3(index_to_world_linear()); }

static Vec3 mul(const Mat3& m, const Vec3& v) {
  return {m[0] * v[0] + m[1] * v[1] + m[2] * v[2], m[3] * v[0] + m[4] * v[1] + m[5] * v[2],
          m[6] * v[0] + m[7] * v[1] + m[8] * v[2]};
}

Vec3 Grid::index_to_world(const Vec3& ijk) const {
  Vec3 w = mul(index_to_world_linear(), ijk);
  for (int a = 0; a < 3; ++a) w[a] += origin[a];
  return w;
}

Vec3 Grid::world_to_index(const Vec3& xyz) const {
  return mul(world_to_index_linear(), {xyz[0] - origin[0], xyz[1] - origin[1], xyz[2] - origin[2]});
}

Vec3 Grid::index_direction_to_world(const Vec3& d) const { return mul(index_to_world_linear(), d); }
Vec3 Grid::world_direction_to_index(const Vec3& d) const { return mul(world_to_index_linear(), d); }

bool Grid::same_geometry(const Grid& o, double tol) const {
  if (size != o.size) return false;
  for (int a = 0; a < 3; ++a) {
    const double s = std::max(std::abs(spacing[a]), 1e-12);
    if (std::abs(spacing[a] - o.spacing[a]) > tol * s) return false;
    if (std::abs(origin[a] - o.origin[a]) > tol * std::max(1.0, s)) return false;
  }
  for (int e = 0; e < 9; ++e)
    if (std::abs(direction[e] - o.direction[e]) > tol) return false;
  return true;
}

std::string Grid::describe() const {
  std::ostringstream s;
  s << size[0] << " x " << size[1] << " x " << size[2] << ", spacing " << spacing[0] << " x " << spacing[1]
    << " x " << spacing[2] << " mm";
  return s.str();
}

Volume::Volume(const Grid& grid, ScalarType type) : grid_(grid), type_(type) {
  for (int a = 0; a < 3; ++a)
    if (grid.size[a] <= 0) throw std::invalid_argument("Volume: non-positive size");
  const std::size_t n = byte_size();
  data_ = std::shared_ptr<std::byte[]>(new std::byte[n]);
  advise_huge_pages(data_.get(), n);
  std::memset(data_.get(), 0, n);
}

Volume::Volume(const Grid& grid, ScalarType type, std::shared_ptr<std::byte[]> data)
    : grid_(grid), type_(type), data_(std::move(data)) {
  for (int a = 0; a < 3; ++a)
    if (grid.size[a] <= 0) throw std::invalid_argument("Volume: non-positive size");
  if (!data_) throw std::invalid_argument("Volume: no data");
}

double Volume::value(int64_t linear) const {
  return visit_scalars(*this, [&](const auto* p) { return static_cast<double>(p[linear]); });
}

template <class T>
static T clamp_round(double v) {
  if constexpr (std::is_floating_point_v<T>) {
    return static_cast<T>(v);
  } else {
    if (std::isnan(v)) return T{0};
    const double r = std::round(v);
    if (r <= static_cast<double>(std::numeric_limits<T>::lowest())) return std::numeric_limits<T>::lowest();
    if (r >= static_cast<double>(std::numeric_limits<T>::max())) return std::numeric_limits<T>::max();
    return static_cast<T>(r);
  }
}

void Volume::set_value(int64_t linear, double v) {
  visit_scalars(*this, [&](auto* p) { p[linear] = clamp_round<std::remove_pointer_t<decltype(p)>>(v); });
}

std::pair<double, double> Volume::value_range() const {
  return visit_scalars(*this, [&](const auto* p) {
    using T = std::remove_cv_t<std::remove_pointer_t<decltype(p)>>;
    const auto n = grid_.voxel_count();
    if (n == 0) return std::pair<double, double>{0.0, 0.0};
    // Plain min and max by value (which vectorise, where minmax_element's iterators do not), per block on every
    // core, then over the blocks in order. As minmax_element, the first least and the last greatest (which only
    // tells -0 from +0).
    constexpr int64_t kBlock = int64_t{1} << 22;
    std::vector<std::pair<T, T>> part(static_cast<std::size_t>((n + kBlock - 1) / kBlock));
    parallel_blocks(n, kBlock, resolve_threads(0), [&](int64_t b, int64_t e) {
      T lo = p[b], hi = p[b];
      for (int64_t i = b; i < e; ++i) {
        lo = p[i] < lo ? p[i] : lo;
        hi = p[i] < hi ? hi : p[i];
      }
      part[static_cast<std::size_t>(b / kBlock)] = {lo, hi};
    });
    T lo = part[0].first, hi = part[0].second;
    for (const auto& [l, h] : part) lo = l < lo ? l : lo, hi = h < hi ? hi : h;
    return std::pair<double, double>{static_cast<double>(lo), static_cast<double>(hi)};
  });
}

Volume Volume::converted(ScalarType to) const {
  Volume out(grid_, to);
  const auto n = grid_.voxel_count();
  visit_scalars(*this, [&](const auto* src) {
    visit_scalars(out, [&](auto* dst) {
      using D = std::remove_pointer_t<decltype(dst)>;
      for (int64_t i = 0; i < n; ++i) dst[i] = clamp_round<D>(static_cast<double>(src[i]));
    });
  });
  return out;
}

uint32_t Volume::crc32() const {
  // Blocks in parallel, joined in order by crc32_combine: the same checksum as one pass, in a fraction of the time
  // on a clinical-size scan (every tool that pairs an octree with its scan computes it).
  constexpr std::size_t kBlock = std::size_t{1} << 24;
  const std::size_t n = byte_size();
  const std::size_t blocks = (n + kBlock - 1) / kBlock;
  std::vector<uLong> part(blocks);
  parallel_blocks(static_cast<int64_t>(blocks), 1, resolve_threads(0), [&](int64_t b, int64_t) {
    const std::size_t off = static_cast<std::size_t>(b) * kBlock;
    const auto len = static_cast<uInt>(std::min(kBlock, n - off));
    part[static_cast<std::size_t>(b)] = ::crc32(::crc32(0L, Z_NULL, 0), reinterpret_cast<const Bytef*>(bytes() + off), len);
  });
  uLong crc = ::crc32(0L, Z_NULL, 0);
  for (std::size_t b = 0; b < blocks; ++b)
    crc = ::crc32_combine(crc, part[b], static_cast<z_off_t>(std::min(kBlock, n - b * kBlock)));
  return static_cast<uint32_t>(crc);
}

}  // namespace ve
