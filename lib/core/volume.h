// A scalar volume on a regular grid with its position in the patient (LPS millimetres, as ITK and DICOM).
#pragma once
#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "core/error.h"

namespace ve {

using Vec3 = std::array<double, 3>;
using Mat3 = std::array<double, 9>;  // row-major

enum class ScalarType : uint8_t { UInt8, Int8, UInt16, Int16, Int32, Float32, Float64 };

std::size_t scalar_size(ScalarType t);
const char* scalar_name(ScalarType t);  // "uint8", "int16", ...
bool is_float(ScalarType t);

// Geometry of a voxel grid. Voxel centres sit on integer indices; index (0,0,0) is at `origin`.
// world = origin + direction * diag(spacing) * index, with the columns of `direction` the unit
// world directions of the i, j and k axes.
struct Grid {
  std::array<int64_t, 3> size{0, 0, 0};
  Vec3 spacing{1, 1, 1};
  Vec3 origin{0, 0, 0};
  Mat3 direction{1, 0, 0, 0, 1, 0, 0, 0, 1};

  int64_t voxel_count() const { return size[0] * size[1] * size[2]; }
  int64_t linear_index(int64_t i, int64_t j, int64_t k) const { return (k * size[1] + j) * size[0] + i; }
  bool contains_index(const Vec3& ijk) const;  // inside [0, size-1] on every axis
  // The scan's length in mm along its longest axis (voxels times spacing): the widest sensible Gaussian.
  double longest_extent_mm() const {
    return std::max({static_cast<double>(size[0]) * spacing[0], static_cast<double>(size[1]) * spacing[1],
                     static_cast<double>(size[2]) * spacing[2]});
  }

  Mat3 index_to_world_linear() const;  // direction * diag(spacing)
  Mat3 world_to_index_linear() const;  // its inverse
  Vec3 index_to_world(const Vec3& ijk) const;
  // The world position of the centre of voxel `linear` (its linear index).
  Vec3 linear_to_world(int64_t linear) const {
    return index_to_world({static_cast<double>(linear % size[0]), static_cast<double>((linear / size[0]) % size[1]),
                           static_cast<double>(linear / (size[0] * size[1]))});
  }
  Vec3 world_to_index(const Vec3& xyz) const;
  Vec3 index_direction_to_world(const Vec3& d) const;
  Vec3 world_direction_to_index(const Vec3& d) const;

  // Same size, and spacing, origin and direction within `tolerance` (relative to spacing, absolute for direction).
  bool same_geometry(const Grid& other, double tolerance = 1e-4) const;
  std::string describe() const;  // "120 x 126 x 164, spacing 1.5 x 1.5 x 1.5 mm"
};

// A volume keeps its source scalar type in memory (CT stays int16): no widening to float.
// Copies share the voxels (a volume is a handle); converted() makes a new buffer.
class Volume {
 public:
  Volume() = default;
  Volume(const Grid& grid, ScalarType type);  // zero-filled
  // Takes `data`, which must hold byte_size() bytes: a reader that decompresses into its own buffer hands it over
  // instead of copying it (the pointer may alias into a larger buffer that `data` keeps alive).
  Volume(const Grid& grid, ScalarType type, std::shared_ptr<std::byte[]> data);

  const Grid& grid() const { return grid_; }
  Grid& grid() { return grid_; }
  ScalarType type() const { return type_; }
  bool empty() const { return grid_.voxel_count() == 0; }

  std::byte* bytes() { return data_.get(); }
  const std::byte* bytes() const { return data_.get(); }
  std::size_t byte_size() const { return static_cast<std::size_t>(grid_.voxel_count()) * scalar_size(type_); }

  template <class T>
  T* data() {
    check_type<T>();
    return reinterpret_cast<T*>(data_.get());
  }
  template <class T>
  const T* data() const {
    check_type<T>();
    return reinterpret_cast<const T*>(data_.get());
  }

  // Generic, slow access for I/O, tests and tools; hot loops use data<T>().
  double value(int64_t linear) const;
  double value(int64_t i, int64_t j, int64_t k) const { return value(grid_.linear_index(i, j, k)); }
  void set_value(int64_t linear, double v);  // rounds and clamps to the type's range

  std::pair<double, double> value_range() const;  // min, max over all voxels (NaN-free data assumed)
  Volume converted(ScalarType to) const;          // rounds and clamps
  uint32_t crc32() const;                         // of the voxel bytes, for octree/volume matching

 private:
  template <class T>
  void check_type() const;

  Grid grid_;
  ScalarType type_ = ScalarType::UInt8;
  std::shared_ptr<std::byte[]> data_;
};

template <class T>
constexpr ScalarType scalar_type_of();
template <> constexpr ScalarType scalar_type_of<uint8_t>() { return ScalarType::UInt8; }
template <> constexpr ScalarType scalar_type_of<int8_t>() { return ScalarType::Int8; }
template <> constexpr ScalarType scalar_type_of<uint16_t>() { return ScalarType::UInt16; }
template <> constexpr ScalarType scalar_type_of<int16_t>() { return ScalarType::Int16; }
template <> constexpr ScalarType scalar_type_of<int32_t>() { return ScalarType::Int32; }
template <> constexpr ScalarType scalar_type_of<float>() { return ScalarType::Float32; }
template <> constexpr ScalarType scalar_type_of<double>() { return ScalarType::Float64; }

template <class T>
void Volume::check_type() const {
  if (scalar_type_of<T>() != type_) throw std::logic_error("Volume::data<T>(): type mismatch");
}

// Calls f(ptr) with the volume's data pointer of its own type.
template <class F>
decltype(auto) visit_scalars(const Volume& v, F&& f) {
  switch (v.type()) {
    case ScalarType::UInt8: return f(v.data<uint8_t>());
    case ScalarType::Int8: return f(v.data<int8_t>());
    case ScalarType::UInt16: return f(v.data<uint16_t>());
    case ScalarType::Int16: return f(v.data<int16_t>());
    case ScalarType::Int32: return f(v.data<int32_t>());
    case ScalarType::Float32: return f(v.data<float>());
    case ScalarType::Float64: break;
  }
  return f(v.data<double>());
}
template <class F>
decltype(auto) visit_scalars(Volume& v, F&& f) {
  switch (v.type()) {
    case ScalarType::UInt8: return f(v.data<uint8_t>());
    case ScalarType::Int8: return f(v.data<int8_t>());
    case ScalarType::UInt16: return f(v.data<uint16_t>());
    case ScalarType::Int16: return f(v.data<int16_t>());
    case ScalarType::Int32: return f(v.data<int32_t>());
    case ScalarType::Float32: return f(v.data<float>());
    case ScalarType::Float64: break;
  }
  return f(v.data<double>());
}

// Calls f(w) for the linear index w of each of the up to 6 face neighbours of voxel v (a linear index) that lie on
// a grid of `size`.
template <class F>
void for_each_neighbour_6(const std::array<int64_t, 3>& size, int64_t v, F&& f) {
  const int64_t nx = size[0], ny = size[1], nz = size[2];
  const int64_t x = v % nx, y = (v / nx) % ny, z = v / (nx * ny);
  if (x > 0) f(v - 1);
  if (x + 1 < nx) f(v + 1);
  if (y > 0) f(v - nx);
  if (y + 1 < ny) f(v + nx);
  if (z > 0) f(v - nx * ny);
  if (z + 1 < nz) f(v + nx * ny);
}

// Calls f(w) for the linear index w of each of the up to 26 neighbours of voxel v (a linear index) that lie on a
// grid of `size`: the cell-corner neighbourhood, in which a surface's cells touch.
template <class F>
void for_each_neighbour_26(const std::array<int64_t, 3>& size, int64_t v, F&& f) {
  const int64_t nx = size[0], ny = size[1], nz = size[2];
  const int64_t x = v % nx, y = (v / nx) % ny, z = v / (nx * ny);
  for (int dz = -1; dz <= 1; ++dz)
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        if (!dx && !dy && !dz) continue;
        const int64_t xx = x + dx, yy = y + dy, zz = z + dz;
        if (xx < 0 || yy < 0 || zz < 0 || xx >= nx || yy >= ny || zz >= nz) continue;
        f(v + dx + nx * (dy + ny * dz));
      }
}

}  // namespace ve
