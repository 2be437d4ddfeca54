// Helpers for the volume I/O tests: temporary folders, volumes with known voxels and geometry, comparisons,
// and building malformed files byte by byte.
#pragma once
#include <gtest/gtest.h>
#include <stdlib.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <sstream>
#include <string>

#include "core/error.h"
#include "core/volume.h"

namespace ve::testing {

namespace fs = std::filesystem;

inline const ScalarType kAllTypes[] = {ScalarType::UInt8, ScalarType::Int8,    ScalarType::UInt16, ScalarType::Int16,
                                       ScalarType::Int32, ScalarType::Float32, ScalarType::Float64};

class TempDir {
 public:
  TempDir() {
    std::string templ = (fs::temp_directory_path() / "ve-io-test-XXXXXX").string();
    if (::mkdtemp(templ.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
    path_ = templ;
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  std::string file(const std::string& name) const { return (path_ / name).string(); }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

inline std::string read_bytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary | std::ios::ate);
  if (!f) return {};
  std::string s(static_cast<std::size_t>(f.tellg()), '\0');
  f.seekg(0);
  f.read(s.data(), static_cast<std::streamsize>(s.size()));
  return s;
}

inline void write_bytes(const std::string& path, const std::string& bytes) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

// An oblique grid: rotated about a skewed axis, one axis reflected, anisotropic spacing, odd sizes.
inline Grid oblique_grid(std::array<int64_t, 3> size = {7, 5, 4}) {
  Grid g;
  g.size = size;
  g.spacing = {0.7, 1.3, 2.1};
  g.origin = {-12.5, 30.25, -7.125};
  const double ax[3] = {1 / std::sqrt(3.0), 1 / std::sqrt(3.0), 1 / std::sqrt(3.0)};
  const double t = 0.5, c = std::cos(t), s = std::sin(t), C = 1 - c;
  const double x = ax[0], y = ax[1], z = ax[2];
  const Mat3 r{c + x * x * C,     x * y * C - z * s, x * z * C + y * s, y * x * C + z * s, c + y * y * C,
               y * z * C - x * s, z * x * C - y * s, z * y * C + x * s, c + z * z * C};
  g.direction = r;
  for (int row = 0; row < 3; ++row) g.direction[row * 3 + 1] = -g.direction[row * 3 + 1];
  return g;
}

// Voxel values that reach both ends of the type's range and, for floats, carry fractions.
inline Volume pattern_volume(ScalarType type, const Grid& g = oblique_grid()) {
  Volume v(g, type);
  const int64_t n = g.voxel_count();
  visit_scalars(v, [&](auto* p) {
    using T = std::remove_pointer_t<decltype(p)>;
    for (int64_t i = 0; i < n; ++i) {
      if constexpr (std::is_floating_point_v<T>) {
        p[i] = static_cast<T>((static_cast<double>(i) - 37.0) * 1.0625 + 0.1);
      } else {
        const double lo = static_cast<double>(std::numeric_limits<T>::lowest());
        const double hi = static_cast<double>(std::numeric_limits<T>::max());
        const double f = n > 1 ? static_cast<double>((i * 7919) % n) / static_cast<double>(n - 1) : 0.0;
        p[i] = static_cast<T>(std::llround(lo + f * (hi - lo)));
      }
    }
    p[0] = std::numeric_limits<T>::lowest();
    p[n - 1] = std::numeric_limits<T>::max();
  });
  return v;
}

inline void expect_same_voxels(const Volume& a, const Volume& b) {
  ASSERT_EQ(scalar_name(a.type()), std::string(scalar_name(b.type())));
  ASSERT_EQ(a.grid().size, b.grid().size);
  ASSERT_EQ(a.byte_size(), b.byte_size());
  EXPECT_EQ(std::memcmp(a.bytes(), b.bytes(), a.byte_size()), 0) << "voxels differ";
}

inline void expect_same_geometry(const Grid& a, const Grid& b, double tol = 1e-5) {
  EXPECT_EQ(a.size, b.size);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(a.spacing[i], b.spacing[i], tol * std::max(1.0, a.spacing[i])) << "spacing " << i;
    EXPECT_NEAR(a.origin[i], b.origin[i], tol * std::max(1.0, std::abs(a.origin[i]))) << "origin " << i;
  }
  for (int i = 0; i < 9; ++i) EXPECT_NEAR(a.direction[i], b.direction[i], tol) << "direction " << i;
}

// Expects `f` to throw InputError whose message names `file` (its file name at least) and contains `what`.
inline void expect_input_error(const std::function<void()>& f, const std::string& file, const std::string& what = "") {
  try {
    f();
    ADD_FAILURE() << "no InputError for " << file << " (expected '" << what << "')";
  } catch (const InputError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(fs::path(file).filename().string()), std::string::npos) << msg;
    EXPECT_NE(msg.find(what), std::string::npos) << "'" << msg << "' lacks '" << what << "'";
    EXPECT_EQ(msg.find('\n'), std::string::npos) << "message is not one line: " << msg;
  } catch (const std::exception& e) {
    ADD_FAILURE() << "not an InputError: " << e.what();
  }
}

// An error in a file that `given` refers to (its data file, a slice of its folder): the message starts with
// `given`, the file the user typed, and names the referred file too.
inline void expect_input_error_naming_both(const std::function<void()>& f, const std::string& given,
                                           const std::string& referred, const std::string& what) {
  try {
    f();
    ADD_FAILURE() << "no InputError for " << given << " (expected '" << what << "')";
  } catch (const InputError& e) {
    const std::string msg = e.what();
    EXPECT_EQ(e.file(), given) << msg;
    EXPECT_EQ(msg.rfind(given + ": ", 0), 0u) << "'" << msg << "' does not start with " << given;
    EXPECT_NE(msg.find(fs::path(referred).filename().string(), given.size()), std::string::npos)
        << "'" << msg << "' does not name " << referred << " after " << given;
    EXPECT_NE(msg.find(what), std::string::npos) << "'" << msg << "' lacks '" << what << "'";
    EXPECT_EQ(msg.find('\n'), std::string::npos) << "message is not one line: " << msg;
  } catch (const std::exception& e) {
    ADD_FAILURE() << "not an InputError: " << e.what();
  }
}

template <class T>
void append(std::string& s, T v, bool big_endian = false) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  if (big_endian) std::reverse(b, b + sizeof(T));
  s.append(b, sizeof(T));
}

// The voxel bytes of `v` in the other byte order.
inline std::string swapped_bytes(const Volume& v) {
  std::string s(reinterpret_cast<const char*>(v.bytes()), v.byte_size());
  const std::size_t w = scalar_size(v.type());
  for (std::size_t i = 0; i + w <= s.size(); i += w) std::reverse(s.begin() + static_cast<std::ptrdiff_t>(i), s.begin() + static_cast<std::ptrdiff_t>(i + w));
  return s;
}

inline std::string raw_bytes(const Volume& v) { return std::string(reinterpret_cast<const char*>(v.bytes()), v.byte_size()); }

}  // namespace ve::testing
