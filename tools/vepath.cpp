// vepath: camera paths for verender, either through keyframe points or along the automatic centre line of a lumen
// (a segmented mask, or the air of a CT scan flood-filled from the start point).
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <string>
#include <vector>

#include "io/atomic_file.h"
#include "path/camera.h"
#include "path/camera_path.h"
#include "path/centerline.h"
#include "segment/airway.h"
#include "tool_main.h"
#include "io/volume_io.h"

namespace {

// The centre line of an airway mask from the trachea's top to a landmark (carina, left or right main bronchus) or
// to the lumen voxel nearest a point, as keyframes.
std::vector<ve::Vec3> airway_points(const std::string& file, const std::string& to, const std::string& coordinates,
                                    double smooth_mm) {
  const ve::Volume mask = ve::read_volume(file);
  const ve::Grid& g = mask.grid();
  const std::vector<uint8_t> lumen = ve::lumen_from_mask(mask);
  const ve::AirwayTree tree = ve::airway_tree(lumen, g, file);
  ve::Vec3 target{};
  if (to == "end") {
    // The most inferior branch end (world z, superior in LPS): as deep as the airway goes, carina or not.
    if (tree.branch_ends.empty()) throw ve::InputError(file, "the airway has no branch end to fly to");
    ve::Vec3 deepest = tree.branch_ends.front();
    for (const ve::Vec3& p : tree.branch_ends)
      if (p[2] < deepest[2]) deepest = p;
    target = g.world_to_index(deepest);
  } else if (to == "carina" || to == "left" || to == "right") {
    const auto& p = to == "carina" ? tree.carina : to == "left" ? tree.left_main_bronchus : tree.right_main_bronchus;
    if (!p)
      throw ve::InputError(file, "the airway does not split into the main bronchi (no carina in the scan), so "
                                 "there is no " + to + " to fly to");
    target = g.world_to_index(*p);
  } else {
    const ve::Vec3 q = ve::parse_triple("--to", to);
    const ve::Vec3 qi = coordinates == "index" ? q : g.world_to_index(q);
    // The lumen voxel nearest to the point, in millimetres (a lesion lies outside the lumen).
    double best = 1e300;
    const int64_t nx = g.size[0], ny = g.size[1];
    for (int64_t v = 0; v < g.voxel_count(); ++v) {
      if (!lumen[static_cast<std::size_t>(v)]) continue;
      const ve::Vec3 vi{static_cast<double>(v % nx), static_cast<double>((v / nx) % ny), static_cast<double>(v / (nx * ny))};
      const ve::Vec3 d = g.index_direction_to_world({vi[0] - qi[0], vi[1] - qi[1], vi[2] - qi[2]});
      const double d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
      if (d2 < best) best = d2, target = vi;
    }
  }
  ve::CenterlineOptions co;
  co.smooth_mm = smooth_mm;
  const ve::Vec3 top = g.world_to_index(tree.trachea_top);
  // Into a main bronchus, the path runs down the trachea's centre to the carina first and turns there, as a
  // bronchoscope does, rather than cutting the corner towards the bronchus.
  const bool via_carina = (to == "left" || to == "right") && tree.carina;
  std::vector<ve::Vec3> points{top};
  if (via_carina) points.push_back(g.world_to_index(*tree.carina));
  points.push_back(target);
  const ve::Centerline line = ve::lumen_centerline_via(lumen, g, points, co, file);
  std::printf("vepath: airway of %lld voxels; from the trachea's top (%.1f, %.1f, %.1f) to %s, through %zu voxels, at "
              "least %.2f mm from the wall\n",
              static_cast<long long>(line.lumen_voxels), tree.trachea_top[0], tree.trachea_top[1], tree.trachea_top[2],
              to.c_str(), line.voxel_path.size(), line.min_wall_mm);
  return line.keyframes;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Makes a camera path (JSON for verender): a smooth constant-speed flight through keyframe points, or "
               "along the centre line of a lumen between two points.",
               "vepath"};
  ve::add_version(app);
  std::string keyframes, lumen, lumen_ct, airway, volume_path, from_text, to_text, up_text, output,
      coordinates = "world";
  bool fly_back = false;
  std::optional<double> air_below, label;
  int frames = 0;
  double look_ahead = 10, fov = 70, smooth = 0;
  auto* kf = app.add_option("--keyframes", keyframes,
                            "Keyframe points: {\"coordinates\": \"world\"|\"index\", \"points\": [[x,y,z], ...]} or a "
                            "3D Slicer markups file (.mrk.json, LPS or RAS)");
  auto* lm = app.add_option("--lumen", lumen, "Lumen mask or label volume: the path follows its centre line");
  auto* aw = app.add_option("--airway", airway,
                            "Airway lumen mask (vesegment airway): the path runs from the trachea's top along the centre "
                            "line to --to carina, left or right (the main bronchus), or X,Y,Z (the lumen point nearest)");
  auto* lc = app.add_option("--lumen-from-ct", lumen_ct,
                            "CT scan: the lumen is the air (below --air-below) 6-connected to --from");
  app.add_option("--air-below", air_below, "Air threshold for --lumen-from-ct, e.g. -900 (HU)")->needs(lc)
      ->check(ve::finite_number());
  app.add_option("--label", label, "With --lumen: the label of the lumen (default: every non-zero voxel)")->needs(lm)
      ->check(ve::finite_number());
  app.add_option("--volume", volume_path, "With --keyframes: the volume whose grid index coordinates refer to")
      ->excludes(lm)
      ->excludes(lc);
  auto* from = app.add_option("--from", from_text, "Start of the centre line, X,Y,Z");
  auto* to = app.add_option("--to", to_text, "End of the centre line, X,Y,Z (with --airway also carina, left, right or end: the deepest branch end)");
  app.add_flag("--return", fly_back, "Fly back the same way, looking the other way (what the way out did not see)");
  auto* coords = app.add_option("--coordinates", coordinates,
                                "Of --from and --to: world (LPS mm) or index (voxel i,j,k)")
                     ->check(CLI::IsMember({"world", "index"}))
                     ->capture_default_str();
  auto* sm = app.add_option("--smooth-mm", smooth,
                            "Gaussian smoothing of the centre line, sigma in mm (default: two voxels)")
                 ->check(CLI::Range(0.0, 1000.0))
      ->check(ve::finite_number());
  // At about 200 bytes a frame, 100000 frames (an hour at 30 frames a second) write 20 MB, within the 64 MB a JSON
  // reader accepts (json_util.h): every path vepath writes is one verender reads.
  app.add_option("--frames", frames, "Number of frames, equally spaced along the path")
      ->required()
      ->check(CLI::Range(2, 100000));
  app.add_option("--look-ahead-mm", look_ahead, "Look at the point this far further along the path (0: the tangent)")
      ->check(CLI::Range(0.0, 10000.0))
      ->capture_default_str()
      ->check(ve::finite_number());
  app.add_option("--fov-deg", fov, "Vertical field of view")->check(CLI::Range(0.001, 178.999))->capture_default_str()
      ->check(ve::finite_number());
  app.add_option("--up", up_text,
                 "Initial up vector X,Y,Z in world LPS, then carried along (default: anterior, 0,-1,0)");
  app.add_option("--output", output, "Camera path JSON (world coordinates)")->required();
  from->needs(to);
  from->excludes(aw);
  // A keyframe file names its own coordinate system and is followed as it is.
  kf->excludes(lm)->excludes(lc)->excludes(aw)->excludes(from)->excludes(coords)->excludes(sm);
  lm->excludes(lc)->excludes(aw);
  lc->excludes(aw);

  return ve::run_tool(app, argc, argv, [&] {
    const int modes = !keyframes.empty() + !lumen.empty() + !lumen_ct.empty() + !airway.empty();
    if (modes != 1) throw ve::UsageError("give one of --keyframes, --lumen, --lumen-from-ct or --airway");
    if (!airway.empty() && to_text.empty()) throw ve::UsageError("--airway needs --to carina, left, right or X,Y,Z");
    if (airway.empty() && !to_text.empty() && from_text.empty())
      throw ve::UsageError("a centre line needs --from and --to");
    if (keyframes.empty() && airway.empty() && from_text.empty())
      throw ve::UsageError("a centre line needs --from and --to");
    if (!lumen_ct.empty() && !air_below) throw ve::UsageError("--lumen-from-ct needs --air-below");
    ve::PathOptions opt;
    opt.frames = frames;
    opt.look_ahead_mm = look_ahead;
    opt.fov_deg = fov;
    if (!up_text.empty()) opt.up = ve::parse_triple("--up", up_text);
    ve::refuse_overwriting_inputs(output, {keyframes, lumen, lumen_ct, airway, volume_path});

    std::vector<ve::Vec3> points;
    if (!keyframes.empty()) {
      std::optional<ve::Grid> grid;
      if (!volume_path.empty()) grid = ve::read_volume(volume_path).grid();
      points = ve::read_keyframes(keyframes, grid ? &*grid : nullptr);
    } else if (!airway.empty()) {
      points = airway_points(airway, to_text, coordinates, smooth);
    } else {
      const ve::Vec3 a = ve::parse_triple("--from", from_text), b = ve::parse_triple("--to", to_text);
      const std::string& file = lumen.empty() ? lumen_ct : lumen;
      const ve::Volume vol = ve::read_volume(file);
      const ve::Grid& g = vol.grid();
      const ve::Vec3 ai = coordinates == "index" ? a : g.world_to_index(a);
      const ve::Vec3 bi = coordinates == "index" ? b : g.world_to_index(b);
      ve::CenterlineOptions co;
      co.smooth_mm = smooth;
      const ve::Centerline line = lumen.empty()
                                      ? ve::centerline_through_air(vol, *air_below, ai, bi, co, file)
                                      : ve::lumen_centerline(ve::lumen_from_mask(vol, label), g, ai, bi, co, file);
      std::printf("vepath: lumen of %lld voxels; centre line through %zu voxels, at least %.2f mm from the wall\n",
                  static_cast<long long>(line.lumen_voxels), line.voxel_path.size(), line.min_wall_mm);
      points = line.keyframes;
    }
    const ve::CatmullRomSpline spline(points);
    if (!fly_back) {
      const auto path = ve::make_camera_path(spline, opt);
      ve::write_camera_path(output, path);
      std::printf("vepath: %d frames over %.1f mm, %.3f mm apart, written to %s\n", frames, spline.length(),
                  spline.length() / (frames - 1), output.c_str());
      return;
    }
    // There and back: the frames shared out, the way back on the same curve reversed, its up vector carried on
    // from the last frame out so that the turn does not roll the view.
    if (frames < 4) throw ve::UsageError("--return needs --frames 4 or more");
    opt.frames = (frames + 1) / 2;
    auto path = ve::make_camera_path(spline, opt);
    std::vector<ve::Vec3> reversed(points.rbegin(), points.rend());
    ve::PathOptions back = opt;
    back.frames = frames - opt.frames;
    back.up = path.back().up;
    const auto way_back = ve::make_camera_path(ve::CatmullRomSpline(reversed), back);
    path.insert(path.end(), way_back.begin(), way_back.end());
    ve::write_camera_path(output, path);
    std::printf("vepath: %d frames there and back over %.1f mm each way, written to %s\n", frames, spline.length(),
                output.c_str());
  });
}
