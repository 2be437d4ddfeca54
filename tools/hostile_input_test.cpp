// Hostile inputs through the real binaries: truncated, mislabelled, oversized, NaN-laden, mismatched and malformed
// files, and command lines that ask for the impossible. Each case must end with the documented exit code (1 bad
// input, 2 usage; vecompare keeps idiff's 4 for an unreadable image), without a signal or a sanitizer report, and
// with one line on stderr that names the culprit, so that a user can tell which of several inputs to fix.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "path/camera.h"
#include "io/gzip.h"
#include "core/phantom.h"
#include "io/volume_io.h"

namespace fs = std::filesystem;

namespace {

const std::string kTools = VE_TOOLS_DIR;

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

void spit(const fs::path& p, const std::string& bytes) {
  std::ofstream f(p, std::ios::binary | std::ios::trunc);
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

template <class T>
void patch(std::string& s, std::size_t offset, T v) {
  std::memcpy(s.data() + offset, &v, sizeof v);
}

std::string raw_bytes(const ve::Volume& v) {
  return std::string(reinterpret_cast<const char*>(v.bytes()), v.byte_size());
}

std::string gzip(const std::string& in) {
  const auto z = ve::deflate_bytes(std::span<const std::byte>(reinterpret_cast<const std::byte*>(in.data()), in.size()),
                                   ve::DeflateFormat::Gzip, 1);
  return std::string(reinterpret_cast<const char*>(z.data()), z.size());
}

// A NIfTI-2 header with no transform (pixdim scaling) and no extensions: the only way to write 100000^3.
std::string nifti2_header(int64_t nx, int64_t ny, int64_t nz, int16_t datatype) {
  std::string h(544, '\0');
  patch<int32_t>(h, 0, 540);
  std::memcpy(h.data() + 4, "n+2\0\r\n\032\n", 8);
  patch<int16_t>(h, 12, datatype);
  const int64_t dim[8] = {3, nx, ny, nz, 1, 1, 1, 1};
  for (int i = 0; i < 8; ++i) patch<int64_t>(h, 16 + 8 * i, dim[i]);
  for (int i = 0; i < 8; ++i) patch<double>(h, 104 + 8 * i, 1.0);
  patch<int64_t>(h, 168, 544);
  return h;
}

struct Case {
  std::string name;
  std::string command;   // run in the scratch folder; the first word is a tool in VE_TOOLS_DIR
  int code;              // the exit code the documentation promises
  std::string culprit;   // what the one-line message must name: a file, or the offending option
};

struct Result {
  bool exited = false;
  int code = -1;
  int signal = 0;
  std::string err;
};

class HostileInput : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::temp_directory_path() / ("ve-hostile-" + std::to_string(::getpid())));
    fs::remove_all(*dir_);
    fs::create_directories(*dir_);
    make_inputs();
  }
  static void TearDownTestSuite() {
    std::error_code ec;
    if (!::testing::Test::HasFailure()) fs::remove_all(*dir_, ec);
    delete dir_;
    dir_ = nullptr;
  }

  static fs::path at(const std::string& name) { return *dir_ / name; }

  static Result run(const std::string& command) {
    const fs::path err = at("stderr.txt");
    // exec, so that a crash shows as the tool's own signal rather than as a shell's exit status.
    const std::string line = "cd '" + dir_->string() + "' && exec " + kTools + "/" + command + " >/dev/null 2>'" +
                             err.string() + "'";
    const int status = std::system(line.c_str());
    Result r;
    r.exited = WIFEXITED(status);
    r.code = r.exited ? WEXITSTATUS(status) : -1;
    r.signal = WIFSIGNALED(status) ? WTERMSIG(status) : 0;
    r.err = slurp(err);
    return r;
  }

  static void build_octree(const std::string& args) {
    const Result r = run("vebuild-octree " + args);
    ASSERT_EQ(r.code, 0) << "vebuild-octree " << args << ": " << r.err;
  }

  static void make_inputs();
  static void check(const std::vector<Case>& table);

  static fs::path* dir_;
};

fs::path* HostileInput::dir_ = nullptr;

void HostileInput::make_inputs() {
  // The good inputs every case but one starts from: a small sphere phantom, two labels, an octree, a scene, a
  // three-frame camera path looking at the sphere from outside the volume, markers and keyframes.
  ve::Grid g;
  g.size = {20, 18, 16};
  g.spacing = {1.0, 1.0, 1.5};
  g.origin = {-10, -9, -12};
  const ve::Vec3 centre = g.index_to_world({9.5, 8.5, 7.5});
  const ve::Volume ct = ve::sample_phantom(ve::sphere_phantom(centre, 5.0, 100.0, 1000.0), g, ve::ScalarType::Int16);
  ve::write_volume(ct, at("ct.nrrd").string());
  ve::write_volume(ct, at("ct.nii").string());
  ve::Volume labels(g, ve::ScalarType::UInt8);
  for (int64_t k = 0; k < g.size[2]; ++k)
    for (int64_t j = 0; j < g.size[1]; ++j)
      for (int64_t i = 0; i < g.size[0]; ++i)
        labels.set_value(g.linear_index(i, j, k), i < 6 ? 1 : (k > 10 ? 2 : 0));
  ve::write_volume(labels, at("labels.nrrd").string());

  ve::Volume other = ct.converted(ve::ScalarType::Int16);
  other.set_value(0, 1234);
  ve::write_volume(other, at("other-ct.nrrd").string());

  ve::Grid smaller = g;
  smaller.size[2] = 15;
  ve::write_volume(ve::Volume(smaller, ve::ScalarType::UInt8), at("labels-smaller-grid.nrrd").string());
  ve::Grid shifted = g;
  shifted.origin[0] += 3.0;
  ve::write_volume(ve::Volume(shifted, ve::ScalarType::UInt8), at("labels-shifted-grid.nrrd").string());
  ve::Volume fractional(g, ve::ScalarType::Float32);
  fractional.set_value(5, 0.5);
  ve::write_volume(fractional, at("labels-fractional.nrrd").string());
  ve::Volume negative(g, ve::ScalarType::Int16);
  negative.set_value(5, -1);
  ve::write_volume(negative, at("labels-negative.nrrd").string());
  ve::Grid flat = g;
  flat.size[2] = 1;
  ve::write_volume(ve::Volume(flat, ve::ScalarType::Int16), at("flat.nrrd").string());

  build_octree("--volume ct.nrrd --labels labels.nrrd --macro-cell 4 --output scene.veoct");
  build_octree("--volume ct.nrrd --macro-cell 4 --output organ-only.veoct");
  build_octree("--volume other-ct.nrrd --labels labels.nrrd --macro-cell 4 --output other.veoct");

  spit(at("scene.json"), R"({"surfaces": [{"name": "sphere", "object": 0, "threshold": 0, "opacity": 1},
    {"name": "left", "object": 1, "threshold": 0, "color": [0.2, 0.4, 1], "opacity": 0.5}]})");
  spit(at("scene-composite.json"),
       R"({"surfaces": [{"name": "left", "object": 1, "threshold": 0, "opacity": {"facing": 0.1, "edge": 0.8}},
    {"name": "sphere", "object": 0, "threshold": 0}], "depth_cue": {"near_mm": 1, "far_mm": 50},
    "behind_wall_tint": {"color": [1, 1, 0], "near_mm": 1, "far_mm": 4}})");
  std::vector<ve::CameraFrame> frames(3);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    frames[i].eye = {centre[0] - 40.0 + 5.0 * double(i), centre[1], centre[2]};
    frames[i].look_at = centre;
    frames[i].up = {0, 0, 1};
  }
  ve::write_camera_path(at("camera.json").string(), frames);
  spit(at("markers.json"), R"({"coordinates": "index", "markers": [{"label": 1, "point": [9, 8, 7], "radius_mm": 2},
    {"label": 2, "point": [2, 2, 2]}]})");
  spit(at("keyframes.json"), R"({"points": [[0, 0, 0], [5, 5, 5], [10, 0, 10]]})");

  // ---- NIfTI: ct.nii is 352 header bytes (with the extension flag) and int16 voxels.
  const std::string nii = slurp(at("ct.nii"));
  spit(at("truncated-header.nii"), nii.substr(0, 200));
  spit(at("truncated-data.nii"), nii.substr(0, nii.size() - 100));
  std::string s = nii;
  std::memcpy(s.data() + 344, "xyz\0", 4);
  spit(at("wrong-magic.nii"), s);
  s = nii;
  patch<int32_t>(s, 0, 999);
  spit(at("wrong-header-size.nii"), s);
  s = nii;
  patch<int16_t>(s, 70, 128);  // RGB
  spit(at("rgb.nii"), s);
  s = nii;
  patch<int16_t>(s, 40, 4);
  patch<int16_t>(s, 48, 2);  // two volumes in time
  spit(at("two-volumes.nii"), s);
  spit(at("huge.nii"), nifti2_header(100000, 100000, 100000, 4) + std::string(64, '\0'));
  {
    ve::Grid fg = g;
    fg.size = {4, 4, 4};
    ve::Volume f(fg, ve::ScalarType::Float32);
    ve::write_volume(f, at("float.nii").string());
    std::string b = slurp(at("float.nii"));
    patch<float>(b, 352 + 4 * 10, std::numeric_limits<float>::quiet_NaN());
    spit(at("nan.nii"), b);
    fs::remove(at("float.nii"));
  }
  const std::string nii_gz = gzip(nii);
  spit(at("truncated.nii.gz"), nii_gz.substr(0, nii_gz.size() / 2));
  spit(at("empty.nii"), "");

  // ---- NRRD
  const std::string raw_header =
      "NRRD0004\ntype: short\ndimension: 3\nsizes: 20 18 16\nendian: little\nencoding: raw\n\n";
  spit(at("truncated.nrrd"), raw_header + raw_bytes(ct).substr(0, 1000));
  spit(at("wrong-magic.nrrd"), "NRRX0004\n" + raw_header.substr(9) + raw_bytes(ct));
  spit(at("huge.nrrd"), "NRRD0004\ntype: short\ndimension: 3\nsizes: 100000 100000 100000\nendian: little\n"
                        "encoding: raw\n\n" + std::string(64, '\0'));
  spit(at("bomb.nrrd"), "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 1000 1000 1000\nencoding: gzip\n\n" +
                            gzip(std::string(4096, '\0')));
  spit(at("block-type.nrrd"), "NRRD0004\ntype: block\nblock size: 4\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n\n" +
                                  std::string(32, '\0'));
  {
    std::string voxels(2 * 2 * 2 * 4, '\0');
    patch<float>(voxels, 4 * 3, std::numeric_limits<float>::quiet_NaN());
    spit(at("nan.nrrd"),
         "NRRD0004\ntype: float\ndimension: 3\nsizes: 2 2 2\nendian: little\nencoding: raw\n\n" + voxels);
  }
  spit(at("missing-data.nhdr"), "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n"
                                "data file: nowhere.raw\n");
  spit(at("bad-gzip.nrrd"), "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 4 4 4\nencoding: gzip\n\n" +
                                std::string("\x1f\x8b\x08\x00garbage-that-does-not-inflate", 33));
  spit(at("two-d.nrrd"), "NRRD0004\ntype: uchar\ndimension: 2\nsizes: 4 4\nencoding: raw\n\n" + std::string(16, '\0'));
  spit(at("zero-spacing.nrrd"), "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\n"
                                "space directions: (1,0,0) (0,0,0) (0,0,1)\nencoding: raw\n\n" + std::string(8, '\0'));

  // ---- MetaImage
  const std::string mha_header = "ObjectType = Image\nNDims = 3\nDimSize = 20 18 16\nElementType = MET_SHORT\n"
                                 "BinaryDataByteOrderMSB = False\nElementDataFile = LOCAL\n";
  spit(at("truncated.mha"), mha_header + raw_bytes(ct).substr(0, 999));
  spit(at("array-type.mha"), "NDims = 3\nDimSize = 2 2 2\nElementType = MET_FLOAT_ARRAY\nElementDataFile = LOCAL\n" +
                                 std::string(64, '\0'));
  spit(at("huge.mha"), "NDims = 3\nDimSize = 100000 100000 100000\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n");
  spit(at("garbage.mha"), std::string("\x7f\x45\x4c\x46\x02\x01\x01\x00\x00\x00\x00", 11) + std::string(100, '\xff'));
  {
    std::string voxels(8 * 4, '\0');
    patch<float>(voxels, 4, std::numeric_limits<float>::infinity());
    spit(at("inf.mha"), "NDims = 3\nDimSize = 2 2 2\nElementType = MET_FLOAT\nElementDataFile = LOCAL\n" + voxels);
  }

  // ---- Octree files
  const std::string oct = slurp(at("scene.veoct"));
  spit(at("truncated.veoct"), oct.substr(0, oct.size() / 2));
  s = oct;
  s[0] = 'X';
  spit(at("wrong-magic.veoct"), s);
  s = oct;
  s[s.size() / 2] = static_cast<char>(s[s.size() / 2] ^ 0x10);
  spit(at("bit-flip.veoct"), s);
  s = oct;
  patch<uint32_t>(s, 8, 2);
  spit(at("version-2.veoct"), s);
  spit(at("empty.veoct"), "");

  // ---- JSON
  spit(at("scene-broken.json"), R"({"surfaces": [{"threshold": 0},)");
  {
    std::string many = R"({"surfaces": [)";
    for (int i = 0; i < 17; ++i) many += std::string(i ? "," : "") + R"({"threshold": )" + std::to_string(i) + "}";
    spit(at("scene-17-surfaces.json"), many + "]}");
  }
  spit(at("scene-colour.json"), R"({"surfaces": [{"threshold": 0, "color": [2, 0, 0]}]})");
  spit(at("scene-opacity.json"), R"({"surfaces": [{"threshold": 0, "opacity": 0}]})");
  spit(at("scene-string-threshold.json"), R"({"surfaces": [{"threshold": "high"}]})");
  spit(at("scene-view-opacity.json"), R"({"surfaces": [{"threshold": 0, "opacity": {"facing": 0.1, "edge": 2}}]})");
  spit(at("scene-view-opacity-key.json"),
       R"({"surfaces": [{"threshold": 0, "opacity": {"facing": 0.1, "edge": 0.8, "power": 2}}]})");
  spit(at("scene-depth-cue.json"), R"({"surfaces": [{"threshold": 0}], "depth_cue": {"near_mm": 50, "far_mm": 5}})");
  spit(at("scene-tint-nan.json"),
       R"({"surfaces": [{"threshold": 0}], "behind_wall_tint": {"color": [1, 0, 0], "near_mm": NaN, "far_mm": 5}})");
  spit(at("scene-misspelt-key.json"), R"({"surfaces": [{"threshold": 0, "colour": [1, 0, 0]}]})");
  spit(at("scene-huge-threshold.json"), R"({"surfaces": [{"threshold": 1e300}]})");
  spit(at("camera-misspelt-key.json"), R"({"frames": [{"eye": [0, 0, 0], "look_at": [1, 0, 0], "fov": 30}]})");
  spit(at("scene-deep.json"), std::string(200, '[') + std::string(200, ']'));
  spit(at("scene-array.json"), "[1, 2, 3]");
  spit(at("camera-broken.json"), R"({"frames": [{"eye": [0, 0, 0], "look_at": [1, 0, 0])");
  spit(at("camera-nan.json"), R"({"frames": [{"eye": [NaN, 0, 0], "look_at": [1, 0, 0]}]})");
  spit(at("camera-inf.json"), R"({"frames": [{"eye": [1e999, 0, 0], "look_at": [1, 0, 0]}]})");
  spit(at("camera-far.json"), R"({"frames": [{"eye": [1e300, 0, 0], "look_at": [1, 0, 0]}]})");
  spit(at("camera-same.json"), R"({"frames": [{"eye": [1, 2, 3], "look_at": [1, 2, 3]}]})");
  spit(at("camera-empty.json"), R"({"frames": []})");
  spit(at("camera-up.json"), R"({"frames": [{"eye": [0, 0, 0], "look_at": [0, 0, 5], "up": [0, 0, 1]}]})");
  spit(at("camera-fov.json"), R"({"frames": [{"eye": [0, 0, 0], "look_at": [1, 0, 0], "fov_deg": 180}]})");
  spit(at("camera-coordinates.json"),
       R"({"coordinates": "voxels", "frames": [{"eye": [0, 0, 0], "look_at": [1, 0, 0]}]})");
  spit(at("camera-eye-string.json"), R"({"frames": [{"eye": "here", "look_at": [1, 0, 0]}]})");
  spit(at("markers-outside.json"), R"({"coordinates": "index", "markers": [{"label": 1, "point": [500, 0, 0]}]})");
  spit(at("markers-world-outside.json"),
       R"({"coordinates": "world", "markers": [{"label": 1, "point": [0, 0, -9000]}]})");
  spit(at("markers-broken.json"), R"({"coordinates": "index", "markers": [)");
  spit(at("markers-swallowed.json"), R"({"coordinates": "index", "markers": [{"label": 1, "point": [9, 8, 7],
      "radius_mm": 1}, {"label": 2, "point": [9, 8, 7], "radius_mm": 3}, {"label": 3, "point": [2, 2, 2]}]})");
  spit(at("markers-label-0.json"), R"({"coordinates": "index", "markers": [{"label": 0, "point": [1, 1, 1]}]})");
  spit(at("markers-inf.json"), R"({"coordinates": "index", "markers": [{"label": 1, "point": [-1e999, 1, 1]}]})");
  spit(at("seeds-outside.json"), R"({"coordinates": "index", "seeds": [{"point": [-3, 4, 4]}]})");
  spit(at("keyframes-one-point.json"), R"({"points": [[1, 2, 3], [1, 2, 3]]})");
  spit(at("keyframes-broken.json"), R"({"points": [[1, 2, 3], [4, 5)");
  spit(at("markups-system.mrk.json"), R"({"markups": [{"coordinateSystem": "XYZ", "controlPoints": []}]})");
  spit(at("fields-missing-volume.json"),
       R"({"objects": [{"label": 1, "field": "volume", "file": "no-such-field.nrrd"}]})");
  spit(at("fields-broken.json"), R"({"objects": [{"label": 1,)");
  spit(at("fields-label-0.json"), R"({"objects": [{"label": 0}]})");
  spit(at("fields-kind.json"), R"({"objects": [{"label": 1, "field": "sparkly"}]})");
  {
    ve::Grid fg = g;
    fg.size = {4, 4, 4};
    fg.origin = g.index_to_world({18, 0, 0});  // sticks out of the scan on the first axis
    ve::write_volume(ve::Volume(fg, ve::ScalarType::Float32), at("field-outside.nrrd").string());
    spit(at("fields-box-outside.json"),
         R"({"objects": [{"label": 3, "field": "volume", "file": "field-outside.nrrd"}]})");
  }
  // Special files: opening a FIFO blocks until someone writes to it, so a reader that opens before it checks hangs.
  spit(at("fifo-data.nhdr"), "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\ndata file: fifo.raw\n");
  ASSERT_EQ(::mkfifo(at("fifo.raw").c_str(), 0600), 0);
  ASSERT_EQ(::mkfifo(at("fifo.json").c_str(), 0600), 0);
  ASSERT_EQ(::mkfifo(at("fifo.veoct").c_str(), 0600), 0);
  fs::create_directories(at("folder.veoct"));
  fs::create_directories(at("folder.json"));
  fs::create_directories(at("not-dicom"));
  spit(at("not-dicom/readme.txt"), "no images here\n");
  spit(at("ct.xyz"), "neither NIfTI nor NRRD nor MetaImage\n");
  spit(at("not-an-image.png"), "PNG? no.\n");
}

// A command line of good options with some replaced: `changes` is "--option value ..." pairs; an option already
// there gets the new value, others are added (CLI11 refuses an option given twice).
std::string with_changes(const std::string& tool, const std::string& base, const std::string& changes) {
  const auto words = [](const std::string& text) {
    std::vector<std::string> w;
    std::istringstream in(text);
    for (std::string x; in >> x;) w.push_back(x);
    return w;
  };
  std::vector<std::string> args = words(base);
  const std::vector<std::string> c = words(changes);
  for (std::size_t i = 0; i + 1 < c.size(); i += 2) {
    auto it = std::find(args.begin(), args.end(), c[i]);
    if (it != args.end()) {
      *(it + 1) = c[i + 1];
    } else {
      args.push_back(c[i]);
      args.push_back(c[i + 1]);
    }
  }
  std::string out = tool;
  for (const auto& a : args) out += " " + a;
  return out;
}

std::string render(const std::string& changes) {
  return with_changes("verender",
                      "--volume ct.nrrd --labels labels.nrrd --octree scene.veoct --scene scene.json "
                      "--camera camera.json --size 32x24 --output out/frame_%04d.png",
                      changes);
}

std::string octree(const std::string& changes) {
  return with_changes("vebuild-octree", "--volume ct.nrrd --labels labels.nrrd --macro-cell 4 --output built.veoct",
                      changes);
}

std::vector<Case> volume_cases() {
  return {
      // NIfTI
      {"nifti truncated header", octree("--volume truncated-header.nii"), 1, "truncated-header.nii"},
      {"nifti truncated data", render("--volume truncated-data.nii"), 1, "truncated-data.nii"},
      {"nifti wrong magic", octree("--volume wrong-magic.nii"), 1, "wrong-magic.nii"},
      {"nifti wrong header size", octree("--volume wrong-header-size.nii"), 1, "wrong-header-size.nii"},
      {"nifti RGB datatype", octree("--volume rgb.nii"), 1, "rgb.nii"},
      {"nifti 4-D with two volumes", octree("--volume two-volumes.nii"), 1, "two-volumes.nii"},
      {"nifti-2 of 100000^3 voxels", octree("--volume huge.nii"), 1, "huge.nii"},
      {"nifti NaN voxel", octree("--volume nan.nii"), 1, "nan.nii"},
      {"nifti gzip truncated", octree("--volume truncated.nii.gz"), 1, "truncated.nii.gz"},
      {"nifti empty file", render("--volume empty.nii"), 1, "empty.nii"},
      {"nifti labels truncated", render("--labels truncated-data.nii"), 1, "truncated-data.nii"},
      // NRRD
      {"nrrd truncated data", octree("--volume truncated.nrrd"), 1, "truncated.nrrd"},
      {"nrrd wrong magic", octree("--volume wrong-magic.nrrd"), 1, "wrong-magic.nrrd"},
      {"nrrd 100000^3 voxels", render("--volume huge.nrrd"), 1, "huge.nrrd"},
      {"nrrd gzip bomb", octree("--volume bomb.nrrd"), 1, "bomb.nrrd"},
      {"nrrd block type", octree("--volume block-type.nrrd"), 1, "block-type.nrrd"},
      {"nrrd NaN voxel", octree("--volume nan.nrrd"), 1, "nan.nrrd"},
      {"nrrd detached data file missing", octree("--volume missing-data.nhdr"), 1, "nowhere.raw"},
      {"nrrd gzip garbage", octree("--volume bad-gzip.nrrd"), 1, "bad-gzip.nrrd"},
      {"nrrd 2-D image", octree("--volume two-d.nrrd"), 1, "two-d.nrrd"},
      {"nrrd zero spacing", octree("--volume zero-spacing.nrrd"), 1, "zero-spacing.nrrd"},
      {"scan one voxel thick", octree("--volume flat.nrrd"), 1, "flat.nrrd"},
      // MetaImage
      {"metaimage truncated", octree("--volume truncated.mha"), 1, "truncated.mha"},
      {"metaimage array type", octree("--volume array-type.mha"), 1, "array-type.mha"},
      {"metaimage 100000^3 voxels", octree("--volume huge.mha"), 1, "huge.mha"},
      {"metaimage binary garbage", octree("--volume garbage.mha"), 1, "garbage.mha"},
      {"metaimage infinite voxel", octree("--volume inf.mha"), 1, "inf.mha"},
      // Other volume inputs
      {"volume missing", octree("--volume no-such-scan.nrrd"), 1, "no-such-scan.nrrd"},
      {"volume folder without DICOM", octree("--volume not-dicom"), 1, "not-dicom"},
      {"volume unknown format", octree("--volume ct.xyz"), 1, "ct.xyz"},
      {"volume a device", octree("--volume /dev/zero"), 1, "/dev/zero"},
      {"nrrd data file a FIFO", octree("--volume fifo-data.nhdr"), 1, "fifo.raw"},
      {"vesegment truncated input",
       "vesegment grow --input truncated.nrrd --start 100 --stop 0 --step 10 --objects 1 --output g.nrrd", 1,
       "truncated.nrrd"},
  };
}

std::vector<Case> labels_and_octree_cases() {
  return {
      // Labels on another grid, or no labels at all
      {"labels on a smaller grid (octree)", octree("--labels labels-smaller-grid.nrrd"), 1, "labels-smaller-grid.nrrd"},
      {"labels on a shifted grid (render)", render("--labels labels-shifted-grid.nrrd"), 1, "labels-shifted-grid.nrrd"},
      {"labels fractional", octree("--labels labels-fractional.nrrd"), 1, "labels-fractional.nrrd"},
      {"labels negative", octree("--labels labels-negative.nrrd"), 1, "labels-negative.nrrd"},
      {"marker volume on another grid",
       "vesegment markers --input ct.nrrd --markers labels-smaller-grid.nrrd --output m.nrrd", 1,
       "labels-smaller-grid.nrrd"},
      // Octree files
      {"octree truncated", render("--octree truncated.veoct"), 1, "truncated.veoct"},
      {"octree wrong magic", render("--octree wrong-magic.veoct"), 1, "wrong-magic.veoct"},
      {"octree bit flip", render("--octree bit-flip.veoct"), 1, "bit-flip.veoct"},
      {"octree version 2", render("--octree version-2.veoct"), 1, "version-2.veoct"},
      {"octree empty", render("--octree empty.veoct"), 1, "empty.veoct"},
      {"octree missing", render("--octree no-such.veoct"), 1, "no-such.veoct"},
      {"octree a FIFO", render("--octree fifo.veoct"), 1, "fifo.veoct"},
      {"octree a folder", render("--octree folder.veoct"), 1, "folder.veoct"},
      {"octree of another scan", render("--octree other.veoct"), 1, "other.veoct"},
      {"octree without labels, labels given", render("--octree organ-only.veoct"), 1, "organ-only.veoct"},
  };
}

std::vector<Case> json_cases() {
  return {
      // Scene JSON
      {"scene broken JSON", render("--scene scene-broken.json"), 1, "scene-broken.json"},
      {"scene 17 surfaces", render("--scene scene-17-surfaces.json"), 1, "scene-17-surfaces.json"},
      {"scene colour out of range", render("--scene scene-colour.json"), 1, "scene-colour.json"},
      {"scene opacity 0", render("--scene scene-opacity.json"), 1, "scene-opacity.json"},
      {"scene threshold a string", render("--scene scene-string-threshold.json"), 1, "scene-string-threshold.json"},
      {"scene view-dependent edge opacity 2", render("--scene scene-view-opacity.json"), 1, "scene-view-opacity.json"},
      {"scene view-dependent opacity key misspelt", render("--scene scene-view-opacity-key.json"), 1,
       "scene-view-opacity-key.json"},
      {"scene depth cue far before near", render("--scene scene-depth-cue.json"), 1, "scene-depth-cue.json"},
      {"scene tint distance NaN", render("--scene scene-tint-nan.json"), 1, "scene-tint-nan.json"},
      {"scene key misspelt (colour)", render("--scene scene-misspelt-key.json"), 1, "scene-misspelt-key.json"},
      {"scene threshold beyond float", render("--scene scene-huge-threshold.json"), 1, "scene-huge-threshold.json"},
      {"camera key misspelt (fov)", render("--camera camera-misspelt-key.json"), 1, "camera-misspelt-key.json"},
      {"scene nested 200 deep", render("--scene scene-deep.json"), 1, "scene-deep.json"},
      {"scene a FIFO", render("--scene fifo.json"), 1, "fifo.json"},
      {"scene a folder", render("--scene folder.json"), 1, "folder.json"},
      {"scene an array", render("--scene scene-array.json"), 1, "scene-array.json"},
      // Camera path JSON
      {"camera broken JSON", render("--camera camera-broken.json"), 1, "camera-broken.json"},
      {"camera eye NaN", render("--camera camera-nan.json"), 1, "camera-nan.json"},
      {"camera eye infinite", render("--camera camera-inf.json"), 1, "camera-inf.json"},
      {"camera eye on look_at", render("--camera camera-same.json"), 1, "camera-same.json"},
      {"camera eye 1e300 mm away", render("--camera camera-far.json"), 1, "camera-far.json"},
      {"camera no frames", render("--camera camera-empty.json"), 1, "camera-empty.json"},
      {"camera up along the view", render("--camera camera-up.json"), 1, "camera-up.json"},
      {"camera fov 180", render("--camera camera-fov.json"), 1, "camera-fov.json"},
      {"camera unknown coordinates", render("--camera camera-coordinates.json"), 1, "camera-coordinates.json"},
      {"camera eye a string", render("--camera camera-eye-string.json"), 1, "camera-eye-string.json"},
      {"camera missing", render("--camera no-such-camera.json"), 1, "no-such-camera.json"},
      // Numeric options: NaN passes CLI11's range checks unless refused
      {"EST gate NaN", render("--est-min-pixels nan"), 2, "--est-min-pixels"},
      {"footprint gate NaN", render("--footprint-min-pixels nan"), 2, "--footprint-min-pixels"},
      {"sub-cell gate NaN", render("--subcell-min-pixels NaN"), 2, "--subcell-min-pixels"},
      // Markers and seeds
      {"markers outside the volume", "vesegment markers --input ct.nrrd --markers markers-outside.json --output m.nrrd",
       1, "markers-outside.json"},
      {"markers world point outside",
       "vesegment markers --input ct.nrrd --markers markers-world-outside.json --output m.nrrd", 1,
       "markers-world-outside.json"},
      {"markers broken JSON", "vesegment markers --input ct.nrrd --markers markers-broken.json --output m.nrrd", 1,
       "markers-broken.json"},
      {"markers of one label inside another's",
       "vesegment markers --input ct.nrrd --markers markers-swallowed.json --output m.nrrd", 1,
       "markers-swallowed.json"},
      {"markers label 0", "vesegment markers --input ct.nrrd --markers markers-label-0.json --output m.nrrd", 1,
       "markers-label-0.json"},
      {"markers infinite point", "vesegment markers --input ct.nrrd --markers markers-inf.json --output m.nrrd", 1,
       "markers-inf.json"},
      {"seeds outside the volume",
       "vesegment grow --input ct.nrrd --start 500 --stop 0 --step 100 --seeds seeds-outside.json --output g.nrrd", 1,
       "seeds-outside.json"},
      // Keyframes and Slicer markups
      {"keyframes one distinct point", "vepath --keyframes keyframes-one-point.json --frames 10 --output p.json", 1,
       "keyframes-one-point.json"},
      {"keyframes broken JSON", "vepath --keyframes keyframes-broken.json --frames 10 --output p.json", 1,
       "keyframes-broken.json"},
      {"markups unknown coordinate system", "vepath --keyframes markups-system.mrk.json --frames 10 --output p.json", 1,
       "markups-system.mrk.json"},
      // Object fields
      {"fields volume file missing", octree("--fields fields-missing-volume.json"), 1, "no-such-field.nrrd"},
      {"fields broken JSON", octree("--fields fields-broken.json"), 1, "fields-broken.json"},
      {"fields label 0", octree("--fields fields-label-0.json"), 1, "fields-label-0.json"},
      {"fields unknown kind", octree("--fields fields-kind.json"), 1, "fields-kind.json"},
      {"fields box outside the scan", octree("--fields fields-box-outside.json"), 1, "field-outside.nrrd"},
  };
}

std::vector<Case> command_line_cases() {
  return {
      // Frames, sizes and other command-line mistakes
      {"frames beyond the path", render("--frames 5-9"), 2, "--frames 5-9"},
      {"frames reversed", render("--frames 2-1"), 2, "--frames 2-1"},
      {"frames not a range", render("--frames first"), 2, "--frames first"},
      {"shard index beyond count", render("--shard 3/2"), 2, "--shard"},
      {"size zero", render("--size 0x10"), 2, "--size 0x10"},
      {"size not WxH", render("--size big"), 2, "--size big"},
      {"size 100000 square", render("--size 100000x100000"), 2, "--size 100000x100000"},
      {"size 16384 square, 11 GB of buffers", render("--size 16384x16384"), 2, "--size 16384x16384"},
      {"size negative", render("--size 64x-64"), 2, "--size 64x-64"},
      {"several frames, no pattern", render("--output out/frame.png"), 2, "out/frame.png"},
      {"output pattern with %s", render("--output out/frame_%s.png"), 2, "out/frame_%s.png"},
      {"unknown method", render("--method magic"), 2, "--method"},
      {"samples 3", render("--samples 3"), 2, "--samples"},
      {"samples NaN", render("--samples nan"), 2, "--samples"},
      {"behind-wall pattern with %s", render("--behind-wall out/behind_%s.exr"), 2, "out/behind_%s.exr"},
      {"behind-wall image over the scene", render("--frames 1 --behind-wall scene.json"), 2, "scene.json"},
      {"unknown option", render("--colour red"), 2, "--colour"},
      {"macro-cell 1", octree("--macro-cell 1"), 2, "--macro-cell"},
      {"required option missing", "vebuild-octree --output x.veoct", 2, "--volume"},
      {"frames into a file, not a folder", render("--frames 0 --output ct.nrrd/frame_%04d.png"), 1, "ct.nrrd"},
      // Outputs that would replace an input
      {"render stats over the scene", render("--stats scene.json"), 2, "scene.json"},
      {"render frame over the camera path", render("--frames 1 --output camera.json"), 2, "camera.json"},
      {"octree over the scan", octree("--output ct.nrrd"), 2, "ct.nrrd"},
      {"octree over the scan via ..", octree("--output out/../ct.nrrd"), 2, "ct.nrrd"},
      {"octree report over the labels", octree("--report labels.nrrd"), 2, "labels.nrrd"},
      {"segmentation over its input", "vesegment grow --input ct.nrrd --start 500 --stop 0 --step 100 --output ct.nrrd",
       2, "ct.nrrd"},
      {"path over its keyframes", "vepath --keyframes keyframes.json --frames 10 --output keyframes.json", 2,
       "keyframes.json"},
      // Segmentation and path parameters that are not numbers, or absurd (CLI::Range and plain comparisons let NaN
      // through; a Gaussian of 1e6 mm used to run for minutes, one of 1e300 to overflow its radius)
      {"grow threshold NaN",
       "vesegment grow --input ct.nrrd --objects 1 --start nan --stop 0 --step 100 --output g.nrrd", 2, "--start"},
      {"watershed sigma wider than the scan", "vesegment watershed --input ct.nrrd --sigma-mm 1e6 --output g.nrrd", 2,
       "--sigma-mm"},
      {"markers sigma NaN", "vesegment markers --input ct.nrrd --markers markers.json --sigma-mm nan --output m.nrrd",
       2, "--sigma-mm"},
      {"field smoothing wider than the scan",
       "vesegment field --input ct.nrrd --labels labels.nrrd --label 1 --smooth-mm 1e300 --output g.nrrd", 2,
       "--smooth-mm"},
      {"field margin NaN",
       "vesegment field --input ct.nrrd --labels labels.nrrd --label 1 --margin-mm nan --output g.nrrd", 2,
       "--margin-mm"},
      {"synth lesion value NaN", "vesegment synth --input ct.nrrd --sphere 2,2,2 --hu nan --output g.nrrd", 2, "--hu"},
      {"sweep threshold NaN", "vesegment sweep --field ct.nrrd --centre 2,2,2 --from nan --to 100", 2, "--from"},
      {"path look-ahead NaN", "vepath --keyframes keyframes.json --frames 10 --look-ahead-mm nan --output p.json", 2,
       "--look-ahead-mm"},
      // vecompare keeps idiff's codes: 4 for a file that cannot be read
      {"vecompare unreadable image", "vecompare not-an-image.png not-an-image.png", 4, "not-an-image.png"},
  };
}

// Runs a table; the groups are separate tests so that each stays well inside ctest's timeout under sanitizers.
void HostileInput::check(const std::vector<Case>& table) {
  const ::testing::TestResult& result = *::testing::UnitTest::GetInstance()->current_test_info()->result();
  int passed = 0;
  for (const Case& c : table) {
    SCOPED_TRACE(c.name + ": " + c.command);
    const int parts_before = result.total_part_count();
    const Result r = run(c.command);
    ASSERT_TRUE(r.exited) << "killed by signal " << r.signal << "\n" << r.err;
    EXPECT_EQ(r.code, c.code) << r.err;
    EXPECT_EQ(r.err.find("Sanitizer"), std::string::npos) << r.err;
    EXPECT_EQ(r.err.find("runtime error"), std::string::npos) << r.err;
    ASSERT_FALSE(r.err.empty());
    std::string line = r.err;
    if (line.back() == '\n') line.pop_back();
    EXPECT_EQ(line.find('\n'), std::string::npos) << "more than one line:\n" << r.err;
    EXPECT_NE(line.find(c.culprit), std::string::npos) << "'" << line << "' does not name " << c.culprit;
    if (result.total_part_count() == parts_before) ++passed;
  }
  // A refused run writes nothing.
  for (const char* name : {"built.veoct", "g.nrrd", "m.nrrd", "p.json", "x.veoct"})
    EXPECT_FALSE(fs::exists(at(name))) << name << " was written by a failing run";
  EXPECT_FALSE(fs::exists(at("out")) && !fs::is_empty(at("out"))) << "a refused render wrote frames";
  std::printf("hostile inputs: %d of %zu cases passed\n", passed, table.size());
}

TEST(HostileInputTable, HoldsAtLeastFortyCases) {
  const std::size_t n = volume_cases().size() + labels_and_octree_cases().size() + json_cases().size() +
                        command_line_cases().size();
  EXPECT_GE(n, 40u);
  std::printf("hostile inputs: %zu cases in all\n", n);
}

// The control: the good inputs the cases start from do work, so each refusal is the changed input's doing.
TEST_F(HostileInput, TheGoodInputsWork) {
  for (const std::string& command :
       {octree("--output ok.veoct"), render("--output ok/frame_%04d.png"),
        render("--output ok/aa_%04d.png --samples 4 --behind-wall ok/behind_%04d.exr --scene scene-composite.json"),
        std::string("vesegment markers --input ct.nrrd --markers markers.json --output ok-markers.nrrd"),
        std::string("vepath --keyframes keyframes.json --frames 10 --output ok-path.json")}) {
    const Result r = run(command);
    EXPECT_EQ(r.code, 0) << command << "\n" << r.err;
  }
  EXPECT_TRUE(fs::exists(at("ok/frame_0002.png")));
  EXPECT_TRUE(fs::exists(at("ok/aa_0002.png")));
  EXPECT_TRUE(fs::exists(at("ok/behind_0002.exr")));
}

TEST_F(HostileInput, MalformedVolumes) { check(volume_cases()); }
TEST_F(HostileInput, MismatchedLabelsAndDamagedOctrees) { check(labels_and_octree_cases()); }
TEST_F(HostileInput, MalformedAndOutOfRangeJson) { check(json_cases()); }
TEST_F(HostileInput, CommandLineMistakesAndOverwrites) { check(command_line_cases()); }

}  // namespace
