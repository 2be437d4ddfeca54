// Gradient magnitude by Gaussian derivatives: the height field that the watershed floods (paper section 4,
// "the segmentation process must take into account gradient information").
#pragma once
#include <cstdint>
#include <vector>

#include "core/volume.h"

namespace ve {

// Sampled 1-D kernels for a Gaussian of `sigma_vox` voxels and its first derivative (correlation form:
// out[i] = sum_k w[k] in[i + k], k = -radius..radius). A sigma below 0.1 voxel gives the identity and a central
// difference, so sigma 0 still yields a gradient.
// On an axis of n voxels whose borders replicate the edge, every tap at |k| >= n - 1 reads an edge voxel, so the
// taps beyond max_radius = n - 1 are folded into the two end taps: the same result, and work bounded by the axis
// however wide the Gaussian. Throws std::invalid_argument for a sigma that is NaN or above kMaxSigmaVoxels.
struct GaussianKernels {
  int radius = 0;
  std::vector<float> smooth;      // sums to 1
  std::vector<float> derivative;  // sum k w[k] = 1: a unit ramp gives 1
};
inline constexpr double kMaxSigmaVoxels = 1e6;
GaussianKernels gaussian_kernels(double sigma_vox, int64_t max_radius = INT32_MAX);

// Separable Gaussian smoothing in place of a float field laid out like `grid` (x fastest); sigma in mm per axis
// is converted to voxels with the grid's own spacing, so anisotropic data are smoothed isotropically in space.
// Borders replicate the edge value. On `threads` threads (slices, then blocks of slices along z), with the same
// result as one; working memory a few slices a thread.
void gaussian_smooth(std::vector<float>& field, const std::array<int64_t, 3>& size, const Vec3& spacing,
                     double sigma_mm, int threads = 1);

// |grad (G_sigma * I)| in value units per mm (HU/mm for CT), each axis differentiated with the derivative of a
// Gaussian of sigma_mm and smoothed with the Gaussian along the other two. A slice at a time on `threads` threads,
// bit-identical to one. Working memory: the result (4 bytes a voxel) plus four slices a thread.
std::vector<float> gradient_magnitude(const Volume& volume, double sigma_mm, int threads = 1);

// The gradient quantized to 16 bits for the hierarchical queue of the watershed: level = round(g * scale), with
// scale = 65535 / max(g). Peak working memory 6 bytes a voxel while converting, 2 bytes after.
struct QuantizedGradient {
  std::vector<uint16_t> level;
  double scale = 1.0;  // levels per (value unit / mm)
  double max_gradient = 0.0;
};
QuantizedGradient quantized_gradient(const Volume& volume, double sigma_mm, int threads = 1);

}  // namespace ve
