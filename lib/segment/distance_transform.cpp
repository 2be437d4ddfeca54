#include "segment/distance_transform.h"

#include <algorithm>
#include <limits>
#include <stdexcept>

namespace ve {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// One line of the separable transform: d[p] = min_q (w2 (p - q)^2 + f[q]) by the lower envelope of the parabolas
// rooted at the finite samples (Felzenszwalb and Huttenlocher). Infinite samples contribute no parabola, which
// keeps inf - inf out of the intersection formula; a line without any finite sample stays infinite.
void envelope_1d(const double* f, double* d, int64_t n, double w2, std::vector<int64_t>& v, std::vector<double>& z) {
  int64_t k = -1;
  for (int64_t q = 0; q < n; ++q) {
    if (f[q] == kInf) continue;
    if (k < 0) {
      k = 0;
      v[0] = q;
      z[0] = -kInf;
      z[1] = kInf;
      continue;
    }
    const double fq = f[q] + w2 * static_cast<double>(q) * static_cast<double>(q);
    double s = 0;
    for (;;) {
      const int64_t r = v[static_cast<std::size_t>(k)];
      const double fr = f[r] + w2 * static_cast<double>(r) * static_cast<double>(r);
      s = (fq - fr) / (2.0 * w2 * static_cast<double>(q - r));
      // z[0] is -inf, so the first parabola is never popped and k stays >= 0.
      if (s > z[static_cast<std::size_t>(k)]) break;
      --k;
    }
    ++k;
    v[static_cast<std::size_t>(k)] = q;
    z[static_cast<std::size_t>(k)] = s;
    z[static_cast<std::size_t>(k) + 1] = kInf;
  }
  if (k < 0) {
    for (int64_t p = 0; p < n; ++p) d[p] = kInf;
    return;
  }
  std::size_t j = 0;
  for (int64_t p = 0; p < n; ++p) {
    while (z[j + 1] < static_cast<double>(p)) ++j;
    const double dq = static_cast<double>(p - v[j]);
    d[p] = w2 * dq * dq + f[v[j]];
  }
}

}  // namespace

std::vector<float> squared_distance_transform(const std::vector<uint8_t>& inside, const Grid& grid) {
  const int64_t nx = grid.size[0], ny = grid.size[1], nz = grid.size[2];
  if (static_cast<int64_t>(inside.size()) != grid.voxel_count())
    throw std::invalid_argument("squared_distance_transform: mask size does not match the grid");
  std::vector<float> out(inside.size());
  if (inside.empty()) return out;

  const int64_t longest = std::max({nx, ny, nz});
  std::vector<double> f(static_cast<std::size_t>(longest)), d(static_cast<std::size_t>(longest));
  std::vector<int64_t> v(static_cast<std::size_t>(longest));
  std::vector<double> z(static_cast<std::size_t>(longest) + 1);

  // Intermediate results are kept in float: 24 bits are far finer than a voxel and it halves the memory that a
  // large scan needs; each line is transformed in double.
  auto pass = [&](int axis, bool first) {
    const int64_t n = grid.size[axis];
    const int64_t stride = axis == 0 ? 1 : axis == 1 ? nx : nx * ny;
    const double w2 = grid.spacing[axis] * grid.spacing[axis];
    const int64_t a_n = axis == 0 ? ny : nx, b_n = axis == 2 ? ny : nz;
    for (int64_t b = 0; b < b_n; ++b)
      for (int64_t a = 0; a < a_n; ++a) {
        int64_t base = 0;
        if (axis == 0) base = grid.linear_index(0, a, b);
        else if (axis == 1) base = grid.linear_index(a, 0, b);
        else base = grid.linear_index(a, b, 0);
        for (int64_t p = 0; p < n; ++p) {
          const auto idx = static_cast<std::size_t>(base + p * stride);
          f[static_cast<std::size_t>(p)] = first ? (inside[idx] ? kInf : 0.0) : static_cast<double>(out[idx]);
        }
        envelope_1d(f.data(), d.data(), n, w2, v, z);
        for (int64_t p = 0; p < n; ++p)
          out[static_cast<std::size_t>(base + p * stride)] = static_cast<float>(d[static_cast<std::size_t>(p)]);
      }
  };
  pass(0, true);
  pass(1, false);
  pass(2, false);
  return out;
}

}  // namespace ve
