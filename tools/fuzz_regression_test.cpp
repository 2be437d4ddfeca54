// Every input the fuzzers found a problem with (testdata/fuzz/regressions/) goes back through the parser it broke,
// which must now refuse it with an InputError naming the file instead of crashing, hanging or allocating gigabytes.
// The file name's prefix says which parser, and each is driven the way its fuzz target drove it (same grids, same
// memory limit, the same follow-up work on what the parser accepted), so that the finding reproduces here.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <string>

#include "path/camera.h"
#include "path/camera_path.h"
#include "core/error.h"
#include "segment/markers.h"
#include "octree/object_field.h"
#include "octree/octree.h"
#include "render/scene.h"
#include "io/volume_io.h"

namespace fs = std::filesystem;

namespace {

const fs::path kRegressions = fs::path(VE_TESTDATA_DIR) / "fuzz" / "regressions";

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

void spit(const fs::path& p, const std::string& bytes) {
  std::ofstream f(p, std::ios::binary | std::ios::trunc);
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

ve::ReadOptions fuzz_options() {
  ve::ReadOptions o;
  o.max_bytes = 8u << 20;  // as in the fuzz targets
  return o;
}

ve::Grid rotated_grid(std::array<int64_t, 3> size, ve::Vec3 spacing, ve::Vec3 origin, ve::Mat3 direction) {
  ve::Grid g;
  g.size = size;
  g.spacing = spacing;
  g.origin = origin;
  g.direction = direction;
  return g;
}

// The grids of camera_fuzz, markers_fuzz, markups_fuzz and object_field_fuzz.
ve::Grid camera_grid() {
  const double c = std::cos(0.4), s = std::sin(0.4);
  return rotated_grid({20, 17, 9}, {0.75, 1.1, 2.5}, {-30.5, 12.25, 400.0}, {c, -s, 0, s, c, 0, 0, 0, -1});
}
ve::Grid markers_grid() {
  const double c = std::cos(0.3), s = std::sin(0.3);
  return rotated_grid({13, 11, 6}, {0.6, 0.9, 2.0}, {10.0, -20.0, 55.5}, {c, 0, s, 0, -1, 0, -s, 0, c});
}
ve::Grid markups_grid() {
  const double c = std::cos(0.2), s = std::sin(0.2);
  return rotated_grid({40, 30, 20}, {0.8, 0.8, 1.5}, {-100.0, 50.0, -20.0}, {1, 0, 0, 0, c, -s, 0, s, c});
}
ve::Grid fields_grid() {
  return rotated_grid({16, 12, 10}, {0.7, 0.7, 1.25}, {-5.0, 8.0, 100.0}, {1, 0, 0, 0, 1, 0, 0, 0, 1});
}

class Scratch {
 public:
  Scratch() : dir_(fs::temp_directory_path() / ("ve-fuzz-regression-" + std::to_string(::getpid()))) {
    fs::create_directories(dir_);
  }
  ~Scratch() {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  fs::path file(const std::string& name) const { return dir_ / name; }

  // The two-file targets (nrrd_detached_fuzz, metaimage_fuzz) split their input at this line.
  std::string split(const fs::path& input, const std::string& header_name) const {
    const std::string all = slurp(input);
    const std::string sep = "\n----DATA----\n";
    const std::size_t cut = all.find(sep);
    spit(file(header_name), all.substr(0, cut));
    spit(file("data.raw"), cut == std::string::npos ? std::string() : all.substr(cut + sep.size()));
    return file(header_name).string();
  }

 private:
  fs::path dir_;
};

// Runs the parser named by the file's prefix on it.
using Driver = std::function<void(const fs::path& input, const Scratch& scratch)>;

const std::map<std::string, Driver>& drivers() {
  static const std::map<std::string, Driver> d = {
      {"nifti", [](const fs::path& in, const Scratch&) {
         (void)ve::read_nifti(in.string(), fuzz_options()).value_range();
       }},
      {"nrrd", [](const fs::path& in, const Scratch&) {
         (void)ve::read_nrrd(in.string(), fuzz_options()).value_range();
       }},
      {"nhdr", [](const fs::path& in, const Scratch& s) {
         const std::string header = s.split(in, "input.nhdr");
         (void)ve::read_nrrd(header, fuzz_options()).value_range();
       }},
      {"mha", [](const fs::path& in, const Scratch& s) {
         const std::string header = s.split(in, "input.mha");
         (void)ve::read_metaimage(header, fuzz_options()).value_range();
       }},
      {"octree", [](const fs::path& in, const Scratch&) {
         (void)ve::Octree::read(in.string());
       }},
      {"scene", [](const fs::path& in, const Scratch&) {
         (void)ve::read_scene(in.string());
       }},
      {"camera", [](const fs::path& in, const Scratch&) {
         const ve::Grid g = camera_grid();
         for (const auto& f : ve::read_camera_path(in.string(), g))
           (void)ve::make_pixel_camera(f, 7, 5).direction(3, 2);
       }},
      {"markers", [](const fs::path& in, const Scratch&) {
         const ve::Grid g = markers_grid();
         const ve::MarkerSet set = ve::read_markers(in.string());
         (void)ve::paint_markers(set, g);
       }},
      {"keyframes", [](const fs::path& in, const Scratch&) {
         const ve::Grid g = markups_grid();
         const ve::CatmullRomSpline spline(ve::read_keyframes(in.string(), &g));
         ve::PathOptions options;
         options.frames = 6;
         (void)ve::make_camera_path(spline, options);
       }},
      {"fields", [](const fs::path& in, const Scratch& s) {
         // object_field_fuzz's folder: the JSON beside field.nrrd, a float box at voxel (2, 1, 3) of the scan.
         const ve::Grid scan = fields_grid();
         ve::Grid g = scan;
         g.size = {4, 3, 2};
         g.origin = scan.index_to_world({2, 1, 3});
         ve::write_volume(ve::Volume(g, ve::ScalarType::Float32), s.file("field.nrrd").string());
         const fs::path json = s.file("objects.json");
         fs::copy_file(in, json, fs::copy_options::overwrite_existing);
         (void)ve::read_object_fields(json.string(), scan);
       }},
  };
  return d;
}

TEST(FuzzRegression, EveryFindingIsRefusedWithAnInputErrorNamingTheFile) {
  ASSERT_TRUE(fs::is_directory(kRegressions)) << kRegressions;
  int files = 0;
  for (const auto& entry : fs::directory_iterator(kRegressions)) {
    if (!entry.is_regular_file() || entry.path().filename() == "README.md") continue;
    const std::string name = entry.path().filename().string();
    SCOPED_TRACE(name);
    const std::string prefix = name.substr(0, name.find('-'));
    const auto it = drivers().find(prefix);
    ASSERT_NE(it, drivers().end()) << "no parser for the prefix '" << prefix << "'";
    ++files;
    const Scratch scratch;
    try {
      it->second(entry.path(), scratch);
      ADD_FAILURE() << "accepted";
    } catch (const ve::InputError& e) {
      const std::string msg = e.what();
      EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
      EXPECT_FALSE(e.file().empty()) << msg;
      EXPECT_EQ(msg.rfind(e.file() + ": ", 0), 0u) << msg;
    } catch (const std::exception& e) {
      ADD_FAILURE() << "not an InputError: " << e.what();
    }
  }
  EXPECT_GT(files, 0);
}

}  // namespace
