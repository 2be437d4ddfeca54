#include "segment/gradient.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

namespace ve {
namespace {

Volume ramp(const std::array<int64_t, 3>& size, const Vec3& spacing, int axis, double slope_per_mm) {
  Grid g;
  g.size = size;
  g.spacing = spacing;
  Volume v(g, ScalarType::Float32);
  float* p = v.data<float>();
  for (int64_t k = 0; k < size[2]; ++k)
    for (int64_t j = 0; j < size[1]; ++j)
      for (int64_t i = 0; i < size[0]; ++i) {
        const int64_t idx[3] = {i, j, k};
        p[g.linear_index(i, j, k)] = static_cast<float>(slope_per_mm * idx[axis] * spacing[axis]);
      }
  return v;
}

TEST(Gradient, KernelsAreNormalised) {
  for (double s : {0.0, 0.5, 1.0, 2.7}) {
    const GaussianKernels k = gaussian_kernels(s);
    EXPECT_NEAR(std::accumulate(k.smooth.begin(), k.smooth.end(), 0.0), 1.0, 1e-6);
    double ramp = 0;
    for (int i = -k.radius; i <= k.radius; ++i) ramp += i * k.derivative[i + k.radius];
    EXPECT_NEAR(ramp, 1.0, 1e-6) << "sigma " << s;
  }
}

TEST(Gradient, RampGivesItsSlopeInUnitsPerMmOnEveryAxis) {
  for (int axis = 0; axis < 3; ++axis) {
    const Vec3 spacing{0.7, 1.3, 2.5};
    const Volume v = ramp({24, 20, 16}, spacing, axis, 3.0);
    const std::vector<float> g = gradient_magnitude(v, 2.0);
    // Away from the replicated borders the Gaussian derivative of a ramp is exact.
    EXPECT_NEAR(g[v.grid().linear_index(12, 10, 8)], 3.0, 1e-3) << "axis " << axis;
  }
}

TEST(Gradient, AnisotropicSpacingGivesTheSameEdgeInMillimetres) {
  // The same physical step edge sampled at 0.5 mm and 1.5 mm along x: sigma in mm makes the peaks agree.
  double peak[2];
  int n = 0;
  for (double sx : {0.5, 1.5}) {
    Grid g;
    const int64_t nx = static_cast<int64_t>(std::lround(48.0 / sx));
    g.size = {nx, 8, 8};
    g.spacing = {sx, 1.0, 1.0};
    Volume v(g, ScalarType::Int16);
    for (int64_t k = 0; k < 8; ++k)
      for (int64_t j = 0; j < 8; ++j)
        for (int64_t i = 0; i < nx; ++i) {
          const double x = i * sx;
          v.set_value(g.linear_index(i, j, k), 1000.0 / (1.0 + std::exp(-(x - 24.0) / 0.8)));
        }
    const std::vector<float> grad = gradient_magnitude(v, 2.0);
    float mx = 0;
    for (float x : grad) mx = std::max(mx, x);
    peak[n++] = mx;
  }
  EXPECT_NEAR(peak[0], peak[1], 0.03 * peak[0]);
  // The logistic edge is close to a Gaussian-blurred step of sigma 0.8 pi / sqrt(3) mm; with the 2 mm derivative
  // the peak is about 1000 / (sqrt(2 pi) sqrt(4 + 2.1)).
  EXPECT_NEAR(peak[0], 1000.0 / (std::sqrt(2 * M_PI) * std::sqrt(4.0 + 0.64 * M_PI * M_PI / 3.0)), 8.0);
}

TEST(Gradient, QuantizedMapsTheMaximumTo65535) {
  const Volume v = ramp({16, 16, 16}, {1, 1, 1}, 1, 5.0);
  const QuantizedGradient q = quantized_gradient(v, 1.0);
  EXPECT_EQ(*std::max_element(q.level.begin(), q.level.end()), 65535);
  EXPECT_NEAR(q.max_gradient * q.scale, 65535.0, 1e-6);
}

TEST(Gradient, SmoothingPreservesALinearField) {
  std::vector<float> f(20 * 18 * 16);
  for (int k = 0; k < 16; ++k)
    for (int j = 0; j < 18; ++j)
      for (int i = 0; i < 20; ++i) f[(k * 18 + j) * 20 + i] = 2.0f * i + 3.0f * j - k;
  std::vector<float> s = f;
  gaussian_smooth(s, {20, 18, 16}, {1.0, 1.5, 2.0}, 1.5);
  EXPECT_NEAR(s[(8 * 18 + 9) * 20 + 10], f[(8 * 18 + 9) * 20 + 10], 1e-3);
}

// Correlation along one line of n samples with replicated edges, by the definition.
std::vector<double> correlate_line(const std::vector<double>& in, const std::vector<float>& w, int r) {
  const int n = static_cast<int>(in.size());
  std::vector<double> out(in.size(), 0.0);
  for (int i = 0; i < n; ++i)
    for (int k = -r; k <= r; ++k) {
      const auto at = static_cast<std::size_t>(std::clamp(i + k, 0, n - 1));
      out[static_cast<std::size_t>(i)] += w[static_cast<std::size_t>(k + r)] * in[at];
    }
  return out;
}

// Beyond the axis every tap reads an edge voxel, so the kernels cut to the axis (their tails folded into the end
// taps) must give what the whole kernels give, for the Gaussian and its derivative alike.
TEST(Gradient, KernelsCutToTheAxisGiveTheWholeKernelsResult) {
  for (const int n : {1, 2, 5, 9}) {
    std::vector<double> line(static_cast<std::size_t>(n));
    for (int i = 0; i < n; ++i) line[static_cast<std::size_t>(i)] = std::sin(1.7 * i) * 100 + i * i;
    for (const double sigma : {0.05, 0.8, 3.0, 40.0}) {
      const GaussianKernels whole = gaussian_kernels(sigma), cut = gaussian_kernels(sigma, n - 1);
      EXPECT_LE(cut.radius, std::max(1, n - 1));
      const auto a = correlate_line(line, whole.smooth, whole.radius), b = correlate_line(line, cut.smooth, cut.radius);
      const auto da = correlate_line(line, whole.derivative, whole.radius),
                 db = correlate_line(line, cut.derivative, cut.radius);
      for (int i = 0; i < n; ++i) {
        EXPECT_NEAR(a[static_cast<std::size_t>(i)], b[static_cast<std::size_t>(i)], 1e-3) << n << " " << sigma;
        EXPECT_NEAR(da[static_cast<std::size_t>(i)], db[static_cast<std::size_t>(i)], 1e-3) << n << " " << sigma;
      }
    }
  }
}

// A huge sigma costs no more than the axis (it used to make a kernel of 3 sigma taps, or overflow its radius).
TEST(Gradient, WideGaussiansAreBoundedAndAbsurdOnesRefused) {
  std::vector<float> f(6 * 5 * 4);
  for (std::size_t i = 0; i < f.size(); ++i) f[i] = static_cast<float>(i % 7);
  // With edges replicated without end, a Gaussian far wider than a line weighs its two edge voxels half each and
  // the rest next to nothing; over the three axes every output tends to the mean of the eight corners.
  double corners = 0;
  for (int k : {0, 3})
    for (int j : {0, 4})
      for (int i : {0, 5}) corners += f[static_cast<std::size_t>((k * 5 + j) * 6 + i)] / 8.0;
  gaussian_smooth(f, {6, 5, 4}, {1.0, 1.0, 1.0}, 1e5);
  for (float v : f) EXPECT_NEAR(v, corners, 1e-3);
  EXPECT_EQ(gaussian_kernels(1e5, 5).radius, 5);
  EXPECT_THROW(gaussian_kernels(2 * kMaxSigmaVoxels), std::invalid_argument);
  EXPECT_THROW(gaussian_kernels(std::nan("")), std::invalid_argument);
}

}  // namespace
}  // namespace ve
