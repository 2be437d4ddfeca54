#include "io/dicom_structure.h"

#include <array>
#include <cstdint>
#include <cstdio>
#include <fstream>

#include "core/error.h"

namespace ve::io {

namespace {

constexpr uint32_t kUndefinedLength = 0xffffffffu;
constexpr int kMaxNesting = 32;  // real files nest sequences a few levels deep; a hostile one must not blow the stack

struct Tag {
  uint16_t group = 0, element = 0;
  bool is(uint16_t g, uint16_t e) const { return group == g && element == e; }
};

std::string describe(Tag t) {
  char s[16];
  std::snprintf(s, sizeof s, "(%04x,%04x)", t.group, t.element);
  return s;
}

// The VRs whose explicit form has two reserved bytes and a 32-bit length (PS3.5 section 7.1.2).
bool has_long_length(const char vr[2]) {
  static constexpr std::array<const char*, 13> kLong = {"OB", "OD", "OF", "OL", "OV", "OW", "SQ",
                                                        "SV", "UC", "UN", "UR", "UT", "UV"};
  for (const char* l : kLong)
    if (vr[0] == l[0] && vr[1] == l[1]) return true;
  return false;
}

// Every VR of PS3.5 table 6.2-1. GDCM reads an unknown one with another header layout, so a length comes from
// other bytes: one changed letter made it allocate 2 GB.
bool is_known_vr(const char vr[2]) {
  static constexpr std::array<const char*, 34> kKnown = {
      "AE", "AS", "AT", "CS", "DA", "DS", "DT", "FD", "FL", "IS", "LO", "LT", "OB", "OD", "OF", "OL", "OV",
      "OW", "PN", "SH", "SL", "SQ", "SS", "ST", "SV", "TM", "UC", "UI", "UL", "UN", "UR", "US", "UT", "UV"};
  for (const char* k : kKnown)
    if (vr[0] == k[0] && vr[1] == k[1]) return true;
  return false;
}

class Walker {
 public:
  explicit Walker(const std::string& file) : file_(file), in_(file, std::ios::binary) {
    if (!in_) throw InputError(file, "cannot open the file");
    in_.seekg(0, std::ios::end);
    size_ = static_cast<uint64_t>(in_.tellg());
  }

  bool has_magic() {
    if (size_ < 132) return false;
    char magic[4];
    read(128, magic, 4);
    return magic[0] == 'D' && magic[1] == 'I' && magic[2] == 'C' && magic[3] == 'M';
  }

  void walk() {
    uint64_t pos = 132;
    std::string syntax;
    // The meta group is always explicit VR little endian (PS3.10 section 7.1).
    while (pos < size_ && peek_group(pos, false) == 0x0002) {
      const Element e = element_header(pos, true, false, size_);
      if (e.tag.is(0x0002, 0x0010) && e.length != kUndefinedLength && e.length < 256) {
        syntax.resize(e.length);
        read(e.value, syntax.data(), e.length);
        while (!syntax.empty() && (syntax.back() == '\0' || syntax.back() == ' ')) syntax.pop_back();
      }
      pos = skip_value(e, true, false, size_, 0);
    }
    if (syntax == "1.2.840.10008.1.2.1.99" || syntax == "1.2.840.10008.1.2.1.99.1") return;  // deflated
    const bool explicit_vr = syntax != "1.2.840.10008.1.2";
    const bool big_endian = syntax == "1.2.840.10008.1.2.2";
    walk_data_set(pos, size_, false, explicit_vr, big_endian, 0);
  }

  // A data set from byte 0, explicit VR little endian when bytes 4-5 read as a VR, as GDCM guesses.
  void walk_bare() {
    if (size_ < 8) fail("shorter than one element");
    uint8_t b[6];
    read(0, b, 6);
    const bool explicit_vr = b[4] >= 'A' && b[4] <= 'Z' && b[5] >= 'A' && b[5] <= 'Z';
    walk_data_set(0, size_, false, explicit_vr, false, 0);
  }

 private:
  struct Element {
    Tag tag;
    char vr[2] = {0, 0};
    uint32_t length = 0;
    uint64_t start = 0, value = 0;
  };

  [[noreturn]] void fail(const std::string& problem) const {
    throw InputError(file_, "not a readable DICOM file (" + std::to_string(size_) + " bytes): " + problem);
  }

  void read(uint64_t pos, void* dst, uint64_t n) {
    in_.seekg(static_cast<std::streamoff>(pos));
    in_.read(static_cast<char*>(dst), static_cast<std::streamsize>(n));
    if (!in_) fail("a read at byte " + std::to_string(pos) + " failed");
  }

  static uint16_t u16(const uint8_t* p, bool big) {
    return big ? static_cast<uint16_t>(p[0] << 8 | p[1]) : static_cast<uint16_t>(p[1] << 8 | p[0]);
  }
  static uint32_t u32(const uint8_t* p, bool big) {
    return big ? uint32_t{p[0]} << 24 | uint32_t{p[1]} << 16 | uint32_t{p[2]} << 8 | p[3]
               : uint32_t{p[3]} << 24 | uint32_t{p[2]} << 16 | uint32_t{p[1]} << 8 | p[0];
  }

  uint16_t peek_group(uint64_t pos, bool big) {
    if (pos + 2 > size_) fail("the file ends inside an element's tag at byte " + std::to_string(pos));
    uint8_t b[2];
    read(pos, b, 2);
    return u16(b, big);
  }

  // An element's tag, VR and length at `pos`, inside a region that ends at `end`.
  Element element_header(uint64_t pos, bool explicit_vr, bool big, uint64_t end) {
    if (pos + 8 > end)
      fail("the " + std::string(end == size_ ? "file" : "item") + " ends inside an element's header at byte " +
           std::to_string(pos));
    uint8_t b[12];
    read(pos, b, 8);
    Element e;
    e.start = pos;
    e.tag = {u16(b, big), u16(b + 2, big)};
    // Items and delimiters have no VR in any transfer syntax (PS3.5 section 7.5).
    if (explicit_vr && e.tag.group != 0xfffe) {
      e.vr[0] = static_cast<char>(b[4]);
      e.vr[1] = static_cast<char>(b[5]);
      if (!is_known_vr(e.vr))
        fail("element " + describe(e.tag) + " at byte " + std::to_string(pos) + " has no valid VR");
      if (has_long_length(e.vr)) {
        if (pos + 12 > end) fail("the file ends inside element " + describe(e.tag) + "'s header");
        read(pos + 8, b + 8, 4);
        e.length = u32(b + 8, big);
        e.value = pos + 12;
      } else {
        e.length = u16(b + 6, big);
        e.value = pos + 8;
      }
    } else {
      e.length = u32(b + 4, big);
      e.value = pos + 8;
    }
    return e;
  }

  // The position after element `e`, its nested items walked.
  uint64_t skip_value(const Element& e, bool explicit_vr, bool big, uint64_t end, int depth) {
    if (e.length == kUndefinedLength) {
      if (e.tag.is(0x7fe0, 0x0010)) return skip_fragments(e.value, big);
      // An explicit UN of undefined length holds implicit VR little endian inside (PS3.5 section 6.2.2).
      const bool un = explicit_vr && e.vr[0] == 'U' && e.vr[1] == 'N';
      return walk_sequence(e.value, 0, true, un ? false : explicit_vr, un ? false : big, depth + 1);
    }
    if (e.value + e.length > end)
      fail("element " + describe(e.tag) + " at byte " + std::to_string(e.start) + " has " +
           std::to_string(e.length) + " bytes of value, past the end of the " + (end == size_ ? "file" : "item"));
    if (explicit_vr && e.vr[0] == 'S' && e.vr[1] == 'Q')
      walk_sequence(e.value, e.value + e.length, false, explicit_vr, big, depth + 1);
    return e.value + e.length;
  }

  uint64_t walk_data_set(uint64_t pos, uint64_t end, bool until_item_end, bool explicit_vr, bool big, int depth) {
    while (until_item_end || pos < end) {
      const Element e = element_header(pos, explicit_vr, big, end);
      if (e.tag.is(0xfffe, 0xe00d)) {
        if (until_item_end) return e.value;
        fail("an item delimiter outside an item at byte " + std::to_string(pos));
      }
      if (e.tag.group == 0xfffe) fail("an item tag " + describe(e.tag) + " among elements at byte " + std::to_string(pos));
      pos = skip_value(e, explicit_vr, big, end, depth);
    }
    return pos;
  }

  uint64_t walk_sequence(uint64_t pos, uint64_t end, bool undefined, bool explicit_vr, bool big, int depth) {
    if (depth > kMaxNesting) fail("sequences nested deeper than " + std::to_string(kMaxNesting) + " levels");
    const uint64_t limit = undefined ? size_ : end;
    while (undefined || pos < end) {
      const Element item = element_header(pos, false, big, limit);
      if (item.tag.is(0xfffe, 0xe0dd)) {
        if (undefined) return item.value;
        fail("a sequence delimiter in a sequence of defined length at byte " + std::to_string(pos));
      }
      if (!item.tag.is(0xfffe, 0xe000)) fail("a sequence holds " + describe(item.tag) + " where an item belongs");
      if (item.length == kUndefinedLength) {
        pos = walk_data_set(item.value, size_, true, explicit_vr, big, depth);
      } else {
        if (item.value + item.length > limit) fail("an item at byte " + std::to_string(pos) + " runs past its end");
        walk_data_set(item.value, item.value + item.length, false, explicit_vr, big, depth);
        pos = item.value + item.length;
      }
    }
    return pos;
  }

  // Encapsulated pixel data: items of compressed fragments up to a sequence delimiter (PS3.5 section A.4).
  uint64_t skip_fragments(uint64_t pos, bool big) {
    while (true) {
      const Element item = element_header(pos, false, big, size_);
      if (item.tag.is(0xfffe, 0xe0dd)) return item.value;
      if (!item.tag.is(0xfffe, 0xe000) || item.length == kUndefinedLength)
        fail("encapsulated pixel data holds " + describe(item.tag) + " at byte " + std::to_string(pos));
      if (item.value + item.length > size_) fail("a pixel data fragment runs past the end of the file");
      pos = item.value + item.length;
    }
  }

  std::string file_;
  std::ifstream in_;
  uint64_t size_ = 0;
};

}  // namespace

bool check_dicom_structure(const std::string& file) {
  Walker w(file);
  if (w.has_magic()) {
    w.walk();
    return true;
  }
  try {
    w.walk_bare();
    return true;
  } catch (const InputError&) {
    return false;
  }
}

}  // namespace ve::io
