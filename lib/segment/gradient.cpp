#include "segment/gradient.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "core/huge_pages.h"
#include "core/interrupt.h"
#include "core/parallel.h"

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

// Slices a thread takes at once: enough to amortise the slice buffers, few enough to balance two threads.
constexpr int64_t kSlicesPerBlock = 4;

// Correlates every row of `rows` contiguous rows of length nx with w; borders replicate the edge. Each output sums
// its taps from the first to the last, all outputs of a row at once: that loop vectorises across the row, where a
// loop over one output's taps would wait on each addition in turn (and, summed in another order, change the bits).
void conv_rows(const float* in, float* out, int64_t nx, int64_t rows, const std::vector<float>& w, int r,
               std::vector<float>& pad) {
  pad.resize(static_cast<std::size_t>(nx + 2 * r));
  for (int64_t row = 0; row < rows; ++row) {
    const float* src = in + row * nx;
    float* dst = out + row * nx;
    for (int64_t i = 0; i < nx + 2 * r; ++i) pad[i] = src[std::clamp<int64_t>(i - r, 0, nx - 1)];
    std::fill(dst, dst + nx, 0.0f);
    for (int k = 0; k <= 2 * r; ++k) {
      const float wk = w[k];
      const float* p = pad.data() + k;
      for (int64_t i = 0; i < nx; ++i) dst[i] += wk * p[i];
    }
  }
}

// Output line l of a correlation along an axis whose lines are `stride` elements apart (`count` lines): the
// weighted sum of lines l+k, taken from `line(j)`. Whole lines at a time keep the inner loop contiguous; every
// caller sums the taps in the same order, so a line comes out the same however the work is split.
template <class Line>
void conv_line(Line&& line, float* dst, int64_t l, int64_t count, int64_t stride, const std::vector<float>& w, int r) {
  std::fill(dst, dst + stride, 0.0f);
  for (int k = -r; k <= r; ++k) {
    const float wk = w[k + r];
    if (wk == 0.0f) continue;
    const auto* src = line(std::clamp<int64_t>(l + k, 0, count - 1));
    for (int64_t i = 0; i < stride; ++i) dst[i] += wk * static_cast<float>(src[i]);
  }
}

template <class T>
void conv_lines(const T* in, float* out, int64_t count, int64_t stride, const std::vector<float>& w, int r) {
  for (int64_t l = 0; l < count; ++l)
    conv_line([&](int64_t j) { return in + j * stride; }, out + l * stride, l, count, stride, w, r);
}

// The z pass of the smoothing in place, on `threads` threads, without a second volume: each thread owns a block
// of slices and keeps the originals its outputs still need (the r slices below the one being written, in a ring)
// and, saved before anyone writes, the r slices on either side of its block.
void smooth_z_in_place(std::vector<float>& field, int64_t nz, int64_t nxy, const GaussianKernels& k, int threads) {
  const int r = k.radius;
  const int64_t blocks = std::clamp<int64_t>(threads, 1, nz);
  const int64_t per = (nz + blocks - 1) / blocks;
  const auto slice_floats = static_cast<std::size_t>(nxy);
  struct Halo {
    int64_t z0, z1;
    std::vector<float> below, above;  // original slices [z0 - r, z0) and [z1, z1 + r), clamped to the volume
  };
  std::vector<Halo> halos;
  for (int64_t z0 = 0; z0 < nz; z0 += per) {
    Halo h{z0, std::min(nz, z0 + per), {}, {}};
    for (int64_t j = std::max<int64_t>(0, h.z0 - r); j < h.z0; ++j)
      h.below.insert(h.below.end(), field.begin() + j * nxy, field.begin() + (j + 1) * nxy);
    for (int64_t j = h.z1; j < std::min(nz, h.z1 + r); ++j)
      h.above.insert(h.above.end(), field.begin() + j * nxy, field.begin() + (j + 1) * nxy);
    halos.push_back(std::move(h));
  }
  parallel_blocks(static_cast<int64_t>(halos.size()), 1, threads, [&](int64_t b, int64_t) {
    const Halo& h = halos[static_cast<std::size_t>(b)];
    const int64_t below0 = std::max<int64_t>(0, h.z0 - r);
    std::vector<float> ring(static_cast<std::size_t>(r + 1) * slice_floats);
    for (int64_t z = h.z0; z < h.z1; ++z) {
      check_interrupted();
      float* dst = field.data() + z * nxy;
      std::copy(dst, dst + nxy, ring.begin() + static_cast<std::ptrdiff_t>((z % (r + 1)) * nxy));
      const auto original = [&](int64_t j) -> const float* {
        if (j >= h.z1) return h.above.data() + (j - h.z1) * nxy;
        if (j > z) return field.data() + j * nxy;
        if (j >= h.z0) return ring.data() + (j % (r + 1)) * nxy;
        return h.below.data() + (j - below0) * nxy;
      };
      conv_line(original, dst, z, nz, nxy, k.smooth, r);
    }
  });
}

}  // namespace

void gaussian_smooth(std::vector<float>& field, const std::array<int64_t, 3>& size, const Vec3& spacing,
                     double sigma_mm, int threads) {
  if (!(sigma_mm > 0)) return;
  const int64_t nx = size[0], ny = size[1], nz = size[2], nxy = nx * ny;
  const GaussianKernels kx = gaussian_kernels(sigma_mm / spacing[0], nx - 1);
  const GaussianKernels ky = gaussian_kernels(sigma_mm / spacing[1], ny - 1);
  const GaussianKernels kz = gaussian_kernels(sigma_mm / spacing[2], nz - 1);
  parallel_blocks(nz, kSlicesPerBlock, threads, [&](int64_t z0, int64_t z1) {
    std::vector<float> pad, slice(static_cast<std::size_t>(nxy));
    for (int64_t z = z0; z < z1; ++z) {
      check_interrupted();
      float* s = field.data() + z * nxy;
      conv_rows(s, slice.data(), nx, ny, kx.smooth, kx.radius, pad);
      conv_lines(slice.data(), s, ny, nx, ky.smooth, ky.radius);
    }
  });
  smooth_z_in_place(field, nz, nxy, kz, threads);
}

std::vector<float> gradient_magnitude(const Volume& volume, double sigma_mm, int threads) {
  const Grid& g = volume.grid();
  const int64_t nx = g.size[0], ny = g.size[1], nz = g.size[2], nxy = nx * ny;
  GaussianKernels k[3];
  for (int a = 0; a < 3; ++a) k[a] = gaussian_kernels(sigma_mm / g.spacing[a], g.size[a] - 1);
  const float inv_s[3] = {static_cast<float>(1.0 / g.spacing[0]), static_cast<float>(1.0 / g.spacing[1]),
                          static_cast<float>(1.0 / g.spacing[2])};

  std::vector<float> mag = huge_vector<float>(static_cast<std::size_t>(g.voxel_count()));
  // A slice at a time, from the scan itself: its z-smoothed and z-differentiated slices are made when needed, so
  // the gradient is the only float volume. Per voxel the sums run in the same order as ever.
  visit_scalars(volume, [&](const auto* p) {
    const auto scan_slice = [&](int64_t j) { return p + j * nxy; };
    parallel_blocks(nz, kSlicesPerBlock, threads, [&](int64_t z0, int64_t z1) {
      std::vector<float> along_z(static_cast<std::size_t>(nxy)), buf1(static_cast<std::size_t>(nxy)),
          buf2(static_cast<std::size_t>(nxy)), pad;
      for (int64_t z = z0; z < z1; ++z) {
        check_interrupted();
        float* m = mag.data() + z * nxy;
        conv_line(scan_slice, along_z.data(), z, nz, nxy, k[2].smooth, k[2].radius);
        conv_lines(along_z.data(), buf1.data(), ny, nx, k[1].smooth, k[1].radius);
        conv_rows(buf1.data(), buf2.data(), nx, ny, k[0].derivative, k[0].radius, pad);
        for (int64_t i = 0; i < nxy; ++i) m[i] = (buf2[i] * inv_s[0]) * (buf2[i] * inv_s[0]);
        conv_lines(along_z.data(), buf1.data(), ny, nx, k[1].derivative, k[1].radius);
        conv_rows(buf1.data(), buf2.data(), nx, ny, k[0].smooth, k[0].radius, pad);
        for (int64_t i = 0; i < nxy; ++i) m[i] += (buf2[i] * inv_s[1]) * (buf2[i] * inv_s[1]);
        conv_line(scan_slice, along_z.data(), z, nz, nxy, k[2].derivative, k[2].radius);
        conv_lines(along_z.data(), buf1.data(), ny, nx, k[1].smooth, k[1].radius);
        conv_rows(buf1.data(), buf2.data(), nx, ny, k[0].smooth, k[0].radius, pad);
        for (int64_t i = 0; i < nxy; ++i) m[i] = std::sqrt(m[i] + (buf2[i] * inv_s[2]) * (buf2[i] * inv_s[2]));
      }
    });
  });
  return mag;
}

QuantizedGradient quantized_gradient(const Volume& volume, double sigma_mm, int threads) {
  QuantizedGradient q;
  std::vector<uint16_t> level;
  {
    const std::vector<float> g = gradient_magnitude(volume, sigma_mm, threads);
    const auto n = static_cast<int64_t>(g.size());
    constexpr int64_t kBlock = 1 << 20;
    // The maximum of per-block maxima: exact, in any order.
    std::vector<float> block_max(static_cast<std::size_t>((n + kBlock - 1) / kBlock), 0.0f);
    parallel_blocks(n, kBlock, threads, [&](int64_t b, int64_t e) {
      float mx = 0;
      for (int64_t i = b; i < e; ++i) mx = std::max(mx, g[static_cast<std::size_t>(i)]);
      block_max[static_cast<std::size_t>(b / kBlock)] = mx;
    });
    float mx = 0;
    for (float v : block_max) mx = std::max(mx, v);
    q.max_gradient = mx;
    q.scale = mx > 0 ? 65535.0 / mx : 1.0;
    const float s = static_cast<float>(q.scale);
    level = huge_vector<uint16_t>(g.size());
    parallel_blocks(n, kBlock, threads, [&](int64_t b, int64_t e) {
      for (int64_t i = b; i < e; ++i)
        level[static_cast<std::size_t>(i)] = static_cast<uint16_t>(std::min(65535.0f, g[static_cast<std::size_t>(i)] * s + 0.5f));
    });
  }
  q.level = std::move(level);
  return q;
}

}  // namespace ve
