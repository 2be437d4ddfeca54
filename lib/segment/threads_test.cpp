// Every threaded step of the segmentation gives, bit for bit, what one thread gives, and the slice-at-a-time
// smoothing gives what the plain whole-volume separable smoothing gives: on an analytic phantom with noise and on
// chest-cta.
#include <gtest/gtest.h>

#include <cstring>
#include <random>

#include "core/phantom.h"
#include "io/volume_io.h"
#include "segment/airway.h"
#include "segment/gradient.h"
#include "segment/region_growing.h"
#include "segment/watershed.h"

namespace ve {
namespace {

// A torus of 300 HU in -1000 HU air, with noise so that ties are rare and every voxel's sum matters; odd sizes
// so that blocks of slices do not divide the volume evenly.
Volume noisy_phantom() {
  Grid g;
  g.size = {37, 29, 41};
  g.spacing = {0.6, 0.7, 0.5};
  const AnalyticPhantom torus = torus_phantom({11, 10, 10}, 6, 2.5, 300.0);
  Volume v = sample_phantom(torus, g, ScalarType::Int16);
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, 40.0);
  for (int64_t i = 0; i < g.voxel_count(); ++i) v.set_value(i, v.value(i) + noise(rng));
  return v;
}

Volume chest_cta() { return read_volume(std::string(VE_TESTDATA_DIR) + "/chest-cta/ct.nii.gz"); }

std::vector<float> as_float(const Volume& v) {
  std::vector<float> f(static_cast<std::size_t>(v.grid().voxel_count()));
  for (std::size_t i = 0; i < f.size(); ++i) f[i] = static_cast<float>(v.value(static_cast<int64_t>(i)));
  return f;
}

template <class T>
bool same_bits(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0;
}

// The textbook separable smoothing, x, then y, then z, each axis from a full copy, with the taps summed from -r to
// r: the reference for the in-place, slice-at-a-time version.
std::vector<float> plain_smoothing(std::vector<float> f, const Grid& g, double sigma_mm) {
  for (int axis = 0; axis < 3; ++axis) {
    const GaussianKernels k = gaussian_kernels(sigma_mm / g.spacing[axis], g.size[axis] - 1);
    const std::vector<float> in = f;
    for (int64_t z = 0; z < g.size[2]; ++z)
      for (int64_t y = 0; y < g.size[1]; ++y)
        for (int64_t x = 0; x < g.size[0]; ++x) {
          const int64_t at[3] = {x, y, z};
          float s = 0;
          for (int t = -k.radius; t <= k.radius; ++t) {
            const float w = k.smooth[static_cast<std::size_t>(t + k.radius)];
            if (axis > 0 && w == 0.0f) continue;  // the line passes skip zero taps; adding 0 * x changes nothing
            int64_t c[3] = {at[0], at[1], at[2]};
            c[axis] = std::clamp<int64_t>(c[axis] + t, 0, g.size[axis] - 1);
            s += w * in[static_cast<std::size_t>(g.linear_index(c[0], c[1], c[2]))];
          }
          f[static_cast<std::size_t>(g.linear_index(x, y, z))] = s;
        }
  }
  return f;
}

TEST(Threads, SmoothingMatchesThePlainSeparableSmoothingOnAnyThreadCount) {
  const Volume v = noisy_phantom();
  const std::vector<float> want = plain_smoothing(as_float(v), v.grid(), 1.0);
  for (int threads : {1, 2, 3, 7}) {
    std::vector<float> f = as_float(v);
    gaussian_smooth(f, v.grid().size, v.grid().spacing, 1.0, threads);
    float worst = 0;
    for (std::size_t i = 0; i < f.size(); ++i) worst = std::max(worst, std::abs(f[i] - want[i]));
    // The same sums in the same order; only the compiler's fused multiply-adds may differ between the two codes.
    EXPECT_LT(worst, 1e-3f) << threads << " threads";
  }
}

TEST(Threads, SmoothingAndGradientAreBitIdenticalToOneThread) {
  for (const Volume& v : {noisy_phantom(), chest_cta()}) {
    std::vector<float> one = as_float(v);
    gaussian_smooth(one, v.grid().size, v.grid().spacing, 1.0, 1);
    const QuantizedGradient q1 = quantized_gradient(v, 1.0, 1);
    for (int threads : {2, 3}) {
      std::vector<float> many = as_float(v);
      gaussian_smooth(many, v.grid().size, v.grid().spacing, 1.0, threads);
      EXPECT_TRUE(same_bits(one, many)) << threads << " threads";
      const QuantizedGradient q = quantized_gradient(v, 1.0, threads);
      EXPECT_EQ(q.max_gradient, q1.max_gradient);
      EXPECT_TRUE(same_bits(q.level, q1.level)) << threads << " threads";
    }
  }
}

TEST(Threads, GrowingAndTheAirwayAreBitIdenticalToOneThread) {
  const Volume ct = chest_cta();
  GrowOptions o;
  o.start = 300;
  o.stop = 150;
  o.step = 10;
  o.objects = 3;
  o.connectivity = 26;
  const GrowResult g1 = grow_regions(ct, o, "chest-cta");
  o.threads = 2;
  const GrowResult g2 = grow_regions(ct, o, "chest-cta");
  EXPECT_TRUE(same_bits(g1.labels, g2.labels));
  EXPECT_EQ(g1.contested_voxels, g2.contested_voxels);

  AirwayOptions a;
  const AirwaySegmentation a1 = segment_airway(ct, a, "chest-cta");
  a.threads = 2;
  const AirwaySegmentation a2 = segment_airway(ct, a, "chest-cta");
  EXPECT_TRUE(same_bits(a1.lumen, a2.lumen));
  EXPECT_EQ(a1.threshold, a2.threshold);
  ASSERT_TRUE(a1.tree.carina && a2.tree.carina);
  EXPECT_EQ(*a1.tree.carina, *a2.tree.carina);
}

}  // namespace
}  // namespace ve
