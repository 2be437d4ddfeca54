// Slices that follow the camera (multi-planar reformatting): the axial, coronal and sagittal planes of the scan
// through the eye, windowed, with the eye, the view direction and the scene's surfaces drawn on them.
#pragma once
#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "core/volume.h"
#include "octree/octree.h"
#include "path/camera.h"
#include "render/scene.h"

namespace ve {

enum class SlicePlane { Axial, Coronal, Sagittal };

// World orientation, radiological convention (as DICOM's usual image orientations): on the axial and coronal slices
// the patient's right is on the image's left (image x runs along +x of LPS, towards the patient's left); the axial
// slice has anterior at the top (image y along +y, posterior), the coronal and the sagittal superior at the top
// (image y along -z); the sagittal has anterior on the left (image x along +y). The scan's own axes do not matter.
struct SliceView {
  SlicePlane plane = SlicePlane::Axial;
  int size = 0;               // a square panel, pixels
  Vec3 corner{0, 0, 0};       // world point at the top-left corner of pixel (0, 0)
  Vec3 right{0, 0, 0}, down{0, 0, 0};  // world step of one pixel along image x and image y

  // World point at continuous image position (x, y); pixel (x, y) covers [x, x+1) x [y, y+1), its centre at
  // (x + 0.5, y + 0.5).
  Vec3 world(double x, double y) const;
  // Continuous image position of a world point's projection onto the plane.
  std::array<double, 2> image(const Vec3& world) const;
};

// The plane through `eye`, showing the scan's whole world bounding box at the same scale in all three planes (the
// scan's longest world extent across `size` pixels), centred on the box.
SliceView make_slice_view(SlicePlane plane, const Grid& scan, const Vec3& eye, int size);

struct Window {
  double level = -600, width = 1500;  // lung window, for airways; mediastinum: 40, 400
};

struct MprOptions {
  Window window;
  bool outlines = true;  // the scene's surfaces where they cut the plane, in their colours
};

// An RGB8 image, rows from the top.
struct RgbImage {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;
  RgbImage() = default;
  RgbImage(int w, int h) : width(w), height(h), rgb(static_cast<std::size_t>(w) * static_cast<std::size_t>(h) * 3) {}
  uint8_t* at(int x, int y) { return &rgb[(static_cast<std::size_t>(y) * static_cast<std::size_t>(width) + x) * 3]; }
  const uint8_t* at(int x, int y) const {
    return &rgb[(static_cast<std::size_t>(y) * static_cast<std::size_t>(width) + x) * 3];
  }
};

inline constexpr std::array<uint8_t, 3> kEyeMarkerColor{255, 230, 0};

class MprRenderer {
 public:
  // `labels` may be null when the scene shows the scan's own surfaces only; the octree gives each object's field.
  MprRenderer(const Volume& scan, const Volume* labels, const Octree& octree, const Scene& scene, MprOptions options);
  ~MprRenderer();
  MprRenderer(const MprRenderer&) = delete;
  MprRenderer& operator=(const MprRenderer&) = delete;

  // The scan's trilinear interpolant at each pixel centre of the view (NaN outside the scan), rows from the top.
  std::vector<float> sample(const SliceView& view) const;
  // The panel of one plane into `out` at (x0, y0): windowed slice, outlines, the eye and the view direction.
  void draw(const SliceView& view, const CameraFrame& camera, RgbImage& out, int x0, int y0) const;
  // Panels of `size` pixels of the planes through the camera's eye, each at its place in `out`, in parallel.
  struct PanelPlacement {
    SlicePlane plane;
    int x, y;
  };
  void draw_planes(const CameraFrame& camera, int size, const std::vector<PanelPlacement>& panels, RgbImage& out) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// How --mpr composes: the three panels alone (3H x H), beside the endoscopic frame (W + 3H x H), or a 2 x 2 grid
// with the frame at the top left (W + H x 2H), which keeps a video's aspect near the frame's.
enum class MprLayout { Panels, Beside, Grid };

// The image --mpr writes for one frame: `frame_rgb` is the endoscopic frame, width x height RGB8 (not read for
// Panels); the panels are `height` pixels square.
RgbImage compose_mpr(const MprRenderer& mpr, const CameraFrame& camera, MprLayout layout, const uint8_t* frame_rgb,
                     int width, int height);

}  // namespace ve
