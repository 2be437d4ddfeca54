#include <gdcmAttribute.h>
#include <gdcmReader.h>
#include <gdcmWriter.h>

#include <chrono>

#include "io/volume_io.h"
#include "io/volume_io_testing.h"

namespace ve {
namespace {

using namespace ve::testing;

const std::string kPelvis = std::string(VE_TESTDATA_DIR) + "/pelvis-dicom";

std::vector<fs::path> pelvis_files() {
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(kPelvis)) files.push_back(e.path());
  std::sort(files.begin(), files.end());
  return files;
}

// Copies a slice, changing its header through `edit` (pixel data untouched).
void copy_slice(const fs::path& from, const fs::path& to, const std::function<void(gdcm::DataSet&)>& edit = {}) {
  if (!edit) {
    fs::copy_file(from, to, fs::copy_options::overwrite_existing);
    return;
  }
  gdcm::Reader r;
  r.SetFileName(from.c_str());
  ASSERT_TRUE(r.Read());
  edit(r.GetFile().GetDataSet());
  gdcm::Writer w;
  w.SetFile(r.GetFile());
  w.SetFileName(to.c_str());
  w.CheckFileMetaInformationOff();  // keep the slice's own meta header as it is
  ASSERT_TRUE(w.Write());
}

void set_series_uid(gdcm::DataSet& ds) {
  gdcm::Attribute<0x0020, 0x000e> a;
  a.SetValue("1.2.826.0.1.3680043.2.1125.99.1");
  ds.Replace(a.GetAsDataElement());
}

TEST(Dicom, PelvisSeriesInHounsfieldUnits) {
  const auto t0 = std::chrono::steady_clock::now();
  const Volume v = read_dicom_series(kPelvis);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("pelvis-dicom: %s, %s, read in %.3f s\n", v.grid().describe().c_str(), scalar_name(v.type()), seconds);
  const Grid& g = v.grid();
  EXPECT_EQ(g.size, (std::array<int64_t, 3>{512, 512, 20}));
  EXPECT_EQ(v.type(), ScalarType::Int16);  // uint16 storage with intercept -1024
  EXPECT_DOUBLE_EQ(g.spacing[0], 0.9765625);
  EXPECT_DOUBLE_EQ(g.spacing[1], 0.9765625);
  EXPECT_NEAR(g.spacing[2], 2.0, 1e-9);  // from the positions, not SliceThickness (3 mm)
  EXPECT_EQ(g.origin, (Vec3{-249.51171875, -437.51171875, -804.5}));  // the most inferior slice comes first
  for (int e = 0; e < 9; ++e) EXPECT_NEAR(g.direction[e], e % 4 == 0 ? 1.0 : 0.0, 1e-12);
  const auto [lo, hi] = v.value_range();
  EXPECT_EQ(lo, -1024);
  EXPECT_GE(hi, 1436);
  EXPECT_LE(hi, 3071);
  // The top slice (first file, z = -766.5) spans -1024 .. 1436 HU.
  double top_max = -1e9;
  for (int64_t j = 0; j < 512; ++j)
    for (int64_t i = 0; i < 512; ++i) top_max = std::max(top_max, v.value(i, j, 19));
  EXPECT_EQ(top_max, 1436);
  EXPECT_LT(v.value(2, 2, 10), -900);  // air outside the patient
}

TEST(Dicom, OrderComesFromPositionsNotFileNames) {
  TempDir dir;
  const auto files = pelvis_files();
  std::vector<fs::path> picked(files.begin(), files.begin() + 4);
  // Reverse the name order and add a file that is not DICOM: it is skipped.
  for (std::size_t i = 0; i < picked.size(); ++i)
    copy_slice(picked[i], dir.path() / ("slice" + std::to_string(picked.size() - i) + ".dcm"));
  write_bytes(dir.file("README.txt"), "not an image\n");
  const Volume shuffled = read_volume(dir.path().string());  // a folder is a DICOM series

  TempDir same;
  for (std::size_t i = 0; i < picked.size(); ++i) copy_slice(picked[i], same.path() / picked[i].filename());
  const Volume ordered = read_dicom_series(same.path().string());
  EXPECT_EQ(shuffled.grid().size[2], 4);
  expect_same_voxels(ordered, shuffled);
  expect_same_geometry(ordered.grid(), shuffled.grid(), 1e-12);
}

TEST(Dicom, RescalePerSliceAndNonUnitSlope) {
  TempDir dir;
  const auto files = pelvis_files();
  for (int i = 0; i < 3; ++i)
    copy_slice(files[i], dir.path() / files[i].filename(), [&](gdcm::DataSet& ds) {
      if (i != 1) return;
      gdcm::Attribute<0x0028, 0x1052> intercept;
      intercept.SetValue(-1000);
      ds.Replace(intercept.GetAsDataElement());
    });
  TempDir ref;
  for (int i = 0; i < 3; ++i) copy_slice(files[i], ref.path() / files[i].filename());
  const Volume a = read_dicom_series(dir.path().string()), b = read_dicom_series(ref.path().string());
  ASSERT_EQ(a.type(), ScalarType::Int16);
  // Files 0, 1, 2 sit at z = -766.5, -768.5, -770.5: sorted, file 1 is the middle slice.
  for (int64_t k = 0; k < 3; ++k)
    EXPECT_EQ(a.value(100, 200, k) - b.value(100, 200, k), k == 1 ? 24 : 0) << k;

  TempDir slope;
  for (int i = 0; i < 3; ++i)
    copy_slice(files[i], slope.path() / files[i].filename(), [&](gdcm::DataSet& ds) {
      gdcm::Attribute<0x0028, 0x1053> s;
      s.SetValue(0.5);
      ds.Replace(s.GetAsDataElement());
    });
  const Volume c = read_dicom_series(slope.path().string());
  ASSERT_EQ(c.type(), ScalarType::Float32);
  for (int64_t i : {0, 5000, 262143}) {
    const double stored = b.value(i) + 1024;
    EXPECT_DOUBLE_EQ(c.value(i), stored * 0.5 - 1024);
  }
}

TEST(Dicom, BadFoldersAreRefusedWithTheirName) {
  const auto files = pelvis_files();
  {
    TempDir dir;
    expect_input_error([&] { read_dicom_series(dir.path().string()); }, dir.path().string(), "empty folder");
    write_bytes(dir.file("notes.txt"), "hello");
    expect_input_error([&] { read_dicom_series(dir.path().string()); }, dir.path().string(), "no DICOM files");
    expect_input_error([&] { read_dicom_series(dir.file("notes.txt")); }, "notes.txt", "not a folder");
    expect_input_error([&] { read_dicom_series(dir.file("gone")); }, "gone", "no such folder");
  }
  {
    TempDir dir;
    copy_slice(files[0], dir.path() / "a.dcm");
    expect_input_error([&] { read_dicom_series(dir.path().string()); }, dir.path().string(), "2-D");
    copy_slice(files[1], dir.path() / "b.dcm", set_series_uid);
    copy_slice(files[2], dir.path() / "c.dcm");
    expect_input_error([&] { read_dicom_series(dir.path().string()); }, dir.path().string(), "mixes 2 series");
  }
  {
    TempDir dir;
    copy_slice(files[0], dir.path() / "a.dcm");
    copy_slice(files[1], dir.path() / "b.dcm", [](gdcm::DataSet& ds) {
      gdcm::Attribute<0x0028, 0x0010> rows;
      rows.SetValue(256);
      ds.Replace(rows.GetAsDataElement());
    });
    expect_input_error([&] { read_dicom_series(dir.path().string()); }, dir.path().string(), "mixes image sizes");
  }
  {
    TempDir dir;
    copy_slice(files[0], dir.path() / "a.dcm");
    copy_slice(files[0], dir.path() / "a-again.dcm");
    copy_slice(files[1], dir.path() / "b.dcm");
    expect_input_error([&] { read_dicom_series(dir.path().string()); }, dir.path().string(), "same position");
  }
  {
    TempDir dir;
    for (int i : {0, 1, 3}) copy_slice(files[i], dir.path() / files[i].filename());
    expect_input_error([&] { read_dicom_series(dir.path().string()); }, dir.path().string(), "uneven slice spacing");
  }
  {
    TempDir dir;
    copy_slice(files[0], dir.path() / "a.dcm");
    copy_slice(files[1], dir.path() / "b.dcm", [](gdcm::DataSet& ds) {
      gdcm::Attribute<0x0020, 0x0037> iop;
      const double v[6] = {0, 1, 0, 1, 0, 0};
      iop.SetValues(v);
      ds.Replace(iop.GetAsDataElement());
    });
    expect_input_error([&] { read_dicom_series(dir.path().string()); }, dir.path().string(), "orientations");
  }
  {
    TempDir dir;
    copy_slice(files[0], dir.path() / "a.dcm");
    std::string broken = read_bytes(files[1].string());
    broken.resize(broken.size() / 2);  // pixel data cut in half
    write_bytes(dir.file("b.dcm"), broken);
    // A slice's own fault names the folder the user gave, then the slice.
    expect_input_error_naming_both([&] { read_dicom_series(dir.path().string()); }, dir.path().string(), "b.dcm",
                                   "its slice file b.dcm: ");
  }
  {
    TempDir dir;
    copy_slice(files[0], dir.path() / "a.dcm");
    copy_slice(files[1], dir.path() / "b.dcm", [](gdcm::DataSet& ds) { ds.Remove(gdcm::Tag(0x0020, 0x0032)); });
    expect_input_error_naming_both([&] { read_dicom_series(dir.path().string()); }, dir.path().string(), "b.dcm",
                                   "no valid Image Position");
    const std::string with_slash = dir.path().string() + "/";
    expect_input_error_naming_both([&] { read_dicom_series(with_slash); }, with_slash, "b.dcm",
                                   "its slice file b.dcm: ");
  }
}

// Debian's GDCM asserts (aborting the process) on a file cut inside its header; every cut must instead be refused
// in one line that names the folder and the slice.
TEST(Dicom, ASliceCutAnywhereOrWithABrokenLengthIsRefused) {
  const auto files = pelvis_files();
  const std::string whole = read_bytes(files[1].string());
  std::size_t pixel_data = whole.find(std::string("\xe0\x7f\x10\x00", 4));
  ASSERT_NE(pixel_data, std::string::npos);
  TempDir dir;
  copy_slice(files[0], dir.path() / "a.dcm");
  int refused = 0;
  for (std::size_t cut = 135; cut < pixel_data + 64; cut += 13) {
    write_bytes(dir.file("b.dcm"), whole.substr(0, cut));
    expect_input_error_naming_both([&] { read_dicom_series(dir.path().string()); }, dir.path().string(), "b.dcm",
                                   "its slice file b.dcm: ");
    ++refused;
  }
  EXPECT_GT(refused, 50);
  // Cut inside the preamble, the file is no DICOM: the folder holds one slice.
  for (std::size_t cut : {0, 7, 64, 127, 131}) {
    write_bytes(dir.file("b.dcm"), whole.substr(0, cut));
    expect_input_error([&] { read_dicom_series(dir.path().string()); }, dir.path().string(), "a single 2-D slice");
  }
  // A length field made huge: the element would run past the end of the file.
  std::string broken = whole;
  const std::size_t rows = broken.find(std::string("\x28\x00\x10\x00US", 6));
  ASSERT_NE(rows, std::string::npos);
  broken[rows + 6] = '\xff';
  broken[rows + 7] = '\x7f';
  write_bytes(dir.file("b.dcm"), broken);
  expect_input_error_naming_both([&] { read_dicom_series(dir.path().string()); }, dir.path().string(), "b.dcm",
                                 "not a readable DICOM file");
}

}  // namespace
}  // namespace ve
