#include <nlohmann/json.hpp>

#include <cstdio>
#include <cstdlib>

#include <sys/wait.h>

#include "io/volume_io.h"
#include "io/volume_io_testing.h"

namespace ve {
namespace {

using namespace ve::testing;

const std::string kChest = std::string(VE_TESTDATA_DIR) + "/chest-cta/ct.nii.gz";

std::vector<std::string> files_in(const fs::path& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dir)) out.push_back(e.path().filename().string());
  std::sort(out.begin(), out.end());
  return out;
}

// The machine's physical memory from the kernel's own account, /proc/meminfo's MemTotal (kB), not from sysconf as
// the library reads it: the kernel derives both from the same page count, so half of it is the limit to the byte.
uint64_t mem_total_bytes() {
  std::ifstream in("/proc/meminfo");
  for (std::string key; in >> key;) {
    uint64_t kb = 0;
    std::string unit;
    in >> kb >> unit;
    if (key == "MemTotal:" && unit == "kB") return kb * 1024;
  }
  return 0;
}

TEST(VolumeIo, DefaultMemoryLimitIsHalfTheMachine) {
  const uint64_t total = mem_total_bytes();
  ASSERT_GT(total, 0u) << "no MemTotal in /proc/meminfo";
  EXPECT_EQ(ReadOptions::default_memory_limit(), total / 2);
  EXPECT_EQ(ReadOptions{}.max_bytes, total / 2);
}

TEST(VolumeIo, ReadVolumeChoosesByExtensionThenByContent) {
  TempDir dir;
  const Volume v = pattern_volume(ScalarType::Int16);
  for (const char* ext : {".nrrd", ".nii", ".nii.gz", ".mha"}) {
    SCOPED_TRACE(ext);
    const std::string named = dir.file(std::string("v") + ext);
    write_volume(v, named);
    expect_same_voxels(v, read_volume(named));
    const std::string anonymous = dir.file("v.vol");
    fs::copy_file(named, anonymous, fs::copy_options::overwrite_existing);
    const Volume r = read_volume(anonymous);
    expect_same_voxels(v, r);
    expect_same_geometry(v.grid(), r.grid());
  }
  write_bytes(dir.file("slice.dcm"), "x");
  expect_input_error([&] { read_volume(dir.file("slice.dcm")); }, "slice.dcm", "folder of the series");
  write_bytes(dir.file("noise.bin"), std::string(600, '\x07'));
  expect_input_error([&] { read_volume(dir.file("noise.bin")); }, "noise.bin", "unknown volume format");
  expect_input_error([&] { read_volume(dir.file("absent.nii")); }, "absent.nii", "no such file");
}

TEST(VolumeIo, WritesAreAtomic) {
  TempDir dir;
  const Volume good = pattern_volume(ScalarType::Float32);
  const std::string path = dir.file("out.nii.gz");
  write_volume(good, path);
  Volume bad = good.converted(ScalarType::Float32);  // a copy would share the voxels
  bad.data<float>()[3] = std::numeric_limits<float>::quiet_NaN();
  for (const char* name : {"out.nii.gz", "out.nrrd", "out.mha", "out.nii"})
    expect_input_error([&] { write_volume(bad, dir.file(name)); }, name, "NaN");
  // The earlier file is intact and nothing half-written is left beside it.
  expect_same_voxels(good, read_volume(path));
  EXPECT_EQ(files_in(dir.path()), std::vector<std::string>{"out.nii.gz"});

  expect_input_error([&] { write_volume(good, dir.file("out.tiff")); }, "out.tiff", "unknown output format");
  expect_input_error([&] { write_volume(good, dir.file("out.nhdr")); }, "out.nhdr", "detached");
  expect_input_error([&] { write_volume(Volume(), dir.file("empty.nrrd")); }, "empty.nrrd", "empty");
  EXPECT_EQ(files_in(dir.path()), std::vector<std::string>{"out.nii.gz"});

  write_volume(good, dir.file("sub/folder/out.nrrd"));  // folders are created
  expect_same_voxels(good, read_volume(dir.file("sub/folder/out.nrrd")));
}

TEST(VolumeIo, ChestCtaNiftiToNrrdToNiftiIsIdentical) {
  TempDir dir;
  const Volume a = read_volume(kChest);
  write_volume(a, dir.file("ct.nrrd"));
  const Volume b = read_volume(dir.file("ct.nrrd"));
  write_volume(b, dir.file("ct.nii.gz"));
  const Volume c = read_volume(dir.file("ct.nii.gz"));
  expect_same_voxels(a, b);
  expect_same_voxels(a, c);
  EXPECT_EQ(a.crc32(), c.crc32());
  expect_same_geometry(a.grid(), b.grid(), 1e-12);
  // NIfTI-1 keeps the affine in float32, which the source already was: nothing is lost.
  expect_same_geometry(a.grid(), c.grid(), 1e-9);
}

// ------------------------------------------------------------------------- the independent readers

std::string quoted(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

// Debian's python3 carries the Debian packages (nibabel, pydicom, gdcm); a python3 earlier in PATH may not.
std::string python() { return fs::exists("/usr/bin/python3") ? "/usr/bin/python3" : "python3"; }

bool is_dicom_folder(const fs::path& dir) {
  for (const auto& e : fs::directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    const std::string head = read_bytes(e.path().string()).substr(0, 132);
    if (head.size() == 132 && head.compare(128, 4, "DICM") == 0) return true;
  }
  return false;
}

std::vector<std::string> testdata_volumes() {
  std::vector<std::string> out;
  for (auto it = fs::recursive_directory_iterator(VE_TESTDATA_DIR); it != fs::recursive_directory_iterator(); ++it) {
    const auto& e = *it;
    // Fuzzer seeds are fragments made to be mangled (a detached header's data comes from the harness), not scans.
    if (e.is_directory() && e.path().filename() == "fuzz") {
      it.disable_recursion_pending();
      continue;
    }
    const std::string p = e.path().string();
    // 3D Slicer's layered segmentation is a 4D NRRD, not a scalar volume: read_volume refuses it by design, and
    // segmentation_io_test reads it (the flat Segmentation.seg.nrrd is a 3D label volume and stays here).
    if (e.path().filename() == "SegmentationOverlapping.seg.nrrd") continue;
    const auto ends = [&](const char* s) { return p.size() >= std::strlen(s) && p.compare(p.size() - std::strlen(s), std::string::npos, s) == 0; };
    if (e.is_directory() && is_dicom_folder(e.path())) out.push_back(p);
    if (e.is_regular_file() && (ends(".nii") || ends(".nii.gz") || ends(".nrrd") || ends(".nhdr"))) out.push_back(p);
  }
  std::sort(out.begin(), out.end());
  return out;
}

void expect_agreement(const Volume& ours, const nlohmann::json& theirs, const std::string& raw_path) {
  const Grid& g = ours.grid();
  ASSERT_EQ(theirs["size"].get<std::vector<int64_t>>(), std::vector<int64_t>(g.size.begin(), g.size.end()));
  const auto spacing = theirs["spacing"].get<std::vector<double>>();
  const auto origin = theirs["origin"].get<std::vector<double>>();
  const auto direction = theirs["direction"].get<std::vector<double>>();
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(g.spacing[a], spacing[a], 1e-6 * spacing[a]) << "spacing " << a;
    EXPECT_NEAR(g.origin[a], origin[a], 1e-4) << "origin " << a;
  }
  for (int e = 0; e < 9; ++e) EXPECT_NEAR(g.direction[e], direction[e], 1e-6) << "direction " << e;
  // World positions (LPS) of the corner voxels.
  for (int corner = 0; corner < 8; ++corner) {
    const Vec3 ijk{corner & 1 ? static_cast<double>(g.size[0] - 1) : 0.0,
                   corner & 2 ? static_cast<double>(g.size[1] - 1) : 0.0,
                   corner & 4 ? static_cast<double>(g.size[2] - 1) : 0.0};
    const Vec3 w = g.index_to_world(ijk);
    for (int r = 0; r < 3; ++r) {
      double t = origin[r];
      for (int c = 0; c < 3; ++c) t += direction[r * 3 + c] * spacing[c] * ijk[c];
      EXPECT_NEAR(w[r], t, 1e-3) << "corner " << corner << " row " << r;
    }
  }
  const std::string raw = read_bytes(raw_path);
  const auto n = static_cast<std::size_t>(g.voxel_count());
  ASSERT_EQ(raw.size(), n * sizeof(double));
  std::size_t differing = 0;
  for (std::size_t i = 0; i < n; ++i) {
    double t;
    std::memcpy(&t, raw.data() + i * sizeof(double), sizeof(double));
    const double o = ours.value(static_cast<int64_t>(i));
    const bool same = is_float(ours.type()) ? std::abs(o - t) <= 1e-6 * std::max(1.0, std::abs(t)) : o == t;
    if (!same && differing++ < 5) ADD_FAILURE() << "voxel " << i << ": ours " << o << ", theirs " << t;
  }
  EXPECT_EQ(differing, 0u);
}

TEST(VolumeIo, AgreesWithIndependentReadersOnAllTestData) {
  const std::string py = python();
  TempDir dir;
  const std::string script = std::string(VE_SOURCE_DIR) + "/scripts/independent_read.py";

  std::vector<std::string> volumes = testdata_volumes();
  ASSERT_GE(volumes.size(), 4u);
  // Our writers' output too, oblique and for the types the other tools know, and a NIfTI-2 made by nibabel.
  for (ScalarType t : {ScalarType::Int16, ScalarType::Float32, ScalarType::UInt8, ScalarType::Float64}) {
    for (const char* ext : {".nrrd", ".nii.gz"}) {
      const std::string p = dir.file(std::string("ours_") + scalar_name(t) + ext);
      write_volume(pattern_volume(t, oblique_grid({9, 8, 7})), p);
      volumes.push_back(p);
    }
  }
  const std::string nifti2 = dir.file("chest_nifti2.nii");
  volumes.push_back(nifti2);

  std::string cmd = py + " " + quoted(script) + " --out-dir " + quoted(dir.path().string()) + " --nifti2 " +
                    quoted(kChest) + " " + quoted(nifti2);
  for (const std::string& v : volumes) cmd += " " + quoted(v);
  FILE* pipe = ::popen(cmd.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::string out;
  char buf[4096];
  for (std::size_t n; (n = std::fread(buf, 1, sizeof buf, pipe)) > 0;) out.append(buf, n);
  const int status = ::pclose(pipe);
  if (WIFEXITED(status) && WEXITSTATUS(status) == 77)
    GTEST_SKIP() << "python3 lacks numpy, nibabel, pydicom or gdcm (make deps installs them)";
  ASSERT_EQ(status, 0) << cmd << "\n" << out;

  std::istringstream lines(out);
  std::string line;
  std::size_t index = 0;
  while (std::getline(lines, line)) {
    ASSERT_LT(index, volumes.size());
    const nlohmann::json theirs = nlohmann::json::parse(line);
    const std::string& path = volumes[index];
    SCOPED_TRACE(path);
    EXPECT_EQ(theirs["path"].get<std::string>(), path);
    const Volume ours = read_volume(path);
    expect_agreement(ours, theirs, dir.file(std::to_string(index) + ".raw"));
    if (theirs.contains("unu")) std::printf("%s: voxels also checked by teem's unu\n", path.c_str());
    ++index;
  }
  EXPECT_EQ(index, volumes.size());
  EXPECT_NE(out.find("\"format\": \"nifti2\""), std::string::npos) << "nibabel did not write NIfTI-2";
}

}  // namespace
}  // namespace ve
