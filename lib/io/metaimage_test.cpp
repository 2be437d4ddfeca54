#include "io/gzip.h"
#include "io/volume_io.h"
#include "io/volume_io_testing.h"

namespace ve {
namespace {

using namespace ve::testing;

std::string zlib(const std::string& s) {
  const auto z = deflate_bytes(std::span<const std::byte>(reinterpret_cast<const std::byte*>(s.data()), s.size()),
                               DeflateFormat::Zlib, 6);
  return std::string(reinterpret_cast<const char*>(z.data()), z.size());
}

Volume small_volume(ScalarType t = ScalarType::Int16) {
  Grid g;
  g.size = {4, 3, 2};
  g.spacing = {0.5, 0.75, 2.5};
  g.origin = {10, -20, 30.5};
  // Axis i along +y, axis j along -x, axis k along +z: a matrix that is not its own transpose, so reading
  // TransformMatrix by rows instead of by axes would show.
  g.direction = {0, -1, 0, 1, 0, 0, 0, 0, 1};
  return pattern_volume(t, g);
}

std::string header(const std::string& type, const std::string& extra, const std::string& datafile = "LOCAL") {
  return "ObjectType = Image\nNDims = 3\nBinaryData = True\n" + extra +
         "TransformMatrix = 0 1 0 -1 0 0 0 0 1\nOffset = 10 -20 30.5\nAnatomicalOrientation = LPI\n"
         "ElementSpacing = 0.5 0.75 2.5\nDimSize = 4 3 2\nElementType = " +
         type + "\nElementDataFile = " + datafile + "\n";
}

TEST(MetaImage, WrittenFilesReadBackForEveryTypeAndOrientation) {
  TempDir dir;
  for (ScalarType t : kAllTypes) {
    SCOPED_TRACE(scalar_name(t));
    const Volume v = pattern_volume(t);
    const std::string path = dir.file(std::string("v_") + scalar_name(t) + ".mha");
    write_volume(v, path);
    const Volume r = read_metaimage(path);
    expect_same_voxels(v, r);
    expect_same_geometry(v.grid(), r.grid(), 1e-12);
  }
}

TEST(MetaImage, TransformMatrixListsTheAxes) {
  TempDir dir;
  const Volume v = small_volume();
  const std::string p = dir.file("m.mha");
  write_bytes(p, header("MET_SHORT", "BinaryDataByteOrderMSB = False\n") + raw_bytes(v));
  const Volume r = read_metaimage(p);
  expect_same_voxels(v, r);
  expect_same_geometry(v.grid(), r.grid(), 1e-12);
  // The world position of voxel (1, 0, 0) is one i step along +y from the origin.
  const Vec3 w = r.grid().index_to_world({1, 0, 0});
  EXPECT_DOUBLE_EQ(w[0], 10);
  EXPECT_DOUBLE_EQ(w[1], -19.5);
}

TEST(MetaImage, RawCompressedDetachedAndBigEndian) {
  TempDir dir;
  for (ScalarType t : {ScalarType::Int16, ScalarType::Float32, ScalarType::UInt16, ScalarType::Int8}) {
    const Volume v = small_volume(t);
    const std::string met = t == ScalarType::Int16     ? "MET_SHORT"
                            : t == ScalarType::Float32 ? "MET_FLOAT"
                            : t == ScalarType::UInt16  ? "MET_USHORT"
                                                       : "MET_CHAR";
    for (bool be : {false, true}) {
      SCOPED_TRACE(met + (be ? " MSB" : " LSB"));
      const std::string order = std::string("ElementByteOrderMSB = ") + (be ? "True" : "False") + "\n";
      const std::string data = be ? swapped_bytes(v) : raw_bytes(v);
      const std::string z = zlib(data);
      const std::string mha = dir.file("a.mha"), mhd = dir.file("a.mhd");
      std::vector<std::string> paths;
      write_bytes(mha, header(met, order) + data);
      expect_same_voxels(v, read_metaimage(mha));
      write_bytes(mha, header(met, order + "CompressedData = True\nCompressedDataSize = " + std::to_string(z.size()) + "\n") + z);
      expect_same_voxels(v, read_metaimage(mha));
      write_bytes(mha, header(met, order + "CompressedData = True\n") + z);  // size left out: to the end
      expect_same_voxels(v, read_metaimage(mha));
      write_bytes(dir.file("a.raw"), data);
      write_bytes(mhd, header(met, order, "a.raw"));
      expect_same_voxels(v, read_metaimage(mhd));
      write_bytes(dir.file("a.zraw"), z);
      write_bytes(mhd, header(met, order + "CompressedData = True\n", "a.zraw"));
      expect_same_voxels(v, read_metaimage(mhd));
      write_bytes(dir.file("h.raw"), std::string(13, 'h') + data);
      write_bytes(mhd, header(met, order + "HeaderSize = 13\n", "h.raw"));
      expect_same_voxels(v, read_metaimage(mhd));
      write_bytes(mhd, header(met, order + "HeaderSize = -1\n", "h.raw"));
      expect_same_voxels(v, read_metaimage(mhd));
      expect_same_geometry(v.grid(), read_volume(mhd).grid(), 1e-12);
    }
  }
}

TEST(MetaImage, DefaultsAndAlternativeKeys) {
  TempDir dir;
  const Volume v = small_volume(ScalarType::UInt8);
  const std::string p = dir.file("d.mha");
  write_bytes(p, "NDims = 3\nDimSize = 4 3 2\nElementSize = 2 3 4\nPosition = 1 2 3\nElementType = MET_UCHAR\n"
                 "ElementDataFile = LOCAL\n" + raw_bytes(v));
  const Grid g = read_metaimage(p).grid();
  EXPECT_EQ(g.spacing, (Vec3{2, 3, 4}));
  EXPECT_EQ(g.origin, (Vec3{1, 2, 3}));
  EXPECT_EQ(g.direction, (Mat3{1, 0, 0, 0, 1, 0, 0, 0, 1}));
  // A fourth axis of one sample.
  write_bytes(p, "NDims = 4\nDimSize = 4 3 2 1\nElementSpacing = 1 1 1 1\nElementType = MET_UCHAR\n"
                 "TransformMatrix = 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\nElementDataFile = LOCAL\n" + raw_bytes(v));
  expect_same_voxels(v, read_metaimage(p));
}

TEST(MetaImage, MalformedFilesAreRefusedWithTheFileName) {
  TempDir dir;
  const Volume v = small_volume();
  const std::string data = raw_bytes(v);
  const std::string p = dir.file("wrong.mha");
  const auto refused = [&](const std::string& bytes, const std::string& what, const ReadOptions& o = {}) {
    SCOPED_TRACE(what);
    write_bytes(p, bytes);
    expect_input_error([&] { read_metaimage(p, o); }, p, what);
  };
  const std::string compressed = "CompressedData = True\n";

  refused("", "empty file");
  refused(std::string("\x89PNG\r\n\x1a\n", 8) + data, "not a MetaImage");
  refused("ObjectType = Image\nNDims = 3\nElementDataFile = LOCAL\n", "NDims, DimSize or ElementType missing");
  refused("NDims = 3\nDimSize = 4 3 2\nElementType = MET_SHORT\n", "no ElementDataFile");
  refused("Comment = " + std::string(1100000, 'c') + "\n", "longer than 1 MiB");
  refused(header("MET_LONG_DOUBLE", "") + data, "unsupported ElementType");
  refused(header("MET_SHORT", "ElementNumberOfChannels = 3\n") + data, "channels");
  refused(header("MET_SHORT", "BinaryData = False\n") + data, "ASCII");
  refused(header("MET_SHORT", "") + data.substr(1), "truncated");
  refused(header("MET_SHORT", "") + data + "x", "bytes more than");
  refused(header("MET_SHORT", compressed) + zlib(data + "more"), "inflate past");
  refused(header("MET_SHORT", compressed) + zlib(data).substr(0, 12), "truncated");
  refused(header("MET_SHORT", compressed + "CompressedDataSize = 100000\n") + zlib(data), "CompressedDataSize");
  refused(header("MET_SHORT", compressed) + "this is not zlib data at all, not at all", "corrupt");
  {
    std::string h = header("MET_SHORT", "");
    h.replace(h.find("DimSize = 4 3 2"), 15, "DimSize = 4 3 x");
    refused(h + data, "bad DimSize");
    h = header("MET_SHORT", "");
    h.replace(h.find("DimSize = 4 3 2"), 15, "DimSize = 4 3");
    refused(h + data, "NDims entries");
    h = header("MET_SHORT", "");
    h.replace(h.find("NDims = 3"), 9, "NDims = 2");
    refused(h + data, "2-D");
    h = header("MET_SHORT", "");
    h.replace(h.find("NDims = 3"), 9, "NDims = 4");
    h.replace(h.find("DimSize = 4 3 2"), 15, "DimSize = 4 3 2 2");
    refused(h + data + data, "only 3-D");
    h = header("MET_SHORT", "");
    h.replace(h.find("DimSize = 4 3 2"), 15, "DimSize = 300000 300000 300000");
    refused(h + data, "limit");
    h = header("MET_SHORT", "");
    h.replace(h.find("DimSize = 4 3 2"), 15, "DimSize = 3000000000 3000000000 3000000000");
    refused(h + data, "overflow");
    h = header("MET_SHORT", compressed);
    h.replace(h.find("DimSize = 4 3 2"), 15, "DimSize = 2000 2000 200");
    refused(h + zlib(data), "cannot hold");
    h = header("MET_SHORT", "");
    h.replace(h.find("ElementSpacing = 0.5 0.75 2.5"), 29, "ElementSpacing = 0.5 0 2.5");
    refused(h + data, "voxel size");
    h = header("MET_SHORT", "");
    h.replace(h.find("TransformMatrix = 0 1 0 -1 0 0 0 0 1"), 36, "TransformMatrix = 0 1 0 0 1 0 0 0 1");
    refused(h + data, "not independent");
    h = header("MET_SHORT", "");
    h.replace(h.find("Offset = 10 -20 30.5"), 20, "Offset = 10 -20 abc");
    refused(h + data, "bad number");
    h = header("MET_SHORT", "");
    h.replace(h.find("ObjectType = Image"), 18, "ObjectType = Tube");
    refused(h + data, "not an image");
  }
  {
    ReadOptions o;
    o.max_bytes = 47;
    refused(header("MET_SHORT", "") + data, "limit", o);
  }
  {
    Volume f = small_volume(ScalarType::Float64);
    f.data<double>()[2] = std::numeric_limits<double>::quiet_NaN();
    refused(header("MET_DOUBLE", "") + raw_bytes(f), "NaN");
  }
  refused(header("MET_SHORT", "", "LIST") + data, "lists and patterns");

  const std::string mhd = dir.file("wrong.mhd");
  write_bytes(dir.file("wrong.raw"), data.substr(2));
  write_bytes(mhd, header("MET_SHORT", "", "wrong.raw"));
  // Errors in the data file name the header the user gave first, then the data file.
  expect_input_error_naming_both([&] { read_metaimage(mhd); }, mhd, "wrong.raw", "truncated");
  write_bytes(dir.file("wrong.raw"), data + "tail");
  expect_input_error_naming_both([&] { read_metaimage(mhd); }, mhd, "wrong.raw", "bytes more than");
  write_bytes(mhd, header("MET_SHORT", "", "nowhere.raw"));
  expect_input_error_naming_both([&] { read_metaimage(mhd); }, mhd, "nowhere.raw", "its data file");
  expect_input_error_naming_both([&] { read_metaimage(mhd); }, mhd, "nowhere.raw", "no such file");
  fs::create_directories(dir.file("folder.raw"));
  write_bytes(mhd, header("MET_SHORT", "", "folder.raw"));
  expect_input_error_naming_both([&] { read_metaimage(mhd); }, mhd, "folder.raw", "is a folder");
  write_bytes(dir.file("z.zraw"), "not zlib at all, not at all");
  write_bytes(mhd, header("MET_SHORT", "CompressedData = True\n", "z.zraw"));
  expect_input_error_naming_both([&] { read_metaimage(mhd); }, mhd, "z.zraw", "");
  // What the header itself gets wrong still names the header alone.
  write_bytes(mhd, header("MET_SHORT", "HeaderSize = -7\n", "wrong.raw"));
  expect_input_error([&] { read_metaimage(mhd); }, mhd, "bad HeaderSize");
}

}  // namespace
}  // namespace ve
