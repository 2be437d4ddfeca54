#include "segment/gradient.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "core/interrupt.h"

namespace ve {

GaussianKernels gaussian_kernels(double sigma_vox, int64_t max_radius) {
  if (std::isnan(sigma_vox) || sigma_vox > kMaxSigmaVoxels)
    throw std::invalid_argument("Gaussian sigma of " + std::to_string(sigma_vox) + " voxels: at most " +
                                std::to_string(kMaxSigmaVoxels));
  GaussianKernels k;
  if (!(sigma_vox >= 0.1)) {
    // Too narrow to sample: identity and a central difference, so that sigma 0 is still a gradient.
    k.radius = 1;
    k.smooth = {0.0f, 1.0f, 0.0f};
    k.derivative = {-0.5f, 0.0f, 0.5f};
    return k;
  }
  // 3 sigma keeps the truncated tail below 0.3 % of the weight.
  const int full = std::max(1, static_cast<int>(std::ceil(3.0 * sigma_vox)));
  k.radius = static_cast<int>(std::clamp<int64_t>(max_radius, 1, full));
  const int n = 2 * k.radius + 1;
  // g[i] for |i| < radius; the end taps hold the sums of the Gaussian (and of i g(i)) from radius to the full one.
  std::vector<double> g(n, 0.0), ig(n, 0.0);
  double sum = 0, moment = 0;
  for (int i = 0; i <= full; ++i) {
    const double w = std::exp(-0.5 * i * i / (sigma_vox * sigma_vox));
    const int at = std::min(i, k.radius);
    g[k.radius + at] += w;
    ig[k.radius + at] += i * w;
    if (i > 0) {
      g[k.radius - at] += w;
      ig[k.radius - at] -= i * w;
    }
    sum += i > 0 ? 2 * w : w;
    moment += 2.0 * i * i * w;
  }
  k.smooth.resize(n);
  k.derivative.resize(n);
  // The derivative is normalised on a ramp rather than analytically, so truncation does not bias the slope.
  for (int i = 0; i < n; ++i) {
    k.smooth[i] = static_cast<float>(g[i] / sum);
    k.derivative[i] = static_cast<float>(ig[i] / moment);
  }
  return k;
}

namespace {

// Correlates every row of `rows` contiguous rows of length nx with w; borders replicate the edge.
void conv_rows(const float* in, float* out, int64_t nx, int64_t rows, const std::vector<float>& w, int r,
               std::vector<float>& pad) {
  pad.resize(static_cast<std::size_t>(nx + 2 * r));
  for (int64_t row = 0; row < rows; ++row) {
    const float* src = in + row * nx;
    float* dst = out + row * nx;
    for (int64_t i = 0; i < nx + 2 * r; ++i) pad[i] = src[std::clamp<int64_t>(i - r, 0, nx - 1)];
    for (int64_t i = 0; i < nx; ++i) {
      float s = 0;
      for (int k = 0; k <= 2 * r; ++k) s += w[k] * pad[i + k];
      dst[i] = s;
    }
  }
}

// Correlates along an axis whose lines are `stride` elements apart (`count` lines): out line l is the weighted sum
// of in lines l+k. Whole lines at a time keep the inner loop contiguous.
template <class T>
void conv_lines(const T* in, float* out, int64_t count, int64_t stride, const std::vector<float>& w, int r) {
  for (int64_t l = 0; l < count; ++l) {
    check_interrupted();
    float* dst = out + l * stride;
    std::fill(dst, dst + stride, 0.0f);
    for (int k = -r; k <= r; ++k) {
      const float wk = w[k + r];
      if (wk == 0.0f) continue;
      const T* src = in + std::clamp<int64_t>(l + k, 0, count - 1) * stride;
      for (int64_t i = 0; i < stride; ++i) dst[i] += wk * static_cast<float>(src[i]);
    }
  }
}

}  // namespace

void gaussian_smooth(std::vector<float>& field, const std::array<int64_t, 3>& size, const Vec3& spacing,
                     double sigma_mm) {
  if (!(sigma_mm > 0)) return;
  const int64_t nx = size[0], ny = size[1], nz = size[2], nxy = nx * ny;
  std::vector<float> pad, slice(static_cast<std::size_t>(nxy));
  const GaussianKernels kx = gaussian_kernels(sigma_mm / spacing[0], nx - 1);
  const GaussianKernels ky = gaussian_kernels(sigma_mm / spacing[1], ny - 1);
  const GaussianKernels kz = gaussian_kernels(sigma_mm / spacing[2], nz - 1);
  for (int64_t z = 0; z < nz; ++z) {
    check_interrupted();
    float* s = field.data() + z * nxy;
    conv_rows(s, slice.data(), nx, ny, kx.smooth, kx.radius, pad);
    conv_lines(slice.data(), s, ny, nx, ky.smooth, ky.radius);
  }
  std::vector<float> copy(field);
  conv_lines(copy.data(), field.data(), nz, nxy, kz.smooth, kz.radius);
}

std::vector<float> gradient_magnitude(const Volume& volume, double sigma_mm) {
  const Grid& g = volume.grid();
  const int64_t nx = g.size[0], ny = g.size[1], nz = g.size[2], nxy = nx * ny;
  GaussianKernels k[3];
  for (int a = 0; a < 3; ++a) k[a] = gaussian_kernels(sigma_mm / g.spacing[a], g.size[a] - 1);
  const float inv_s[3] = {static_cast<float>(1.0 / g.spacing[0]), static_cast<float>(1.0 / g.spacing[1]),
                          static_cast<float>(1.0 / g.spacing[2])};

  std::vector<float> mag2(static_cast<std::size_t>(g.voxel_count()), 0.0f);
  std::vector<float> along_z(static_cast<std::size_t>(g.voxel_count()));
  std::vector<float> buf1(static_cast<std::size_t>(nxy)), buf2(static_cast<std::size_t>(nxy)), pad;

  // d/dx and d/dy share the z smoothing; d/dz needs its own z pass. Only the z pass touches whole volumes:
  // x and y are done a slice at a time so two float volumes are the whole working set.
  visit_scalars(volume, [&](const auto* p) {
    conv_lines(p, along_z.data(), nz, nxy, k[2].smooth, k[2].radius);
  });
  for (int64_t z = 0; z < nz; ++z) {
    check_interrupted();
    const float* s = along_z.data() + z * nxy;
    float* m = mag2.data() + z * nxy;
    conv_lines(s, buf1.data(), ny, nx, k[1].smooth, k[1].radius);
    conv_rows(buf1.data(), buf2.data(), nx, ny, k[0].derivative, k[0].radius, pad);
    for (int64_t i = 0; i < nxy; ++i) m[i] = (buf2[i] * inv_s[0]) * (buf2[i] * inv_s[0]);
    conv_lines(s, buf1.data(), ny, nx, k[1].derivative, k[1].radius);
    conv_rows(buf1.data(), buf2.data(), nx, ny, k[0].smooth, k[0].radius, pad);
    for (int64_t i = 0; i < nxy; ++i) m[i] += (buf2[i] * inv_s[1]) * (buf2[i] * inv_s[1]);
  }
  visit_scalars(volume, [&](const auto* p) {
    conv_lines(p, along_z.data(), nz, nxy, k[2].derivative, k[2].radius);
  });
  for (int64_t z = 0; z < nz; ++z) {
    check_interrupted();
    const float* s = along_z.data() + z * nxy;
    float* m = mag2.data() + z * nxy;
    conv_lines(s, buf1.data(), ny, nx, k[1].smooth, k[1].radius);
    conv_rows(buf1.data(), buf2.data(), nx, ny, k[0].smooth, k[0].radius, pad);
    for (int64_t i = 0; i < nxy; ++i) m[i] = std::sqrt(m[i] + (buf2[i] * inv_s[2]) * (buf2[i] * inv_s[2]));
  }
  return mag2;
}

QuantizedGradient quantized_gradient(const Volume& volume, double sigma_mm) {
  QuantizedGradient q;
  std::vector<uint16_t> level;
  {
    const std::vector<float> g = gradient_magnitude(volume, sigma_mm);
    float mx = 0;
    for (float v : g) mx = std::max(mx, v);
    q.max_gradient = mx;
    q.scale = mx > 0 ? 65535.0 / mx : 1.0;
    const float s = static_cast<float>(q.scale);
    level.resize(g.size());
    for (std::size_t i = 0; i < g.size(); ++i)
      level[i] = static_cast<uint16_t>(std::min(65535.0f, g[i] * s + 0.5f));
  }
  q.level = std::move(level);
  return q;
}

}  // namespace ve
