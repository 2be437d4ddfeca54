// The scene stage's levels, tolerances and tuned values, named in one place (as Open VKL names its epsilons), each
// with why it has the value it has. Levels in Hounsfield units apply to Hounsfield scans (moved by the stored
// offset); a display-windowed scan, where no Hounsfield unit is known, gets the fraction of its value range beside
// them.
#pragma once
#include <array>

namespace ve::scene_constants {

// The airway wall: half way between tracheal air (-1000 to -850 HU) and the wall's soft tissue (0 to 40 HU).
inline constexpr double kWallHU = -500;
inline constexpr double kWallWindowedFraction = 0.08;

// Competitive growing of the contrast-filled blood pool (paper section 4): every object at or above the start level,
// the biggest kept, grown together down to the stop level in kGrowSteps steps. 300 HU lies above unenhanced blood and
// soft tissue (30-60 HU) and below enhanced blood (chest-cta: median 450 HU); 150 HU is half way down the aorta's
// partial-volume rim into fat.
inline constexpr double kGrowStartHU = 300, kGrowStopHU = 150;
inline constexpr double kGrowStartWindowedFraction = 0.63, kGrowStopWindowedFraction = 0.43;
inline constexpr int kGrowObjects = 3;
inline constexpr int kGrowSteps = 15;

// Bone competes in the growing (so that the blood pool does not swallow the spine and ribs) but is not shown. Contrast
// blood is homogeneous (chest-cta: median 450, 90th percentile 586 HU); bone mixes marrow with cortex (median 290-306,
// 90th percentile 613-691 HU): an object whose 90th percentile lies this far above its median is bone.
inline constexpr double kBoneSpreadHU = 200;
// A grown, non-bone object is contrast-filled blood when its median is at least this (unenhanced blood: 30-60 HU)
// and it holds at least this volume (a calcified node or a stent is smaller).
inline constexpr double kContrastBloodMinMedianHU = 150;
inline constexpr double kContrastBloodMinMl = 5;

// The lungs of a scan without contrast: air below this level (lung parenchyma -950 to -700 HU, soft tissue 0 and
// up), in components that do not reach the side of an axial slice (the air around the body does) and hold at
// least kLungMinMl. The lung vessels are the tissue inside them above a level half way between the lungs' median
// and blood (kBloodHU); voxels within kAirwayWallMm of the airway lumen (rounded to whole voxels, at least one) are its
// wall, not a vessel: an intrapulmonary bronchus's wall is 1 to 2 mm thick, and the artery beside it touches it.
inline constexpr double kLungAirHU = -400;
inline constexpr double kLungAirWindowedFraction = 0.02;
inline constexpr double kLungMinMl = 100;
inline constexpr double kBloodHU = 40;
inline constexpr double kBloodWindowedFraction = 0.5;
inline constexpr double kAirwayWallMm = 2.0;
// Components of vessel voxels smaller than this are noise or partial volume of the wall, not a vessel.
inline constexpr double kMinVesselComponentMm3 = 8.0;

// An object given as a mask: its level is half way between the scan's median in the mask's core (the mask eroded by
// one voxel, so a mask one voxel too wide does not pull the median towards the surroundings) and the median in a
// shell kShellInnerVoxels to kShellOuterVoxels voxels outside it (past the partial-volume voxels that a mask one voxel
// too narrow leaves just outside; other objects' voxels left out).
inline constexpr double kShellInnerVoxels = 1.0, kShellOuterVoxels = 3.0;
// The level means an edge only where it separates the two: at least this share of the shell lies below it and of
// the core above it, and the medians differ by kMinContrastNoise times the scan's noise in the core (from neighbours'
// differences, so that a real variation inside, such as a dissection's two lumens, does not count as noise) or more.
// Else the mask's own smooth surface is drawn (the artificial iso-surface of paper section 4).
// The shell's share is the looser: a vessel running beside a bronchus has the bronchial wall's tissue in its shell
// (the chest phantom's lung arteries: 62 %); an unenhanced aorta in soft tissue has half (and fails the contrast).
inline constexpr double kMinShellBelow = 0.55, kMinCoreAbove = 0.7;
inline constexpr double kMinContrastNoise = 4.0;
// How far the boundary of a mask that keeps its masked field may move outwards onto the scan's iso-surface
// (boundary_refinement.h): two voxels of a mask made elsewhere, whose boundary is off by a voxel either way.
inline constexpr double kRefineBandVoxels = 2.5;
// The smooth cap of a mask made elsewhere (capped_field.h) lies this far outside the mask: far enough that the scan's
// surface a voxel beyond a mask that is a voxel short stays clear of it, near enough to end the object where its mask
// ends, without taking in the tissue it touches (a lung artery against the bronchial wall).
inline constexpr double kCapOffsetVoxels = 1.5;
// A capped or smooth field is a float copy on the object's box. A box of more than this many voxels (64 MiB), or more
// than this share of the scan, belongs to a sprawling object (the ribs, a vessel tree: its box is the chest's); it
// gets the copy only where its masked field would draw voxel steps on more than kMaxMaskStepShare of its boundary
// voxels (it touches tissue as bright as itself, as lung arteries touch the bronchial wall), and keeps its masked
// field otherwise: issue 38 allows 2 % of an object's pixels to be the mask's.
inline constexpr int64_t kMaxFieldBoxVoxels = int64_t{16} << 20;
inline constexpr double kMaxFieldBoxShare = 0.125;
inline constexpr double kMaxMaskStepShare = 0.02;

// The composite view (render/README.md, "The demo's defaults"): the wall clear where it faces the eye and dense where
// seen edge-on; colours fading with distance; objects close behind the wall tinted (a needle's reach).
struct ViewOpacityValues {
  double facing, edge, exponent;
};
inline constexpr ViewOpacityValues kWallOpacity{0.2, 0.9, 1.5};
inline constexpr double kDepthCueNearMm = 10, kDepthCueFarMm = 100;
inline constexpr double kTintNearMm = 3, kTintFarMm = 8;
// The wall opens only where an object lies behind it within the reach, closing over kWallOpeningFadeMm beyond. On the
// demo path (2026-12-24) the pixels that show an object behind the wall keep 88 % of their share at 30 mm, 91 % at
// 35 and 93 % at 40 (issue 38 asks for 90 % or more), while the median object lies 15.6 mm behind the wall.
inline constexpr double kWallOpeningReachMm = 40, kWallOpeningFadeMm = 10;
// The tint must not look like an object of the scene: yellow, unless an object's colour lies within this RGB
// distance of it; then the strong colour furthest from every object's.
inline constexpr double kTintMinColourDistance = 0.5;
inline constexpr std::array<std::array<float, 3>, 4> kTintCandidates{
    {{1.0f, 0.9f, 0.2f}, {0.2f, 0.9f, 1.0f}, {0.3f, 1.0f, 0.3f}, {1.0f, 0.3f, 1.0f}}};
inline constexpr std::array<float, 3> kWallColour{1.0f, 0.85f, 0.75f};
// Default objects' colours: the blood pool and the lung vessels red, other grown objects from the palette.
inline constexpr std::array<float, 3> kBloodColour{0.85f, 0.12f, 0.1f};
inline constexpr std::array<float, 3> kLungVesselColour{0.8f, 0.2f, 0.25f};
inline constexpr std::array<std::array<float, 3>, 3> kGrownPalette{
    {{0.85f, 0.12f, 0.1f}, {0.2f, 0.35f, 0.9f}, {0.9f, 0.8f, 0.3f}}};

}  // namespace ve::scene_constants
