#include "render/scene.h"

#include <cmath>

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

Scene parse_scene(const std::string& text, const std::string& path) {
  const auto doc = parse_json_text(text, path);
  if (!doc.is_object()) throw InputError(path, "scene must be a JSON object");
  json_reject_unknown_keys(doc, {"surfaces", "background", "light"}, path, "");
  Scene s;
  const auto& list = json_require(doc, "surfaces", path);
  if (!list.is_array() || list.empty()) throw InputError(path, "\"surfaces\" must be a non-empty array");
  if (list.size() > Scene::kMaxSurfaces) throw InputError(path, "at most 16 surfaces");
  for (std::size_t i = 0; i < list.size(); ++i) {
    const std::string where = "surfaces[" + std::to_string(i) + "]";
    const auto& e = list[i];
    if (!e.is_object()) throw InputError(path, where + " must be an object");
    json_reject_unknown_keys(e, {"name", "object", "threshold", "color", "opacity"}, path, where);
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
    if (e.contains("opacity")) {
      const double o = json_number(e, "opacity", path, where);
      if (!(o > 0 && o <= 1)) throw InputError(path, where + ".opacity must be in (0, 1]");
      f.opacity = static_cast<float>(o);
    }
    s.surfaces.push_back(f);
  }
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
  return s;
}

Scene read_scene(const std::string& path) { return parse_scene(read_json_file(path).dump(), path); }

}  // namespace ve
