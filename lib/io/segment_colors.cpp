#include "io/segment_colors.h"

#include <cctype>
#include <cmath>
#include <cstdint>
#include <string>

namespace ve {

namespace {

struct Rgb {
  int r, g, b;
};

// Slicer's GenericAnatomyColors entry for each TotalSegmentator class that has one of its own.
struct NamedColor {
  const char* name;
  Rgb rgb;
};
constexpr NamedColor kExact[] = {
    {"aorta", {224, 97, 76}},
    {"heart", {206, 110, 84}},
    {"atrial_appendage_left", {203, 108, 81}},  // left atrium
    {"pulmonary_artery", {0, 122, 171}},        // pulmonary arterial system
    {"pulmonary_vein", {186, 77, 64}},          // pulmonary venous system
    {"trachea", {182, 228, 255}},
    {"esophagus", {211, 171, 143}},
    {"thyroid_gland", {62, 162, 114}},
    {"lung_upper_lobe_left", {172, 138, 115}},
    {"lung_upper_lobe_right", {172, 138, 115}},
    {"lung_middle_lobe_right", {202, 164, 140}},
    {"lung_lower_lobe_left", {224, 186, 162}},
    {"lung_lower_lobe_right", {224, 186, 162}},
    {"liver", {221, 130, 101}},
    {"spleen", {157, 108, 162}},
    {"pancreas", {249, 180, 111}},
    {"stomach", {216, 132, 105}},
    {"gallbladder", {139, 150, 98}},
    {"small_bowel", {205, 167, 142}},
    {"duodenum", {255, 253, 229}},
    {"colon", {204, 168, 143}},
    {"urinary_bladder", {222, 154, 132}},
    {"prostate", {230, 158, 140}},
    {"adrenal_gland_left", {249, 186, 150}},
    {"adrenal_gland_right", {249, 186, 150}},
    {"brain", {250, 250, 225}},
    {"skull", {241, 213, 144}},
    {"sternum", {244, 217, 154}},
    {"spinal_cord", {244, 214, 49}},
};

// Then by what the name contains, first match wins: the GenericAnatomyColors entry of the structure's kind.
struct KindColor {
  const char* fragment;
  bool prefix;  // the name must start with it
  Rgb rgb;
};
constexpr KindColor kKinds[] = {
    {"rib", true, {253, 232, 158}},            // ribs
    {"vertebrae_c", true, {255, 255, 207}},    // cervical vertebral column
    {"vertebrae_t", true, {226, 202, 134}},    // thoracic vertebral column
    {"vertebrae_l", true, {212, 188, 102}},    // lumbar vertebral column
    {"kidney", false, {185, 102, 83}},         // kidney
    {"artery", false, {216, 101, 79}},         // artery
    {"arteries", false, {216, 101, 79}},
    {"trunk", false, {216, 101, 79}},          // brachiocephalic trunk
    {"vein", false, {0, 151, 206}},            // vein
    {"vena", false, {0, 151, 206}},
    {"lung", false, {197, 165, 145}},          // lung
    {"bronch", false, {175, 216, 244}},        // bronchi
    {"cartilage", false, {111, 184, 210}},     // cartilage
    {"atri", false, {203, 108, 81}},           // atrium
    {"ventricle", false, {181, 85, 57}},       // ventricle of heart
    {"myocardium", false, {206, 110, 84}},     // heart
    {"muscle", false, {192, 104, 88}},         // muscle
    {"gluteus", false, {192, 104, 88}},
    {"iliopsoas", false, {192, 104, 88}},
    {"autochthon", false, {192, 104, 88}},
    {"humerus", false, {241, 214, 145}},       // bone
    {"scapula", false, {241, 214, 145}},
    {"clavicula", false, {241, 214, 145}},
    {"femur", false, {241, 214, 145}},
    {"hip", true, {241, 214, 145}},
    {"sacrum", false, {241, 214, 145}},
    {"vertebra", false, {241, 214, 145}},
    {"bone", false, {241, 214, 145}},
    {"tumour", false, {144, 238, 144}},        // mass
    {"tumor", false, {144, 238, 144}},
    {"lesion", false, {144, 238, 144}},
    {"nodule", false, {144, 238, 144}},
    {"tissue", false, {128, 174, 128}},        // tissue
};

std::array<float, 3> to_unit(Rgb c) {
  return {static_cast<float>(c.r) / 255.0f, static_cast<float>(c.g) / 255.0f, static_cast<float>(c.b) / 255.0f};
}

std::string normalised(std::string_view name) {
  std::string s(name);
  for (char& c : s) {
    if (c == ' ' || c == '-') c = '_';
    c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  }
  return s;
}

}  // namespace

std::array<float, 3> hashed_color(std::string_view name) {
  // FNV-1a: fixed, so a name keeps its colour across runs, machines and versions.
  uint32_t h = 2166136261u;
  for (const char c : normalised(name)) {
    h ^= static_cast<unsigned char>(c);
    h *= 16777619u;
  }
  // A hue of its own at one saturation and value, light enough to shade well on a black background.
  const double hue = static_cast<double>(h % 360u) / 60.0, s = 0.55, v = 0.9;
  const double c = v * s, x = c * (1 - std::abs(std::fmod(hue, 2.0) - 1)), m = v - c;
  double r = 0, g = 0, b = 0;
  switch (static_cast<int>(hue)) {
    case 0: r = c, g = x; break;
    case 1: r = x, g = c; break;
    case 2: g = c, b = x; break;
    case 3: g = x, b = c; break;
    case 4: r = x, b = c; break;
    default: r = c, b = x; break;
  }
  return {static_cast<float>(r + m), static_cast<float>(g + m), static_cast<float>(b + m)};
}

std::array<float, 3> segment_color(std::string_view name) {
  const std::string n = normalised(name);
  for (const NamedColor& e : kExact)
    if (n == e.name) return to_unit(e.rgb);
  for (const KindColor& k : kKinds) {
    const bool hit = k.prefix ? n.rfind(k.fragment, 0) == 0 : n.find(k.fragment) != std::string::npos;
    if (hit) return to_unit(k.rgb);
  }
  return hashed_color(n);
}

}  // namespace ve
