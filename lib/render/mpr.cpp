#include "render/mpr.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <thread>

#include "core/error.h"
#include "octree/field.h"
#include "core/vec3_ops.h"

namespace ve {

namespace {

using namespace vec3;

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

struct SurfaceOutline {
  bool is_object = false;  // false: the scan itself
  ObjectFieldView object;
  float threshold = 0;
  std::array<uint8_t, 3> color{255, 255, 255};
};

}  // namespace

Vec3 SliceView::world(double x, double y) const { return add(corner, add(scale(right, x), scale(down, y))); }

std::array<double, 2> SliceView::image(const Vec3& w) const {
  const Vec3 d = sub(w, corner);
  return {dot(d, right) / dot(right, right), dot(d, down) / dot(down, down)};
}

SliceView make_slice_view(SlicePlane plane, const Grid& g, const Vec3& eye, int size) {
  if (size < 1) throw std::invalid_argument("make_slice_view: size must be positive");
  // The world bounding box of the scan's voxels (their centres half a voxel out, along the scan's own axes).
  Vec3 lo{1e300, 1e300, 1e300}, hi{-1e300, -1e300, -1e300};
  for (int c = 0; c < 8; ++c) {
    const Vec3 ijk{c & 1 ? static_cast<double>(g.size[0]) - 0.5 : -0.5,
                   c & 2 ? static_cast<double>(g.size[1]) - 0.5 : -0.5,
                   c & 4 ? static_cast<double>(g.size[2]) - 0.5 : -0.5};
    const Vec3 w = g.index_to_world(ijk);
    for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], w[a]), hi[a] = std::max(hi[a], w[a]);
  }
  const double mm = std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]}) / size;
  const Vec3 mid = scale(add(lo, hi), 0.5);
  SliceView v;
  v.plane = plane;
  v.size = size;
  // Image axes (x, y) as world axes with signs; the third is the plane's normal, through the eye.
  int ax = 0, ay = 1;
  double sy = 1;
  switch (plane) {
    case SlicePlane::Axial: ax = 0, ay = 1, sy = 1; break;
    case SlicePlane::Coronal: ax = 0, ay = 2, sy = -1; break;
    case SlicePlane::Sagittal: ax = 1, ay = 2, sy = -1; break;
  }
  v.right = {0, 0, 0};
  v.down = {0, 0, 0};
  v.right[ax] = mm;
  v.down[ay] = sy * mm;
  v.corner = eye;
  v.corner[ax] = mid[ax] - 0.5 * size * mm;
  v.corner[ay] = mid[ay] - sy * 0.5 * size * mm;
  return v;
}

struct MprRenderer::Impl {
  const Volume& scan;
  const Volume* labels;
  MprOptions options;
  std::vector<SurfaceOutline> surfaces;

  // The scan's value and the surfaces' inside bits at one pixel centre's continuous index q; false outside.
  template <class T, class L>
  bool sample_at(const FieldSampler<T, L>& fs, const Vec3& q, float& value, uint32_t& bits) const {
    const auto& n = scan.grid().size;
    int64_t i0[3];
    double t[3];
    for (int a = 0; a < 3; ++a) {
      // A hair of tolerance, so that a plane through the outermost voxel centres is inside.
      if (!(q[a] >= -1e-6 && q[a] <= static_cast<double>(n[a] - 1) + 1e-6)) return false;
      const double c = std::clamp(q[a], 0.0, static_cast<double>(n[a] - 1));
      i0[a] = std::min<int64_t>(static_cast<int64_t>(c), std::max<int64_t>(0, n[a] - 2));
      t[a] = n[a] > 1 ? c - static_cast<double>(i0[a]) : 0.0;
    }
    const int64_t di = n[0] > 1, dj = n[1] > 1, dk = n[2] > 1;
    float w[8];
    for (int c = 0; c < 8; ++c)
      w[c] = static_cast<float>((c & 1 ? t[0] : 1 - t[0]) * (c & 2 ? t[1] : 1 - t[1]) * (c & 4 ? t[2] : 1 - t[2]));
    auto interpolate = [&](const ObjectFieldView* o) {
      float s = 0;
      for (int c = 0; c < 8; ++c)
        s += w[c] * fs.value(o, i0[0] + (c & 1 ? di : 0), i0[1] + (c & 2 ? dj : 0), i0[2] + (c & 4 ? dk : 0));
      return s;
    };
    value = interpolate(nullptr);
    bits = 0;
    // A masked or lifted object is at most its floor, so below its threshold, where no corner carries its label:
    // most pixels skip most objects.
    uint32_t corner_labels[8] = {0, 0, 0, 0, 0, 0, 0, 0};
    if (fs.labels)
      for (int c = 0; c < 8; ++c)
        corner_labels[c] = static_cast<uint32_t>(
            fs.labels[fs.index(i0[0] + (c & 1 ? di : 0), i0[1] + (c & 2 ? dj : 0), i0[2] + (c & 4 ? dk : 0))]);
    for (std::size_t s = 0; s < surfaces.size(); ++s) {
      const SurfaceOutline& o = surfaces[s];
      if (o.is_object && o.object.kind != FieldKind::Volume &&
          std::find(corner_labels, corner_labels + 8, o.object.label) == corner_labels + 8)
        continue;
      const float f = o.is_object ? interpolate(&o.object) : value;
      if (f > o.threshold) bits |= 1u << s;
    }
    return true;
  }

  // Calls body(fs) with a field sampler of the scan's and the labels' own types.
  template <class F>
  void with_sampler(F&& body) const {
    visit_scalars(scan, [&](const auto* s) {
      using T = std::remove_cv_t<std::remove_pointer_t<decltype(s)>>;
      if (!labels) return body(FieldSampler<T, uint8_t>(s, nullptr, scan.grid().size));
      if (labels->type() == ScalarType::UInt16)
        return body(FieldSampler<T, uint16_t>(s, labels->data<uint16_t>(), scan.grid().size));
      return body(FieldSampler<T, uint8_t>(s, labels->data<uint8_t>(), scan.grid().size));
    });
  }

  // Values (NaN outside the scan) and inside bits of every pixel centre of a view.
  void sample_view(const SliceView& view, std::vector<float>& values, std::vector<uint32_t>* bits) const {
    const std::size_t n = static_cast<std::size_t>(view.size) * static_cast<std::size_t>(view.size);
    values.assign(n, kNaN);
    if (bits) bits->assign(n, 0);
    const Grid& g = scan.grid();
    const Vec3 q0 = g.world_to_index(view.world(0.5, 0.5));
    const Vec3 qx = g.world_direction_to_index(view.right), qy = g.world_direction_to_index(view.down);
    with_sampler([&](const auto& fs) {
      for (int y = 0; y < view.size; ++y)
        for (int x = 0; x < view.size; ++x) {
          const Vec3 q = add(q0, add(scale(qx, x), scale(qy, y)));
          float v = 0;
          uint32_t b = 0;
          const std::size_t at = static_cast<std::size_t>(y) * static_cast<std::size_t>(view.size) + x;
          if (!sample_at(fs, q, v, b)) continue;
          values[at] = v;
          if (bits) (*bits)[at] = b;
        }
    });
  }
};

MprRenderer::MprRenderer(const Volume& scan, const Volume* labels, const Octree& octree, const Scene& scene,
                         MprOptions options)
    : impl_(std::make_unique<Impl>(Impl{scan, labels, options, {}})) {
  if (!(options.window.width > 0)) throw UsageError("MPR window width must be positive");
  auto& surfaces = impl_->surfaces;
  surfaces.reserve(scene.surfaces.size());
  for (const Surface& s : scene.surfaces) {
    SurfaceOutline o;
    o.threshold = static_cast<float>(s.threshold);
    for (int c = 0; c < 3; ++c)
      o.color[static_cast<std::size_t>(c)] =
          static_cast<uint8_t>(std::lround(255 * std::clamp(s.color[static_cast<std::size_t>(c)], 0.0f, 1.0f)));
    if (s.object != 0) {
      const ObjectTree* tree = octree.object(s.object);
      // The renderer has refused such a scene already; without the object there is nothing to outline.
      if (!tree || (tree->field.kind != FieldKind::Volume && !labels)) continue;
      o.is_object = true;
      o.object = make_field_view(tree->field);
      o.threshold = std::max(o.threshold, static_cast<float>(tree->field.floor));
    }
    surfaces.push_back(o);
  }
}

MprRenderer::~MprRenderer() = default;

std::vector<float> MprRenderer::sample(const SliceView& view) const {
  std::vector<float> values;
  impl_->sample_view(view, values, nullptr);
  return values;
}

void MprRenderer::draw(const SliceView& view, const CameraFrame& camera, RgbImage& out, int x0, int y0) const {
  if (x0 < 0 || y0 < 0 || x0 + view.size > out.width || y0 + view.size > out.height)
    throw std::invalid_argument("MprRenderer::draw: the panel does not fit the image");
  std::vector<float> values;
  std::vector<uint32_t> bits;
  impl_->sample_view(view, values, impl_->options.outlines ? &bits : nullptr);
  const double lo = impl_->options.window.level - impl_->options.window.width / 2;
  const double gain = 255.0 / impl_->options.window.width;
  const int n = view.size;
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) {
      const float v = values[static_cast<std::size_t>(y) * static_cast<std::size_t>(n) + x];
      const auto grey =
          std::isnan(v) ? uint8_t{0} : static_cast<uint8_t>(std::clamp((v - lo) * gain + 0.5, 0.0, 255.0));
      uint8_t* p = out.at(x0 + x, y0 + y);
      p[0] = p[1] = p[2] = grey;
    }
  // An outline pixel is inside a surface (its field above the threshold) with a 4-neighbour outside it; later
  // surfaces of the scene draw over earlier ones.
  if (!bits.empty())
    for (int y = 1; y + 1 < n; ++y)
      for (int x = 1; x + 1 < n; ++x) {
        const std::size_t at = static_cast<std::size_t>(y) * static_cast<std::size_t>(n) + x;
        const uint32_t b = bits[at];
        const uint32_t edge = b & ~(bits[at - 1] & bits[at + 1] & bits[at - n] & bits[at + n]);
        if (!edge || std::isnan(values[at])) continue;
        for (std::size_t s = impl_->surfaces.size(); s-- > 0;)
          if (edge & (1u << s)) {
            std::copy(impl_->surfaces[s].color.begin(), impl_->surfaces[s].color.end(), out.at(x0 + x, y0 + y));
            break;
          }
      }
  // The eye: a ring around its pixel and the pixel itself; the view direction: a line from it, as long as the
  // direction lies in the plane (a view straight through the plane shows as no line).
  auto plot = [&](double fx, double fy) {
    if (!(fx >= 0 && fy >= 0 && fx < n && fy < n)) return;  // an eye far off the panel, or NaN
    const auto x = static_cast<int>(std::floor(fx)), y = static_cast<int>(std::floor(fy));
    if (x < 0 || y < 0 || x >= n || y >= n) return;
    std::copy(kEyeMarkerColor.begin(), kEyeMarkerColor.end(), out.at(x0 + x, y0 + y));
  };
  const auto [ex, ey] = view.image(camera.eye);
  const double ring = std::max(3.0, n / 90.0);
  const int steps = static_cast<int>(std::ceil(2 * M_PI * ring * 1.5));
  for (int s = 0; s < steps; ++s) {
    const double a = 2 * M_PI * s / steps;
    plot(ex + ring * std::cos(a), ey + ring * std::sin(a));
  }
  plot(ex, ey);
  const Vec3 f = sub(camera.look_at, camera.eye);
  const double fl = std::sqrt(dot(f, f));
  const double dx = dot(f, view.right) / (fl * std::sqrt(dot(view.right, view.right)));
  const double dy = dot(f, view.down) / (fl * std::sqrt(dot(view.down, view.down)));
  const double length = 0.1 * n * std::hypot(dx, dy);
  const double h = std::hypot(dx, dy);
  for (double t = ring; h > 0 && t <= ring + length; t += 0.5) plot(ex + t * dx / h, ey + t * dy / h);
}

void MprRenderer::draw_planes(const CameraFrame& camera, int size, const std::vector<PanelPlacement>& panels,
                              RgbImage& out) const {
  // One thread a panel: they write disjoint pixels, and the frame's renderer is idle meanwhile.
  std::vector<std::thread> workers;
  std::vector<std::exception_ptr> failures(panels.size());
  for (std::size_t p = 0; p < panels.size(); ++p)
    workers.emplace_back([&, p] {
      try {
        const PanelPlacement& at = panels[p];
        draw(make_slice_view(at.plane, impl_->scan.grid(), camera.eye, size), camera, out, at.x, at.y);
      } catch (...) {
        failures[p] = std::current_exception();
      }
    });
  for (auto& w : workers) w.join();
  for (auto& e : failures)
    if (e) std::rethrow_exception(e);
}

RgbImage compose_mpr(const MprRenderer& mpr, const CameraFrame& camera, MprLayout layout, const uint8_t* frame,
                     int w, int h) {
  auto paste_frame = [&](RgbImage& out, int x0, int y0) {
    for (int y = 0; y < h; ++y)
      std::copy(frame + static_cast<std::size_t>(y) * static_cast<std::size_t>(w) * 3,
                frame + static_cast<std::size_t>(y + 1) * static_cast<std::size_t>(w) * 3, out.at(x0, y0 + y));
  };
  using P = SlicePlane;
  switch (layout) {
    case MprLayout::Panels: {
      RgbImage out(3 * h, h);
      mpr.draw_planes(camera, h, {{P::Axial, 0, 0}, {P::Coronal, h, 0}, {P::Sagittal, 2 * h, 0}}, out);
      return out;
    }
    case MprLayout::Beside: {
      RgbImage out(w + 3 * h, h);
      paste_frame(out, 0, 0);
      mpr.draw_planes(camera, h, {{P::Axial, w, 0}, {P::Coronal, w + h, 0}, {P::Sagittal, w + 2 * h, 0}}, out);
      return out;
    }
    case MprLayout::Grid: break;
  }
  // The frame at the top left, the axial panel beside it, the coronal below the frame and the sagittal below the
  // axial; the narrower of the frame and the coronal is centred in its column.
  const int left = std::max(w, h);
  RgbImage out(left + h, 2 * h);
  paste_frame(out, (left - w) / 2, 0);
  mpr.draw_planes(camera, h, {{P::Axial, left, 0}, {P::Coronal, (left - h) / 2, h}, {P::Sagittal, left, h}}, out);
  return out;
}

}  // namespace ve
