#!/usr/bin/env bash
# A fly-through of any chest CT, with no per-scan code: the airway found and segmented, a camera path down it, the
# background objects, the octree, the render, a contact sheet and a video (ffmpeg).
#
#   scripts/flythrough.sh --ct SCAN [--segmentation SEG [--structures a,b,...] [--ml]] [--target-object NAME]
#                         [--to carina|left|right|end|X,Y,Z|target] [--return] [--frames N] [--size WxH] [--output DIR]
#                         [--build DIR] [--threads T] [--samples 1|4|9|16|adaptive] [--mpr] [--demo]
#
# SCAN: a volume file (NIfTI, NRRD, MetaImage) or a DICOM series folder. SEG: the background objects from a
# segmentation made elsewhere, with its names and colours, instead of the default objects (vesegment scene chooses
# every object and level and says why in scene-report.json). --target-object: the lesion drawn even where others hide
# it, with its distances in stats.json. --to X,Y,Z (world LPS mm) or --to target: a route to that lesion, its last
# frames turned to look at it, and route.json (branches passed, narrowest lumen, needle exit and reach, objects
# within 5 mm of the needle).
# --demo: the bundled chest-cta, 24 frames of 384x384 (what `make demo` runs). --samples: rays a pixel, for frames
# meant to be watched (adaptive by default: the rotated grid's 4 only where a pixel's neighbourhood needs them;
# verender --help). Outputs in --output (default
# out/flythrough): airway.nrrd and airway.json (the landmarks), path.json, scene-labels.nrrd, scene.veoct, both.json
# (the scene), frames/frame_NNNN.png, rays/rays_NNNN.png, stats.json (with the airway's diameter and area at each
# eye), path-profile.png (the diameter along the path), contact-sheet.png, flythrough.mp4, and the wall coverage
# within 20 mm of the path: coverage.json (seen share, unseen patches), unseen.nrrd (their labels), coverage.png (the
# chart); with --mpr also mpr/mpr_NNNN.png and flythrough-mpr.mp4: the view beside the axial, coronal and sagittal
# slices through the eye. Exit 1 when the scan shows no airway.
set -euo pipefail
source "$(dirname "$0")/common.sh"  # here, build, results; usage, die, common_option, publish, stamp
out=$here/out/flythrough
frames=100
size=512x512
threads=0
samples=adaptive
ct=
to=carina
back=()
scene_args=()
mpr=()
while [[ $# -gt 0 ]]; do
  case $1 in
    --demo) frames=24; size=384x384; ct=${ct:-$here/testdata/chest-cta/ct.nii.gz} ;;
    --ct) ct=$2; shift ;;
    --to) to=$2; shift ;;
    --return) back=(--return) ;;
    --segmentation|--structures|--target-object) scene_args+=("$1" "$2"); shift ;;
    --ml) scene_args+=(--ml) ;;
    --output) out=$2; shift ;;
    --frames) frames=$2; shift ;;
    --size) size=$2; shift ;;
    --threads) threads=$2; shift ;;
    --samples) samples=$2; shift ;;
    --mpr) mpr=(--mpr "$out/mpr/mpr_%04d.png" --mpr-layout grid) ;;
    *) common_option "$@"; shift $((used - 1)) ;;
  esac
  shift
done
[[ -n $ct ]] || { echo "flythrough.sh: give --ct SCAN (or --demo)" >&2; exit 2; }
[[ -e $ct ]] || { echo "flythrough.sh: $ct: no such file or folder" >&2; exit 1; }
bin=$build/bin
mkdir -p "$out"
step() { printf '== %s\n' "$*" >&2; }
t0=$(date +%s.%N)

step "airway, camera path, background objects, octree (scripts/prepare-scene.sh)"
"$here/scripts/prepare-scene.sh" "$ct" "$out" "$frames" "$build" --to "$to" "${back[@]}" "${scene_args[@]}"
scan=$(ls -d "$out"/ct* | head -1)

step "render $frames frames of $size"
rm -rf "$out/frames" "$out/rays" "$out/mpr"
[[ ${#mpr[@]} -eq 0 ]] || mpr[1]=$out/mpr/mpr_%04d.png  # --output may have come after --mpr
"$bin/verender" --volume "$scan" --labels "$out/scene-labels.nrrd" --octree "$out/scene.veoct" --scene "$out/both.json" \
  --camera "$out/path.json" --size "$size" --threads "$threads" --samples "$samples" --output "$out/frames/frame_%04d.png" \
  --rays "$out/rays/rays_%04d.png" --stats "$out/stats.json" "${mpr[@]}" \
  --lumen "$out/airway.nrrd" --coverage-within-mm 20 --coverage "$out/coverage.json" --unseen "$out/unseen.nrrd" --coverage-chart "$out/coverage.png"
"$here/scripts/path-profile.sh" "$out/stats.json" "$out/path-profile.png" --title "Airway diameter along the path" >&2

"$here/scripts/frames-to-video.sh" "$out"
t1=$(date +%s.%N)
read -r ml threshold carina frames median rays < <(jq -r -s '.[0].summary as $s | .[1] |
  "\(.volume_ml) \(.threshold) \(.carina != null) \($s.frames) \($s.time_ms.median) \($s.local_rays_per_pixel.mean)"' \
  "$out/stats.json" "$out/airway.json")
seen=$(jq -r .coverage_percent "$out/coverage.json")
[[ $carina == true ]] && carina_note= || carina_note=" (no carina in the scan)"
printf 'flythrough: airway %.1f ml at threshold %g%s; %d frames, median %.1f ms a frame (render only), %.2f local rays per pixel; %.1f %% of the wall within 20 mm seen; %.1f s in all\n' \
  "$ml" "$threshold" "$carina_note" "$frames" "$median" "$rays" "$seen" "$(awk -v a="$t0" -v b="$t1" 'BEGIN { print b - a }')"
echo "outputs in $out"
