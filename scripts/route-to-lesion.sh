#!/usr/bin/env bash
# A route to a lesion, drawn: the chest phantom (vephantom chest, its nodule beside a bronchus of about generation 5)
# flown through by scripts/flythrough.sh --to target, the nodule being the target. Publishes route-to-lesion.png (the
# airway tree vesegment airway found, seen from the front and coloured by generation, beside the route's last frame,
# which looks at the nodule through the wall) and route-to-lesion.json (vepath's route report: the branches passed,
# the narrowest lumen, the needle's exit point and reach, the objects within 5 mm of the needle). Also
# airway-chest-cta.png: chest-cta's tree from the single global threshold (left) and grown on branch by branch
# (right), seen from the front, and airway-chest-cta.md, their volumes and branches.
#
#   scripts/route-to-lesion.sh [--build DIR] [--seed N] [--frames N] [--output DIR] [--results DIR|none]
set -euo pipefail
source "$(dirname "$0")/common.sh"  # here, build, results; usage, die, common_option, publish, stamp
seed=1
frames=30
out=$here/out/route-to-lesion
while [[ $# -gt 0 ]]; do
  case $1 in
    --seed) seed=$2; shift ;;
    --frames) frames=$2; shift ;;
    --output) out=$2; shift ;;
    *) common_option "$@"; shift $((used - 1)) ;;
  esac
  shift
done
bin=$build/bin
mkdir -p "$out"
size=384x384
"$bin/vephantom" chest --seed "$seed" --output "$out/phantom" >&2
"$here/scripts/flythrough.sh" --ct "$out/phantom/ct.nrrd" --segmentation "$out/phantom/objects.seg.nrrd" \
  --target-object nodule --to target --frames "$frames" --size "$size" --output "$out/fly" --build "$build" >&2
last=$(printf '%s/fly/frames/frame_%04d.png' "$out" $((frames - 1)))
oiiotool "$out/fly/airway-tree.png" --fit "$size" "$last" --ch R,G,B --mosaic:pad=8 2x1 -o "$out/route-to-lesion.png"
publish "$out/route-to-lesion.png"
for method in single-threshold branch-by-branch; do
  flag=(); [[ $method == single-threshold ]] && flag=(--single-threshold)
  "$bin/vesegment" airway --input "$here/testdata/chest-cta/ct.nii.gz" "${flag[@]}" --output "$out/cta-$method.nrrd" \
    --report "$out/cta-$method.json" --tree-image "$out/cta-$method.png" >&2
done
oiiotool "$out/cta-single-threshold.png" "$out/cta-branch-by-branch.png" --mosaic:pad=8 2x1 --resize 300% \
  -o "$out/airway-chest-cta.png"
{
  echo "| chest-cta's airway | volume (ml) | branches | deepest generation |"
  echo "|---|---|---|---|"
  for method in single-threshold branch-by-branch; do
    jq -r --arg m "$method" '"| \($m) | \(.volume_ml * 10 | round / 10) | \(.branches | length) | \([.branches[].generation] | max) |"' \
      "$out/cta-$method.json"
  done
} > "$out/airway-chest-cta.md"
publish "$out/airway-chest-cta.png"
publish "$out/airway-chest-cta.md"
publish "$out/fly/route.json" route-to-lesion.json
