#include "path/camera_path.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "core/error.h"
#include "io/json_util.h"
#include "core/vec3_ops.h"

namespace ve {

namespace {

using namespace vec3;

constexpr double kMergeMm = 1e-6;
constexpr int kSub = 16;  // arc-length table entries per segment: the speed varies along a segment
constexpr std::size_t kMaxPoints = 1000000;

// 5-point Gauss-Legendre on [-1, 1]: exact for the polynomial part of the speed and very close for its square root.
constexpr double kGaussX[5] = {-0.9061798459386640, -0.5384693101056831, 0.0, 0.5384693101056831,
                               0.9061798459386640};
constexpr double kGaussW[5] = {0.2369268850561891, 0.4786286704993665, 0.5688888888888889, 0.4786286704993665,
                               0.2369268850561891};

std::vector<Vec3> merge_duplicates(const std::vector<Vec3>& points) {
  std::vector<Vec3> out;
  out.reserve(points.size());
  for (const auto& p : points)
    if (out.empty() || norm(sub(p, out.back())) > kMergeMm) out.push_back(p);
  return out;
}

std::string format_vec(const Vec3& v) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "(%g, %g, %g)", v[0], v[1], v[2]);
  return buf;
}

// The smallest rotation turning unit vector a into unit vector b, applied to v.
Vec3 rotate_minimally(const Vec3& v, const Vec3& a, const Vec3& b) {
  Vec3 k = cross(a, b);
  const double s = norm(k), c = dot(a, b);
  // A reversal has no unique smallest rotation; the half turn about v itself (v is perpendicular to a) keeps v.
  if (s < 1e-12) return v;
  k = scale(k, 1.0 / s);
  const Vec3 kv = cross(k, v);
  return add(add(scale(v, c), scale(kv, s)), scale(k, dot(k, v) * (1.0 - c)));
}

}  // namespace

CatmullRomSpline::CatmullRomSpline(const std::vector<Vec3>& input) {
  for (const auto& p : input)
    for (double x : p)
      if (!std::isfinite(x)) throw std::invalid_argument("CatmullRomSpline: non-finite keyframe");
  points_ = merge_duplicates(input);
  const std::size_t n = points_.size();
  if (n < 2) throw std::invalid_argument("CatmullRomSpline: fewer than two distinct keyframes");

  // Phantom points mirror the second and the second-last keyframe through the ends.
  std::vector<Vec3> p(n + 2);
  p[0] = sub(scale(points_[0], 2.0), points_[1]);
  for (std::size_t i = 0; i < n; ++i) p[i + 1] = points_[i];
  p[n + 1] = sub(scale(points_[n - 1], 2.0), points_[n - 2]);
  std::vector<double> t(n + 2, 0.0);
  for (std::size_t i = 1; i < n + 2; ++i) t[i] = t[i - 1] + std::sqrt(norm(sub(p[i], p[i - 1])));

  // Each segment in Hermite form: the centripetal Catmull-Rom tangents for non-uniform knots, scaled to u in [0,1].
  cubics_.reserve(n - 1);
  for (std::size_t i = 1; i + 2 < n + 2; ++i) {
    const Vec3 &a = p[i - 1], &b = p[i], &c = p[i + 1], &d = p[i + 2];
    const double ta = t[i - 1], tb = t[i], tc = t[i + 1], td = t[i + 2];
    const double h = tc - tb;
    Vec3 mb{}, mc{};
    for (int k = 0; k < 3; ++k) {
      mb[k] = h * ((b[k] - a[k]) / (tb - ta) - (c[k] - a[k]) / (tc - ta) + (c[k] - b[k]) / h);
      mc[k] = h * ((c[k] - b[k]) / h - (d[k] - b[k]) / (td - tb) + (d[k] - c[k]) / (td - tc));
    }
    Cubic q;
    for (int k = 0; k < 3; ++k) {
      q.a[k] = b[k];
      q.b[k] = mb[k];
      q.c[k] = -3.0 * b[k] - 2.0 * mb[k] + 3.0 * c[k] - mc[k];
      q.d[k] = 2.0 * b[k] + mb[k] - 2.0 * c[k] + mc[k];
    }
    cubics_.push_back(q);
  }

  table_.reserve(cubics_.size() * kSub + 1);
  double total = 0;
  for (const auto& q : cubics_)
    for (int j = 0; j < kSub; ++j) {
      table_.push_back(total);
      total += sub_length(q, static_cast<double>(j) / kSub, static_cast<double>(j + 1) / kSub);
    }
  table_.push_back(total);
}

Vec3 CatmullRomSpline::eval(const Cubic& q, double u) {
  Vec3 r{};
  for (int k = 0; k < 3; ++k) r[k] = q.a[k] + u * (q.b[k] + u * (q.c[k] + u * q.d[k]));
  return r;
}

Vec3 CatmullRomSpline::deriv(const Cubic& q, double u) {
  Vec3 r{};
  for (int k = 0; k < 3; ++k) r[k] = q.b[k] + u * (2.0 * q.c[k] + u * 3.0 * q.d[k]);
  return r;
}

double CatmullRomSpline::sub_length(const Cubic& q, double u0, double u1) const {
  const double mid = 0.5 * (u0 + u1), half = 0.5 * (u1 - u0);
  double sum = 0;
  for (int i = 0; i < 5; ++i) sum += kGaussW[i] * norm(deriv(q, mid + half * kGaussX[i]));
  return sum * half;
}

void CatmullRomSpline::locate(double s, std::size_t& segment, double& u) const {
  const std::size_t entries = table_.size() - 1;
  s = std::clamp(s, 0.0, length());
  std::size_t idx = static_cast<std::size_t>(std::upper_bound(table_.begin(), table_.end(), s) - table_.begin());
  idx = std::min(idx == 0 ? 0 : idx - 1, entries - 1);
  segment = idx / kSub;
  const Cubic& q = cubics_[segment];
  const double u_lo = static_cast<double>(idx % kSub) / kSub, u_hi = u_lo + 1.0 / kSub;
  const double target = s - table_[idx], span = table_[idx + 1] - table_[idx];
  if (!(span > 0)) {
    u = u_lo;
    return;
  }
  // Newton on the arc length within one sub-interval, kept inside a shrinking bracket so it cannot wander.
  double lo = u_lo, hi = u_hi;
  u = u_lo + (u_hi - u_lo) * std::clamp(target / span, 0.0, 1.0);
  const double tolerance = 1e-12 * std::max(1.0, length());
  for (int it = 0; it < 50; ++it) {
    const double f = sub_length(q, u_lo, u) - target;
    if (std::abs(f) <= tolerance) break;
    if (f > 0) hi = u;
    else lo = u;
    const double speed = norm(deriv(q, u));
    double next = speed > 0 ? u - f / speed : 0.5 * (lo + hi);
    if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
    if (next == u) break;
    u = next;
  }
}

Vec3 CatmullRomSpline::point(double s) const {
  std::size_t seg = 0;
  double u = 0;
  locate(s, seg, u);
  return eval(cubics_[seg], u);
}

Vec3 CatmullRomSpline::tangent(double s) const {
  std::size_t seg = 0;
  double u = 0;
  locate(s, seg, u);
  Vec3 d = deriv(cubics_[seg], u);
  double n = norm(d);
  if (!(n > 0)) {
    // Only at a point of zero speed, which centripetal knots rule out in practice; the chord is the best guess.
    d = sub(points_.back(), points_.front());
    n = norm(d);
  }
  return scale(d, 1.0 / n);
}

std::vector<CameraFrame> make_camera_path(const CatmullRomSpline& spline, const PathOptions& o) {
  if (o.frames < 2) throw UsageError("a camera path needs at least 2 frames");
  if (!(std::isfinite(o.look_ahead_mm) && o.look_ahead_mm >= 0))
    throw UsageError("the look-ahead distance must be a finite number >= 0 mm");
  if (!(o.fov_deg > 0 && o.fov_deg < 179)) throw UsageError("the field of view must be above 0 and below 179 degrees");
  const double length = spline.length(), ahead_mm = o.look_ahead_mm;

  // The point looked at, and the unit view direction, from arc length s.
  auto look = [&](double s, Vec3& look_at) -> Vec3 {
    const Vec3 eye = spline.point(s);
    if (ahead_mm > 0) {
      const double t = s + ahead_mm;
      look_at = t <= length ? spline.point(t) : add(spline.point(length), scale(spline.tangent(length), t - length));
      const Vec3 chord = sub(look_at, eye);
      const double n = norm(chord);
      // A path that comes back to where it was has no usable chord; the tangent still says where it heads.
      if (n > 1e-6 * ahead_mm) return scale(chord, 1.0 / n);
    }
    const Vec3 f = spline.tangent(s);
    look_at = add(eye, scale(f, std::max(ahead_mm, 1.0)));
    return f;
  };

  Vec3 first_look{};
  const Vec3 f0 = look(0.0, first_look);
  auto perpendicular = [&](const Vec3& v) {
    const Vec3 p = sub(v, scale(f0, dot(v, f0)));
    const double n = norm(p), vn = norm(v);
    // Within about half a degree of the view the projection says more about rounding than about intent.
    return (vn > 0 && n > 1e-2 * vn) ? std::optional<Vec3>(scale(p, 1.0 / n)) : std::nullopt;
  };
  std::optional<Vec3> up;
  if (o.up) {
    for (double x : *o.up)
      if (!std::isfinite(x)) throw UsageError("the up vector must be finite");
    if (!(norm(*o.up) > 0)) throw UsageError("the up vector must not be zero");
    up = perpendicular(*o.up);
    if (!up)
      throw UsageError("the up vector " + format_vec(*o.up) + " is parallel to the first view direction " +
                       format_vec(f0) + "; choose another");
  } else {
    up = perpendicular({0, -1, 0});
    if (!up) up = perpendicular({0, 0, 1});
  }

  const std::size_t n = static_cast<std::size_t>(o.frames);
  // Sub-steps keep the transport close to the continuous rotation-minimising frame however few frames are asked.
  const std::size_t steps = std::max<std::size_t>(1, (4096 + n - 2) / (n - 1));
  std::vector<CameraFrame> frames;
  frames.reserve(n);
  Vec3 u = *up, f_prev = f0;
  for (std::size_t i = 0; i < n; ++i) {
    const double s = i + 1 == n ? length : length * static_cast<double>(i) / static_cast<double>(n - 1);
    CameraFrame c;
    c.fov_deg = o.fov_deg;
    Vec3 f = f0;
    c.look_at = first_look;
    if (i > 0) {
      const double s_prev = length * static_cast<double>(i - 1) / static_cast<double>(n - 1);
      for (std::size_t k = 1; k <= steps; ++k) {
        const double sk = k == steps ? s : s_prev + (s - s_prev) * static_cast<double>(k) / static_cast<double>(steps);
        Vec3 la{};
        f = look(sk, la);
        if (k == steps) c.look_at = la;
        u = rotate_minimally(u, f_prev, f);
        // Re-projection stops rounding from accumulating into a tilt over thousands of steps.
        u = sub(u, scale(f, dot(u, f)));
        u = scale(u, 1.0 / norm(u));
        f_prev = f;
      }
    }
    c.eye = spline.point(s);
    c.up = u;
    frames.push_back(c);
  }
  return frames;
}

namespace {

Vec3 number_triple(const nlohmann::json& v, const std::string& path, const std::string& where) {
  if (!v.is_array() || v.size() != 3) throw InputError(path, where + " must be an array of 3 numbers");
  Vec3 out{};
  for (std::size_t i = 0; i < 3; ++i) {
    if (!v[i].is_number()) throw InputError(path, where + " must be an array of 3 numbers");
    out[i] = v[i].get<double>();
    if (!std::isfinite(out[i])) throw InputError(path, where + " must hold finite numbers");
  }
  return out;
}

std::vector<Vec3> slicer_points(const nlohmann::json& doc, const std::string& path) {
  const auto& list = doc.at("markups");
  if (!list.is_array() || list.empty()) throw InputError(path, "\"markups\" must be a non-empty array");
  const auto& m = list[0];
  if (!m.is_object()) throw InputError(path, "markups[0] must be an object");
  const std::string system = json_string(m, "coordinateSystem", path, "markups[0]");
  if (system != "LPS" && system != "RAS")
    throw InputError(path, "markups[0].coordinateSystem must be \"LPS\" or \"RAS\", not \"" + system + "\"");
  if (m.contains("coordinateUnits")) {
    const std::string units = json_string(m, "coordinateUnits", path, "markups[0]");
    if (units != "mm") throw InputError(path, "markups[0].coordinateUnits must be \"mm\", not \"" + units + "\"");
  }
  const auto& cps = json_require(m, "controlPoints", path, "markups[0]");
  if (!cps.is_array()) throw InputError(path, "markups[0].controlPoints must be an array");
  if (cps.size() > kMaxPoints) throw InputError(path, "more than 1000000 control points");
  std::vector<Vec3> out;
  for (std::size_t i = 0; i < cps.size(); ++i) {
    const std::string where = "markups[0].controlPoints[" + std::to_string(i) + "]";
    const auto& cp = cps[i];
    if (!cp.is_object()) throw InputError(path, where + " must be an object");
    if (cp.contains("positionStatus")) {
      const std::string status = json_string(cp, "positionStatus", path, where);
      if (status == "undefined" || status == "preview") continue;
    }
    Vec3 p = number_triple(json_require(cp, "position", path, where), path, where + ".position");
    if (system == "RAS") {
      p[0] = -p[0];
      p[1] = -p[1];
    }
    out.push_back(p);
  }
  return out;
}

std::vector<Vec3> own_points(const nlohmann::json& doc, const std::string& path, const Grid* grid) {
  json_reject_unknown_keys(doc, {"coordinates", "points"}, path, "");
  std::string coords = "world";
  if (doc.contains("coordinates")) coords = json_string(doc, "coordinates", path, "");
  if (coords != "world" && coords != "index")
    throw InputError(path, "coordinates must be \"world\" or \"index\", not \"" + coords + "\"");
  const auto& list = json_require(doc, "points", path);
  if (!list.is_array()) throw InputError(path, "\"points\" must be an array of [x, y, z] points");
  if (list.size() > kMaxPoints) throw InputError(path, "more than 1000000 points");
  if (coords == "index" && !grid)
    throw UsageError(path + ": the points are in index coordinates; give the volume they index (--volume)");
  std::vector<Vec3> out;
  out.reserve(list.size());
  for (std::size_t i = 0; i < list.size(); ++i) {
    const Vec3 p = number_triple(list[i], path, "points[" + std::to_string(i) + "]");
    out.push_back(coords == "index" ? grid->index_to_world(p) : p);
  }
  return out;
}

}  // namespace

std::vector<Vec3> parse_keyframes(const std::string& text, const std::string& path, const Grid* grid) {
  const auto doc = parse_json_text(text, path);
  if (!doc.is_object()) throw InputError(path, "keyframes must be a JSON object");
  const std::vector<Vec3> pts = doc.contains("markups") ? slicer_points(doc, path) : own_points(doc, path, grid);
  if (pts.empty()) throw InputError(path, "no keyframe points");
  for (std::size_t i = 0; i < pts.size(); ++i)
    for (double x : pts[i])
      if (!(std::abs(x) <= kMaxCoordinateMm))
        throw InputError(path, "keyframe point " + std::to_string(i) + " at " + format_vec(pts[i]) +
                                   " mm lies more than 1 km from the origin");
  const std::size_t distinct = merge_duplicates(pts).size();
  if (distinct < 2)
    throw InputError(path, "a path needs at least 2 distinct keyframe points, found " + std::to_string(distinct));
  return pts;
}

std::vector<Vec3> read_keyframes(const std::string& path, const Grid* grid) {
  return parse_keyframes(read_json_file(path).dump(), path, grid);
}

}  // namespace ve
