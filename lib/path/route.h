// A route to a lesion for a trans-bronchial biopsy (the paper's use, section 1): the bronchoscope goes down the airway
// tree to the airway point nearest the lesion, or as far as it fits, and the needle goes on through the wall along
// the last view. The route's report gives what the pulmonologist plans with: the branches passed and their
// generations, the route's length and narrowest lumen, where the needle leaves the wall, its reach to the lesion,
// and the segmented objects (vessels) within a few mm of the needle's line.
#pragma once
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/volume.h"
#include "path/camera.h"

namespace ve {

// Objects within this distance of the needle's line are reported (the vessels to avoid).
inline constexpr double kNeedleClearanceMm = 5.0;
// The needle is followed from the wall this far at most, looking for the lesion's surface.
inline constexpr double kMaxNeedleReachMm = 150.0;
// Steps of the march along a ray through a mask's trilinear interpolation (a share of the smallest spacing); the
// crossing is then bisected to this accuracy.
inline constexpr double kRayMarchStepVoxels = 0.1;
inline constexpr double kCrossingToleranceMm = 1e-3;
// Half way between the air of the lumen (-1000 HU) and the soft tissue of its wall (40 HU): where a voxel is half
// lumen, half wall.
inline constexpr double kWallCrossingHounsfield = -480;
// An object's edge in the scan is sought this far either side of its mask's surface, and its half-maximum level
// taken from the scan this far inside and outside.
inline constexpr double kEdgeSearchMm = 2.0;

// The camera turns from the route's direction to the lesion over this share of the frames (at least two).
inline constexpr double kTurnShareOfFrames = 0.15;

struct RouteObject {
  uint32_t label = 0;
  std::string name;
};

struct RouteTarget {
  Vec3 point{};  // world LPS mm; with a target label, its centroid is used instead
  // Optional: the scene's objects on the airway's grid (one label a voxel) and their names; the target is one of
  // them (0: the point alone, a lesion of no extent).
  const Volume* labels = nullptr;
  std::vector<RouteObject> objects;
  uint32_t target_label = 0;
  // Optional: the scan (Hounsfield units plus hounsfield_offset) on the same grid. A mask gives a surface to half a
  // voxel; the scan's partial volume places it to a fraction of one: the wall where the scan crosses
  // kWallCrossingHounsfield, an object where it crosses half way between its values either side of the mask's
  // surface (the half-maximum of the edge).
  const Volume* ct = nullptr;
  double hounsfield_offset = 0;
};

struct RouteOptions {
  double scope_mm = 0;  // a bronchoscope's outer diameter: the route stops where the lumen narrows below it (0: none)
  double smooth_mm = 0;  // the centre line's smoothing (CenterlineOptions)
};

struct RouteBranch {
  int id = 0, generation = 0;
};

struct NeedleNeighbour {
  uint32_t label = 0;
  std::string name;
  double distance_mm = 0;  // from the needle's line (wall to lesion) to the object's surface; 0 where it crosses it
  Vec3 nearest{};          // the object's surface point nearest the line
};

struct Route {
  std::vector<Vec3> keyframes;  // world: the centre line from the trachea's top to the route's end
  Vec3 lesion{};                // the lesion's centre (or the point given)
  Vec3 nearest_airway_point{};  // the airway voxel nearest the lesion
  Vec3 end{};                   // where the route ends: the nearest airway point, or where the scope stopped
  bool stopped_by_scope = false;
  std::vector<RouteBranch> branches;  // passed, from the trachea on
  double length_mm = 0;               // of the keyframes
  double narrowest_lumen_mm = 0;      // the smallest lumen diameter along the centre line (before its last approach)
  Vec3 narrowest_at{};
  Vec3 view_direction{};  // unit, from the end towards the lesion
  Vec3 exit_point{};      // where the needle leaves the airway lumen along the view
  Vec3 lesion_entry{};    // where it meets the lesion's surface (the point itself for a point target)
  double needle_reach_mm = 0;
  std::vector<NeedleNeighbour> near_needle;  // within kNeedleClearanceMm, nearest first
};

// Throws InputError(file, ...) for an empty airway, a target label no voxel has, or a lesion the airway does not
// reach (not connected to the trachea's top).
Route plan_route(const std::vector<uint8_t>& lumen, const Grid& grid, const RouteTarget& target, const RouteOptions& options,
                 const std::string& file);

// The last frames turn from the path's own view to look at `target`, over kTurnShareOfFrames of them; the up vector
// is kept perpendicular to the view.
void turn_towards(std::vector<CameraFrame>& frames, const Vec3& target);

// The distance between point p and the segment a-b, and the segment's point nearest p.
double distance_to_segment(const Vec3& p, const Vec3& a, const Vec3& b, Vec3* nearest = nullptr);

}  // namespace ve
