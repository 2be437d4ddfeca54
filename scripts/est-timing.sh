#!/usr/bin/env bash
# Frame time with and without early scan line termination (EST with hole recovery), on the scene that
# scripts/bench-frames.sh (or scripts/prepare-scene.sh) prepared: 512x512, one thread, the wall scene over half- and
# quarter-cell footprints and the background and combined scenes over quarter-cells (the default), all in packets of
# eight local rays; then the wall with local rays one at a time (--packets off), over quarter-cells and without a
# footprint (the paper's setting). Runs alternate EST off and on so that a change in machine load hits both; prints
# the median over the runs of each run's median CPU ms per frame, the mean local rays per pixel and the ratio on / off.
#
#   scripts/est-timing.sh [--build DIR] [--scene-dir DIR] [--runs N] [--output DIR]
#
# Outputs in OUTPUT (default out/est-timing): est-timing.md (the table printed), est-frames.csv (per frame and
# configuration: local rays per pixel and CPU ms, median over the runs, EST off beside on) and est-frames.png (the
# wall scene's frames: rays per pixel and CPU ms, off against on).
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
build=$here/build
dir=$here/out/bench-frames/chest-cta
runs=3
out=$here/out/est-timing
while [[ $# -gt 0 ]]; do
  case $1 in
    --build) build=$(cd "$2" && pwd); shift ;;
    --scene-dir) dir=$(cd "$2" && pwd); shift ;;
    --runs) runs=$2; shift ;;
    --output) out=$2; shift ;;
    -h|--help) sed -n '2,13p' "$0"; exit 0 ;;
    *) echo "est-timing.sh: unknown option $1" >&2; exit 2 ;;
  esac
  shift
done
for f in scene-labels.nrrd scene.veoct path.json surface.json background.json both.json; do
  [[ -f "$dir/$f" ]] || { echo "est-timing.sh: $dir/$f missing (run scripts/bench-frames.sh first)" >&2; exit 1; }
done
ct=$here/testdata/chest-cta/ct.nii.gz
mkdir -p "$out"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# scene:footprint sub-cells (0: no footprint):packets (on, or off for one local ray at a time)
configs="surface:2:on surface:4:on background:4:on both:4:on surface:4:off surface:0:off"
for ((r = 1; r <= runs; r++)); do
  for c in $configs; do
    IFS=: read -r scene sub packets <<<"$c"
    footprint=(--footprint-subcells "$sub")
    [[ $sub == 0 ]] && footprint=(--footprint off)
    for est in off on; do
      "$build/bin/verender" --volume "$ct" --labels "$dir/scene-labels.nrrd" --octree "$dir/scene.veoct" \
        --scene "$dir/$scene.json" --camera "$dir/path.json" --size 512x512 --threads 1 --est "$est" --hole-fill "$est" \
        "${footprint[@]}" --packets "$packets" --output "$work/f-%04d.png" --stats "$work/$c-$est-$r.json" 2>/dev/null
    done
  done
done
/usr/bin/python3 - "$work" "$runs" "$configs" "$out" <<'PY'
import json, statistics, sys
work, runs, configs, out = sys.argv[1], int(sys.argv[2]), sys.argv[3].split(), sys.argv[4]
lines = ["| scene, footprint sub-cells, local rays | EST off: ms, rays/px | EST + recovery: ms, rays/px | time ratio |",
         "|---|---|---|---|"]
csv = ["scene,footprint_subcells,packets,frame,rays_off,rays_on,cpu_ms_off,cpu_ms_on"]
for c in configs:
    scene, sub, packets = c.split(":")
    row, per_frame = [], []
    for est in ("off", "on"):
        docs = [json.load(open(f"{work}/{c}-{est}-{r}.json")) for r in range(1, runs + 1)]
        s = [d["summary"] for d in docs]
        row.append((statistics.median(x["cpu_ms"]["median"] for x in s), s[0]["local_rays_per_pixel"]["mean"]))
        # Rays per pixel are the same in every run; the CPU time of a frame is its median over the runs.
        per_frame.append([(f["index"], f["local_rays_per_pixel"], statistics.median(d["frames"][i]["cpu_ms"] for d in docs))
                          for i, f in enumerate(docs[0]["frames"])])
    how = "in packets" if packets == "on" else "one at a time"
    lines.append(f"| {scene}, {sub if sub != '0' else 'none'}, {how} | {row[0][0]:.1f}, {row[0][1]:.3f} | {row[1][0]:.1f}, {row[1][1]:.3f} "
                 f"| {row[1][0] / row[0][0]:.2f} |")
    frames = [f"{off[0]} {off[1]:.4f} {on[1]:.4f} {off[2]:.2f} {on[2]:.2f}" for off, on in zip(*per_frame)]
    csv += [f"{scene},{sub},{packets}," + f.replace(" ", ",") for f in frames]
    if scene == "surface" and packets == "on":  # the chart's data
        open(f"{out}/wall-{sub}.dat", "w").write("\n".join(frames) + "\n")
open(f"{out}/est-timing.md", "w").write("\n".join(lines) + "\n")
open(f"{out}/est-frames.csv", "w").write("\n".join(csv) + "\n")
print("\n".join(lines))
PY
if command -v gnuplot >/dev/null; then
  gnuplot <<EOF2
set terminal pngcairo size 1000,720 font ",10"
set output "$out/est-frames.png"
set multiplot layout 2,1 title "chest-cta trachea path, wall only, 512x512, one thread: EST with recovery against EST off, per frame"
set grid; set key outside right top; set xlabel "frame"
set ylabel "local rays per pixel"
plot "$out/wall-2.dat" using 1:2 with lines lw 2 lc rgb "#1b9e77" title "half-cells, EST off", \\
     "" using 1:3 with lines lw 2 dt 2 lc rgb "#1b9e77" title "half-cells, EST on", \\
     "$out/wall-4.dat" using 1:2 with lines lw 2 lc rgb "#7570b3" title "quarter-cells, EST off", \\
     "" using 1:3 with lines lw 2 dt 2 lc rgb "#7570b3" title "quarter-cells, EST on", \\
     1.2 with lines lc rgb "red" title "the issue's 1.2"
set ylabel "CPU ms (median over the runs)"
plot "$out/wall-2.dat" using 1:4 with lines lw 2 lc rgb "#1b9e77" title "half-cells, EST off", \\
     "" using 1:5 with lines lw 2 dt 2 lc rgb "#1b9e77" title "half-cells, EST on", \\
     "$out/wall-4.dat" using 1:4 with lines lw 2 lc rgb "#7570b3" title "quarter-cells, EST off", \\
     "" using 1:5 with lines lw 2 dt 2 lc rgb "#7570b3" title "quarter-cells, EST on"
unset multiplot
EOF2
fi
