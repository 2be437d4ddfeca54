// Scene JSON: which iso-surfaces to show, each on its object's field with its own threshold, colour and opacity.
#pragma once
#include <array>
#include <string>
#include <vector>

namespace ve {

struct Surface {
  std::string name;
  uint32_t object = 0;  // 0: the organ field (the scan itself); k: label k's field
  double threshold = 0;
  std::array<float, 3> color{1, 1, 1};
  float opacity = 1;  // 1 opaque; below 1 composited front to back and the ray goes on
};

struct Light {  // Phong with a head light (the light sits at the eye)
  float ambient = 0.12f, diffuse = 0.78f, specular = 0.25f, shininess = 24.0f;
};

struct Scene {
  static constexpr std::size_t kMaxSurfaces = 16;
  std::vector<Surface> surfaces;
  std::array<float, 3> background{0, 0, 0};
  Light light;
};

// {"surfaces": [{"name": "airway wall", "object": 0, "threshold": -500, "color": [1, 0.85, 0.75],
//   "opacity": 0.35}, ...], "background": [0, 0, 0],
//  "light": {"ambient": 0.12, "diffuse": 0.78, "specular": 0.25, "shininess": 24}}
// Validated: 1 to 16 surfaces, colours in [0,1], opacity in (0,1], finite numbers.
Scene read_scene(const std::string& path);
Scene parse_scene(const std::string& json_text, const std::string& path);

}  // namespace ve
