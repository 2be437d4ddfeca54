#!/usr/bin/env bash
# Frame time with and without early scan line termination (EST with hole recovery), on the scene that
# scripts/bench-frames.sh (or scripts/prepare-scene.sh) prepared: 512x512, one thread, the wall scene over half- and
# quarter-cell footprints and the background and combined scenes over half-cells. Runs alternate EST off and on so
# that a change in machine load hits both; prints the median over the runs of each run's median CPU ms per frame,
# the mean local rays per pixel and the ratio on / off.
#
#   scripts/est-timing.sh [--build DIR] [--scene-dir DIR] [--runs N]
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
build=$here/build
dir=$here/out/bench-frames/chest-cta
runs=3
while [[ $# -gt 0 ]]; do
  case $1 in
    --build) build=$(cd "$2" && pwd); shift ;;
    --scene-dir) dir=$(cd "$2" && pwd); shift ;;
    --runs) runs=$2; shift ;;
    -h|--help) sed -n '2,8p' "$0"; exit 0 ;;
    *) echo "est-timing.sh: unknown option $1" >&2; exit 2 ;;
  esac
  shift
done
for f in scene-labels.nrrd scene.veoct path.json surface.json background.json both.json; do
  [[ -f "$dir/$f" ]] || { echo "est-timing.sh: $dir/$f missing (run scripts/bench-frames.sh first)" >&2; exit 1; }
done
ct=$here/testdata/chest-cta/ct.nii.gz
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
configs="surface:2 surface:4 background:2 both:2"
for ((r = 1; r <= runs; r++)); do
  for c in $configs; do
    scene=${c%%:*} sub=${c##*:}
    for est in off on; do
      "$build/bin/verender" --volume "$ct" --labels "$dir/scene-labels.nrrd" --octree "$dir/scene.veoct" \
        --scene "$dir/$scene.json" --camera "$dir/path.json" --size 512x512 --threads 1 --est "$est" --hole-fill "$est" \
        --footprint-subcells "$sub" --output "$work/f-%04d.png" --stats "$work/$scene-$sub-$est-$r.json" 2>/dev/null
    done
  done
done
/usr/bin/python3 - "$work" "$runs" "$configs" <<'PY'
import json, statistics, sys
work, runs, configs = sys.argv[1], int(sys.argv[2]), sys.argv[3].split()
print("| scene, footprint sub-cells | EST off: ms, rays/px | EST + recovery: ms, rays/px | time ratio |")
print("|---|---|---|---|")
for c in configs:
    scene, sub = c.split(":")
    row = []
    for est in ("off", "on"):
        s = [json.load(open(f"{work}/{scene}-{sub}-{est}-{r}.json"))["summary"] for r in range(1, runs + 1)]
        row.append((statistics.median(x["cpu_ms"]["median"] for x in s), s[0]["local_rays_per_pixel"]["mean"]))
    print(f"| {scene}, {sub} | {row[0][0]:.1f}, {row[0][1]:.3f} | {row[1][0]:.1f}, {row[1][1]:.3f} | {row[1][0] / row[0][0]:.2f} |")
PY
