// TotalSegmentator's outputs: a folder with one <structure>.nii.gz mask a class, and the multilabel file of --ml,
// whose label names sit in a Caret label table that TotalSegmentator writes as a NIfTI header extension.
#include <algorithm>
#include <cstring>
#include <filesystem>
#include <map>
#include <optional>
#include <utility>

#include "io/segment_colors.h"
#include "io/segmentation_detail.h"
#include "io/segmentation_io.h"
#include "io/volume_io_detail.h"

namespace ve {

namespace fs = std::filesystem;

namespace {

bool ends_with(const std::string& s, std::string_view suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// The structure a mask file holds: its name without .nii.gz or .nii; nullopt for any other file.
std::optional<std::string> structure_of(const std::string& file_name) {
  for (const char* ext : {".nii.gz", ".nii"})
    if (ends_with(io::lower(file_name), ext) && file_name.size() > std::strlen(ext))
      return file_name.substr(0, file_name.size() - std::strlen(ext));
  return std::nullopt;
}

// XML's five entities and numeric references; anything else stays as written.
std::string xml_text(std::string_view s) {
  std::string out;
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] != '&') {
      out += s[i];
      continue;
    }
    const std::size_t semi = s.find(';', i);
    if (semi == std::string_view::npos || semi - i > 10) {
      out += s[i];
      continue;
    }
    const std::string_view e = s.substr(i + 1, semi - i - 1);
    uint32_t code = 0;
    if (e == "amp") code = '&';
    else if (e == "lt") code = '<';
    else if (e == "gt") code = '>';
    else if (e == "quot") code = '"';
    else if (e == "apos") code = '\'';
    else if (e.size() > 1 && e[0] == '#') {
      const bool hex = e[1] == 'x' || e[1] == 'X';
      const std::string_view digits = e.substr(hex ? 2 : 1);
      for (char c : digits) {
        const int d = std::isdigit(static_cast<unsigned char>(c)) ? c - '0'
                      : hex && std::isxdigit(static_cast<unsigned char>(c))
                          ? std::tolower(static_cast<unsigned char>(c)) - 'a' + 10
                          : -1;
        if (d < 0 || code > 0x10FFFF) {
          code = 0;
          break;
        }
        code = code * (hex ? 16 : 10) + static_cast<uint32_t>(d);
      }
      if (code > 0x10FFFF) code = 0;
    }
    if (code == 0) {
      out += s[i];
      continue;
    }
    // UTF-8
    if (code < 0x80) {
      out += static_cast<char>(code);
    } else if (code < 0x800) {
      out += static_cast<char>(0xC0 | (code >> 6));
      out += static_cast<char>(0x80 | (code & 0x3F));
    } else if (code < 0x10000) {
      out += static_cast<char>(0xE0 | (code >> 12));
      out += static_cast<char>(0x80 | ((code >> 6) & 0x3F));
      out += static_cast<char>(0x80 | (code & 0x3F));
    } else {
      out += static_cast<char>(0xF0 | (code >> 18));
      out += static_cast<char>(0x80 | ((code >> 12) & 0x3F));
      out += static_cast<char>(0x80 | ((code >> 6) & 0x3F));
      out += static_cast<char>(0x80 | (code & 0x3F));
    }
    i = semi;
  }
  return out;
}

// name="value" pairs of a start tag (either quote).
std::map<std::string, std::string> attributes(std::string_view tag, const std::string& path) {
  std::map<std::string, std::string> out;
  std::size_t i = 0;
  const auto blank = [](char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; };
  while (true) {
    while (i < tag.size() && blank(tag[i])) ++i;
    if (i >= tag.size() || tag[i] == '/') break;
    const std::size_t eq = tag.find('=', i);
    if (eq == std::string_view::npos) throw InputError(path, "label table: a <Label> attribute without a value");
    const std::string name(io::trim(tag.substr(i, eq - i)));
    std::size_t q = eq + 1;
    while (q < tag.size() && blank(tag[q])) ++q;
    if (q >= tag.size() || (tag[q] != '"' && tag[q] != '\''))
      throw InputError(path, "label table: attribute " + io::shown_text(name) + " is not quoted");
    const std::size_t close = tag.find(tag[q], q + 1);
    if (close == std::string_view::npos) throw InputError(path, "label table: an attribute's quote is not closed");
    out[name] = xml_text(tag.substr(q + 1, close - q - 1));
    i = close + 1;
  }
  return out;
}

}  // namespace

namespace io {

bool is_nifti_file(const std::string& path) {
  const std::string name = lower(fs::path(path).filename().string());
  if (ends_with(name, ".nii") || ends_with(name, ".nii.gz")) return true;
  for (const char* other : {".nrrd", ".nhdr", ".mha", ".mhd"})
    if (ends_with(name, other)) return false;
  return guarded(path, [&] {
    InputFile f(path);
    const std::string head = f.read_prefix(4);
    if (head.size() < 4) return false;
    if (static_cast<unsigned char>(head[0]) == 0x1f && static_cast<unsigned char>(head[1]) == 0x8b) return true;
    int32_t n;
    std::memcpy(&n, head.data(), 4);
    const auto swapped = static_cast<int32_t>(__builtin_bswap32(static_cast<uint32_t>(n)));
    return n == 348 || n == 540 || swapped == 348 || swapped == 540;
  });
}

const NiftiExtension* find_label_table(const std::vector<NiftiExtension>& extensions) {
  for (const NiftiExtension& e : extensions)
    if (e.data.find("<LabelTable") != std::string::npos) return &e;
  return nullptr;
}

std::vector<LabelName> parse_caret_label_table(const std::string& xml, const std::string& path) {
  const std::size_t table = xml.find("<LabelTable");
  if (table == std::string::npos) throw InputError(path, "the header extension holds no <LabelTable>");
  const std::size_t table_end = xml.find("</LabelTable>", table);
  if (table_end == std::string::npos) throw InputError(path, "label table: <LabelTable> is not closed");
  std::vector<LabelName> out;
  std::map<uint32_t, bool> seen;
  std::size_t pos = xml.find('>', table) + 1;
  while (true) {
    const std::size_t open = xml.find("<Label", pos);
    if (open == std::string::npos || open >= table_end) break;
    const char after = xml[open + 6];
    if (after != ' ' && after != '\t' && after != '\r' && after != '\n' && after != '>') {
      pos = open + 6;
      continue;
    }
    const std::size_t tag_end = xml.find('>', open);
    if (tag_end == std::string::npos || tag_end > table_end)
      throw InputError(path, "label table: a <Label> is not closed");
    const std::map<std::string, std::string> attrs =
        attributes(std::string_view(xml).substr(open + 6, tag_end - open - 6), path);
    const std::size_t close = xml.find("</Label>", tag_end);
    if (xml[tag_end - 1] == '/' || close == std::string::npos || close > table_end)
      throw InputError(path, "label table: a <Label> without a name and </Label>");
    const auto key_it = attrs.find("Key");
    const auto key = key_it == attrs.end() ? std::nullopt : parse_int(key_it->second);
    if (!key || *key < 0 || *key > kMaxLabel)
      throw InputError(path, "label table: a <Label> without a Key from 0 to 65535");
    std::string_view content = trim(std::string_view(xml).substr(tag_end + 1, close - tag_end - 1));
    std::string name;
    if (content.rfind("<![CDATA[", 0) == 0 && content.size() >= 12 && content.substr(content.size() - 3) == "]]>") {
      name = std::string(content.substr(9, content.size() - 12));
    } else {
      name = xml_text(content);
    }
    pos = close + 8;
    if (*key == 0) continue;  // Caret's "unassigned" entry for the background
    const auto label = static_cast<uint32_t>(*key);
    if (seen[label]) throw InputError(path, "label table: Key " + std::to_string(label) + " appears twice");
    seen[label] = true;
    LabelName n;
    n.label = label;
    n.name = name.empty() ? "label " + std::to_string(label) : name;
    const char* channels[3] = {"Red", "Green", "Blue"};
    int given = 0;
    for (int c = 0; c < 3; ++c) {
      const auto it = attrs.find(channels[c]);
      if (it == attrs.end()) continue;
      const auto v = parse_double(it->second);
      if (!v || !(*v >= 0 && *v <= 1))
        throw InputError(path, "label table: Key " + std::to_string(label) + " has " + channels[c] + " '" +
                                   shown_text(it->second) + "', not a number in [0, 1]");
      n.color[c] = static_cast<float>(*v);
      ++given;
    }
    n.has_color = given == 3;
    out.push_back(std::move(n));
  }
  return out;
}

}  // namespace io

Segmentation read_totalsegmentator_folder(const std::string& folder, const std::vector<std::string>& structures,
                                          const ReadOptions& options) {
  for (std::size_t a = 0; a < structures.size(); ++a)
    for (std::size_t b = a + 1; b < structures.size(); ++b)
      if (structures[a] == structures[b]) throw UsageError("'" + structures[a] + "' is picked twice");
  return io::guarded(folder, [&] {
    std::map<std::string, std::string> files;  // structure -> file, by name
    for (const fs::directory_entry& entry : fs::directory_iterator(folder)) {
      std::error_code ec;
      if (!entry.is_regular_file(ec)) continue;
      const std::string file_name = entry.path().filename().string();
      const auto structure = structure_of(file_name);
      if (!structure) continue;
      if (!files.emplace(*structure, entry.path().string()).second)
        throw InputError(folder, "holds two files for '" + io::shown_text(*structure) + "' (.nii and .nii.gz)");
    }
    if (files.empty())
      throw InputError(folder, "holds no <structure>.nii.gz file: not a TotalSegmentator output folder");
    std::vector<std::string> names;
    for (const std::string& s : structures) {
      if (!files.count(s)) {
        std::vector<std::string> have;
        for (const auto& f : files) have.push_back(f.first);
        throw InputError(folder, "has no " + io::shown_text(s) + ".nii.gz (it has " + io::list_names(have) + ")");
      }
      names.push_back(s);
    }
    const bool picked = !names.empty();
    if (!picked)
      for (const auto& f : files) names.push_back(f.first);
    if (names.size() > io::kMaxLabel) throw InputError(folder, "more than 65535 masks");

    Segmentation seg;
    seg.source_format = "totalsegmentator-folder";
    const ScalarType type = io::label_type(static_cast<uint32_t>(names.size()));
    std::optional<Grid> grid;
    std::string first_file;
    std::vector<std::string> empty;
    for (const std::string& name : names) {
      const std::string& file = files[name];
      const Volume mask = read_volume(file, options);
      if (!grid) {
        grid = mask.grid();
        first_file = file;
      } else if (mask.grid().size != grid->size || !mask.grid().same_geometry(*grid)) {
        throw InputError(file, "lies on another grid (" + mask.grid().describe() + ") than " + first_file + " (" +
                                   grid->describe() + ")");
      }
      const int64_t n = grid->voxel_count();
      const bool has_voxels =
          visit_scalars(mask, [&](const auto* m) { return std::any_of(m, m + n, [](auto v) { return v != 0; }); });
      if (!has_voxels && !picked) {
        empty.push_back(name);
        continue;
      }
      // The first layer none of whose voxels the mask covers; overlapping masks start a layer of their own.
      std::size_t layer = 0;
      for (; layer < seg.layers.size(); ++layer) {
        const bool overlaps = visit_scalars(mask, [&](const auto* m) {
          return visit_scalars(std::as_const(seg.layers[layer]), [&](const auto* l) {
            for (int64_t i = 0; i < n; ++i)
              if (m[i] != 0 && l[i] != 0) return true;
            return false;
          });
        });
        if (!overlaps) break;
      }
      if (layer == seg.layers.size()) seg.layers.emplace_back(*grid, type);
      Segment s;
      s.id = name;
      s.name = name;
      s.label = static_cast<uint32_t>(seg.segments.size() + 1);
      s.layer = static_cast<int>(layer);
      s.color = segment_color(name);
      s.color_auto_generated = true;  // TotalSegmentator's masks carry no colour
      visit_scalars(mask, [&](const auto* m) {
        visit_scalars(seg.layers[layer], [&](auto* l) {
          for (int64_t i = 0; i < n; ++i)
            if (m[i] != 0) l[i] = static_cast<std::remove_pointer_t<decltype(l)>>(s.label);
        });
      });
      if (!has_voxels) seg.warnings.push_back("mask " + file + " has no voxel");
      seg.segments.push_back(std::move(s));
    }
    if (seg.layers.empty()) seg.layers.emplace_back(*grid, type);
    if (!empty.empty())
      seg.warnings.push_back(std::to_string(empty.size()) + " masks without a voxel were left out: " +
                             io::list_names(empty));
    return seg;
  });
}

}  // namespace ve
