// The fixture of hostile_input_test.cpp: the good inputs every case starts from, made once in a temporary folder,
// and the case and result types. Its own file so that the cases read on their own.
#pragma once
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

inline const std::string kTools = VE_TOOLS_DIR;

inline std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

inline void spit(const fs::path& p, const std::string& bytes) {
  std::ofstream f(p, std::ios::binary | std::ios::trunc);
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

template <class T>
inline void patch(std::string& s, std::size_t offset, T v) {
  std::memcpy(s.data() + offset, &v, sizeof v);
}

inline std::string raw_bytes(const ve::Volume& v) {
  return std::string(reinterpret_cast<const char*>(v.bytes()), v.byte_size());
}

inline std::string gzip(const std::string& in) {
  const auto z = ve::deflate_bytes(std::span<const std::byte>(reinterpret_cast<const std::byte*>(in.data()), in.size()),
                                   ve::DeflateFormat::Gzip, 1);
  return std::string(reinterpret_cast<const char*>(z.data()), z.size());
}

// A NIfTI-2 header with no transform (pixdim scaling) and no extensions: the only way to write 100000^3.
inline std::string nifti2_header(int64_t nx, int64_t ny, int64_t nz, int16_t datatype) {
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
  // For a fault in a file that the culprit refers to (a header's data file, a folder's slice, a JSON's volume):
  // the files the message must name after the culprit, in order.
  std::vector<std::string> referred = {};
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

inline void HostileInput::make_inputs() {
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
  spit(at("short-data.nhdr"), "NRRD0004\ntype: short\ndimension: 3\nsizes: 4 4 4\nendian: little\nencoding: raw\n"
                              "data file: short-data.raw\n");
  spit(at("short-data.raw"), std::string(100, '\0'));
  spit(at("folder-data.nhdr"), "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n"
                               "data file: data-folder\n");
  fs::create_directories(at("data-folder"));
  spit(at("bad-gzip-data.nhdr"), "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 4 4 4\nencoding: gzip\n"
                                 "data file: bad-gzip-data.raw.gz\n");
  spit(at("bad-gzip-data.raw.gz"), std::string("\x1f\x8b\x08\x00garbage-that-does-not-inflate", 33));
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

  const std::string mhd_header = "ObjectType = Image\nNDims = 3\nDimSize = 20 18 16\nElementType = MET_SHORT\n"
                                 "BinaryDataByteOrderMSB = False\nElementDataFile = ";
  spit(at("nodata.mhd"), mhd_header + "missing.raw\n");
  spit(at("short.mhd"), mhd_header + "short.raw\n");
  spit(at("short.raw"), raw_bytes(ct).substr(0, 999));
  spit(at("fifo-data.mhd"), mhd_header + "fifo.raw\n");

  // ---- DICOM: a series of two slices, the second with its Image Position (Patient) overwritten by letters
  {
    std::vector<fs::path> slices;
    for (const auto& e : fs::directory_iterator(std::string(VE_TESTDATA_DIR) + "/pelvis-dicom"))
      slices.push_back(e.path());
    std::sort(slices.begin(), slices.end());
    fs::create_directories(at("broken-series"));
    fs::copy_file(slices[0], at("broken-series") / "slice-1.dcm");
    std::string second = slurp(slices[1]);
    const std::size_t tag = second.find(std::string("\x20\x00\x32\x00""DS", 6));  // explicit VR little endian
    ASSERT_NE(tag, std::string::npos);
    uint16_t length = 0;
    std::memcpy(&length, second.data() + tag + 6, 2);
    std::fill_n(second.begin() + static_cast<std::ptrdiff_t>(tag + 8), length, 'x');
    spit(at("broken-series") / "slice-2.dcm", second);
    // The second slice cut inside its header, where GDCM would fail an assertion.
    fs::create_directories(at("cut-series"));
    fs::copy_file(slices[0], at("cut-series") / "slice-1.dcm");
    spit(at("cut-series") / "slice-2.dcm", slurp(slices[1]).substr(0, 1000));
    // A file whose structure is sound but whose Recognition Code fails an assertion deep inside GDCM.
    fs::create_directories(at("gdcm-assert"));
    fs::copy_file(std::string(VE_TESTDATA_DIR) + "/fuzz/dicom_structure_fuzz/gdcm-asserts-on-recognition-code.dcm",
                  at("gdcm-assert") / "odd.dcm");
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
  spit(at("fields-chain.json"), R"({"objects": [{"label": 1, "field": "volume", "file": "missing-data.nhdr"}]})");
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

}  // namespace
