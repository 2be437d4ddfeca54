// Seeded synthetic CT phantoms with known truth: a chest (body, fat, lungs, mediastinum, heart, spine, ribs, aorta,
// a branching airway tree with a pulmonary artery beside every bronchus, a nodule), and non-chest scans that hold
// gas but no airway (abdomen, pelvis, head). Every boundary is partial-volume averaged, noise is added last, and
// the same seed gives the same bytes on any machine and thread count (README "Chest phantom").
#pragma once
#include <cstdint>
#include <vector>

#include "core/volume.h"

namespace ve {

// The CT numbers the phantoms are made of (HU).
namespace phantom_hu {
constexpr double kAir = -1000;
constexpr double kLung = -850;
constexpr double kFat = -100;
constexpr double kSoftTissue = 40;  // muscle, mediastinum, heart, airway wall, bowel wall
constexpr double kLiver = 55;
constexpr double kBlood = 40;
constexpr double kAortaContrast = 350;
constexpr double kPulmonaryContrast = 300;
constexpr double kCorticalBone = 700;
constexpr double kMarrow = 250;
constexpr double kDisc = 80;
constexpr double kFluid = 10;  // cerebrospinal fluid, urine, stomach contents
constexpr double kBrain = 35;
constexpr double kSkull = 1100;
constexpr double kNodule = 30;
// Every scan is clamped to the range a 12-bit scanner stores, so that stored = HU + 1024 holds exactly.
constexpr double kMinimum = -1024;
constexpr double kMaximum = 3071;
}  // namespace phantom_hu

struct ChestPhantomOptions {
  // Every random choice (branch angles, lengths, the nodule's place, the noise) comes from this seed through
  // std::mt19937_64 and hand-written uniform and normal variates, so the bytes do not depend on the standard library.
  uint64_t seed = 1;
  Vec3 size_mm{220, 180, 240};  // field of view (x left-right, y front-back, z up-down), LPS mm, centred on 0
  double spacing_mm = 1.0;      // isotropic voxel size
  // The deepest airway generation made: the trachea is generation 0, the main bronchi 1, the lobar bronchi 2.
  int generations = 8;
  double min_lumen_diameter_mm = 1.5;  // branches thinner than this are not made
  double wall_mm = 1.2;                // airway wall thickness below the trachea (whose wall is 2 mm)
  double noise_hu = 30;                // Gaussian noise sigma in HU
  bool contrast = false;  // false: blood at 40 HU; true: aorta ~350 HU, pulmonary arteries ~300 HU
  enum class Storage {
    Hounsfield,            // int16 HU
    StoredWithoutRescale,  // uint16 HU + 1024 (a scan whose rescale intercept was dropped)
    DisplayWindowed        // uint8 through window_level/window_width: air, lung and fat all at 0
  } storage = Storage::Hounsfield;
  // The display window of DisplayWindowed: round(clamp((HU - (level - width/2)) / width, 0, 1) * 255) of the
  // Hounsfield scan's integer values. Level 150, width 450 runs from -75 HU: fat (-100) falls below it, where the
  // textbook soft-tissue window W400 L40 would still show fat at 38/255; soft tissue is at 65, contrast blood near
  // 240, bone saturates.
  double window_level = 150, window_width = 450;
  // The nodule, a solid sphere, sits in a lung 2-6 mm from the wall of a branch of about nodule_near_generation.
  bool nodule = true;
  double nodule_diameter_mm = 12;
  int nodule_near_generation = 5;
  int threads = 0;  // 0: every core; the result does not depend on it
};

struct PhantomBranch {
  int id = 0, parent = -1 /*-1 for the trachea*/, generation = 0;
  Vec3 from{}, to{};  // centre line, world LPS mm
  double lumen_radius_mm = 0;
  double wall_mm = 0;
  int lung = 0;  // the lung it leads into: 0 for the trachea, 1 the right lung (x < 0), 2 the left
};

// The pulmonary artery beside one bronchus: a polyline whose first point joins its parent's vessel (for a main
// bronchus, the pulmonary trunk's bifurcation).
struct PhantomVessel {
  int branch = 0;
  std::vector<Vec3> points;
  double radius_mm = 0;
};

// Labels of ChestPhantom::labels.
enum ChestLabel : uint8_t { kChestNone = 0, kChestLungVessels = 1, kChestNodule = 2, kChestAorta = 3, kChestBone = 4 };
const char* chest_label_name(int label);  // "lung vessels", "nodule", "aorta", "bone"; "" for others

struct ChestPhantom {
  Volume ct;            // int16 HU, or the storage asked for
  Volume airway_lumen;  // uint8 1 where the voxel centre lies inside the true lumen
  // uint8 ChestLabel: the topmost object whose surface holds the voxel centre (an airway passing in front of a
  // vessel takes the voxel from it)
  Volume labels;
  Volume lungs;  // uint8 1 right lung, 2 left lung (parenchyma and what runs through it), voxel centre inside
  std::vector<PhantomBranch> branches;  // branches[i].id == i; parents come before their children
  std::vector<PhantomVessel> vessels;   // vessels[i] beside branches[i + 1]: every bronchus but the trachea
  std::vector<Vec3> aorta_centre_line;
  double aorta_radius_mm = 0;
  Vec3 nodule_centre{};
  double nodule_radius_mm = 0;  // 0 when there is no nodule
  int nodule_branch = -1;       // the branch it sits beside
  double nodule_wall_gap_mm = 0;  // from the nodule's surface to that branch's outer wall
  Vec3 carina{};                // world LPS of the trachea's split point
};

// The grid every phantom of these options is made on: round(size / spacing) voxels a side, centred on 0.
Grid phantom_grid(const ChestPhantomOptions& options);

ChestPhantom make_chest_phantom(const ChestPhantomOptions& options);

// Scans that hold gas but no airway, for the "no trachea here" tests: an abdomen (colon and stomach gas, round
// pockets, a gas-filled colon running partly head-foot), a pelvis (rectal and sigmoid gas, a bone ring, femoral
// heads), a head (air sinuses, mastoid cells, skull). No gas reaches the top sixth of the box. Same size, noise and
// storage options; the airway options are ignored.
enum class BodyPart { Abdomen, Pelvis, Head };
Volume make_gas_phantom(BodyPart part, const ChestPhantomOptions& options);

}  // namespace ve
