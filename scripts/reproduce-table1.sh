#!/usr/bin/env bash
# The paper's table 1 on testdata: three sequences of 100 frames of 512x512 along the trachea fly-through of chest-cta
# (organ surface only; background objects only; the surface semi-transparent over the background), min, max and
# average frame time for cell and conventional casting with 1 thread (as in the paper) and all threads, and local
# rays per pixel with and without EST, as a Markdown table beside the paper's numbers and as CSV.
#
#   scripts/reproduce-table1.sh [--build DIR] [--output DIR] [--frames N]
#
# Outputs: OUTPUT/table1.md, OUTPUT/table1.csv (default out/table1).
set -euo pipefail
source "$(dirname "$0")/common.sh"  # here, build, results; usage, die, common_option, publish, stamp
out=$here/out/table1
frames=100
while [[ $# -gt 0 ]]; do
  case $1 in
    --output) out=$2; shift ;;
    --frames) frames=$2; shift ;;
    *) common_option "$@"; shift $((used - 1)) ;;
  esac
  shift
done
bin=$build/bin
dir=$out/chest-cta
mkdir -p "$dir"
[[ -f $dir/scene.veoct && -f $dir/path.json ]] || "$here/scripts/prepare-scene.sh" chest-cta "$dir" "$frames" "$build"
ct=$here/testdata/chest-cta/ct.nii.gz
threads_all=$(nproc)
rows=()
for scene in surface background both; do
  for cfg in "cell 1 off" "cell $threads_all off" "conventional 1 off" "conventional $threads_all off" "cell 1 on"; do
    set -- $cfg
    label=$scene/$1/$2/est-$3
    echo "== $label" >&2
    "$bin/verender" --volume "$ct" --labels "$dir/scene-labels.nrrd" --octree "$dir/scene.veoct" --scene "$dir/$scene.json" \
      --camera "$dir/path.json" --size 512x512 --method "$1" --threads "$2" --est "$3" --hole-fill "$3" \
      --output "$dir/frames/$scene-%04d.png" --stats "$dir/stats-$scene-$1-$2-$3.json"
    rows+=("$label=$dir/stats-$scene-$1-$2-$3.json")
  done
done
python3 "$here/scripts/summarize_stats.py" "${rows[@]}" > "$out/table1.csv"
python3 - "$out/table1.csv" "$frames" > "$out/table1.md" <<'PY'
import csv, sys, datetime, os
rows = {r["label"]: r for r in csv.DictReader(open(sys.argv[1]))}
paper = {"surface": (0.873, 1.249, 0.968), "background": (1.224, 1.769, 1.502), "both": (2.186, 2.896, 2.532)}
names = {"surface": "surface only", "background": "background objects only", "both": "surface and background objects"}
cpu = open("/proc/cpuinfo").read().split("model name")[1].split("\n")[0].strip(": \t")
print("# Table 1 reproduced, %s, %s, %d cores\n" % (datetime.date.today(), cpu, os.cpu_count()))
print("Frame times in seconds over %s frames of 512x512 (paper: Intel P4 1.9 GHz, 364 x 264 x 144 chest data set)." % sys.argv[2])
print()
print("| sequence | paper min | paper max | paper avg | method | threads | min | max | avg | local rays per pixel |")
print("|---|---|---|---|---|---|---|---|---|---|")
for scene in ("surface", "background", "both"):
    p = paper[scene]
    for label, r in rows.items():
        sc, method, threads, est = label.split("/")
        if sc != scene or est != "est-off":
            continue
        print("| %s | %.3f | %.3f | %.3f | %s | %s | %.4f | %.4f | %.4f | %s |" % (
            names[scene], p[0], p[1], p[2], method, threads, float(r["time_ms_min"]) / 1e3,
            float(r["time_ms_max"]) / 1e3, float(r["time_ms_mean"]) / 1e3, r["local_rays_per_pixel"]))
print()
print("Local rays per pixel, cell-based casting, 1 thread (paper: 2.803 without EST, 1.143 with, surface only;")
print("1.1-1.4 surface or background, 2.5-3 semi-transparent):\n")
print("| sequence | without EST | with EST and hole recovery | holes filled |")
print("|---|---|---|---|")
for scene in ("surface", "background", "both"):
    off = rows["%s/cell/1/est-off" % scene]
    on = rows["%s/cell/1/est-on" % scene]
    print("| %s | %s | %s | %s |" % (names[scene], off["local_rays_per_pixel"], on["local_rays_per_pixel"], on["holes_filled"]))
PY
publish "$out/table1.md"
cat "$out/table1.md"
