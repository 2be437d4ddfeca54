// Scene JSON: which iso-surfaces to show, each on its object's field with its own threshold, colour and opacity, and
// how the composite view is cued (depth cueing, the tint of objects by their distance behind the wall).
#pragma once
#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace ve {

// Opacity that rises where a surface is seen edge-on and falls where it faces the eye, so that a semi-transparent
// tube reads as a tube: opacity = facing + (edge - facing) (1 - |n . v|)^exponent, with n the shading normal and v
// the ray's direction.
struct ViewOpacity {
  float facing = 0.1f, edge = 0.8f, exponent = 2.0f;
};

struct Surface {
  std::string name;
  uint32_t object = 0;  // 0: the organ field (the scan itself); k: label k's field
  double threshold = 0;
  std::array<float, 3> color{1, 1, 1};
  float opacity = 1;  // constant opacity: 1 opaque; below 1 composited front to back and the ray goes on
  std::optional<ViewOpacity> view_opacity;  // replaces `opacity` when set
  // The target (a lesion to reach): drawn even where other surfaces hide it, as navigation systems draw theirs, and
  // measured from the eye and the wall in each frame's stats. At most one surface of a scene.
  bool target = false;
  // An opaque surface ends its pixels' rays; every other one is composited at its first crossing (the "wall").
  bool opaque() const { return view_opacity ? view_opacity->facing >= 1 && view_opacity->edge >= 1 : opacity >= 1; }
};

struct Light {  // Phong with a head light (the light sits at the eye)
  float ambient = 0.12f, diffuse = 0.78f, specular = 0.25f, shininess = 24.0f;
};

// Each shaded colour c fades towards the background with its distance t (mm along the ray): c (1 - f) + background
// f, f = clamp((t - near_mm) / (far_mm - near_mm), 0, 1).
struct DepthCue {
  float near_mm = 5, far_mm = 120;
};

// Opaque objects lying close behind the first semi-transparent crossing (the wall) drawn in `color`: the object's
// own colour c becomes c (1 - w) + color w before shading, w = clamp((far_mm - d) / (far_mm - near_mm), 0, 1) for
// its distance d (mm along the ray) behind the wall; full tint under near_mm, none from far_mm on.
struct BehindWallTint {
  std::array<float, 3> color{1, 0, 0};
  float near_mm = 5, far_mm = 20;
};

// The wall (the first semi-transparent surface a ray crosses) is semi-transparent only where an opaque object lies
// behind it within reach_mm along the ray; from reach_mm it closes over fade_mm into a lit, opaque surface, and an
// opened pixel's neighbourhood opens with it (a soft edge, not a hole cut into the wall).
struct WallOpening {
  float reach_mm = 30, fade_mm = 10;
};

struct Scene {
  static constexpr std::size_t kMaxSurfaces = 16;
  std::vector<Surface> surfaces;
  std::array<float, 3> background{0, 0, 0};
  Light light;
  std::optional<DepthCue> depth_cue;
  std::optional<BehindWallTint> behind_wall_tint;
  std::optional<WallOpening> wall_opening;
  int target_surface() const;  // the index of the target surface, or -1
};

// {"surfaces": [{"name": "airway wall", "object": 0, "threshold": -500, "color": [1, 0.85, 0.75],
//   "opacity": {"facing": 0.1, "edge": 0.8, "exponent": 2}}, {..., "opacity": 1}], "background": [0, 0, 0],
//  "light": {"ambient": 0.12, "diffuse": 0.78, "specular": 0.25, "shininess": 24},
//  "depth_cue": {"near_mm": 5, "far_mm": 120},
//  "behind_wall_tint": {"color": [1, 0, 0], "near_mm": 5, "far_mm": 20},
//  "wall_opening": {"reach_mm": 30, "fade_mm": 10}}; a surface's "target": true makes it the target.
// Validated: 1 to 16 surfaces, colours in [0,1], a plain opacity in (0,1], view-dependent facing and edge in [0,1]
// (not both 0) and exponent in [0.1, 64], distances 0 <= near_mm < far_mm <= 1e6, finite numbers.
Scene read_scene(const std::string& path);
Scene parse_scene(const std::string& json_text, const std::string& path);

}  // namespace ve
