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
#include "tool_main.h"
#include "io/volume_io.h"

namespace {

ve::Vec3 parse_triple(const std::string& option, const std::string& text) {
  ve::Vec3 v{};
  const char* p = text.c_str();
  for (int a = 0; a < 3; ++a) {
    char* end = nullptr;
    v[a] = std::strtod(p, &end);
    const bool separator_ok = a < 2 ? *end == ',' : *end == '\0';
    if (end == p || !separator_ok || !std::isfinite(v[a]))
      throw ve::UsageError(option + " " + text + ": expected three finite numbers X,Y,Z");
    p = end + 1;
  }
  return v;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Makes a camera path (JSON for verender): a smooth constant-speed flight through keyframe points, or "
               "along the centre line of a lumen between two points.",
               "vepath"};
  ve::add_version(app);
  std::string keyframes, lumen, lumen_ct, volume_path, from_text, to_text, up_text, output, coordinates = "world";
  std::optional<double> air_below, label;
  int frames = 0;
  double look_ahead = 10, fov = 70, smooth = 0;
  auto* kf = app.add_option("--keyframes", keyframes,
                            "Keyframe points: {\"coordinates\": \"world\"|\"index\", \"points\": [[x,y,z], ...]} or a "
                            "3D Slicer markups file (.mrk.json, LPS or RAS)");
  auto* lm = app.add_option("--lumen", lumen, "Lumen mask or label volume: the path follows its centre line");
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
  auto* to = app.add_option("--to", to_text, "End of the centre line, X,Y,Z");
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
  to->needs(from);
  // A keyframe file names its own coordinate system and is followed as it is.
  kf->excludes(lm)->excludes(lc)->excludes(from)->excludes(coords)->excludes(sm);
  lm->excludes(lc);

  return ve::run_tool(app, argc, argv, [&] {
    const int modes = !keyframes.empty() + !lumen.empty() + !lumen_ct.empty();
    if (modes != 1) throw ve::UsageError("give one of --keyframes, --lumen or --lumen-from-ct");
    if (keyframes.empty() && from_text.empty()) throw ve::UsageError("a centre line needs --from and --to");
    if (!lumen_ct.empty() && !air_below) throw ve::UsageError("--lumen-from-ct needs --air-below");
    ve::PathOptions opt;
    opt.frames = frames;
    opt.look_ahead_mm = look_ahead;
    opt.fov_deg = fov;
    if (!up_text.empty()) opt.up = parse_triple("--up", up_text);
    ve::refuse_overwriting_inputs(output, {keyframes, lumen, lumen_ct, volume_path});

    std::vector<ve::Vec3> points;
    if (!keyframes.empty()) {
      std::optional<ve::Grid> grid;
      if (!volume_path.empty()) grid = ve::read_volume(volume_path).grid();
      points = ve::read_keyframes(keyframes, grid ? &*grid : nullptr);
    } else {
      const ve::Vec3 a = parse_triple("--from", from_text), b = parse_triple("--to", to_text);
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
    const auto path = ve::make_camera_path(spline, opt);
    ve::write_camera_path(output, path);
    std::printf("vepath: %d frames over %.1f mm, %.3f mm apart, written to %s\n", frames, spline.length(),
                spline.length() / (frames - 1), output.c_str());
  });
}
