// The fly-through path with no coordinates given, through the real tools: `vesegment airway` then `vepath
// --airway`. On chest-cta the path starts in the trachea, passes within 5 mm of the carina measured on the slices,
// ends inside the chosen main bronchus, and every eye is inside the air lumen. The same scan re-written with its
// axes in another order and flipped, on an oblique grid, and as a DICOM series gives the same path in world
// coordinates. A scan without an airway gets exit 1, one line, and no output.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "io/volume_io.h"
#include "path/camera.h"
#include "tool_testing.h"

namespace fs = std::filesystem;
using ve::Vec3;

namespace {

using ve_tool_testing::kTools;
const std::string kCt = std::string(VE_TESTDATA_DIR) + "/chest-cta/ct.nii.gz";
// Measured on chest-cta's axial slices (lib/segment/airway_test.cpp): the trachea parts into two at index
// (44, 74, 119.5).
const Vec3 kCarina{-71.658 + 1.5 * 44, -255.658 + 1.5 * 74, 540.2 + 1.5 * 119.5};

double distance(const Vec3& a, const Vec3& b) { return std::hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2]); }

// The distance from p to the polyline through `eyes`; with `before_start`, the first step continued backwards too,
// for a path that starts earlier on the same line.
double to_polyline(const Vec3& p, const std::vector<ve::CameraFrame>& eyes, bool before_start = false) {
  double best = 1e300;
  for (std::size_t i = 0; i + 1 < eyes.size(); ++i) {
    const Vec3 &a = eyes[i].eye, &b = eyes[i + 1].eye;
    const Vec3 ab{b[0] - a[0], b[1] - a[1], b[2] - a[2]}, ap{p[0] - a[0], p[1] - a[1], p[2] - a[2]};
    const double l2 = ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2];
    const double lowest = before_start && i == 0 ? -1e300 : 0.0;
    const double t = l2 > 0 ? std::clamp((ap[0] * ab[0] + ap[1] * ab[1] + ap[2] * ab[2]) / l2, lowest, 1.0) : 0.0;
    best = std::min(best, distance(p, {a[0] + t * ab[0], a[1] + t * ab[1], a[2] + t * ab[2]}));
  }
  return best;
}

class AirwayPath : public ve_tool_testing::ToolTest {
 protected:
  // The airway of `scan` and the path to `to`; the mask is read back for the lumen checks.
  std::vector<ve::CameraFrame> fly(const std::string& scan, const std::string& to, const std::string& tag,
                                   const std::string& extra = "") {
    std::string err;
    EXPECT_EQ(run(kTools + "/vesegment airway --input " + scan + " --output " + path(tag + "-airway.nrrd"), &err), 0)
        << err;
    EXPECT_EQ(run(kTools + "/vepath --airway " + path(tag + "-airway.nrrd") + " --to " + to + " --frames 40 " +
                      extra + " --output " + path(tag + "-path.json"),
                  &err),
              0)
        << err;
    mask_ = ve::read_volume(path(tag + "-airway.nrrd"));
    return ve::read_camera_path(path(tag + "-path.json"), mask_.grid());
  }

  bool in_lumen(const Vec3& world) const {
    const ve::Grid& g = mask_.grid();
    const Vec3 i = g.world_to_index(world);
    if (!g.contains_index(i)) return false;
    return mask_.value(std::llround(i[0]), std::llround(i[1]), std::llround(i[2])) != 0;
  }

  ve::Volume mask_;
};

TEST_F(AirwayPath, FromTheTracheaPastTheCarinaIntoEachMainBronchus) {
  for (const std::string to : {"left", "right"}) {
    const auto frames = fly(kCt, to, to);
    ASSERT_EQ(frames.size(), 40u);
    for (const auto& f : frames) EXPECT_TRUE(in_lumen(f.eye)) << to << " " << f.eye[0] << " " << f.eye[1] << " " << f.eye[2];
    // It starts high in the trachea, well above the carina.
    EXPECT_GT(frames.front().eye[2], kCarina[2] + 40);
    EXPECT_LT(to_polyline(kCarina, frames), 5.0) << to;
    // It ends below the carina, on the chosen side (LPS: +x is the patient's left), in the bronchus's lumen.
    const Vec3& end = frames.back().eye;
    EXPECT_LT(end[2], kCarina[2]);
    if (to == "left") {
      EXPECT_GT(end[0], kCarina[0] + 5);
    } else {
      EXPECT_LT(end[0], kCarina[0] - 5);
    }
  }
  const auto carina = fly(kCt, "carina", "carina");
  EXPECT_LT(distance(carina.back().eye, kCarina), 5.0);
}

TEST_F(AirwayPath, TheReturnFlightComesBackTheSameWayLookingTheOtherWay) {
  const auto frames = fly(kCt, "left", "return", "--return");
  ASSERT_EQ(frames.size(), 40u);
  const auto& out = frames[0];
  const auto& back = frames.back();
  EXPECT_LT(distance(out.eye, back.eye), 0.5);
  const Vec3 d_out{out.look_at[0] - out.eye[0], out.look_at[1] - out.eye[1], out.look_at[2] - out.eye[2]};
  const Vec3 d_back{back.look_at[0] - back.eye[0], back.look_at[1] - back.eye[1], back.look_at[2] - back.eye[2]};
  EXPECT_LT(d_out[0] * d_back[0] + d_out[1] * d_back[1] + d_out[2] * d_back[2], 0.0);  // facing the other way
  // The turn is at the far end, inside the left main bronchus.
  EXPECT_GT(frames[19].eye[0], kCarina[0] + 5);
  for (const auto& f : frames) EXPECT_TRUE(in_lumen(f.eye));
}

// The scan with its axes in another order, every axis flipped, and on a grid turned 12 degrees about z and 8 about
// x (resampled trilinearly), written as NRRD; and as a DICOM series.
ve::Volume reoriented(const ve::Volume& in) {
  const ve::Grid& a = in.grid();
  ve::Grid b;
  const int axis_of[3] = {2, 0, 1};  // new axis n is old axis axis_of[n], reversed
  for (int n = 0; n < 3; ++n) {
    const int o = axis_of[n];
    b.size[static_cast<std::size_t>(n)] = a.size[static_cast<std::size_t>(o)];
    b.spacing[static_cast<std::size_t>(n)] = a.spacing[static_cast<std::size_t>(o)];
    for (int r = 0; r < 3; ++r) b.direction[static_cast<std::size_t>(3 * r + n)] = -a.direction[static_cast<std::size_t>(3 * r + o)];
  }
  b.origin = a.index_to_world({double(a.size[0] - 1), double(a.size[1] - 1), double(a.size[2] - 1)});
  ve::Volume out(b, in.type());
  for (int64_t n = 0; n < b.voxel_count(); ++n) {
    const Vec3 w = b.index_to_world({double(n % b.size[0]), double((n / b.size[0]) % b.size[1]), double(n / (b.size[0] * b.size[1]))});
    const Vec3 i = a.world_to_index(w);
    out.set_value(n, in.value(std::llround(i[0]), std::llround(i[1]), std::llround(i[2])));
  }
  return out;
}

ve::Volume oblique(const ve::Volume& in) {
  const ve::Grid& a = in.grid();
  const double cz = std::cos(12 * M_PI / 180), sz = std::sin(12 * M_PI / 180);
  const double cx = std::cos(8 * M_PI / 180), sx = std::sin(8 * M_PI / 180);
  // R = Rz * Rx, applied to the grid's own axes; the grid turned about the scan's centre.
  const double r[9] = {cz, -sz * cx, sz * sx, sz, cz * cx, -cz * sx, 0, sx, cx};
  ve::Grid b = a;
  for (int row = 0; row < 3; ++row)
    for (int col = 0; col < 3; ++col) {
      double s = 0;
      for (int k = 0; k < 3; ++k) s += r[3 * row + k] * a.direction[static_cast<std::size_t>(3 * k + col)];
      b.direction[static_cast<std::size_t>(3 * row + col)] = s;
    }
  const Vec3 centre_index{0.5 * double(a.size[0] - 1), 0.5 * double(a.size[1] - 1), 0.5 * double(a.size[2] - 1)};
  const Vec3 centre = a.index_to_world(centre_index);
  const Vec3 offset = b.index_direction_to_world(centre_index);
  b.origin = {centre[0] - offset[0], centre[1] - offset[1], centre[2] - offset[2]};
  ve::Volume out(b, in.type());
  for (int64_t n = 0; n < b.voxel_count(); ++n) {
    const Vec3 w = b.index_to_world({double(n % b.size[0]), double((n / b.size[0]) % b.size[1]), double(n / (b.size[0] * b.size[1]))});
    const Vec3 p = a.world_to_index(w);
    // Beyond the scan the edge values go on (clamped), so that the trachea, cut by the scan's top, stays a tube.
    auto clamp_floor = [](double x, int64_t n) { return std::clamp<int64_t>(static_cast<int64_t>(std::floor(x)), 0, n - 2); };
    const int64_t i0 = clamp_floor(p[0], a.size[0]), j0 = clamp_floor(p[1], a.size[1]), k0 = clamp_floor(p[2], a.size[2]);
    const double fx = std::clamp(p[0] - double(i0), 0.0, 1.0), fy = std::clamp(p[1] - double(j0), 0.0, 1.0),
                 fz = std::clamp(p[2] - double(k0), 0.0, 1.0);
    double v = 0;
    for (int c = 0; c < 8; ++c) {
      const double w8 = ((c & 1) ? fx : 1 - fx) * ((c & 2) ? fy : 1 - fy) * ((c & 4) ? fz : 1 - fz);
      v += w8 * in.value(i0 + (c & 1), j0 + ((c >> 1) & 1), k0 + ((c >> 2) & 1));
    }
    out.set_value(n, v);
  }
  return out;
}

TEST_F(AirwayPath, OtherAxisOrdersAnObliqueGridAndADicomSeriesGiveTheSamePath) {
  const auto reference = fly(kCt, "left", "reference");
  const ve::Volume ct = ve::read_volume(kCt);
  ve::write_volume(reoriented(ct), path("reoriented.nrrd"));
  ve::write_volume(oblique(ct), path("oblique.nrrd"));
  std::vector<std::pair<std::string, std::string>> variants = {{"reoriented", path("reoriented.nrrd")},
                                                               {"oblique", path("oblique.nrrd")}};
  const std::string py = fs::exists("/usr/bin/python3") ? "/usr/bin/python3" : "python3";
  const int dicom = run(py + " " + std::string(VE_SOURCE_DIR) + "/scripts/write_dicom_series.py " + kCt + " " + path("dicom"));
  if (dicom == 0) {
    variants.push_back({"dicom", path("dicom")});
  } else {
    ADD_FAILURE() << "write_dicom_series.py exited " << dicom << " (make deps installs pydicom and nibabel)";
  }
  for (const auto& [tag, scan] : variants) {
    const auto frames = fly(scan, "left", tag);
    ASSERT_EQ(frames.size(), reference.size()) << tag;
    // The same voxels in another order and format: the same path, frame by frame. The turned grid holds other
    // voxels, trilinear resamples of the scan 1.5 mm apart, and its top slice is tilted, so its trachea may start a
    // little higher up the same line (1.0 mm on chest-cta): every eye within 1 mm of the reference's line continued
    // upwards. Measured on 2026-12-24: 0.76 mm at worst, near the carina (1.71 mm while the carina was a voxel and
    // the path was pinned to it).
    double worst = 0;
    for (const auto& f : frames) worst = std::max(worst, to_polyline(f.eye, reference, tag == "oblique"));
    EXPECT_LT(worst, 1.0) << tag;
    EXPECT_LT(distance(frames.back().eye, reference.back().eye), 1.0) << tag;
    if (tag != "oblique") {
      EXPECT_LT(distance(frames.front().eye, reference.front().eye), 1.0) << tag;
    }
  }
}

TEST_F(AirwayPath, AScanWithoutAnAirwayGetsExitOneOneLineAndNoOutput) {
  const std::string head = std::string(VE_TESTDATA_DIR) + "/head-ct/ct.nrrd";
  std::string err;
  EXPECT_EQ(run(kTools + "/vesegment airway --input " + head + " --output " + path("a.nrrd") + " --report " +
                    path("a.json"),
                &err),
            1);
  EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
  EXPECT_NE(err.find("no trachea found in " + head), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(path("a.nrrd")));
  EXPECT_FALSE(fs::exists(path("a.json")));
  for (const auto& e : fs::directory_iterator(dir_)) EXPECT_EQ(e.path().filename().string()[0] == '.', false) << e.path();
}

}  // namespace
