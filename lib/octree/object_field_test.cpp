// The --fields JSON names volume files of its own: their faults name the JSON file first, then the volume (and,
// for a detached header, its data file), so the user learns which of the files they typed to look at.
#include "octree/object_field.h"

#include <gtest/gtest.h>

#include <string>

#include "io/volume_io.h"
#include "io/volume_io_testing.h"

namespace ve {
namespace {

using namespace ve::testing;

Grid scan_grid() {
  Grid g;
  g.size = {8, 6, 4};
  return g;
}

TEST(ObjectFields, AFieldVolumeGoodAndFaulty) {
  TempDir dir;
  Grid box = scan_grid();
  box.size = {2, 2, 2};
  box.origin = scan_grid().index_to_world({3, 2, 1});
  write_volume(Volume(box, ScalarType::Float32), dir.file("field.nrrd"));
  const std::string json = dir.file("fields.json");
  const auto fields_naming = [&](const std::string& file) {
    write_bytes(json, R"({"objects": [{"label": 2, "field": "volume", "file": ")" + file + R"("}]})");
  };

  fields_naming("field.nrrd");  // relative to the JSON file's folder
  const std::vector<ObjectField> good = read_object_fields(json, scan_grid());
  ASSERT_EQ(good.size(), 1u);
  EXPECT_EQ(good[0].box_origin, (std::array<int64_t, 3>{3, 2, 1}));

  fields_naming("absent.nrrd");
  expect_input_error_naming_both([&] { read_object_fields(json, scan_grid()); }, json, "absent.nrrd",
                                 "objects[0].file ");
  write_bytes(dir.file("detached.nhdr"),
              "NRRD0004\ntype: float\ndimension: 3\nsizes: 2 2 2\nendian: little\nencoding: raw\n"
              "data file: gone.raw\n");
  fields_naming("detached.nhdr");
  expect_input_error_naming_both([&] { read_object_fields(json, scan_grid()); }, json, "detached.nhdr",
                                 "its data file " + dir.file("gone.raw") + ": no such file");
  box.origin = scan_grid().index_to_world({7, 0, 0});  // sticks out on the first axis
  write_volume(Volume(box, ScalarType::Float32), dir.file("outside.nrrd"));
  fields_naming("outside.nrrd");
  expect_input_error_naming_both([&] { read_object_fields(json, scan_grid()); }, json, "outside.nrrd",
                                 "outside the scan grid");
}

}  // namespace
}  // namespace ve
