// Helpers for the segmentation tests: small grids and segmentations, mask comparisons, Slicer's own files, a NIfTI
// with a header extension, and teem's unu when it is installed.
#pragma once
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <string>

#include "io/gzip.h"
#include "io/segmentation_io.h"
#include "io/volume_io_testing.h"

namespace ve::testing {

// The two files 3D Slicer wrote (slicerio's test data, testdata/slicer-seg; provenance in testdata/PROVENANCE.md).
// They ship with the project, so a test that needs one fails, naming it, when it is missing.
inline std::string slicer_file(const char* name) { return std::string(VE_TESTDATA_DIR) + "/slicer-seg/" + name; }

inline void assert_slicer_file(const std::string& path) {
  ASSERT_TRUE(std::filesystem::is_regular_file(path)) << path << " is missing: it ships in testdata/slicer-seg";
}

// An axis-aligned grid as Slicer's files have it (i to the right and j to the front, so LPS directions are
// negative), with fractions that show in the header.
inline Grid small_grid(std::array<int64_t, 3> size = {4, 3, 2}) {
  Grid g;
  g.size = size;
  g.spacing = {0.5, 0.75, 2.5};
  g.origin = {10.25, -20.5, 30};
  g.direction = {-1, 0, 0, 0, -1, 0, 0, 0, 1};
  return g;
}

inline Segment make_segment(const std::string& id, const std::string& name, uint32_t label, int layer,
                            std::array<float, 3> color) {
  Segment s;
  s.id = id;
  s.name = name;
  s.label = label;
  s.layer = layer;
  s.color = color;
  return s;
}

// The voxels where `v` equals `label`, as a 0/1 mask.
inline Volume mask_of(const Volume& v, double label) {
  Volume m(v.grid(), ScalarType::UInt8);
  for (int64_t i = 0; i < v.grid().voxel_count(); ++i) m.set_value(i, v.value(i) == label ? 1 : 0);
  return m;
}

inline int64_t count_of(const Volume& mask) {
  int64_t n = 0;
  for (int64_t i = 0; i < mask.grid().voxel_count(); ++i) n += mask.value(i) != 0;
  return n;
}

inline void expect_same_mask(const Volume& a, const Volume& b) {
  ASSERT_EQ(a.grid().size, b.grid().size);
  int64_t differ = 0;
  for (int64_t i = 0; i < a.grid().voxel_count(); ++i) differ += (a.value(i) != 0) != (b.value(i) != 0);
  EXPECT_EQ(differ, 0) << "voxels in one mask and not the other";
}

// The header of a NRRD file: everything up to and including the blank line.
inline std::string nrrd_header(const std::string& path) {
  const std::string bytes = read_bytes(path);
  const std::size_t end = bytes.find("\n\n");
  return end == std::string::npos ? bytes : bytes.substr(0, end + 2);
}

inline std::string gzipped(const std::string& s) {
  const auto z = deflate_bytes(std::span<const std::byte>(reinterpret_cast<const std::byte*>(s.data()), s.size()),
                               DeflateFormat::Gzip, 6);
  return std::string(reinterpret_cast<const char*>(z.data()), z.size());
}

// An uncompressed single-file NIfTI-1 (as write_volume writes it: 348 header bytes, 4 extension bytes, voxels) with
// one header extension of code `ecode` inserted, padded to a multiple of 16 as the standard asks.
inline std::string with_nifti_extension(const std::string& nii, int32_t ecode, std::string content) {
  while ((content.size() + 8) % 16 != 0) content += '\0';
  std::string out = nii.substr(0, 352);
  out[348] = 1;
  append<int32_t>(out, static_cast<int32_t>(content.size() + 8));
  append<int32_t>(out, ecode);
  out += content;
  const float vox_offset = static_cast<float>(out.size());
  std::memcpy(out.data() + 108, &vox_offset, 4);
  return out + nii.substr(352);
}

// TotalSegmentator's multilabel extension: a Caret XML label table, each colour channel over 255 as Python prints it.
inline std::string caret_label_table(const std::vector<std::pair<int, std::string>>& labels) {
  std::string xml =
      "<?xml version=\"1.0\" encoding=\"UTF-8\"?> <CaretExtension>  <Date><![CDATA[2013-07-14T05:45:09]]></Date>   "
      "<VolumeInformation Index=\"0\">   <LabelTable>\n";
  const char* rgb[] = {"Red=\"1.0\" Green=\"0.0\" Blue=\"0.0\"", "Red=\"0.0\" Green=\"1.0\" Blue=\"0.0\"",
                       "Red=\"0.0\" Green=\"0.0\" Blue=\"1.0\"",
                       "Red=\"1.0\" Green=\"0.5019607843137255\" Blue=\"0.0\""};
  for (const auto& [key, name] : labels)
    xml += "<Label Key=\"" + std::to_string(key) + "\" " + rgb[key % 4] + " Alpha=\"1\"><![CDATA[" + name +
           "]]></Label>\n";
  return xml + "\n  </LabelTable>  <StudyMetaDataLinkSet>  </StudyMetaDataLinkSet>  <VolumeType><![CDATA[Label]]>"
               "</VolumeType>   </VolumeInformation></CaretExtension>\n              ";
}

// teem's own command line tool (Debian's teem-apps): it re-saves a NRRD with the header teem writes, which is the
// header Slicer writes, so a file it re-saves unchanged is in Slicer's format.
inline bool have_teem_unu() { return std::system("command -v teem-unu > /dev/null 2>&1") == 0; }

inline std::string teem_resaved_header(const std::string& in, const std::string& out) {
  const std::string cmd = "teem-unu save -f nrrd -e gzip -i '" + in + "' -o '" + out + "' 2>&1";
  if (std::system(cmd.c_str()) != 0) return "teem-unu failed on " + in;
  return nrrd_header(out);
}

}  // namespace ve::testing
