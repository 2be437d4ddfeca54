#!/usr/bin/env bash
# The lumen's diameter against the distance along the path, from the stats of `verender --lumen`: a narrowing (a
# stenosis) shows as a dip. Two curves: the diameter of the largest inscribed sphere, and that of the circle with
# the cross-section's area (2 sqrt(area / pi)); frames whose eye lies outside the lumen are left out.
#
#   scripts/path-profile.sh STATS.json OUT.png [--title TEXT]
#
# Also writes OUT.tsv (distance_mm, diameter_mm, area_mm2, equivalent_diameter_mm, frame). Needs jq and gnuplot.
set -euo pipefail
[[ $# -ge 2 ]] || { sed -n '2,8p' "$0" >&2; exit 2; }
stats=$1 out=$2
shift 2
title="Lumen diameter along the path"
while [[ $# -gt 0 ]]; do
  case $1 in
    --title) title=$2; shift 2 ;;
    *) echo "path-profile.sh: unknown argument $1" >&2; exit 2 ;;
  esac
done
[[ -r $stats ]] || { echo "path-profile.sh: $stats: cannot read" >&2; exit 1; }
command -v gnuplot >/dev/null || { echo "path-profile.sh: gnuplot missing (apt-get install gnuplot-nox)" >&2; exit 1; }
command -v jq >/dev/null || { echo "path-profile.sh: jq missing (apt-get install jq)" >&2; exit 1; }
tsv=${out%.png}.tsv
tmp=$(mktemp "${out}.XXXXXX.tmp")
trap 'rm -f "$tmp" "$tsv.tmp"' EXIT
if ! jq -e '.frames | length > 0 and (map(has("lumen")) | all)' "$stats" >/dev/null 2>&1; then
  echo "path-profile.sh: $stats: no per-frame lumen measurements (run verender with --lumen)" >&2
  exit 1
fi
jq -r '.frames | sort_by(.distance_along_path_mm)[] | select(.lumen.diameter_mm != null)
       | [.distance_along_path_mm, .lumen.diameter_mm, .lumen.area_mm2, 2 * ((.lumen.area_mm2 / 3.141592653589793) | sqrt),
          .index] | @tsv' "$stats" > "$tsv.tmp"
[[ -s $tsv.tmp ]] || { echo "path-profile.sh: $stats: the eye lies outside the lumen in every frame" >&2; exit 1; }
mv "$tsv.tmp" "$tsv"
read -r min_s min_d min_f < <(sort -t$'\t' -k2,2g "$tsv" | head -1 | awk -F'\t' '{print $1, $2, $5}')
gnuplot <<GP
set terminal pngcairo size 900,420 font "sans,10"
set output "$tmp"
set title "$title"
set xlabel "distance along the path (mm)"
set ylabel "diameter (mm)"
set grid
set key bottom left
set yrange [0:*]
set label 1 sprintf("narrowest: %.1f mm at %.1f mm along the path (frame %d)", $min_d, $min_s, $min_f) at graph 0.02, graph 0.93
set object 1 circle at $min_s, $min_d size char 0.8 fs empty border lc rgb "red" lw 2
plot "$tsv" using 1:2 with linespoints pt 7 ps 0.5 lw 2 title "largest inscribed sphere", \
     "$tsv" using 1:4 with lines lw 1 dt 2 title "circle of the cross-section's area"
GP
chmod 644 "$tmp"  # mktemp made it private
mv "$tmp" "$out"
trap - EXIT
printf 'path-profile.sh: %s (narrowest %.1f mm at %.1f mm along the path, frame %d)\n' "$out" "$min_d" "$min_s" "$min_f"
