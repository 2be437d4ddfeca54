#include "render/renderer.h"

#include <gtest/gtest.h>

#include <signal.h>
#include <time.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <thread>

#include "core/interrupt.h"
#include "core/phantom.h"
#include "io/scene_data.h"
#include "io/volume_io.h"

#include "render/render_testing.h"

namespace ve {
namespace {

using testing::Agreement;
using testing::compare;
using testing::expect_cell_equals_conventional;
using testing::render;
using testing::cube_grid;
using testing::expect_no_nan;
using testing::one_surface;


TEST(Renderer, ExactHitsLieOnTheTrilinearSurface) {
  const Grid g = cube_grid(12, 1.0);
  const AnalyticPhantom p = trilinear_phantom({10, 3, -2, 0.4, 1.5, -0.3, 0.2, 0.05}, g, 25.0);
  const Volume v = sample_phantom(p, g, ScalarType::Float32);
  const Octree t = Octree::build(v, nullptr, {}, 4);
  CameraFrame c;
  c.eye = {-8, 5.5, 20};
  c.look_at = {5.5, 5.5, 5.5};
  c.up = {0, 0, 1};
  c.fov_deg = 50;
  const Scene s = one_surface(p.iso);
  for (Intersection x : {Intersection::Exact, Intersection::Neubauer, Intersection::Linear}) {
    const auto img = render(v, nullptr, t, s, c, Method::Cell, x, 128);
    const PixelCamera cam = make_pixel_camera(c, 128, 128);
    double worst = 0;
    int hits = 0;
    for (int y = 0; y < 128; ++y)
      for (int xx = 0; xx < 128; ++xx) {
        const float d = img.depth[static_cast<std::size_t>(y * 128 + xx)];
        if (!std::isfinite(d)) continue;
        ++hits;
        const Vec3 dir = cam.direction(xx, y);
        const Vec3 hit{c.eye[0] + d * dir[0], c.eye[1] + d * dir[1], c.eye[2] + d * dir[2]};
        worst = std::max(worst, std::abs(p.distance(hit)));  // spacing 1: mm == voxels
      }
    ASSERT_GT(hits, 1000);
    std::printf("trilinear phantom, %s intersection: worst distance of a hit from the surface %.3g voxel\n",
                x == Intersection::Exact ? "exact" : x == Intersection::Neubauer ? "neubauer" : "linear", worst);
    if (x == Intersection::Exact) {
      EXPECT_LT(worst, 1e-3);
    }
  }
}

TEST(Renderer, SphereErrorsOfEachIntersectionMethodAreMeasured) {
  const Grid g = cube_grid(40, 0.8);
  const Vec3 centre{15.6, 15.6, 15.6};
  const AnalyticPhantom p = sphere_phantom(centre, 10.0, 50.0, 800.0);
  const Volume v = sample_phantom(p, g, ScalarType::Int16);
  const Octree t = Octree::build(v, nullptr, {}, 4);
  CameraFrame c;
  c.eye = {15.6, -40, 25};
  c.look_at = centre;
  c.up = {0, 0, 1};
  c.fov_deg = 40;
  for (Intersection x : {Intersection::Exact, Intersection::Neubauer, Intersection::Linear}) {
    const auto img = render(v, nullptr, t, one_surface(0), c, Method::Cell, x, 128);
    const PixelCamera cam = make_pixel_camera(c, 128, 128);
    double worst = 0, sum = 0;
    int hits = 0;
    for (int y = 0; y < 128; ++y)
      for (int xx = 0; xx < 128; ++xx) {
        const float d = img.depth[static_cast<std::size_t>(y * 128 + xx)];
        if (!std::isfinite(d)) continue;
        const Vec3 dir = cam.direction(xx, y);
        const Vec3 hit{c.eye[0] + d * dir[0], c.eye[1] + d * dir[1], c.eye[2] + d * dir[2]};
        const double e = std::abs(p.distance(hit));
        worst = std::max(worst, e);
        sum += e;
        ++hits;
      }
    ASSERT_GT(hits, 2000);
    std::printf("sphere r=10 mm, %s: mean %.4f mm, worst %.4f mm from the true sphere\n",
                x == Intersection::Exact ? "exact" : x == Intersection::Neubauer ? "neubauer" : "linear", sum / hits, worst);
    // The sampled cone profile's trilinear interpolant stays within a small fraction of a voxel of the sphere.
    EXPECT_LT(worst, 0.1);
  }
}

class TubeScene : public ::testing::Test {
 protected:
  void SetUp() override {
    g_ = cube_grid(48, 1.0);
    const auto line = bifurcation_centre_line({0, 0, 0}, {47, 47, 47});
    p_ = airway_phantom(line, 6.0, 2.5);
    v_ = sample_phantom(p_, g_, ScalarType::Int16);
    t_ = Octree::build(v_, nullptr, {}, 4);
  }
  // Inside the tube's grid or around it, looking at its middle.
  static CameraFrame random_camera(std::mt19937& rng, bool inside) {
    std::uniform_real_distribution<double> u(0, 1);
    CameraFrame c;
    if (inside) {
      c.eye = {u(rng) * 47, u(rng) * 47, u(rng) * 47};
    } else {
      c.eye = {-30 + 100 * u(rng), -30 + 100 * u(rng), -30 + 100 * u(rng)};
    }
    c.look_at = {10 + 27 * u(rng), 10 + 27 * u(rng), 10 + 27 * u(rng)};
    c.up = {u(rng) - 0.5, u(rng) - 0.5, 1};
    c.fov_deg = 30 + 60 * u(rng);
    return c;
  }
  Grid g_;
  AnalyticPhantom p_;
  Volume v_;
  Octree t_;
};

TEST_F(TubeScene, CameraInsideAMacroCell) {
  CameraFrame c;
  c.eye = {23.5, 23.3, 38.2};
  c.look_at = {23.5, 23.5, 10};
  c.up = {0, 1, 0};
  expect_cell_equals_conventional(v_, nullptr, t_, one_surface(-500), c, 96, "eye inside a macro-cell");
}

TEST_F(TubeScene, EyeExactlyOnCellAndMacroCellBoundaries) {
  for (const Vec3& eye : {Vec3{24, 24, 40}, Vec3{24, 23, 36}, Vec3{20, 24, 32}}) {
    CameraFrame c;
    c.eye = eye;
    c.look_at = {eye[0] + 0.3, eye[1] - 0.2, 10};
    c.up = {0, 1, 0};
    expect_cell_equals_conventional(v_, nullptr, t_, one_surface(-500), c, 96, "eye on a boundary");
  }
}

TEST_F(TubeScene, AxisParallelRays) {
  // An odd image size puts the centre pixel's ray, and the middle row and column, exactly on the axes' planes.
  CameraFrame c;
  c.eye = {24, 24, 40};
  c.look_at = {24, 24, 0};
  c.up = {0, 1, 0};
  expect_cell_equals_conventional(v_, nullptr, t_, one_surface(-500), c, 97, "axis-parallel view");
  c.eye = {-10, 24, 24};
  c.look_at = {50, 24, 24};
  c.up = {0, 0, 1};
  expect_cell_equals_conventional(v_, nullptr, t_, one_surface(-500), c, 97, "axis-parallel view from outside");
}

TEST_F(TubeScene, RandomCamerasInsideAndOutside) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0, 1);
  for (int i = 0; i < 12; ++i) {
    const CameraFrame c = random_camera(rng, i % 2 == 1);
    expect_cell_equals_conventional(v_, nullptr, t_, one_surface(-900 + 800 * u(rng)), c, 64, "random camera");
  }
}

// Semi-transparent surfaces in front of an opaque one: once a transparent surface is composited at every pixel of a
// tile or of a macro-cell's projection, its cells leave the traversal; what shows behind must not change.
TEST_F(TubeScene, SemiTransparentSurfacesInFrontOfAnOpaqueOne) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(0, 1);
  for (int i = 0; i < 8; ++i) {
    const CameraFrame c = random_camera(rng, i % 2 == 1);
    Scene s = one_surface(-800 + 200 * u(rng), 0, 0.3f);
    for (const Scene& more : {one_surface(-500 + 100 * u(rng), 0, 0.5f), one_surface(-200 + 150 * u(rng))})
      s.surfaces.push_back(more.surfaces[0]);
    expect_cell_equals_conventional(v_, nullptr, t_, s, c, 64, "three surfaces, two semi-transparent");
  }
}

// The same on random cameras around the tube phantom, where grazing views of its wall leave holes: with 16-pixel
// tiles, with one 96-pixel tile (rows of two bit words, a word boundary inside the image), and under the paper's
// first-blank rule, which stops lines before their first hit and so recovers whole macro-cells.
TEST_F(TubeScene, EarlyScanLineTerminationHolesAreRecovered) {
  struct Setting {
    int tile;
    bool after_hit;
  };
  for (const Setting setting : {Setting{16, true}, Setting{96, true}, Setting{96, false}}) {
    std::mt19937 rng(11);
    std::uniform_real_distribution<double> u(0, 1);
    int64_t total = 0, wrong_recovered = 0, wrong_unrecovered = 0, holes_filled = 0;
    auto render_tiled = [&](const Scene& s, const CameraFrame& c, const RenderOptions& o, FrameStats* st) {
      return render(v_, nullptr, t_, s, c, Method::Cell, Intersection::Exact, 96, st, o, setting.tile);
    };
    for (int i = 0; i < 40; ++i) {
      CameraFrame c;
      c.eye = i % 2 ? Vec3{u(rng) * 47, u(rng) * 47, u(rng) * 47}
                    : Vec3{-30 + 100 * u(rng), -30 + 100 * u(rng), -30 + 100 * u(rng)};
      c.look_at = {10 + 27 * u(rng), 10 + 27 * u(rng), 10 + 27 * u(rng)};
      c.up = {u(rng) - 0.5, u(rng) - 0.5, 1};
      c.fov_deg = 30 + 60 * u(rng);
      const Scene s = one_surface(-900 + 800 * u(rng));
      RenderOptions o;
      o.est_after_hit = setting.after_hit;
      const auto off = render_tiled(s, c, o, nullptr);
      o.est = true;
      o.hole_fill = true;
      FrameStats st;
      const auto est = render_tiled(s, c, o, &st);
      o.hole_fill = false;
      const auto bare = render_tiled(s, c, o, nullptr);
      const Agreement a = compare(est, off, 1e-4, 1), b = compare(bare, off, 1e-4, 1);
      total += a.pixels;
      wrong_recovered += std::max(a.depth_mismatch, a.id_mismatch);
      wrong_unrecovered += std::max(b.depth_mismatch, b.id_mismatch);
      holes_filled += st.holes_filled;
      EXPECT_GE(st.holes_detected, st.holes_filled);
    }
    std::printf("tube, 40 random cameras, %d-pixel tiles, %s rule: wrong pixels %lld without recovery, %lld with "
                "(%lld holes filled) of %lld\n",
                setting.tile, setting.after_hit ? "after-hit" : "first-blank", static_cast<long long>(wrong_unrecovered),
                static_cast<long long>(wrong_recovered), static_cast<long long>(holes_filled),
                static_cast<long long>(total));
    EXPECT_GT(wrong_unrecovered, 0) << "no camera made EST fail: the test shows nothing";
    EXPECT_GT(holes_filled, 0);
    EXPECT_LT(wrong_recovered * 10, wrong_unrecovered);
  }
}

// Local rays one at a time (the paper's setting, --packets off) against packets of eight, with EST and without.
// Without EST the same pixels are cast. With EST a line in packets learns its pixels' outcomes a packet at a time,
// so it stops at the same pixel or later, never earlier: the packets cast at least the rays cast one at a time (the
// paper's line-by-line scan), at most those EST off casts, and with recovery every pixel must agree either way.
TEST_F(TubeScene, OneRayAtATimeEqualsPackets) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(0, 1);
  int64_t rays = 0;
  for (int i = 0; i < 16; ++i) {
    const CameraFrame c = random_camera(rng, i % 2 == 1);
    const Scene s = one_surface(-900 + 800 * u(rng));
    double rays_off = 0;
    for (const bool est : {false, true}) {
      RenderOptions o;
      o.est = o.hole_fill = est;
      FrameStats in_packets, one_by_one;
      const auto a = render(v_, nullptr, t_, s, c, Method::Cell, Intersection::Exact, 64, &in_packets, o);
      o.packets = false;
      const auto b = render(v_, nullptr, t_, s, c, Method::Cell, Intersection::Exact, 64, &one_by_one, o);
      const Agreement d = compare(a, b, 1e-4, 1);
      EXPECT_EQ(d.depth_mismatch, 0) << "camera " << i << (est ? " with EST" : "");
      EXPECT_EQ(d.id_mismatch, 0) << "camera " << i << (est ? " with EST" : "");
      if (!est) {
        rays_off = one_by_one.local_rays_per_pixel;
        EXPECT_EQ(in_packets.local_rays_per_pixel, one_by_one.local_rays_per_pixel) << "camera " << i;
        EXPECT_EQ(in_packets.holes_detected, 0) << "camera " << i;
      } else {
        EXPECT_GE(in_packets.local_rays_per_pixel, one_by_one.local_rays_per_pixel) << "camera " << i;
        EXPECT_LE(in_packets.local_rays_per_pixel, rays_off) << "camera " << i;
        EXPECT_LE(one_by_one.local_rays_per_pixel, rays_off) << "camera " << i;
      }
      // Eight lanes a packet at most; the scalar path traces none.
      EXPECT_GE(in_packets.ray_packets * 8, in_packets.local_rays) << "camera " << i;
      EXPECT_EQ(one_by_one.ray_packets, 0) << "camera " << i;
      rays += static_cast<int64_t>(in_packets.local_rays_per_pixel * 64 * 64);
    }
  }
  EXPECT_GT(rays, 16 * 64 * 64) << "the cameras saw too little of the tube to compare";
}

// The pixels-per-surface-cell gate decides which macro-cells use EST: a gate no macro-cell passes must render
// exactly what EST off renders, with the same rays and no holes; opening EST to every macro-cell (gate 0) must cast
// no more rays in all than the default gate, since each macro-cell it adds casts a subset of its pixels.
TEST_F(TubeScene, EstGateChoosesTheMacroCellsThatUseEst) {
  std::mt19937 rng(23);
  std::uniform_real_distribution<double> u(0, 1);
  double rays_default = 0, rays_everywhere = 0;
  for (int i = 0; i < 12; ++i) {
    const CameraFrame c = random_camera(rng, i % 2 == 1);
    const Scene s = one_surface(-900 + 800 * u(rng));
    RenderOptions o;
    FrameStats off, closed, everywhere, by_default;
    const auto a = render(v_, nullptr, t_, s, c, Method::Cell, Intersection::Exact, 64, &off, o);
    o.est = o.hole_fill = true;
    o.est_min_pixels_per_cell = 1e9;
    const auto b = render(v_, nullptr, t_, s, c, Method::Cell, Intersection::Exact, 64, &closed, o);
    const Agreement d = compare(a, b, 0, 0);
    EXPECT_EQ(d.depth_mismatch, 0) << "camera " << i;
    EXPECT_EQ(d.id_mismatch, 0) << "camera " << i;
    EXPECT_EQ(off.local_rays_per_pixel, closed.local_rays_per_pixel) << "camera " << i;
    EXPECT_EQ(closed.holes_detected, 0) << "camera " << i;
    o.est_min_pixels_per_cell = RenderOptions{}.est_min_pixels_per_cell;
    render(v_, nullptr, t_, s, c, Method::Cell, Intersection::Exact, 64, &by_default, o);
    o.est_min_pixels_per_cell = 0;
    render(v_, nullptr, t_, s, c, Method::Cell, Intersection::Exact, 64, &everywhere, o);
    rays_default += by_default.local_rays_per_pixel;
    rays_everywhere += everywhere.local_rays_per_pixel;
  }
  EXPECT_LE(rays_everywhere, rays_default);
  EXPECT_GT(rays_default, 0);
}

// World geometry end to end: a sphere sampled on an oblique, anisotropic grid whose direction matrix flips an axis
// (as a scan stored feet first is), seen by a world-coordinate camera. Every pixel's depth must be the analytic
// distance along the contract's pixel ray to the sphere in millimetres, whatever the index-to-world mapping: a
// transposed direction, a spacing applied twice or a lost flip moves the hits by millimetres.
TEST(Renderer, ObliqueAnisotropicFlippedGridKeepsWorldDistances) {
  Grid g;
  g.size = {40, 36, 20};
  g.spacing = {0.8, 0.9, 2.0};
  g.origin = {-10, 5, 20};
  const double a = 0.5, b = 0.3;  // rotations about z and x; the third column negated
  const Mat3 rz{std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a), 0, 0, 0, 1};
  const Mat3 rx{1, 0, 0, 0, std::cos(b), -std::sin(b), 0, std::sin(b), std::cos(b)};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      double sum = 0;
      for (int k = 0; k < 3; ++k) sum += rz[3 * i + k] * rx[3 * k + j];
      g.direction[3 * i + j] = j == 2 ? -sum : sum;
    }
  const Vec3 centre = g.index_to_world({19.5, 17.5, 9.5});
  const double radius = 8.0;
  const Volume v = sample_phantom(sphere_phantom(centre, radius, 50.0, 800.0), g, ScalarType::Int16);
  const Octree t = Octree::build(v, nullptr, {}, 4);
  CameraFrame c;
  c.eye = {centre[0] + 21, centre[1] - 17, centre[2] + 13};
  c.look_at = centre;
  c.up = {0.2, 0.1, 1};
  c.fov_deg = 50;
  const int size = 64;
  // The contract's pixel rays, computed here rather than taken from camera.h.
  auto unit = [](Vec3 w) {
    const double l = std::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
    return Vec3{w[0] / l, w[1] / l, w[2] / l};
  };
  auto cross = [](const Vec3& p, const Vec3& q) {
    return Vec3{p[1] * q[2] - p[2] * q[1], p[2] * q[0] - p[0] * q[2], p[0] * q[1] - p[1] * q[0]};
  };
  const Vec3 fw = unit({c.look_at[0] - c.eye[0], c.look_at[1] - c.eye[1], c.look_at[2] - c.eye[2]});
  const Vec3 rw = unit(cross(fw, c.up)), uw = cross(rw, fw);
  const double th = std::tan(c.fov_deg * std::acos(-1.0) / 360.0);
  auto pixel_direction = [&](int x, int y) {
    const double px = (2.0 * (x + 0.5) / size - 1.0) * th, py = (1.0 - 2.0 * (y + 0.5) / size) * th;
    return unit({fw[0] + px * rw[0] + py * uw[0], fw[1] + px * rw[1] + py * uw[1], fw[2] + px * rw[2] + py * uw[2]});
  };
  // Without the specular term a pixel's grey is ambient + diffuse |n . d| with the sphere's radial world normal n:
  // a normal taken in index space, or mapped by the direction without the spacing, is off by up to 30 degrees here.
  Scene scene = one_surface(0);
  scene.light.specular = 0;
  for (const Method m : {Method::Cell, Method::Conventional}) {
    const auto img = render(v, nullptr, t, scene, c, m, Intersection::Exact, size);
    int checked = 0, worst_grey = 0;
    double worst = 0;
    for (int y = 0; y < size; ++y)
      for (int x = 0; x < size; ++x) {
        const Vec3 d = pixel_direction(x, y);
        Vec3 oc;
        for (int k = 0; k < 3; ++k) oc[k] = c.eye[k] - centre[k];
        const double bq = oc[0] * d[0] + oc[1] * d[1] + oc[2] * d[2];
        const double miss2 = oc[0] * oc[0] + oc[1] * oc[1] + oc[2] * oc[2] - bq * bq;  // squared ray-centre distance
        const float depth = img.depth[static_cast<std::size_t>(y * size + x)];
        // Rays within half a millimetre of the silhouette may go either way: sampling rounds the rim.
        if (miss2 > (radius + 0.5) * (radius + 0.5)) {
          EXPECT_FALSE(std::isfinite(depth)) << "pixel " << x << ", " << y << " should miss";
        } else if (miss2 < (radius - 0.5) * (radius - 0.5)) {
          ASSERT_TRUE(std::isfinite(depth)) << "pixel " << x << ", " << y << " should hit";
          // The hit point's distance from the sphere, and its depth against the front root of the ray-sphere
          // quadratic (it is the front one: the eye is outside).
          Vec3 hit;
          for (int k = 0; k < 3; ++k) hit[k] = oc[k] + depth * d[k];
          const double off_surface = std::abs(std::sqrt(hit[0] * hit[0] + hit[1] * hit[1] + hit[2] * hit[2]) - radius);
          worst = std::max(worst, off_surface);
          const double expected = -bq - std::sqrt(radius * radius - miss2);
          EXPECT_NEAR(depth, expected, 3 * 0.1 * radius / std::sqrt(radius * radius - miss2));
          const double ndl = std::abs(hit[0] * d[0] + hit[1] * d[1] + hit[2] * d[2]) / radius;
          const int grey = static_cast<int>(std::lround(
              255 * std::min(1.0, double(scene.light.ambient) + double(scene.light.diffuse) * ndl)));
          worst_grey = std::max(worst_grey, std::abs(int(img.rgb[3 * static_cast<std::size_t>(y * size + x)]) - grey));
          ++checked;
        }
      }
    EXPECT_GT(checked, size * size / 8);
    // The cone profile's trilinear interpolant stays within h^2 / 8R (0.06 mm across the 2 mm slices) of the sphere.
    EXPECT_LT(worst, 0.1) << (m == Method::Cell ? "cell" : "conventional");
    // Central differences of the sampled cone across 2 mm slices tilt the normal by a degree or two.
    EXPECT_LE(worst_grey, 6) << (m == Method::Cell ? "cell" : "conventional");
    std::printf("%s: hits at most %.4f mm off the sphere, grey at most %d levels off, over %d pixels\n",
                m == Method::Cell ? "cell" : "conventional", worst, worst_grey, checked);
  }
}

TEST(Renderer, CameraInsideAnOpaqueObjectSeesItsInsideWall) {
  const Grid g = cube_grid(40, 1.0);
  const Vec3 centre{19.5, 19.5, 19.5};
  const AnalyticPhantom p = sphere_phantom(centre, 9.0, 50.0, 800.0);
  const Volume v = sample_phantom(p, g, ScalarType::Int16);
  const Octree t = Octree::build(v, nullptr, {}, 4);
  CameraFrame c;
  c.eye = {19.3, 19.6, 19.45};
  c.look_at = {19.3, 30, 19.45};
  c.up = {0, 0, 1};
  const auto img = render(v, nullptr, t, one_surface(0), c, Method::Cell, Intersection::Exact, 64);
  for (float d : img.depth) {
    ASSERT_TRUE(std::isfinite(d));
    EXPECT_NEAR(d, 9.0, 0.35);  // the eye is within 0.25 mm of the centre
  }
  expect_cell_equals_conventional(v, nullptr, t, one_surface(0), c, 64, "inside an opaque sphere");
}

double process_cpu_seconds() {
  timespec ts{};
  ::clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// The body of the death test below, in the child process: renders a frame whole, then again while another thread
// sends SIGTERM half-way through the frame's CPU time. Exits 3 when render() threw Interrupted with some of the
// frame's tiles finished, exactly as in the whole frame, and the others never started.
[[noreturn]] void render_and_signal_mid_frame(const Volume& v, const Octree& t, const CameraFrame& c, Method m) {
  install_interrupt_handlers();
  RenderOptions o;
  o.method = m;
  o.threads = 2;
  o.tile_size = 16;
  // A frame big enough to cost at least 0.2 s of CPU (more under the sanitizers), so that half of it is far longer
  // than the 0.2 ms the signaller sleeps between looks at the clock. Timed on its second run: the first allocates
  // and clears the renderer's and the images' buffers, which the interrupted run below finds ready.
  Renderer r(v, nullptr, t, one_surface(0), o);
  int size = 128;
  double cost = 0;
  FrameImages whole, img;
  while (true) {
    whole.width = whole.height = size;
    r.render(c, whole);
    const double c0 = process_cpu_seconds();
    r.render(c, whole);
    cost = process_cpu_seconds() - c0;
    if (cost >= 0.2 || size >= 4096) break;
    size *= 2;
  }
  const std::size_t pixels = static_cast<std::size_t>(size) * static_cast<std::size_t>(size);
  img.width = img.height = size;
  r.render(c, img);
  // A tile that starts is cleared first (ids to kNoObject) and then filled in: one that never started keeps this.
  constexpr uint16_t kUntouched = 12345;
  img.ids.assign(pixels, kUntouched);
  std::atomic<bool> started{false};
  // Process CPU time, not wall time: on a busy machine the frame's threads may wait, but they cannot work without
  // the clock advancing, so the signal comes after about half of the frame's work whatever the load.
  std::thread signaller([&] {
    while (!started.load()) std::this_thread::yield();
    const double c0 = process_cpu_seconds();
    while (process_cpu_seconds() - c0 < cost / 2) std::this_thread::sleep_for(std::chrono::microseconds(200));
    ::kill(::getpid(), SIGTERM);
  });
  bool thrown = false;
  started = true;
  try {
    r.render(c, img);
  } catch (const Interrupted&) {
    thrown = true;
  }
  signaller.join();
  std::size_t done = 0, differ = 0;
  for (std::size_t i = 0; i < pixels; ++i) {
    if (img.ids[i] == kUntouched) continue;
    ++done;
    const bool same_depth = img.depth[i] == whole.depth[i] || (std::isinf(img.depth[i]) && std::isinf(whole.depth[i]));
    differ += !same_depth || img.ids[i] != whole.ids[i] || img.rgb[3 * i] != whole.rgb[3 * i];
  }
  std::fprintf(stderr, "%dx%d frame of %.3f s CPU: thrown %d, %zu of %zu pixels finished, %zu differ\n", size, size,
               cost, thrown ? 1 : 0, done, pixels, differ);
  if (!thrown) std::exit(4);                    // the frame ran to its end
  if (done == 0 || done == pixels) std::exit(5);  // not mid-frame
  if (done % (16 * 16) != 0 || differ != 0) std::exit(6);  // a tile cut short, or finished wrongly
  std::fprintf(stderr, "interrupted mid-frame\n");
  std::exit(3);
}

// A signal that arrives from another thread while a frame is being rendered ends the frame at the next tile (an
// 8192 x 8192 frame takes seconds): render throws Interrupted instead of finishing, the tiles finished by then are
// those of the whole frame, and the rest were never started. Run in a child process, as the signal flag is global
// and stays set.
TEST(RendererDeathTest, ASignalFromAnotherThreadEndsTheFrameBeingRendered) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  const Grid g = cube_grid(24, 1.0);
  const Volume v = sample_phantom(sphere_phantom({11.5, 11.5, 11.5}, 6.0, 50.0, 800.0), g, ScalarType::Int16);
  const Octree t = Octree::build(v, nullptr, {}, 4);
  CameraFrame c;
  c.eye = {11.5, -2, 11.5};  // close: the sphere fills most of the frame, so that every tile has work
  c.look_at = {11.5, 11.5, 11.5};
  c.up = {0, 0, 1};
  for (const Method m : {Method::Cell, Method::Conventional}) {
    SCOPED_TRACE(m == Method::Cell ? "cell" : "conventional");
    EXPECT_EXIT(render_and_signal_mid_frame(v, t, c, m), ::testing::ExitedWithCode(3), "interrupted mid-frame");
  }
}

TEST(Renderer, ThresholdChangeNeedsNoRebuild) {
  const Grid g = cube_grid(32, 1.0);
  const auto line = bifurcation_centre_line({0, 0, 0}, {31, 31, 31});
  const Volume v = sample_phantom(airway_phantom(line, 4.0, 2.0), g, ScalarType::Int16);
  const Octree t = Octree::build(v, nullptr, {}, 4);
  CameraFrame c;
  c.eye = {15.5, 15.5, 28};
  c.look_at = {15.5, 15.5, 0};
  c.up = {0, 1, 0};
  RenderOptions o;
  o.threads = 1;
  Renderer r(v, nullptr, t, one_surface(-500), o);
  FrameImages first, second;
  first.width = first.height = second.width = second.height = 64;
  r.render(c, first);
  r.set_scene(one_surface(-200));
  r.render(c, second);
  const auto want = render(v, nullptr, t, one_surface(-200), c, Method::Conventional, Intersection::Exact, 64);
  const Agreement a = compare(second, want, 1e-4, 1);
  EXPECT_EQ(a.depth_mismatch, 0);
  EXPECT_EQ(a.color_mismatch, 0);
  EXPECT_GT(compare(first, second, 1e-4, 1).depth_mismatch, 100) << "the new threshold changed nothing";
}

}  // namespace
}  // namespace ve
