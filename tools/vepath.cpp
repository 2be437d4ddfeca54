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
#include "path/route.h"
#include "io/segmentation_io.h"
#include "segment/airway.h"
#include "tool_main.h"
#include "io/volume_io.h"

namespace {

using json = nlohmann::json;

json point_json(const ve::Vec3& p) { return json::array({p[0], p[1], p[2]}); }

std::string mm_text(double mm) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f mm", mm);
  return buf;
}

// The route report (lib/path/route.h): JSON for scripts, one line on stderr for the person at the terminal.
void report_route(const ve::Route& r, const std::string& target_name, double scope_mm, const std::string& path) {
  json branches = json::array(), near = json::array();
  for (const ve::RouteBranch& b : r.branches) branches.push_back({{"id", b.id}, {"label", b.id + 1}, {"generation", b.generation}});
  std::string names;
  for (const ve::NeedleNeighbour& n : r.near_needle) {
    near.push_back({{"label", n.label}, {"name", n.name}, {"distance_mm", n.distance_mm}, {"nearest", point_json(n.nearest)}});
    names += (names.empty() ? "" : ", ") + (n.name.empty() ? "label " + std::to_string(n.label) : n.name) + " " +
             mm_text(n.distance_mm);
  }
  const int deepest = r.branches.empty() ? 0 : r.branches.back().generation;
  const std::string scope = r.stopped_by_scope ? ", stopped where the lumen narrows below the " + mm_text(scope_mm) + " scope" : "";
  const std::string objects = r.near_needle.empty() ? "no object within " + mm_text(ve::kNeedleClearanceMm) + " of the needle"
                                                    : "within " + mm_text(ve::kNeedleClearanceMm) + " of the needle: " + names;
  std::fprintf(stderr,
               "vepath: route to %s: %.1f mm through %zu branch%s to generation %d, narrowest lumen %.1f mm%s; the "
               "needle %.1f mm from the wall to the lesion; %s\n",
               target_name.c_str(), r.length_mm, r.branches.size(), r.branches.size() == 1 ? "" : "es", deepest,
               r.narrowest_lumen_mm, scope.c_str(),
               r.needle_reach_mm, objects.c_str());
  if (path.empty()) return;
  const json j = {{"coordinates", "world LPS mm"},
                  {"target", target_name},
                  {"lesion_centre", point_json(r.lesion)},
                  {"nearest_airway_point", point_json(r.nearest_airway_point)},
                  {"end", point_json(r.end)},
                  {"scope_mm", scope_mm > 0 ? json(scope_mm) : json(nullptr)},
                  {"stopped_by_scope", r.stopped_by_scope},
                  {"branches", branches},
                  {"deepest_generation", deepest},
                  {"length_mm", r.length_mm},
                  {"narrowest_lumen_mm", r.narrowest_lumen_mm},
                  {"narrowest_at", point_json(r.narrowest_at)},
                  {"view_direction", point_json(r.view_direction)},
                  {"exit_point", point_json(r.exit_point)},
                  {"lesion_entry", point_json(r.lesion_entry)},
                  {"needle_reach_mm", r.needle_reach_mm},
                  {"clearance_mm", ve::kNeedleClearanceMm},
                  {"objects_near_needle", near}};
  ve::write_file_atomically(path, j.dump(1) + "\n");
}

struct RouteRequest {
  std::string to, coordinates, segmentation, target_object, report, ct;
  double scope_mm = 0, smooth_mm = 0;
};

// A route to a lesion (--to X,Y,Z or --target-object): the keyframes, and the lesion the last frames turn to.
std::vector<ve::Vec3> route_points(const std::string& file, const RouteRequest& q, ve::Vec3& lesion) {
  const ve::Volume mask = ve::read_volume(file);
  const ve::Grid& g = mask.grid();
  const std::vector<uint8_t> lumen = ve::lumen_from_mask(mask);
  ve::RouteTarget target;
  std::optional<ve::Segmentation> flat;
  std::string name = q.to;
  if (!q.segmentation.empty()) {
    flat = ve::flatten(ve::on_grid(ve::read_segmentation(q.segmentation), g, q.segmentation)).segmentation;
    target.labels = &flat->layers.front();
    for (const ve::Segment& s : flat->segments) {
      target.objects.push_back({s.label, s.name});
      if (s.name == q.target_object) target.target_label = s.label;
    }
    if (!q.target_object.empty() && target.target_label == 0)
      throw ve::InputError(q.segmentation, "has no segment named \"" + q.target_object + "\"");
    if (!q.target_object.empty()) name = q.target_object;
  }
  if (target.target_label == 0) {
    const ve::Vec3 p = ve::parse_triple("--to", q.to);
    target.point = q.coordinates == "index" ? g.index_to_world(p) : p;
    // A point inside a segment (a click on the nodule) routes to that segment.
    if (target.labels)
      if (const auto v = ve::nearest_voxel(g, g.world_to_index(target.point)))
        target.target_label = static_cast<uint32_t>(target.labels->value(*v));
  }
  std::optional<ve::Volume> ct;
  if (!q.ct.empty()) {
    ct = ve::read_volume(q.ct);
    if (!ct->grid().same_geometry(g))
      throw ve::InputError(q.ct, "is not on the airway's grid (" + g.describe() + ")");
    target.ct = &*ct;
    const auto [lo, hi] = ct->value_range();
    target.hounsfield_offset = lo <= -500 ? 0.0 : ve::stored_hounsfield_offset(*ct, lo, hi);
  }
  ve::RouteOptions o;
  o.scope_mm = q.scope_mm;
  o.smooth_mm = q.smooth_mm;
  const ve::Route r = ve::plan_route(lumen, g, target, o, file);
  report_route(r, name, q.scope_mm, q.report);
  lesion = r.lesion;
  return r.keyframes;
}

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
  RouteRequest route;
  auto* seg = app.add_option("--segmentation", route.segmentation,
                             "With --airway: the scene's objects (3D Slicer .seg.nrrd, TotalSegmentator folder, label "
                             "map) on the airway's grid; the route report names those within 5 mm of the needle");
  auto* tobj = app.add_option("--target-object", route.target_object,
                              "With --airway and --segmentation: route to this segment (a lesion) instead of --to")
                   ->needs(seg);
  auto* scope = app.add_option("--scope-mm", route.scope_mm,
                               "With a route to a lesion: the bronchoscope's diameter; the route stops where the lumen "
                               "narrows below it")
                    ->check(CLI::Range(0.0, 100.0))
                    ->check(ve::finite_number());
  auto* rct = app.add_option("--ct", route.ct,
                             "With a route to a lesion: the scan (Hounsfield) the airway came from; the needle's exit, "
                             "reach and clearances are placed on its edges, to a fraction of a voxel");
  auto* rr = app.add_option("--route-report", route.report,
                            "With a route to a lesion: JSON of the branches passed, length, narrowest lumen, exit "
                            "point, needle reach and the objects near the needle");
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
  for (CLI::Option* o : {seg, tobj, scope, rr, rct}) o->needs(aw);
  // A keyframe file names its own coordinate system and is followed as it is.
  kf->excludes(lm)->excludes(lc)->excludes(aw)->excludes(from)->excludes(coords)->excludes(sm);
  lm->excludes(lc)->excludes(aw);
  lc->excludes(aw);

  return ve::run_tool(app, argc, argv, [&] {
    const int modes = !keyframes.empty() + !lumen.empty() + !lumen_ct.empty() + !airway.empty();
    if (modes != 1) throw ve::UsageError("give one of --keyframes, --lumen, --lumen-from-ct or --airway");
    if (!airway.empty() && to_text.empty() && route.target_object.empty())
      throw ve::UsageError("--airway needs --to carina, left, right, end or X,Y,Z, or --target-object");
    const bool to_landmark = to_text == "carina" || to_text == "left" || to_text == "right" || to_text == "end";
    const bool to_lesion = !airway.empty() && (!route.target_object.empty() || (!to_text.empty() && !to_landmark));
    if (!airway.empty() && !to_lesion &&
        (route.scope_mm > 0 || !route.report.empty() || !route.segmentation.empty() || !route.ct.empty()))
      throw ve::UsageError("--scope-mm, --route-report, --segmentation and --ct are for a route to a lesion (--to "
                           "X,Y,Z or --target-object)");
    if (!route.target_object.empty() && !to_text.empty()) throw ve::UsageError("give --to or --target-object, not both");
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
    ve::refuse_overwriting_inputs(output, {keyframes, lumen, lumen_ct, airway, volume_path, route.segmentation, route.ct});
    if (!route.report.empty())
      ve::refuse_overwriting_inputs(route.report,
                                    {keyframes, lumen, lumen_ct, airway, volume_path, route.segmentation, route.ct, output});
    std::optional<ve::Vec3> lesion;

    std::vector<ve::Vec3> points;
    if (!keyframes.empty()) {
      std::optional<ve::Grid> grid;
      if (!volume_path.empty()) grid = ve::read_volume(volume_path).grid();
      points = ve::read_keyframes(keyframes, grid ? &*grid : nullptr);
    } else if (to_lesion) {
      route.to = to_text;
      route.coordinates = coordinates;
      route.smooth_mm = smooth;
      lesion.emplace();
      points = route_points(airway, route, *lesion);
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
      auto path = ve::make_camera_path(spline, opt);
      if (lesion) ve::turn_towards(path, *lesion);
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
