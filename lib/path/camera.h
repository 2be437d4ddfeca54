// Camera paths (JSON) and the pixel-ray contract shared with the peer renderers, so that depth images compare
// pixel for pixel: for pixel (x, y) of a W x H image, row 0 at the top, f = normalize(look_at - eye),
// r = normalize(f x up), u = r x f, t = tan(fov/2) (vertical fov),
// d = normalize(f + (2(x+0.5)/W - 1) t (W/H) r + (1 - 2(y+0.5)/H) t u), origin at the eye.
#pragma once
#include <string>
#include <vector>

#include "core/volume.h"

namespace ve {

struct CameraFrame {
  Vec3 eye{0, 0, 0}, look_at{0, 0, 1}, up{0, 1, 0};  // world LPS mm
  double fov_deg = 70.0;
};

// {"coordinates": "world" | "index", "frames": [{"eye": [...], "look_at": [...], "up": [...], "fov_deg": 70}, ...]}
// Index coordinates are continuous voxel indices mapped through the grid's index-to-world matrix (directions by
// its linear part). Validated: finite numbers, eye != look_at, up not parallel to the view, 0 < fov < 180.
std::vector<CameraFrame> read_camera_path(const std::string& path, const Grid& grid);
std::vector<CameraFrame> parse_camera_path(const std::string& json_text, const std::string& path, const Grid& grid);
void write_camera_path(const std::string& path, const std::vector<CameraFrame>& frames);  // world coordinates
// A kilometre: larger than any scanner's world. Far beyond it steps of a few mm no longer change a coordinate
// (1e120 + 10 == 1e120) and a camera's axes come out NaN, so points farther out are refused.
inline constexpr double kMaxCoordinateMm = 1e6;
// Throws InputError(path, "frame N: ...") for a degenerate frame or one more than kMaxCoordinateMm from the origin.
void validate_camera(const CameraFrame& frame, const std::string& path, std::size_t index);

struct PixelCamera {
  Vec3 eye, f, r, u;  // world
  double tan_half = 0, aspect = 1;
  int width = 0, height = 0;

  Vec3 direction(double x, double y) const;  // unit world direction through pixel centre (x, y)
  // The pixel centre's offsets along r and u at unit distance along f: direction = normalize(f + a r + b u).
  double offset_r(double x) const { return (2.0 * (x + 0.5) / width - 1.0) * tan_half * aspect; }
  double offset_u(double y) const { return (1.0 - 2.0 * (y + 0.5) / height) * tan_half; }
  // Camera-space coordinates (along r, u, f) of a world point, and its continuous screen position:
  // pixel (x, y) covers [x, x+1) x [y, y+1); its centre is at (x + 0.5, y + 0.5).
  Vec3 to_camera(const Vec3& world) const;
  double screen_x(const Vec3& cam) const { return (cam[0] / (cam[2] * tan_half * aspect) + 1.0) * 0.5 * width; }
  double screen_y(const Vec3& cam) const { return (1.0 - cam[1] / (cam[2] * tan_half)) * 0.5 * height; }
};

PixelCamera make_pixel_camera(const CameraFrame& frame, int width, int height);

}  // namespace ve
