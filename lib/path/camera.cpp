#include "path/camera.h"

#include <cmath>
#include <sstream>

#include "io/atomic_file.h"
#include "io/json_util.h"

namespace ve {

namespace {
Vec3 sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
double dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
Vec3 normalized(const Vec3& a) {
  const double n = std::sqrt(dot(a, a));
  return {a[0] / n, a[1] / n, a[2] / n};
}
constexpr std::size_t kMaxFrames = 1000000;
}  // namespace

void validate_camera(const CameraFrame& c, const std::string& path, std::size_t index) {
  const std::string where = "frame " + std::to_string(index) + ": ";
  for (const Vec3* p : {&c.eye, &c.look_at})
    for (double x : *p)
      if (!(std::abs(x) <= kMaxCoordinateMm))
        throw InputError(path, where + (p == &c.eye ? "eye" : "look_at") + " lies more than 1 km from the origin");
  const Vec3 f = sub(c.look_at, c.eye);
  const double fl = std::sqrt(dot(f, f));
  if (!(fl > 1e-9)) throw InputError(path, where + "eye and look_at coincide");
  const double ul = std::sqrt(dot(c.up, c.up));
  if (!(ul > 1e-12)) throw InputError(path, where + "up is a zero vector");
  const Vec3 r = cross(f, c.up);
  if (!(std::sqrt(dot(r, r)) > 1e-6 * fl * ul)) throw InputError(path, where + "up is parallel to the view direction");
  if (!(c.fov_deg > 0.0 && c.fov_deg < 179.0)) {
    std::ostringstream v;
    v << c.fov_deg;
    throw InputError(path, where + "fov_deg must be above 0 and below 179 degrees, not " + v.str());
  }
}

std::vector<CameraFrame> parse_camera_path(const std::string& text, const std::string& path, const Grid& grid) {
  const auto doc = parse_json_text(text, path);
  if (!doc.is_object()) throw InputError(path, "camera path must be a JSON object");
  json_reject_unknown_keys(doc, {"coordinates", "frames"}, path, "");
  std::string coords = "world";
  if (doc.contains("coordinates")) coords = json_string(doc, "coordinates", path, "");
  if (coords != "world" && coords != "index")
    throw InputError(path, "coordinates must be \"world\" or \"index\", not \"" + coords + "\"");
  const auto& frames = json_require(doc, "frames", path);
  if (!frames.is_array() || frames.empty()) throw InputError(path, "\"frames\" must be a non-empty array");
  if (frames.size() > kMaxFrames) throw InputError(path, "more than 1000000 frames");
  std::vector<CameraFrame> out;
  out.reserve(frames.size());
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const std::string where = "frames[" + std::to_string(i) + "]";
    const auto& fr = frames[i];
    if (!fr.is_object()) throw InputError(path, where + " must be an object");
    json_reject_unknown_keys(fr, {"eye", "look_at", "up", "fov_deg"}, path, where);
    CameraFrame c;
    c.eye = json_vec3(fr, "eye", path, where);
    c.look_at = json_vec3(fr, "look_at", path, where);
    c.up = fr.contains("up") ? json_vec3(fr, "up", path, where) : Vec3{0, 0, 1};
    if (fr.contains("fov_deg")) c.fov_deg = json_number(fr, "fov_deg", path, where);
    if (coords == "index") {
      c.eye = grid.index_to_world(c.eye);
      c.look_at = grid.index_to_world(c.look_at);
      c.up = grid.index_direction_to_world(c.up);
    }
    validate_camera(c, path, i);
    out.push_back(c);
  }
  return out;
}

std::vector<CameraFrame> read_camera_path(const std::string& path, const Grid& grid) {
  const auto doc = read_json_file(path);
  return parse_camera_path(doc.dump(), path, grid);
}

void write_camera_path(const std::string& path, const std::vector<CameraFrame>& frames) {
  nlohmann::json doc;
  doc["coordinates"] = "world";
  auto& list = doc["frames"] = nlohmann::json::array();
  for (const auto& c : frames)
    list.push_back({{"eye", c.eye}, {"look_at", c.look_at}, {"up", c.up}, {"fov_deg", c.fov_deg}});
  write_file_atomically(path, doc.dump(1) + "\n");
}

PixelCamera make_pixel_camera(const CameraFrame& c, int width, int height) {
  PixelCamera p;
  p.eye = c.eye;
  p.f = normalized(sub(c.look_at, c.eye));
  p.r = normalized(cross(p.f, c.up));
  p.u = cross(p.r, p.f);
  p.tan_half = std::tan(c.fov_deg * M_PI / 360.0);
  p.aspect = static_cast<double>(width) / height;
  p.width = width;
  p.height = height;
  return p;
}

Vec3 PixelCamera::direction(double x, double y) const {
  const double a = offset_r(x), b = offset_u(y);
  return normalized({f[0] + a * r[0] + b * u[0], f[1] + a * r[1] + b * u[1], f[2] + a * r[2] + b * u[2]});
}

Vec3 PixelCamera::to_camera(const Vec3& w) const {
  const Vec3 q = sub(w, eye);
  return {dot(q, r), dot(q, u), dot(q, f)};
}

}  // namespace ve
