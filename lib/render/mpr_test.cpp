#include "render/mpr.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace {

// A cube of n^3 voxels of 1 mm with random values: n pixels a panel put the pixel centres on the voxel centres.
struct RandomScan {
  static constexpr int n = 24;
  ve::Volume scan;
  ve::Octree octree;
  ve::Scene scene;
  explicit RandomScan(const ve::Mat3& direction = {1, 0, 0, 0, 1, 0, 0, 0, 1}) {
    ve::Grid g;
    g.size = {n, n, n};
    g.origin = {-10, 4, 30};
    g.direction = direction;
    scan = ve::Volume(g, ve::ScalarType::Int16);
    std::mt19937 rng(5);
    for (int64_t v = 0; v < g.voxel_count(); ++v) scan.set_value(v, static_cast<double>(rng() % 2000) - 1000);
    octree = ve::Octree::build(scan, nullptr, {}, 4);
    scene.surfaces.push_back({});
    scene.surfaces[0].threshold = 5000;  // no outline: the grey values alone
  }
};

// Each panel pixel against the voxel its centre lands on, found by direct lookup in index space: the planes are
// in world orientation (radiological: the patient's right on the image's left), whatever the scan's axes.
TEST(Mpr, SlicesMatchDirectVoxelLookup) {
  for (const ve::Mat3& dir : {ve::Mat3{1, 0, 0, 0, 1, 0, 0, 0, 1}, ve::Mat3{-1, 0, 0, 0, -1, 0, 0, 0, 1},
                             ve::Mat3{0, 1, 0, 0, 0, -1, 1, 0, 0}}) {
    const RandomScan s(dir);
    const ve::MprRenderer mpr(s.scan, nullptr, s.octree, s.scene, {});
    const ve::Grid& g = s.scan.grid();
    const ve::Vec3 eye = g.index_to_world({7, 15, 11});
    for (const auto plane : {ve::SlicePlane::Axial, ve::SlicePlane::Coronal, ve::SlicePlane::Sagittal}) {
      const ve::SliceView view = ve::make_slice_view(plane, g, eye, RandomScan::n);
      const std::vector<float> v = mpr.sample(view);
      for (int y = 0; y < view.size; ++y)
        for (int x = 0; x < view.size; ++x) {
          // The world point by hand: LPS axes as the radiological convention puts them on the image.
          const double u = x + 0.5 - RandomScan::n / 2.0, w = y + 0.5 - RandomScan::n / 2.0;
          ve::Vec3 p = eye;
          const ve::Vec3 mid = g.index_to_world({11.5, 11.5, 11.5});  // the centre of the scan's box
          if (plane == ve::SlicePlane::Axial) p[0] = mid[0] + u, p[1] = mid[1] + w;      // right: +x, down: +y
          if (plane == ve::SlicePlane::Coronal) p[0] = mid[0] + u, p[2] = mid[2] - w;    // right: +x, down: -z
          if (plane == ve::SlicePlane::Sagittal) p[1] = mid[1] + u, p[2] = mid[2] - w;   // right: +y, down: -z
          const ve::Vec3 q = g.world_to_index(p);
          const auto i = std::llround(q[0]), j = std::llround(q[1]), k = std::llround(q[2]);
          ASSERT_NEAR(q[0], static_cast<double>(i), 1e-6);
          ASSERT_NEAR(q[1], static_cast<double>(j), 1e-6);
          ASSERT_NEAR(q[2], static_cast<double>(k), 1e-6);
          EXPECT_NEAR(v[static_cast<std::size_t>(y * view.size + x)], s.scan.value(i, j, k), 1e-3)
              << "plane " << static_cast<int>(plane) << " pixel " << x << "," << y;
        }
    }
  }
}

// Between voxel centres the slice is the scan's trilinear interpolant, and outside the scan it is NaN.
TEST(Mpr, SlicesInterpolateBetweenVoxelsAndEndAtTheScan) {
  const RandomScan s;
  const ve::MprRenderer mpr(s.scan, nullptr, s.octree, s.scene, {});
  const ve::Grid& g = s.scan.grid();
  const ve::Vec3 eye = g.index_to_world({7.25, 15.5, 11.75});
  const ve::SliceView view = ve::make_slice_view(ve::SlicePlane::Axial, g, eye, 2 * RandomScan::n + 8);
  const std::vector<float> v = mpr.sample(view);
  int inside = 0;
  for (int y = 0; y < view.size; ++y)
    for (int x = 0; x < view.size; ++x) {
      const ve::Vec3 q = g.world_to_index(view.world(x + 0.5, y + 0.5));
      const float got = v[static_cast<std::size_t>(y * view.size + x)];
      if (q[0] < 0 || q[1] < 0 || q[0] > 23 || q[1] > 23) {
        EXPECT_TRUE(std::isnan(got));
        continue;
      }
      ++inside;
      double want = 0;
      const auto i0 = std::min<int64_t>(static_cast<int64_t>(q[0]), 22), j0 = std::min<int64_t>(static_cast<int64_t>(q[1]), 22);
      const double a = q[0] - i0, b = q[1] - j0, c = q[2] - 11;
      for (int d = 0; d < 8; ++d)
        want += (d & 1 ? a : 1 - a) * (d & 2 ? b : 1 - b) * (d & 4 ? c : 1 - c) *
                s.scan.value(i0 + (d & 1), j0 + (d >> 1 & 1), 11 + (d >> 2));
      EXPECT_NEAR(got, want, 1e-2);
    }
  EXPECT_GT(inside, 1000);
}

// The eye marker is centred on the eye's pixel in all three panels.
TEST(Mpr, EyeMarkerLandsAtTheEyesPixel) {
  const RandomScan s;
  ve::MprOptions opt;
  opt.window = {-5000, 100};  // every voxel black: only the marker is coloured
  const ve::MprRenderer mpr(s.scan, nullptr, s.octree, s.scene, opt);
  const ve::Grid& g = s.scan.grid();
  ve::CameraFrame cam;
  cam.eye = g.index_to_world({5.3, 16.7, 9.1});
  const int size = 200;
  for (const auto plane : {ve::SlicePlane::Axial, ve::SlicePlane::Coronal, ve::SlicePlane::Sagittal}) {
    // Looking straight through the plane: no direction line, so the marker is a ring around the eye.
    const ve::Vec3 normal = plane == ve::SlicePlane::Axial ? ve::Vec3{0, 0, 1}
                            : plane == ve::SlicePlane::Coronal ? ve::Vec3{0, 1, 0} : ve::Vec3{1, 0, 0};
    cam.look_at = {cam.eye[0] + normal[0], cam.eye[1] + normal[1], cam.eye[2] + normal[2]};
    const ve::SliceView view = ve::make_slice_view(plane, g, cam.eye, size);
    ve::RgbImage img(size, size);
    mpr.draw(view, cam, img, 0, 0);
    double sx = 0, sy = 0;
    int count = 0;
    for (int y = 0; y < size; ++y)
      for (int x = 0; x < size; ++x)
        if (img.at(x, y)[0] == ve::kEyeMarkerColor[0] && img.at(x, y)[2] == ve::kEyeMarkerColor[2])
          sx += x + 0.5, sy += y + 0.5, ++count;
    ASSERT_GT(count, 8);
    // By hand: 24 mm across 200 pixels, the box centred; the eye's offsets from the box's centre.
    const double mm = 24.0 / size;
    const ve::Vec3 mid = g.index_to_world({11.5, 11.5, 11.5});
    double ex = 0, ey = 0;
    if (plane == ve::SlicePlane::Axial) ex = (cam.eye[0] - mid[0]) / mm, ey = (cam.eye[1] - mid[1]) / mm;
    if (plane == ve::SlicePlane::Coronal) ex = (cam.eye[0] - mid[0]) / mm, ey = -(cam.eye[2] - mid[2]) / mm;
    if (plane == ve::SlicePlane::Sagittal) ex = (cam.eye[1] - mid[1]) / mm, ey = -(cam.eye[2] - mid[2]) / mm;
    EXPECT_NEAR(sx / count, size / 2.0 + ex, 0.75);
    EXPECT_NEAR(sy / count, size / 2.0 + ey, 0.75);
    EXPECT_EQ(img.at(static_cast<int>(size / 2.0 + ex), static_cast<int>(size / 2.0 + ey))[1],
              ve::kEyeMarkerColor[1]);
  }
}

// A labelled sphere's outline: drawn in its scene colour on the circle where the plane cuts it, and nowhere else.
TEST(Mpr, OutlinesTheScenesObjectsInTheirColours) {
  ve::Grid g;
  g.size = {40, 40, 40};
  ve::Volume scan(g, ve::ScalarType::Int16), labels(g, ve::ScalarType::UInt8);
  const ve::Vec3 c{20, 19, 21};
  const double r = 9;
  for (int64_t k = 0; k < 40; ++k)
    for (int64_t j = 0; j < 40; ++j)
      for (int64_t i = 0; i < 40; ++i) {
        const double d = std::sqrt((i - c[0]) * (i - c[0]) + (j - c[1]) * (j - c[1]) + (k - c[2]) * (k - c[2]));
        scan.set_value(g.linear_index(i, j, k), d < r ? 200 : -100);
        labels.set_value(g.linear_index(i, j, k), d < r + 1 ? 1 : 0);
      }
  const ve::Octree octree = ve::Octree::build(scan, &labels, {}, 4);
  ve::Scene scene;
  scene.surfaces.push_back({"sphere", 1, 50, {0, 1, 0}, 1, {}});
  const ve::MprRenderer mpr(scan, &labels, octree, scene, {});
  ve::CameraFrame cam;
  cam.eye = {20, 19, 24};  // 3 mm above the centre: the axial cut is a circle of radius sqrt(81 - 9)
  cam.look_at = {20, 19, 25};
  const int size = 160;
  ve::RgbImage img(size, size);
  const ve::SliceView view = ve::make_slice_view(ve::SlicePlane::Axial, g, cam.eye, size);
  mpr.draw(view, cam, img, 0, 0);
  const double cut = std::sqrt(r * r - 9.0), mm = 40.0 / size;
  int outline = 0;
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x) {
      const uint8_t* p = img.at(x, y);
      if (!(p[0] == 0 && p[1] == 255 && p[2] == 0)) continue;
      ++outline;
      const ve::Vec3 w = view.world(x + 0.5, y + 0.5);
      EXPECT_NEAR(std::hypot(w[0] - c[0], w[1] - c[1]), cut, 1.0) << x << "," << y;
    }
  EXPECT_GT(outline, 2 * M_PI * cut / mm * 0.8);  // the whole circle
}

TEST(Mpr, LayoutsPlaceTheFrameAndThePanels) {
  const RandomScan s;
  const ve::MprRenderer mpr(s.scan, nullptr, s.octree, s.scene, {});
  ve::CameraFrame cam;
  cam.eye = s.scan.grid().index_to_world({12, 12, 12});
  cam.look_at = {cam.eye[0], cam.eye[1], cam.eye[2] + 1};
  const int w = 60, h = 40;
  std::vector<uint8_t> frame(static_cast<std::size_t>(w * h * 3), 77);
  const ve::RgbImage panels = ve::compose_mpr(mpr, cam, ve::MprLayout::Panels, frame.data(), w, h);
  EXPECT_EQ(panels.width, 3 * h);
  EXPECT_EQ(panels.height, h);
  const ve::RgbImage beside = ve::compose_mpr(mpr, cam, ve::MprLayout::Beside, frame.data(), w, h);
  EXPECT_EQ(beside.width, w + 3 * h);
  EXPECT_EQ(beside.at(w - 1, h - 1)[0], 77);
  // The panels beside the frame are those of the panels-only layout.
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < 3 * h; ++x) ASSERT_EQ(beside.at(w + x, y)[0], panels.at(x, y)[0]);
  const ve::RgbImage grid = ve::compose_mpr(mpr, cam, ve::MprLayout::Grid, frame.data(), w, h);
  EXPECT_EQ(grid.width, w + h);
  EXPECT_EQ(grid.height, 2 * h);
  EXPECT_EQ(grid.at(0, 0)[0], 77);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < h; ++x) {
      ASSERT_EQ(grid.at(w + x, y)[0], panels.at(x, y)[0]);               // axial
      ASSERT_EQ(grid.at((w - h) / 2 + x, h + y)[0], panels.at(h + x, y)[0]);  // coronal
      ASSERT_EQ(grid.at(w + x, h + y)[0], panels.at(2 * h + x, y)[0]);   // sagittal
    }
}

}  // namespace
