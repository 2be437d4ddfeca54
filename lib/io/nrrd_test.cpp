#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "io/gzip.h"
#include "io/volume_io_detail.h"
#include "io/volume_io.h"
#include "io/volume_io_testing.h"

namespace ve {
namespace {

using namespace ve::testing;

std::string gz(const std::string& s, DeflateFormat f = DeflateFormat::Gzip) {
  const auto z = deflate_bytes(std::span<const std::byte>(reinterpret_cast<const std::byte*>(s.data()), s.size()), f, 6);
  return std::string(reinterpret_cast<const char*>(z.data()), z.size());
}

// A small int16 volume with an axis-aligned but flipped geometry, and its header lines in LPS.
Volume small_volume(ScalarType t = ScalarType::Int16) {
  Grid g;
  g.size = {4, 3, 2};
  g.spacing = {0.5, 0.75, 2.5};
  g.origin = {10, -20, 30.5};
  g.direction = {1, 0, 0, 0, -1, 0, 0, 0, -1};
  return pattern_volume(t, g);
}

const char* kSmallGeometry =
    "space: left-posterior-superior\n"
    "sizes: 4 3 2\n"
    "space directions: (0.5,0,0) (0,-0.75,0) (0,0,-2.5)\n"
    "space origin: (10,-20,30.5)\n";

std::string header(const std::string& type, const std::string& encoding, const std::string& extra = "",
                   const std::string& geometry = kSmallGeometry) {
  return "NRRD0004\n# a comment\ntype: " + type + "\ndimension: 3\n" + geometry + "kinds: domain domain domain\n" +
         "encoding: " + encoding + "\n" + extra;
}

TEST(Nrrd, WrittenFilesReadBackForEveryTypeAndOrientation) {
  TempDir dir;
  for (ScalarType t : kAllTypes) {
    SCOPED_TRACE(scalar_name(t));
    const Volume v = pattern_volume(t);
    const std::string path = dir.file(std::string("v_") + scalar_name(t) + ".nrrd");
    write_volume(v, path);
    const Volume r = read_nrrd(path);
    expect_same_voxels(v, r);
    expect_same_geometry(v.grid(), r.grid(), 1e-12);
  }
}

// What our writer puts in the header, on a flipped int16 volume: the type, the geometry in LPS, gzip, the byte order.
TEST(Nrrd, WriterHeaderNamesTypeGeometryInLpsAndEncoding) {
  TempDir dir;
  const std::string path = dir.file("s.nrrd");
  write_volume(small_volume(), path);
  const std::string text = read_bytes(path);
  EXPECT_EQ(text.rfind("NRRD0004\n", 0), 0u);
  for (const char* line : {"type: int16\n", "dimension: 3\n", "space: left-posterior-superior\n", "sizes: 4 3 2\n",
                           "space directions: (0.5,0,0) (0,-0.75,0) (0,0,-2.5)\n", "encoding: gzip\n",
                           "endian: little\n", "space origin: (10,-20,30.5)\n"})
    EXPECT_NE(text.find(line), std::string::npos) << line;
}

// The header's fields ("key: value" lines; not comments, not "key:=value" pairs), by key.
std::map<std::string, std::string> nrrd_fields(const std::string& path) {
  const std::string bytes = read_bytes(path);
  std::istringstream in(bytes.substr(0, bytes.find("\n\n")));
  std::map<std::string, std::string> out;
  std::string line;
  std::getline(in, line);  // the magic
  while (std::getline(in, line)) {
    const std::size_t colon = line.find(": ");
    if (line.empty() || line[0] == '#' || line.find(":=") != std::string::npos || colon == std::string::npos) continue;
    out[line.substr(0, colon)] = line.substr(colon + 2);
  }
  return out;
}

std::vector<double> numbers_in(const std::string& text) {
  std::vector<double> out;
  std::string t = text;
  for (char& ch : t)
    if (ch == '(' || ch == ')' || ch == ',') ch = ' ';
  std::istringstream in(t);
  for (std::string w; in >> w;)
    if (w != "none") out.push_back(std::stod(w));
  return out;
}

// Against a header 3D Slicer wrote itself (testdata/slicer-seg/Segmentation.seg.nrrd, through teem): its voxels and
// grid, written by write_volume, give Slicer's fields. The type by another of NRRD's names for it (the format's
// specification lists "uchar", "unsigned char", "uint8" and "uint8_t" as one type); the geometry to a double's
// precision, as we print the shortest text that reads back to the same double and teem prints 17 digits; and one
// field more, "endian", which the specification makes optional for one-byte types and teem leaves out.
TEST(Nrrd, WriterHeaderHasTheFieldsSlicerWrites) {
  const std::string slicer = std::string(VE_TESTDATA_DIR) + "/slicer-seg/Segmentation.seg.nrrd";
  ASSERT_TRUE(fs::is_regular_file(slicer)) << slicer << " is missing: it ships in testdata/slicer-seg";
  TempDir dir;
  const std::string ours = dir.file("ours.nrrd");
  const Volume v = read_nrrd(slicer);
  write_volume(v, ours);
  const auto theirs = nrrd_fields(slicer), mine = nrrd_fields(ours);
  ASSERT_EQ(theirs.at("type"), "unsigned char");
  EXPECT_EQ(mine.at("type"), "uint8");
  for (const char* key : {"dimension", "space", "sizes", "kinds", "encoding"}) {
    ASSERT_TRUE(theirs.count(key)) << key;
    EXPECT_EQ(mine.count(key) ? mine.at(key) : "(none)", theirs.at(key)) << key;
  }
  for (const char* key : {"space directions", "space origin"}) {
    ASSERT_TRUE(theirs.count(key) && mine.count(key)) << key;
    const auto a = numbers_in(theirs.at(key)), b = numbers_in(mine.at(key));
    ASSERT_EQ(a.size(), b.size()) << key;
    for (std::size_t i = 0; i < a.size(); ++i) EXPECT_NEAR(b[i], a[i], 1e-13 * std::max(1.0, std::abs(a[i]))) << key;
  }
  for (const auto& [key, value] : mine) {
    if (key == "endian") continue;
    EXPECT_TRUE(theirs.count(key)) << "we write '" << key << ": " << value << "', Slicer does not";
  }
  EXPECT_EQ(mine.at("endian"), "little");
  // And the voxels read back the same.
  expect_same_voxels(v, read_nrrd(ours));
}

TEST(Nrrd, RawAndGzipInBothByteOrders) {
  TempDir dir;
  for (ScalarType t : {ScalarType::Int16, ScalarType::Float64, ScalarType::UInt8}) {
    const Volume v = small_volume(t);
    const std::string type = t == ScalarType::Int16 ? "short" : t == ScalarType::Float64 ? "double" : "unsigned char";
    for (bool be : {false, true}) {
      SCOPED_TRACE(type + (be ? " big" : " little"));
      const std::string endian = std::string("endian: ") + (be ? "big" : "little") + "\n";
      const std::string data = be ? swapped_bytes(v) : raw_bytes(v);
      const std::string a = dir.file("raw.nrrd"), b = dir.file("gz.nrrd");
      write_bytes(a, header(type, "raw", endian) + "\n" + data);
      write_bytes(b, header(type, "gzip", endian) + "\n" + gz(data));
      for (const std::string& p : {a, b}) {
        const Volume r = read_nrrd(p);
        expect_same_voxels(v, r);
        expect_same_geometry(v.grid(), r.grid(), 1e-12);
      }
    }
  }
}

TEST(Nrrd, DetachedHeadersWithRawGzipAndSkips) {
  TempDir dir;
  const Volume v = small_volume();
  const std::string nhdr = dir.file("d.nhdr");
  write_bytes(dir.file("d.raw"), raw_bytes(v));
  write_bytes(nhdr, header("int16", "raw", "endian: little\ndata file: d.raw\n"));
  expect_same_voxels(v, read_nrrd(nhdr));

  write_bytes(dir.file("d.raw.gz"), gz(raw_bytes(v)));
  write_bytes(nhdr, header("int16", "gz", "endian: little\ndatafile: d.raw.gz"));  // no final newline
  expect_same_voxels(v, read_nrrd(nhdr));

  write_bytes(dir.file("skip.raw"), "line one\nline two\n" + std::string(5, '?') + raw_bytes(v));
  write_bytes(nhdr, header("int16", "raw", "endian: little\nline skip: 2\nbyte skip: 5\ndata file: skip.raw\n"));
  expect_same_voxels(v, read_nrrd(nhdr));

  write_bytes(dir.file("tail.raw"), std::string(77, 'h') + raw_bytes(v));
  write_bytes(nhdr, header("int16", "raw", "endian: little\nbyte skip: -1\ndata file: " + dir.file("tail.raw") + "\n"));
  expect_same_voxels(v, read_nrrd(nhdr));

  // A byte skip applies to the decompressed data.
  write_bytes(dir.file("gskip.gz"), gz(std::string(9, 's') + raw_bytes(v)));
  write_bytes(nhdr, header("int16", "gzip", "endian: little\nbyte skip: 9\ndata file: gskip.gz\n"));
  expect_same_voxels(v, read_nrrd(nhdr));

  // read_volume picks the NRRD reader for .nhdr.
  expect_same_voxels(v, read_volume(nhdr));
}

TEST(Nrrd, OtherSpacesAreConvertedToLps) {
  TempDir dir;
  const Volume v = small_volume();
  const std::string p = dir.file("ras.nrrd");
  const std::string ras =
      "space: right-anterior-superior\nsizes: 4 3 2\n"
      "space directions: (-0.5,0,0) (0,0.75,0) (0,0,-2.5)\nspace origin: (-10,20,30.5)\n";
  write_bytes(p, header("int16", "raw", "endian: little\n", ras) + "\n" + raw_bytes(v));
  expect_same_geometry(v.grid(), read_nrrd(p).grid(), 1e-12);

  const std::string las =
      "space: LAS\nsizes: 4 3 2\nspace directions: (0.5,0,0) (0,0.75,0) (0,0,-2.5)\nspace origin: (10,20,30.5)\n";
  write_bytes(p, header("int16", "raw", "endian: little\n", las) + "\n" + raw_bytes(v));
  expect_same_geometry(v.grid(), read_nrrd(p).grid(), 1e-12);
}

TEST(Nrrd, SpacingsWithoutSpaceDirections) {
  TempDir dir;
  const Volume v = small_volume(ScalarType::UInt8);
  const std::string p = dir.file("spacings.nrrd");
  write_bytes(p, header("uint8", "raw", "spacings: 0.5 0.75 nan\n", "sizes: 4 3 2\n") + "\n" + raw_bytes(v));
  const Grid g = read_nrrd(p).grid();
  EXPECT_EQ(g.spacing, (Vec3{0.5, 0.75, 1.0}));
  EXPECT_EQ(g.direction, (Mat3{1, 0, 0, 0, 1, 0, 0, 0, 1}));
  EXPECT_EQ(g.origin, (Vec3{0, 0, 0}));
  write_bytes(p, header("uint8", "raw", "", "sizes: 4 3 2\n") + "\n" + raw_bytes(v));
  EXPECT_EQ(read_nrrd(p).grid().spacing, (Vec3{1, 1, 1}));
}

TEST(Nrrd, FourthAxisOfOneSampleIsAccepted) {
  TempDir dir;
  const Volume v = small_volume();
  const std::string p = dir.file("4d.nrrd");
  const std::string geo =
      "space: left-posterior-superior\nsizes: 1 4 3 2\n"
      "space directions: none (0.5,0,0) (0,-0.75,0) (0,0,-2.5)\nspace origin: (10,-20,30.5)\n";
  std::string h = header("int16", "raw", "endian: little\n", geo);
  h.replace(h.find("dimension: 3"), 12, "dimension: 4");
  write_bytes(p, h + "\n" + raw_bytes(v));
  const Volume r = read_nrrd(p);
  expect_same_voxels(v, r);
  expect_same_geometry(v.grid(), r.grid(), 1e-12);

  std::string h2 = header("int16", "raw", "endian: little\n", "sizes: 4 3 2 1\n");
  h2.replace(h2.find("dimension: 3"), 12, "dimension: 4");
  write_bytes(p, h2 + "\n" + raw_bytes(v));
  expect_same_voxels(v, read_nrrd(p));

  std::string h3 = header("int16", "raw", "endian: little\n", "sizes: 4 3 1 2\n");
  h3.replace(h3.find("dimension: 3"), 12, "dimension: 4");
  write_bytes(p, h3 + "\n" + raw_bytes(v));
  expect_same_voxels(v, read_nrrd(p));

  std::string h4 = header("int16", "raw", "endian: little\n", "sizes: 4 3 1 2\n");
  h4.replace(h4.find("dimension: 3"), 12, "dimension: 4");
  h4.replace(h4.find("sizes: 4 3 1 2"), 14, "sizes: 4 3 2 2");
  write_bytes(p, h4 + "\n" + raw_bytes(v) + raw_bytes(v));
  expect_input_error([&] { read_nrrd(p); }, p, "only 3-D");

  const std::string geo5 =
      "space: left-posterior-superior\nsizes: 2 4 3 2\n"
      "space directions: none (0.5,0,0) (0,-0.75,0) (0,0,-2.5)\n";
  std::string h5 = header("int16", "raw", "endian: little\n", geo5);
  h5.replace(h5.find("dimension: 3"), 12, "dimension: 4");
  write_bytes(p, h5 + "\n" + raw_bytes(v) + raw_bytes(v));
  expect_input_error([&] { read_nrrd(p); }, p, "non-spatial axis 0 of 2 samples");
}

TEST(Nrrd, KeyValuePairsAreKeptAndUnescaped) {
  TempDir dir;
  const Volume v = small_volume(ScalarType::UInt8);
  const std::string p = dir.file("kv.nrrd");
  // teem writes a newline as backslash-n and a backslash as two; a value may hold ':' and ":=" itself.
  write_bytes(p, header("uchar", "raw", "Segment0_Name:=a:=b \\\\ c\\nd\nempty:=\nrepeated:=1\nrepeated:=2\n") + "\n" +
                     raw_bytes(v));
  const io::NrrdContents c = io::read_nrrd_contents(p, {}, 1);
  EXPECT_EQ(c.key_values.at("Segment0_Name"), "a:=b \\ c\nd");
  EXPECT_EQ(c.key_values.at("empty"), "");
  EXPECT_EQ(c.key_values.at("repeated"), "2");
  ASSERT_EQ(c.components.size(), 1u);
  expect_same_voxels(v, c.components[0]);
  expect_same_voxels(v, read_nrrd(p));  // and read_nrrd reads the same file as before
}

TEST(Nrrd, ComponentsOfOneNonSpatialAxisAreSplit) {
  TempDir dir;
  const Volume a = small_volume(ScalarType::Int16), b = pattern_volume(ScalarType::Int16, a.grid());
  const std::string p = dir.file("c.nrrd");
  // The non-spatial axis first (interleaved, as Slicer's layers) and last (one block after the other).
  std::string first;
  for (int64_t i = 0; i < a.grid().voxel_count(); ++i) {
    append<int16_t>(first, a.data<int16_t>()[i]);
    append<int16_t>(first, static_cast<int16_t>(-b.data<int16_t>()[i] / 2));
  }
  std::string h = header("short", "gzip", "endian: little\n",
                         "space: left-posterior-superior\nsizes: 2 4 3 2\n"
                         "space directions: none (0.5,0,0) (0,-0.75,0) (0,0,-2.5)\nspace origin: (10,-20,30.5)\n");
  h.replace(h.find("dimension: 3"), 12, "dimension: 4");
  h.replace(h.find("kinds: domain domain domain"), 27, "kinds: list domain domain domain");
  write_bytes(p, h + "\n" + gz(first));
  io::NrrdContents c = io::read_nrrd_contents(p, {}, 4);
  ASSERT_EQ(c.components.size(), 2u);
  EXPECT_EQ(c.component_kind, "list");
  expect_same_voxels(a, c.components[0]);
  for (int64_t i = 0; i < a.grid().voxel_count(); ++i)
    ASSERT_EQ(c.components[1].data<int16_t>()[i], static_cast<int16_t>(-b.data<int16_t>()[i] / 2));
  expect_same_geometry(a.grid(), c.components[1].grid(), 1e-12);
  expect_input_error([&] { io::read_nrrd_contents(p, {}, 1); }, p, "non-spatial axis 0 of 2 samples");
  expect_input_error([&] { read_nrrd(p); }, p, "non-spatial axis 0 of 2 samples");

  // Last, and told apart by kinds alone (no space directions).
  std::string h2 = header("short", "raw", "endian: little\n", "sizes: 4 3 2 2\n");
  h2.replace(h2.find("dimension: 3"), 12, "dimension: 4");
  h2.replace(h2.find("kinds: domain domain domain"), 27, "kinds: domain domain domain list");
  write_bytes(p, h2 + "\n" + raw_bytes(a) + raw_bytes(b));
  c = io::read_nrrd_contents(p, {}, 2);
  ASSERT_EQ(c.components.size(), 2u);
  expect_same_voxels(a, c.components[0]);
  expect_same_voxels(b, c.components[1]);
  expect_input_error([&] { io::read_nrrd_contents(p, {}, 1); }, p, "non-spatial axis 3 of 2 samples");

  // Three samples where two are allowed; two axes of several samples; kinds of the wrong length, ignored.
  std::string h3 = h2;
  h3.replace(h3.find("sizes: 4 3 2 2"), 14, "sizes: 4 3 2 3");
  write_bytes(p, h3 + "\n" + raw_bytes(a) + raw_bytes(b) + raw_bytes(a));
  expect_input_error([&] { io::read_nrrd_contents(p, {}, 2); }, p, "at most 2 are read");
  std::string h4 = header("short", "raw", "endian: little\n", "sizes: 2 4 3 2 2\n");
  h4.replace(h4.find("dimension: 3"), 12, "dimension: 5");
  h4.replace(h4.find("kinds: domain domain domain"), 27, "kinds: list domain domain domain list");
  write_bytes(p, h4 + "\n" + raw_bytes(a) + raw_bytes(b) + raw_bytes(a) + raw_bytes(b));
  expect_input_error([&] { io::read_nrrd_contents(p, {}, 8); }, p, "both hold several samples");
  h4.replace(h4.find("kinds: list domain domain domain list"), 37, "kinds: list domain");
  write_bytes(p, h4 + "\n" + raw_bytes(a) + raw_bytes(b) + raw_bytes(a) + raw_bytes(b));
  expect_input_error([&] { io::read_nrrd_contents(p, {}, 8); }, p, "5-D image: only 3-D volumes are read");
}

TEST(Nrrd, TestDataVolumes) {
  const Volume head = read_nrrd(std::string(VE_TESTDATA_DIR) + "/head-ct/ct.nrrd");
  EXPECT_EQ(head.type(), ScalarType::Int16);
  EXPECT_EQ(head.grid().size, (std::array<int64_t, 3>{64, 64, 93}));
  EXPECT_EQ(head.grid().spacing, (Vec3{3.2, 3.2, 1.5}));
  EXPECT_EQ(head.value_range(), (std::pair<double, double>{0, 3926}));

  const Volume lidc = read_nrrd(std::string(VE_TESTDATA_DIR) + "/lidc-chest/ct.nrrd");
  EXPECT_EQ(lidc.type(), ScalarType::UInt8);
  EXPECT_EQ(lidc.grid().size, (std::array<int64_t, 3>{256, 256, 133}));
  EXPECT_EQ(lidc.grid().spacing, (Vec3{1.40625, 1.40625, 2.5}));
  EXPECT_EQ(lidc.grid().direction, (Mat3{1, 0, 0, 0, -1, 0, 0, 0, -1}));  // +i left, +j anterior, +k inferior
}

TEST(Nrrd, MalformedFilesAreRefusedWithTheFileName) {
  TempDir dir;
  const Volume v = small_volume();
  const std::string data = raw_bytes(v);
  const std::string p = dir.file("broken.nrrd");
  const auto refused = [&](const std::string& bytes, const std::string& what, const ReadOptions& o = {}) {
    SCOPED_TRACE(what);
    write_bytes(p, bytes);
    expect_input_error([&] { read_nrrd(p, o); }, p, what);
  };
  const std::string little = "endian: little\n";

  refused("", "not a NRRD");
  refused("NIFTI\n", "not a NRRD");
  refused("NRRD0004\n# " + std::string(1100000, 'c') + "\n", "longer than 1 MiB");
  refused("NRRD0004\ntype: int16\n\n" + data, "lacks");
  refused(header("block", "raw", little) + "\n" + data, "unsupported NRRD type 'block'");
  refused(header("int16", "bzip2", little) + "\n" + data, "encoding 'bzip2'");
  refused(header("int16", "raw") + "\n" + data, "endian");
  refused(header("int16", "raw", "endian: middle\n") + "\n" + data, "endian");
  refused(header("int16", "raw", little) + "\n" + data.substr(3), "truncated");
  refused(header("int16", "raw", little) + "\n" + data + "zz", "bytes more than");
  refused(header("int16", "gzip", little) + "\n" + gz(data + "zz"), "inflate past");
  refused(header("int16", "gzip", little) + "\n" + gz(data).substr(0, 20), "truncated");
  {
    std::string z = gz(data);
    for (std::size_t i = 10; i < z.size(); i += 3) z[i] = static_cast<char>(z[i] ^ 0x3c);
    refused(header("int16", "gzip", little) + "\n" + z, "");
  }
  refused(header("int16", "raw", little), "no blank line");
  refused(header("int16", "raw", little, "sizes: 4 3\n") + "\n" + data, "sizes has 2 entries");
  refused(header("int16", "raw", little, "sizes: 4 0 2\n") + "\n" + data, "bad size");
  refused(header("int16", "raw", little, "sizes: 4 3 x\n") + "\n" + data, "bad size");
  {
    std::string h = header("int16", "raw", little, "sizes: 24\n");
    h.replace(h.find("dimension: 3"), 12, "dimension: 1");
    refused(h + "\n" + data, "1-D");
    std::string h2 = header("int16", "raw", little, "sizes: 4 6\n");
    h2.replace(h2.find("dimension: 3"), 12, "dimension: 2");
    refused(h2 + "\n" + data, "2-D");
  }
  // Sizes that overflow, or only exceed the memory limit: refused before allocating.
  refused(header("double", "raw", little, "sizes: 4294967296 4294967296 4294967296\n") + "\n" + data, "overflow");
  refused(header("int16", "raw", little, "sizes: 100000 100000 100000\n") + "\n" + data, "limit");
  {
    ReadOptions o;
    o.max_bytes = 40;
    refused(header("int16", "raw", little) + "\n" + data, "limit", o);
  }
  // A gzip "bomb" header: a billion voxels announced over a few bytes of compressed data.
  refused(header("int16", "gzip", little, "sizes: 1000 1000 1000\n") + "\n" + gz(data), "cannot hold");
  refused(header("int16", "raw", little,
                 "space: left-posterior-superior\nsizes: 4 3 2\nspace directions: (0,0,0) (0,1,0) (0,0,1)\n") +
              "\n" + data,
          "voxel size");
  refused(header("int16", "raw", little,
                 "space: left-posterior-superior\nsizes: 4 3 2\nspace directions: (1,0,0) (2,0,0) (0,0,1)\n") +
              "\n" + data,
          "not independent");
  refused(header("int16", "raw", little, "space: LPS\nsizes: 4 3 2\nspace directions: (1,0,0) (0,1,0)\n") + "\n" + data,
          "space directions has 2 entries");
  refused(header("int16", "raw", little, "space: LPS\nsizes: 4 3 2\nspace directions: (1,0,0) (0,1,0) (0,0,x)\n") +
              "\n" + data,
          "cannot parse space directions");
  refused(header("int16", "raw", little, "space: LPS\nsizes: 4 3 2\nspace directions: (1,0,0) (0,1,0) (0,0,1,0)\n") +
              "\n" + data,
          "3 components");
  refused(header("int16", "raw", little, "space: posterior-left-superior\nsizes: 4 3 2\n") + "\n" + data,
          "unsupported NRRD space");
  refused(header("int16", "raw", little + "data file: LIST\n") + "\n" + data, "lists and patterns");
  refused(header("int16", "raw", little + "data file: slice%03d.raw 0 1 1\n") + "\n" + data, "lists and patterns");
  refused(header("int16", "raw", "endian: little\nline skip: -3\n") + "\n" + data, "line skip");
  refused(header("int16", "gzip", "endian: little\nbyte skip: -1\n") + "\n" + gz(data), "byte skip -1");
  refused(header("int16", "raw", little) + "not a field line\n\n" + data, "not 'field: value'");
  {
    Volume f = small_volume(ScalarType::Float32);
    f.data<float>()[5] = std::numeric_limits<float>::infinity();
    refused(header("float", "gzip", little) + "\n" + gz(raw_bytes(f)), "infinite");
    f.data<float>()[5] = std::numeric_limits<float>::quiet_NaN();
    refused(header("float", "raw", little) + "\n" + raw_bytes(f), "NaN");
  }

  // Detached data files: missing, too short, too long, not gzip. The message names the header the user gave,
  // then the data file.
  const std::string nhdr = dir.file("broken.nhdr");
  const auto refused_detached = [&](const std::string& raw, const std::string& encoding, const std::string& what) {
    SCOPED_TRACE(what);
    write_bytes(dir.file("broken.raw"), raw);
    write_bytes(nhdr, header("int16", encoding, little + "data file: broken.raw\n"));
    expect_input_error_naming_both([&] { read_nrrd(nhdr); }, nhdr, "broken.raw", what);
  };
  refused_detached(data.substr(0, 10), "raw", "truncated");
  refused_detached(data + "x", "raw", "bytes more than");
  refused_detached(std::string(64, 'x'), "gzip", "its data file");
  write_bytes(nhdr, header("int16", "raw", little + "data file: absent.raw\n"));
  expect_input_error_naming_both([&] { read_nrrd(nhdr); }, nhdr, "absent.raw", "its data file");
  expect_input_error_naming_both([&] { read_nrrd(nhdr); }, nhdr, "absent.raw", "no such file");
  write_bytes(nhdr, header("int16", "raw", little + "data file: " + dir.file("absent.raw") + "\n"));  // absolute
  expect_input_error_naming_both([&] { read_nrrd(nhdr); }, nhdr, dir.file("absent.raw"), "no such file");
}

}  // namespace
}  // namespace ve
