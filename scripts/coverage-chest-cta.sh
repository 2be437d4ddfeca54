#!/usr/bin/env bash
# Wall coverage of chest-cta's airway fly-through, one way to the left main bronchus and there and back (vepath
# --return): the coverage numbers, a chart of both against frame number, and a picture of what was missed (the path's
# own cameras, the wall magenta where the one-way flight never saw it and green where it did, then the same frames
# coloured by the flight there and back).
#
#   scripts/coverage-chest-cta.sh [--build DIR] [--output DIR] [--within MM] [--size WxH]
#
# Outputs in --output (default out/coverage-chest-cta): oneway/ and return/ (prepare-scene.sh's files, coverage.json,
# unseen.nrrd, coverage.png, stats.json), coverage-chart.png, missed.png, summary.md (the table for the README).
set -euo pipefail
source "$(dirname "$0")/common.sh"  # here, build, results; usage, die, common_option, publish, stamp
out=$here/out/coverage-chest-cta
within=20
size=512x512
while [[ $# -gt 0 ]]; do
  case $1 in
    --output) out=$2; shift ;;
    --within) within=$2; shift ;;
    --size) size=$2; shift ;;
    *) common_option "$@"; shift $((used - 1)) ;;
  esac
  shift
done
bin=$build/bin
mkdir -p "$out"
"$here/scripts/prepare-scene.sh" chest-cta "$out/oneway" 100 "$build" --to left
"$here/scripts/prepare-scene.sh" chest-cta "$out/return" 200 "$build" --to left --return
for run in oneway return; do
  d=$out/$run
  "$bin/verender" --volume "$d/ct.nii.gz" --labels "$d/scene-labels.nrrd" --octree "$d/scene.veoct" --scene "$d/both.json" \
    --camera "$d/path.json" --size "$size" --output "$d/frames/frame_%04d.png" --stats "$d/stats.json" \
    --lumen "$d/airway.nrrd" --coverage-within-mm "$within" --coverage "$d/coverage.json" --unseen "$d/unseen.nrrd" \
    --coverage-chart "$d/coverage.png"
done
# The return path's cameras (the one-way path's, then back), coloured by each run's coverage.
for run in oneway return; do
  "$bin/verender" --volume "$out/return/ct.nii.gz" --labels "$out/return/scene-labels.nrrd" --octree "$out/return/scene.veoct" --scene "$out/return/surface.json" \
    --camera "$out/return/path.json" --size 384x384 --output "$out/overlay-$run/frame_%04d.png" \
    --coverage-overlay "$out/$run/coverage.json"
done
picks=(0010 0040 0070 0095 0150 0185)
args=()
for run in oneway return; do
  for f in "${picks[@]}"; do
    args+=(-label "$([[ $run == oneway ]] && echo 'one way' || echo 'there and back'), frame $((10#$f))" "$out/overlay-$run/frame_$f.png")
  done
done
font=DejaVu-Sans
montage -font "$font" -pointsize 14 -fill white -background "#202020" "${args[@]}" -tile 6x -geometry 256x256+3+3 "$out/.missed.tmp.png"
mv "$out/.missed.tmp.png" "$out/missed.png"
/usr/bin/python3 - "$out" <<'PY'
import json, sys
out = sys.argv[1]
rows = []
for run, name in (("oneway", "one way to the left main bronchus"), ("return", "there and back (vepath --return)")):
    c = json.load(open(f"{out}/{run}/coverage.json"))
    big = sum(p["area_mm2"] for p in c["patches"] if p["area_mm2"] >= 300)
    reviewed = 100 * (c["seen_area_mm2"] + big) / c["wall_area_mm2"]
    top = c["patches"][0] if c["patches"] else None
    rows.append(f"| {name} | {len(c['frames'])} | {c['wall_area_mm2']:.0f} | {c['coverage_percent']:.1f} | "
                f"{sum(1 for p in c['patches'] if p['area_mm2'] >= 300)} | {reviewed:.1f} | "
                + (f"{top['area_mm2']:.0f} mm2 at ({', '.join(f'{x:.1f}' for x in top['centroid_lps_mm'])}), frame {top['nearest_frame']}" if top else "-") + " |")
    with open(f"{out}/{run}/curve.dat", "w") as f:
        for fr in c["frames"]:
            f.write(f"{fr['index']} {fr['coverage_percent']}\n")
with open(f"{out}/summary.md", "w") as f:
    f.write("| flight | frames | wall (mm2) | seen (%) | missed patches >= 300 mm2 | seen after reviewing them (%) | largest missed patch |\n")
    f.write("|---|---|---|---|---|---|---|\n")
    f.write("\n".join(rows) + "\n")
PY
gnuplot <<GP
set terminal pngcairo size 800,450
set output '$out/.chart.tmp.png'
set title 'chest-cta airway wall seen (within $within mm of the path)'
set xlabel 'frame'
set ylabel 'wall seen so far (%)'
set yrange [0:100]
set grid
set key bottom right
plot '$out/return/curve.dat' using 1:2 with lines lw 6 lc rgb '#9ecae1' title 'there and back', \
     '$out/oneway/curve.dat' using 1:2 with lines lw 2 lc rgb '#08519c' title 'one way (the first 100 frames of it)', \
     76.6 with lines dt 2 lc rgb '#888888' title 'CT colonography, one way (76.6 %)', \
     94.1 with lines dt 3 lc rgb '#888888' title 'CT colonography, there and back (94.1 %)'
GP
mv "$out/.chart.tmp.png" "$out/coverage-chart.png"
publish "$out/summary.md" coverage-chest-cta.md
publish "$out/coverage-chart.png" coverage-chest-cta-chart.png
publish "$out/missed.png" coverage-chest-cta-missed.png
cat "$out/summary.md"
