#!/usr/bin/env bash
# Everything a fly-through needs from one chest CT, with no per-scan coordinates: the airway (vesegment airway), a
# camera path down it (vepath --airway), the background objects (a segmentation given, or competitive threshold
# growing of the three biggest objects, paper section 4), the octree, and the three scenes of the paper's table 1
# (surface only, background objects only, surface semi-transparent over the background).
#
#   scripts/prepare-scene.sh SCAN OUTDIR [FRAMES] [BUILD] [--to carina|left|right|end|X,Y,Z|target] [--return]
#                            [--segmentation SEG [--structures a,b,...] [--ml]] [--target-object NAME]
#
# --segmentation: the background objects from a segmentation made elsewhere, with its names and colours (a 3D
# Slicer .seg.nrrd, a TotalSegmentator folder or --ml file, a label map), instead of the default objects.
# --target-object: the object drawn even where others hide it (verender's target).
#
# SCAN is a volume file or DICOM folder; `chest-cta` and `lidc` name the bundled scans. Every level and choice of
# object is vesegment scene's (lib/scene/README.md); scene-report.json says which and why. --to defaults to carina,
# and to the deepest branch end where the scan shows no carina. --to X,Y,Z (world LPS mm, a lesion) or --to target
# (the --target-object) plans a route to it (vepath): route.json gives the branches passed, the narrowest lumen, the
# needle's exit point and reach, and the segmented objects within 5 mm of the needle.
# Outputs in OUTDIR: ct (a link), airway.nrrd and airway.json (with its branches), airway-branches.nrrd (their
# labels), airway-tree.png (the tree by generation), path.json, route.json (to a lesion), scene-labels.nrrd, fields.json and
# field-*.nrrd, scene.veoct, surface.json, background.json (when an object is shown), both.json, scene-report.json.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
positional=()
to=carina
back=()
segmentation=
target=
import_args=()
while [[ $# -gt 0 ]]; do
  case $1 in
    --to) to=$2; shift ;;
    --segmentation) segmentation=$2; shift ;;
    --structures) import_args+=(--structures "$2"); shift ;;
    --ml) import_args+=(--ml) ;;
    --target-object) target=$2; shift ;;
    --return) back=(--return) ;;
    -h|--help) sed -n '2,22p' "$0"; exit 0 ;;
    *) positional+=("$1") ;;
  esac
  shift
done
scan=${positional[0]:?scan: a volume, a DICOM folder, chest-cta or lidc}
out=${positional[1]:?output folder}
frames=${positional[2]:-100}
build=${positional[3]:-$here/build}
bin=$build/bin
case $scan in
  chest-cta) scan=$here/testdata/chest-cta/ct.nii.gz ;;
  lidc) scan=$here/testdata/lidc-chest/ct.nrrd ;;
esac
mkdir -p "$out"

"$bin/vesegment" airway --input "$scan" --output "$out/airway.nrrd" --report "$out/airway.json" \
  --branch-labels "$out/airway-branches.nrrd" --tree-image "$out/airway-tree.png"
# To a lesion (X,Y,Z, or `target`: the --target-object): vepath plans the route and writes its report.
destination=(--to "$to")
if [[ $to == target ]]; then
  [[ -n $target && -n $segmentation ]] || { echo "prepare-scene.sh: --to target needs --segmentation and --target-object" >&2; exit 2; }
  destination=(--target-object "$target")
fi
if [[ $to == target || $to == *,*,* ]]; then
  destination+=(--ct "$scan" --route-report "$out/route.json")
  [[ -n $segmentation ]] && destination+=(--segmentation "$segmentation")
fi
if ! "$bin/vepath" --airway "$out/airway.nrrd" "${destination[@]}" "${back[@]}" --frames "$frames" \
     --output "$out/path.json" 2>"$out/.vepath.err"; then
  if [[ $to == carina || $to == left || $to == right ]] && grep -q "no carina" "$out/.vepath.err"; then
    echo "prepare-scene.sh: $(cat "$out/.vepath.err"); flying to the deepest branch end instead" >&2
    "$bin/vepath" --airway "$out/airway.nrrd" --to end "${back[@]}" --frames "$frames" --output "$out/path.json"
  else
    cat "$out/.vepath.err" >&2
    exit 1
  fi
fi
cat "$out/.vepath.err" >&2
rm -f "$out/.vepath.err"

# The scene (lib/scene, vesegment scene): the objects behind the wall (the segmentation's, or the contrast blood pool,
# or the lung vessels), each at the level its own data gives, the wall, the cues, and scene-report.json saying why.
scene_args=()
[[ -n $segmentation ]] && scene_args+=(--segmentation "$segmentation" "${import_args[@]}")
[[ -n $target ]] && scene_args+=(--target-object "$target")
"$bin/vesegment" scene --input "$scan" --airway "$out/airway.nrrd" --output-dir "$out" "${scene_args[@]}"
name=$(basename "$scan")
ln -sfn "$(cd "$(dirname "$scan")" && pwd)/$name" "$out/ct$( [[ -d $scan ]] && echo "" || echo ".${name#*.}")"
fields=()
[[ -f $out/fields.json ]] && fields=(--fields "$out/fields.json")
"$bin/vebuild-octree" --volume "$scan" --labels "$out/scene-labels.nrrd" "${fields[@]}" --macro-cell 4 \
  --output "$out/scene.veoct" --report "$out/octree-report.json"
echo "prepared $scan in $out" >&2
