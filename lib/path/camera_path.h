// Camera paths for fly-throughs: a smooth curve through keyframe points, travelled at constant speed, looking
// ahead along the curve with the up vector carried along without sudden rolls.
#pragma once
#include <optional>
#include <string>
#include <vector>

#include "path/camera.h"
#include "core/volume.h"

namespace ve {

// A centripetal Catmull-Rom spline (knot spacing sqrt of the chord): unlike the uniform one it neither overshoots
// into loops nor forms cusps where keyframes are unevenly spaced, which matters for hand-placed points. The end
// segments use mirrored phantom points, so the curve starts and ends heading along its first and last chords.
// Parametrised by arc length, which is integrated numerically (Gauss-Legendre) and inverted by safeguarded Newton
// steps, so equal steps in s are equal distances travelled.
class CatmullRomSpline {
 public:
  // Consecutive points closer than 1e-6 mm are merged; throws std::invalid_argument when fewer than two distinct
  // points remain or a coordinate is not finite (callers that read files check first and name the file).
  explicit CatmullRomSpline(const std::vector<Vec3>& points);

  double length() const { return table_.back(); }
  const std::vector<Vec3>& points() const { return points_; }  // the merged keyframes
  Vec3 point(double s) const;    // at arc length s, clamped to [0, length()]
  Vec3 tangent(double s) const;  // unit

 private:
  struct Cubic {
    Vec3 a, b, c, d;  // a + b u + c u^2 + d u^3, u in [0, 1]
  };
  static Vec3 eval(const Cubic& q, double u);
  static Vec3 deriv(const Cubic& q, double u);
  double sub_length(const Cubic& q, double u0, double u1) const;
  void locate(double s, std::size_t& segment, double& u) const;

  std::vector<Vec3> points_;
  std::vector<Cubic> cubics_;
  std::vector<double> table_;  // arc length at the start of each sub-interval, and the total at the end
};

struct PathOptions {
  int frames = 100;           // >= 2; the first at the curve's start, the last at its end
  double look_ahead_mm = 10;  // look_at is this far further along the curve (0: one mm along the tangent)
  double fov_deg = 70;
  // World LPS. Unset: anterior (-Y), or superior (+Z) for a path whose first view is (nearly) anterior.
  std::optional<Vec3> up;
};

// Frames equally spaced in arc length. Past the end of the curve the look-ahead continues along its end tangent.
// The up vector starts as `up` made perpendicular to the first view direction and is then parallel-transported:
// each step applies the smallest rotation that turns the previous view direction into the next (taken in fine
// sub-steps between frames, so the result does not depend on the frame count), which gives a rotation-minimising
// frame without the flips that a fixed world "up" produces when the path turns through it.
// Throws UsageError for frames < 2, a negative or non-finite look-ahead, fov outside (0, 179), or an up vector
// that is zero or parallel to the first view direction.
std::vector<CameraFrame> make_camera_path(const CatmullRomSpline& spline, const PathOptions& options);

// Keyframes in world LPS mm, from either
//   {"coordinates": "world" | "index", "points": [[x, y, z], ...]}   ("coordinates" defaults to "world"), or
//   a 3D Slicer markups file (.mrk.json): markups[0].controlPoints[].position in markups[0].coordinateSystem
//   "LPS" or "RAS" (RAS is turned into LPS by negating x and y); control points whose positionStatus is
//   "undefined" or "preview" are skipped, as Slicer does not consider them placed.
// Index coordinates are continuous voxel indices mapped through `grid`; without a grid they are a UsageError.
// Throws InputError(path, ...) for fewer than two distinct points, non-finite values or unknown systems.
std::vector<Vec3> read_keyframes(const std::string& path, const Grid* grid);
std::vector<Vec3> parse_keyframes(const std::string& json_text, const std::string& path, const Grid* grid);

}  // namespace ve
