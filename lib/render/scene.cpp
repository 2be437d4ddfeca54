#include "render/scene.h"

#include <cmath>
#include <cstdio>

#include "core/error.h"
#include "io/json_util.h"

namespace ve {

static std::array<float, 3> color_of(const nlohmann::json& obj, const char* key, const std::string& path,
                                     const std::string& where) {
  const auto v = json_vec3(obj, key, path, where);
  for (double c : v)
    if (c < 0 || c > 1) throw InputError(path, where + "." + key + " components must be in [0, 1]");
  return {static_cast<float>(v[0]), static_cast<float>(v[1]), static_cast<float>(v[2])};
}

static std::string shortest(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

// A number of object `obj` within [lo, hi].
static float number_in(const nlohmann::json& obj, const char* key, double lo, double hi, const std::string& path,
                       const std::string& where) {
  const double v = json_number(obj, key, path, where);
  if (!(v >= lo && v <= hi))
    throw InputError(path, where + "." + key + " must be in [" + shortest(lo) + ", " + shortest(hi) + "]");
  return static_cast<float>(v);
}

// {"near_mm": N, "far_mm": F} with 0 <= N < F; both required, so that a cue is never half made of defaults.
static void distances_of(const nlohmann::json& obj, const std::string& path, const std::string& where, float& near_mm,
                         float& far_mm) {
  near_mm = number_in(obj, "near_mm", 0, 1e6, path, where);
  far_mm = number_in(obj, "far_mm", 0, 1e6, path, where);
  if (!(near_mm < far_mm)) throw InputError(path, where + ".near_mm must be less than " + where + ".far_mm");
}

static const nlohmann::json& object_at(const nlohmann::json& doc, const char* key, const std::string& path,
                                       const std::string& where) {
  const auto& v = doc[key];
  if (!v.is_object()) throw InputError(path, where + " must be an object");
  return v;
}

Scene parse_scene(const std::string& text, const std::string& path) {
  const auto doc = parse_json_text(text, path);
  if (!doc.is_object()) throw InputError(path, "scene must be a JSON object");
  json_reject_unknown_keys(doc, {"surfaces", "background", "light", "depth_cue", "behind_wall_tint", "wall_opening"}, path, "");
  Scene s;
  const auto& list = json_require(doc, "surfaces", path);
  if (!list.is_array() || list.empty()) throw InputError(path, "\"surfaces\" must be a non-empty array");
  if (list.size() > Scene::kMaxSurfaces) throw InputError(path, "at most 16 surfaces");
  for (std::size_t i = 0; i < list.size(); ++i) {
    const std::string where = "surfaces[" + std::to_string(i) + "]";
    const auto& e = list[i];
    if (!e.is_object()) throw InputError(path, where + " must be an object");
    json_reject_unknown_keys(e, {"name", "object", "threshold", "color", "opacity", "target"}, path, where);
    Surface f;
    f.name = e.contains("name") ? json_string(e, "name", path, where) : where;
    const double object = e.contains("object") ? json_number(e, "object", path, where) : 0.0;
    if (object < 0 || object > 65535 || object != std::floor(object))
      throw InputError(path, where + ".object must be an integer from 0 to 65535");
    f.object = static_cast<uint32_t>(object);
    f.threshold = json_number(e, "threshold", path, where);
    // Rendering compares thresholds in float: beyond this a threshold would turn into infinity and match nothing.
    if (!(std::abs(f.threshold) <= 1e30)) throw InputError(path, where + ".threshold must lie within +-1e30");
    if (e.contains("color")) f.color = color_of(e, "color", path, where);
    if (e.contains("opacity") && e["opacity"].is_object()) {
      const std::string at = where + ".opacity";
      const auto& o = e["opacity"];
      json_reject_unknown_keys(o, {"facing", "edge", "exponent"}, path, at);
      ViewOpacity v;
      v.facing = number_in(o, "facing", 0, 1, path, at);
      v.edge = number_in(o, "edge", 0, 1, path, at);
      if (o.contains("exponent")) v.exponent = number_in(o, "exponent", 0.1, 64, path, at);
      if (v.facing == 0 && v.edge == 0) throw InputError(path, at + ": facing and edge cannot both be 0");
      f.view_opacity = v;
    } else if (e.contains("opacity")) {
      const double o = json_number(e, "opacity", path, where);
      if (!(o > 0 && o <= 1)) throw InputError(path, where + ".opacity must be in (0, 1]");
      f.opacity = static_cast<float>(o);
    }
    if (e.contains("target")) {
      if (!e["target"].is_boolean()) throw InputError(path, where + ".target must be true or false");
      f.target = e["target"].get<bool>();
    }
    s.surfaces.push_back(f);
  }
  int targets = 0;
  for (const auto& f : s.surfaces) targets += f.target;
  if (targets > 1) throw InputError(path, "at most one surface may be the target");
  if (doc.contains("background")) s.background = color_of(doc, "background", path, "");
  if (doc.contains("light")) {
    const auto& l = doc["light"];
    if (!l.is_object()) throw InputError(path, "light must be an object");
    json_reject_unknown_keys(l, {"ambient", "diffuse", "specular", "shininess"}, path, "light");
    auto get = [&](const char* key, float& out, double lo, double hi) {
      if (!l.contains(key)) return;
      const double v = json_number(l, key, path, "light");
      if (v < lo || v > hi) throw InputError(path, std::string("light.") + key + " out of range");
      out = static_cast<float>(v);
    };
    get("ambient", s.light.ambient, 0, 1);
    get("diffuse", s.light.diffuse, 0, 1);
    get("specular", s.light.specular, 0, 1);
    get("shininess", s.light.shininess, 1, 1000);
  }
  if (doc.contains("depth_cue")) {
    const auto& d = object_at(doc, "depth_cue", path, "depth_cue");
    json_reject_unknown_keys(d, {"near_mm", "far_mm"}, path, "depth_cue");
    DepthCue cue;
    distances_of(d, path, "depth_cue", cue.near_mm, cue.far_mm);
    s.depth_cue = cue;
  }
  if (doc.contains("behind_wall_tint")) {
    const auto& d = object_at(doc, "behind_wall_tint", path, "behind_wall_tint");
    json_reject_unknown_keys(d, {"color", "near_mm", "far_mm"}, path, "behind_wall_tint");
    BehindWallTint tint;
    if (d.contains("color")) tint.color = color_of(d, "color", path, "behind_wall_tint");
    distances_of(d, path, "behind_wall_tint", tint.near_mm, tint.far_mm);
    s.behind_wall_tint = tint;
  }
  if (doc.contains("wall_opening")) {
    const auto& d = object_at(doc, "wall_opening", path, "wall_opening");
    json_reject_unknown_keys(d, {"reach_mm", "fade_mm"}, path, "wall_opening");
    WallOpening w;
    w.reach_mm = number_in(d, "reach_mm", 0, 1e6, path, "wall_opening");
    w.fade_mm = number_in(d, "fade_mm", 0.01, 1e6, path, "wall_opening");
    s.wall_opening = w;
  }
  return s;
}

int Scene::target_surface() const {
  for (std::size_t i = 0; i < surfaces.size(); ++i)
    if (surfaces[i].target) return static_cast<int>(i);
  return -1;
}

Scene read_scene(const std::string& path) { return parse_scene(read_json_file(path).dump(), path); }

}  // namespace ve
