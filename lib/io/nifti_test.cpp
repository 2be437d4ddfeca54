#include <chrono>

#include "io/gzip.h"
#include "io/volume_io_detail.h"
#include "io/volume_io.h"
#include "io/volume_io_testing.h"

namespace ve {
namespace {

using namespace ve::testing;

int16_t datatype_code(ScalarType t) {
  switch (t) {
    case ScalarType::UInt8: return 2;
    case ScalarType::Int8: return 256;
    case ScalarType::UInt16: return 512;
    case ScalarType::Int16: return 4;
    case ScalarType::Int32: return 8;
    case ScalarType::Float32: return 16;
    case ScalarType::Float64: return 64;
  }
  return 0;
}

template <class T>
void put(std::string& s, std::size_t offset, T v, bool big_endian) {
  std::string b;
  append(b, v, big_endian);
  s.replace(offset, sizeof(T), b);
}

// The fields a test sets; everything else stays zero.
struct Spec {
  std::array<int64_t, 8> dim{3, 1, 1, 1, 1, 1, 1, 1};
  int datatype = 4;
  std::array<double, 8> pixdim{1, 1, 1, 1, 1, 1, 1, 1};
  double vox_offset = 0;  // 0: right after the header and the 4 extension bytes
  double slope = 1, inter = 0;
  int units = 2;
  int qform_code = 0, sform_code = 0;
  std::array<double, 6> quatern{};  // b c d, offsets x y z
  std::array<double, 12> srow{};
  std::string magic;  // empty: the right one for the version
};

Spec spec_for(const Volume& v) {
  Spec s;
  const Grid& g = v.grid();
  s.dim = {3, g.size[0], g.size[1], g.size[2], 1, 1, 1, 1};
  s.datatype = datatype_code(v.type());
  s.pixdim = {1, g.spacing[0], g.spacing[1], g.spacing[2], 1, 1, 1, 1};
  s.sform_code = 2;
  const Mat3 m = g.index_to_world_linear();
  for (int r = 0; r < 3; ++r) {
    const double flip = r < 2 ? -1.0 : 1.0;  // LPS -> RAS
    for (int c = 0; c < 3; ++c) s.srow[r * 4 + c] = flip * m[r * 3 + c];
    s.srow[r * 4 + 3] = flip * g.origin[r];
  }
  return s;
}

std::string nifti1_header(const Spec& s, bool be) {
  std::string h(352, '\0');
  put<int32_t>(h, 0, 348, be);
  for (int i = 0; i < 8; ++i) put<int16_t>(h, 40 + 2 * i, static_cast<int16_t>(s.dim[i]), be);
  put<int16_t>(h, 70, static_cast<int16_t>(s.datatype), be);
  for (int i = 0; i < 8; ++i) put<float>(h, 76 + 4 * i, static_cast<float>(s.pixdim[i]), be);
  put<float>(h, 108, static_cast<float>(s.vox_offset == 0 ? 352 : s.vox_offset), be);
  put<float>(h, 112, static_cast<float>(s.slope), be);
  put<float>(h, 116, static_cast<float>(s.inter), be);
  h[123] = static_cast<char>(s.units);
  put<int16_t>(h, 252, static_cast<int16_t>(s.qform_code), be);
  put<int16_t>(h, 254, static_cast<int16_t>(s.sform_code), be);
  for (int i = 0; i < 6; ++i) put<float>(h, 256 + 4 * i, static_cast<float>(s.quatern[i]), be);
  for (int i = 0; i < 12; ++i) put<float>(h, 280 + 4 * i, static_cast<float>(s.srow[i]), be);
  h.replace(344, 4, s.magic.empty() ? std::string("n+1\0", 4) : s.magic);
  return h;
}

std::string nifti2_header(const Spec& s, bool be) {
  std::string h(544, '\0');
  put<int32_t>(h, 0, 540, be);
  h.replace(4, 8, s.magic.empty() ? std::string("n+2\0\r\n\032\n", 8) : s.magic);
  put<int16_t>(h, 12, static_cast<int16_t>(s.datatype), be);
  for (int i = 0; i < 8; ++i) put<int64_t>(h, 16 + 8 * i, s.dim[i], be);
  for (int i = 0; i < 8; ++i) put<double>(h, 104 + 8 * i, s.pixdim[i], be);
  put<int64_t>(h, 168, static_cast<int64_t>(s.vox_offset == 0 ? 544 : s.vox_offset), be);
  put<double>(h, 176, s.slope, be);
  put<double>(h, 184, s.inter, be);
  put<int32_t>(h, 344, s.qform_code, be);
  put<int32_t>(h, 348, s.sform_code, be);
  for (int i = 0; i < 6; ++i) put<double>(h, 352 + 8 * i, s.quatern[i], be);
  for (int i = 0; i < 12; ++i) put<double>(h, 400 + 8 * i, s.srow[i], be);
  put<int32_t>(h, 500, s.units, be);
  return h;
}

std::string gz(const std::string& s) {
  const auto z = deflate_bytes(std::span<const std::byte>(reinterpret_cast<const std::byte*>(s.data()), s.size()),
                               DeflateFormat::Gzip, 6);
  return std::string(reinterpret_cast<const char*>(z.data()), z.size());
}

std::string voxels(const Volume& v, bool be) { return be ? swapped_bytes(v) : raw_bytes(v); }

TEST(Nifti, WrittenFilesReadBackForEveryTypeAndOrientation) {
  TempDir dir;
  for (ScalarType t : kAllTypes) {
    for (const char* ext : {".nii", ".nii.gz"}) {
      SCOPED_TRACE(std::string(scalar_name(t)) + ext);
      const Volume v = pattern_volume(t);
      const std::string path = dir.file(std::string("v_") + scalar_name(t) + ext);
      write_volume(v, path);
      const Volume r = read_nifti(path);
      expect_same_voxels(v, r);
      expect_same_geometry(v.grid(), r.grid());
    }
  }
}

TEST(Nifti, WriterSetsQformToo) {
  TempDir dir;
  Grid swapped = oblique_grid();
  swapped.direction = {0, 1, 0, 1, 0, 0, 0, 0, 1};  // i and j exchanged: a 180-degree quaternion with qfac -1
  Grid flipped = oblique_grid();
  flipped.direction = {-1, 0, 0, 0, 1, 0, 0, 0, -1};
  for (const Grid& g : {oblique_grid(), swapped, flipped}) {
    const Volume v = pattern_volume(ScalarType::Int16, g);
    const std::string path = dir.file("q.nii");
    write_volume(v, path);
    std::string bytes = read_bytes(path);
    put<int16_t>(bytes, 254, 0, false);  // sform_code: unknown, so the qform must carry the geometry
    for (int i = 0; i < 12; ++i) put<float>(bytes, 280 + 4 * i, 1e6f, false);
    write_bytes(path, bytes);
    const Volume r = read_nifti(path);
    expect_same_geometry(v.grid(), r.grid(), 2e-6);
    expect_same_voxels(v, r);
  }
}

TEST(Nifti, SformPreferredOverQformAndPixdimLast) {
  TempDir dir;
  const Volume v = pattern_volume(ScalarType::UInt8);
  Spec s = spec_for(v);
  s.qform_code = 1;  // a qform that disagrees: identity rotation, other offsets
  s.quatern = {0, 0, 0, 100, 200, 300};
  const std::string a = dir.file("a.nii");
  write_bytes(a, nifti1_header(s, false) + raw_bytes(v));
  expect_same_geometry(v.grid(), read_nifti(a).grid());

  s.sform_code = 0;
  write_bytes(a, nifti1_header(s, false) + raw_bytes(v));
  Grid q = read_nifti(a).grid();
  EXPECT_NEAR(q.origin[0], -100, 1e-9);  // RAS (100, 200, 300) is LPS (-100, -200, 300)
  EXPECT_NEAR(q.origin[1], -200, 1e-9);
  EXPECT_NEAR(q.origin[2], 300, 1e-9);
  EXPECT_NEAR(q.direction[0], -1, 1e-12);
  EXPECT_NEAR(q.direction[4], -1, 1e-12);
  EXPECT_NEAR(q.direction[8], 1, 1e-12);
  EXPECT_NEAR(q.spacing[1], 1.3, 1e-6);

  s.qform_code = 0;
  s.pixdim[0] = -1;  // qfac only matters to the qform
  write_bytes(a, nifti1_header(s, false) + raw_bytes(v));
  const Grid p = read_nifti(a).grid();
  EXPECT_EQ(p.origin, (Vec3{0, 0, 0}));
  EXPECT_EQ(p.direction, (Mat3{-1, 0, 0, 0, -1, 0, 0, 0, 1}));
  EXPECT_NEAR(p.spacing[2], 2.1, 1e-6);
}

TEST(Nifti, QformWithReflectionAndNegativePixdim) {
  TempDir dir;
  const Volume v = pattern_volume(ScalarType::Int16);
  Spec s = spec_for(v);
  s.sform_code = 0;
  s.qform_code = 1;
  // 90 degrees about z: b = c = 0, d = sin(45), so RAS i -> +y, j -> -x; qfac -1 flips k.
  s.quatern = {0, 0, std::sqrt(0.5), 10, 20, 30};
  s.pixdim = {-1, 2, -3, 4, 1, 1, 1, 1};
  const std::string a = dir.file("r.nii");
  write_bytes(a, nifti1_header(s, false) + raw_bytes(v));
  const Grid g = read_nifti(a).grid();
  EXPECT_NEAR(g.spacing[0], 2, 1e-6);
  EXPECT_NEAR(g.spacing[1], 3, 1e-6);
  EXPECT_NEAR(g.spacing[2], 4, 1e-6);
  // RAS columns: i = (0,1,0), j = -3*(-1,0,0)/3 = (1,0,0), k = (0,0,-1); in LPS rows 0 and 1 change sign.
  const Mat3 want{0, -1, 0, -1, 0, 0, 0, 0, -1};
  for (int e = 0; e < 9; ++e) EXPECT_NEAR(g.direction[e], want[e], 1e-6) << e;
  EXPECT_NEAR(g.origin[0], -10, 1e-6);
  EXPECT_NEAR(g.origin[1], -20, 1e-6);
}

TEST(Nifti, BigEndianAndNifti2ForEveryType) {
  TempDir dir;
  for (ScalarType t : kAllTypes) {
    const Volume v = pattern_volume(t);
    const Spec s = spec_for(v);
    for (bool be : {false, true}) {
      SCOPED_TRACE(std::string(scalar_name(t)) + (be ? " big-endian" : " little-endian"));
      const std::string one = dir.file("one.nii"), two = dir.file("two.nii.gz");
      write_bytes(one, nifti1_header(s, be) + voxels(v, be));
      write_bytes(two, gz(nifti2_header(s, be) + voxels(v, be)));
      const Volume a = read_nifti(one), b = read_nifti(two);
      expect_same_voxels(v, a);
      expect_same_voxels(v, b);
      expect_same_geometry(v.grid(), a.grid());
      expect_same_geometry(v.grid(), b.grid(), 1e-12);  // NIfTI-2 keeps doubles
    }
  }
}

TEST(Nifti, ExtensionsAreSkipped) {
  TempDir dir;
  const Volume v = pattern_volume(ScalarType::Int32);
  Spec s = spec_for(v);
  s.vox_offset = 352 + 32;
  std::string h = nifti1_header(s, false);
  h[348] = 1;  // an extension follows
  std::string ext(32, 'x');
  const std::string p = dir.file("ext.nii.gz");
  write_bytes(p, gz(h + ext + raw_bytes(v)));
  expect_same_voxels(v, read_nifti(p));
  write_bytes(dir.file("ext.nii"), h + ext + raw_bytes(v));
  expect_same_voxels(v, read_nifti(dir.file("ext.nii")));
}

TEST(Nifti, ExtensionsAreReadWhenAskedFor) {
  TempDir dir;
  const Volume v = pattern_volume(ScalarType::UInt8);
  for (bool be : {false, true}) {
    SCOPED_TRACE(be ? "big endian" : "little endian");
    Spec s = spec_for(v);
    s.vox_offset = 352 + 32 + 16;
    std::string h = nifti1_header(s, be);
    h[348] = 1;
    std::string ext;
    append<int32_t>(ext, 32, be);
    append<int32_t>(ext, 30, be);
    ext += std::string("<LabelTable/>\0\0\0\0\0\0\0\0\0\0\0", 24);
    append<int32_t>(ext, 16, be);
    append<int32_t>(ext, 0, be);
    ext += "12345678";
    for (const char* name : {"ext.nii", "ext.nii.gz"}) {
      SCOPED_TRACE(name);
      const std::string bytes = h + ext + voxels(v, be);
      write_bytes(dir.file(name), std::string(name).ends_with(".gz") ? gz(bytes) : bytes);
      const io::NiftiContents c = io::read_nifti_contents(dir.file(name), {});
      expect_same_voxels(v, c.volume);
      ASSERT_EQ(c.extensions.size(), 2u);
      EXPECT_EQ(c.extensions[0].code, 30);
      EXPECT_EQ(c.extensions[0].data.substr(0, 13), "<LabelTable/>");
      EXPECT_EQ(c.extensions[0].data.size(), 24u);
      EXPECT_EQ(c.extensions[1].code, 0);
      EXPECT_EQ(c.extensions[1].data, "12345678");
    }
  }
  // No extension flag, or an esize of 0 (padding up to vox_offset): no extensions, the voxels read all the same.
  Spec s = spec_for(v);
  s.vox_offset = 352 + 16;
  std::string h = nifti1_header(s, false);
  write_bytes(dir.file("none.nii"), h + std::string(16, '\0') + raw_bytes(v));
  EXPECT_TRUE(io::read_nifti_contents(dir.file("none.nii"), {}).extensions.empty());
  h[348] = 1;
  write_bytes(dir.file("none.nii"), h + std::string(16, '\0') + raw_bytes(v));
  EXPECT_TRUE(io::read_nifti_contents(dir.file("none.nii"), {}).extensions.empty());
}

TEST(Nifti, CorruptExtensionsAreRefused) {
  TempDir dir;
  const Volume v = pattern_volume(ScalarType::UInt8);
  Spec s = spec_for(v);
  s.vox_offset = 352 + 32;
  std::string h = nifti1_header(s, false);
  h[348] = 1;
  const std::string p = dir.file("bad.nii.gz");
  for (int32_t esize : {48, 4, -16, 0x7fffffff}) {
    SCOPED_TRACE(esize);
    std::string ext;
    append<int32_t>(ext, esize);
    append<int32_t>(ext, 0);
    ext += std::string(24, 'x');
    write_bytes(p, gz(h + ext + raw_bytes(v)));
    expect_input_error([&] { io::read_nifti_contents(p, {}); }, p, "does not fit between the header and vox_offset");
    // The plain reader skips extensions unread, as before.
    expect_same_voxels(v, read_nifti(p));
  }
}

TEST(Nifti, ConcatenatedGzipMembersAreOneStream) {
  TempDir dir;
  const Volume v = pattern_volume(ScalarType::UInt16);
  const std::string p = dir.file("multi.nii.gz");
  write_bytes(p, gz(nifti1_header(spec_for(v), false)) + gz(raw_bytes(v)));
  expect_same_voxels(v, read_nifti(p));
}

Volume with_scaling(ScalarType stored, double slope, double inter, const std::function<void(Volume&)>& fill,
                    const TempDir& dir) {
  Grid g;
  g.size = {4, 3, 2};
  Volume v(g, stored);
  fill(v);
  Spec s = spec_for(v);
  s.slope = slope;
  s.inter = inter;
  const std::string p = dir.file("scaled.nii");
  write_bytes(p, nifti1_header(s, false) + raw_bytes(v));
  return read_nifti(p);
}

TEST(Nifti, ScalingKeepsIntegersWhenItCanAndFloatOtherwise) {
  TempDir dir;
  const auto ramp = [](Volume& v) {
    for (int64_t i = 0; i < v.grid().voxel_count(); ++i) v.set_value(i, static_cast<double>(i * 100));
  };
  // CT stored as uint16 with intercept -1024: Hounsfield units fit int16.
  Volume a = with_scaling(ScalarType::UInt16, 1, -1024, ramp, dir);
  EXPECT_EQ(a.type(), ScalarType::Int16);
  EXPECT_EQ(a.value(0), -1024);
  EXPECT_EQ(a.value(23), 2300 - 1024);
  // Already fits: the stored type stays.
  Volume b = with_scaling(ScalarType::Int16, 1, -1000, ramp, dir);
  EXPECT_EQ(b.type(), ScalarType::Int16);
  EXPECT_EQ(b.value(5), -500);
  // uint8 + 100 exceeds 255: int16.
  Volume c = with_scaling(ScalarType::UInt8, 1, 100, [](Volume& v) { v.set_value(3, 200); }, dir);
  EXPECT_EQ(c.type(), ScalarType::Int16);
  EXPECT_EQ(c.value(3), 300);
  EXPECT_EQ(c.value(0), 100);
  // A fractional intercept or a slope other than 1: float32.
  Volume d = with_scaling(ScalarType::Int16, 1, 0.5, ramp, dir);
  EXPECT_EQ(d.type(), ScalarType::Float32);
  EXPECT_FLOAT_EQ(static_cast<float>(d.value(2)), 200.5f);
  Volume e = with_scaling(ScalarType::Int16, 2, -3, ramp, dir);
  EXPECT_EQ(e.type(), ScalarType::Float32);
  EXPECT_FLOAT_EQ(static_cast<float>(e.value(2)), 397.0f);
  // Slope 0 means "not scaled".
  Volume f = with_scaling(ScalarType::Int16, 0, 55, ramp, dir);
  EXPECT_EQ(f.type(), ScalarType::Int16);
  EXPECT_EQ(f.value(2), 200);
  // float64 stays float64.
  Volume h = with_scaling(ScalarType::Float64, 0.5, 1, ramp, dir);
  EXPECT_EQ(h.type(), ScalarType::Float64);
  EXPECT_DOUBLE_EQ(h.value(4), 201);
}

TEST(Nifti, WideIntegersNarrowedWhenTheyFit) {
  TempDir dir;
  Grid g;
  g.size = {3, 2, 2};
  Volume ref(g, ScalarType::Int32);
  std::string data;
  for (int64_t i = 0; i < 12; ++i) {
    ref.set_value(i, static_cast<double>(i - 5));
    append<int64_t>(data, i - 5);
  }
  Spec s = spec_for(ref);
  s.datatype = 1024;  // int64
  const std::string p = dir.file("wide.nii");
  write_bytes(p, nifti1_header(s, false) + data);
  expect_same_voxels(ref, read_nifti(p));
  std::string big = data;
  big.replace(8, 8, std::string("\0\0\0\0\1\0\0\0", 8));  // 2^32
  write_bytes(p, nifti1_header(s, false) + big);
  expect_input_error([&] { read_nifti(p); }, p, "does not fit");
}

TEST(Nifti, FourDimensionsWithOneVolumeAccepted) {
  TempDir dir;
  const Volume v = pattern_volume(ScalarType::Int16);
  Spec s = spec_for(v);
  s.dim[0] = 4;
  const std::string p = dir.file("t1.nii");
  write_bytes(p, nifti1_header(s, false) + raw_bytes(v));
  expect_same_voxels(v, read_nifti(p));
  s.dim[4] = 2;
  write_bytes(p, nifti1_header(s, false) + raw_bytes(v) + raw_bytes(v));
  expect_input_error([&] { read_nifti(p); }, p, "2 volumes");
}

TEST(Nifti, MalformedFilesAreRefusedWithTheFileName) {
  TempDir dir;
  const Volume v = pattern_volume(ScalarType::Float32);
  const Spec good = spec_for(v);
  const std::string header = nifti1_header(good, false), data = raw_bytes(v);
  const std::string p = dir.file("bad-file.nii"), pz = dir.file("bad-file.nii.gz");
  const auto refused = [&](const std::string& bytes, const std::string& what, bool compress = false) {
    SCOPED_TRACE(what);
    const std::string& target = compress ? pz : p;
    write_bytes(target, compress ? gz(bytes) : bytes);
    expect_input_error([&] { read_nifti(target); }, target, what);
  };

  refused("", "truncated");
  refused(header.substr(0, 200), "truncated");
  refused(header + data.substr(0, data.size() - 1), "truncated");
  refused(header + data + "xx", "bytes more than");
  refused(header.substr(0, 200), "truncated", true);
  refused(header + data.substr(0, 100), "truncated", true);
  refused(header + data + "extra", "inflate past", true);
  {
    std::string z = gz(header + data);
    z[z.size() / 2] = static_cast<char>(z[z.size() / 2] ^ 0x55);
    z[z.size() / 2 + 1] = static_cast<char>(z[z.size() / 2 + 1] ^ 0x55);
    write_bytes(pz, z);
    expect_input_error([&] { read_nifti(pz); }, pz, "");
    write_bytes(pz, gz(header + data).substr(0, 40));
    expect_input_error([&] { read_nifti(pz); }, pz, "");
  }
  refused(std::string(352, 'x') + data, "not a NIfTI");
  {
    Spec s = good;
    s.magic = std::string("ni1\0", 4);
    refused(nifti1_header(s, false) + data, "pair");
    s.magic = std::string("abc\0", 4);
    refused(nifti1_header(s, false) + data, "magic");
  }
  {
    Spec s = good;
    s.datatype = 128;
    refused(nifti1_header(s, false) + data, "datatype 128 (RGB)");
    s.datatype = 77;
    refused(nifti1_header(s, false) + data, "datatype 77");
  }
  {
    Spec s = good;
    s.dim[0] = 2;
    refused(nifti1_header(s, false) + data, "2-D");
    s.dim[0] = 9;
    refused(nifti1_header(s, false) + data, "dim[0]");
    s.dim[0] = 3;
    s.dim[2] = -4;
    refused(nifti1_header(s, false) + data, "dim[2]");
  }
  {
    // 32767^3 float32 voxels: far over the limit, refused before any allocation.
    Spec s = good;
    s.dim = {3, 32767, 32767, 32767, 1, 1, 1, 1};
    refused(nifti1_header(s, false) + data, "limit");
    refused(nifti1_header(s, false) + data, "", true);
    // NIfTI-2 sizes whose product overflows 64 bits.
    s.dim = {3, int64_t{1} << 40, int64_t{1} << 40, 4, 1, 1, 1, 1};
    refused(nifti2_header(s, false) + data, "overflow");
  }
  {
    Spec s = good;
    s.dim = {3, 100, 100, 100, 1, 1, 1, 1};
    write_bytes(p, nifti1_header(s, false) + data);
    ReadOptions small;
    small.max_bytes = 1000;
    expect_input_error([&] { read_nifti(p, small); }, p, "limit");
  }
  {
    Spec s = good;
    s.vox_offset = 100;
    refused(nifti1_header(s, false) + data, "vox_offset");
    s.vox_offset = 1e12;
    refused(nifti1_header(s, false) + data, "truncated");
    refused(nifti1_header(s, false) + data, "extensions", true);
  }
  {
    Spec s = good;
    s.srow = {};  // sform of zeros: no geometry
    refused(nifti1_header(s, false) + data, "voxel size");
  }
  {
    Volume nan = v;
    nan.data<float>()[7] = std::numeric_limits<float>::quiet_NaN();
    refused(header + raw_bytes(nan), "NaN");
    Volume inf(v.grid(), ScalarType::Float64);
    inf.data<double>()[3] = -std::numeric_limits<double>::infinity();
    Spec s = good;
    s.datatype = 64;
    refused(nifti1_header(s, false) + raw_bytes(inf), "infinite", true);
  }
  expect_input_error([&] { read_nifti(dir.file("missing.nii")); }, "missing.nii", "no such file");
}

// The read time is a benchmark (volume_io_bench.cpp, BM_ReadChestCta), not a test.
TEST(Nifti, ChestCtaReadsWithItsHeadersGrid) {
  const std::string path = std::string(VE_TESTDATA_DIR) + "/chest-cta/ct.nii.gz";
  const Volume v = read_nifti(path);
  EXPECT_EQ(v.type(), ScalarType::Int16);
  EXPECT_EQ(v.grid().size, (std::array<int64_t, 3>{120, 126, 164}));
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(v.grid().spacing[a], 1.5, 1e-6);
  // The NIfTI affine diag(-1.5, -1.5, 1.5) is +x +y +z in LPS.
  EXPECT_EQ(v.grid().direction, (Mat3{1, 0, 0, 0, 1, 0, 0, 0, 1}));
  const auto [lo, hi] = v.value_range();
  EXPECT_EQ(lo, -1078);
  EXPECT_EQ(hi, 3343);
}

}  // namespace
}  // namespace ve
