#!/usr/bin/env bash
# Frame time and accuracy with and without early scan line termination (EST with hole recovery), on the scene that
# scripts/bench-frames.sh (or scripts/prepare-scene.sh) prepared: 512x512, one thread. The wall scene over half- and
# quarter-cell footprints and the background and combined scenes over quarter-cells (the default), all in packets of
# eight local rays; the wall over quarter-cells with EST's pixels-per-surface-cell gate swept (--est-min-pixels 0 to
# 256: EST in more or fewer macro-cells); the wall in packets without a footprint, where EST saves the most rays,
# under both rules; then the wall with local rays one at a time (--packets off), over quarter-cells and without a
# footprint (the paper's setting), there also with the paper's first-blank rule. Runs alternate EST off and on so
# that a change in machine load hits both (EST off is rendered once a run for every scene, footprint and packet
# setting); prints the median over the runs of each run's median CPU ms per frame, the mean local rays per pixel,
# the ratio on / off, the time EST adds per local ray it saves beside what a local ray costs on average, the packets
# of local rays traced a frame, and the pixels whose depth differs from EST off by more than 0.01 mm (one more,
# untimed, run).
#
#   scripts/est-timing.sh [--build DIR] [--scene-dir DIR] [--runs N] [--output DIR]
#
# Outputs in OUTPUT (default out/est-timing): est-timing.md (the table printed), est-frames.csv (per frame and
# configuration: local rays per pixel and CPU ms, median over the runs, EST off beside on), est-frames.png (the
# wall scene's frames: rays per pixel and CPU ms, off against on) and est-tradeoff.png (frame time against local
# rays per pixel for the gate sweep, EST off beside it).
set -euo pipefail
source "$(dirname "$0")/common.sh"  # here, build, results; usage, die, common_option, publish, stamp
dir=$here/out/bench-frames/chest-cta
runs=3
out=$here/out/est-timing
while [[ $# -gt 0 ]]; do
  case $1 in
    --scene-dir) dir=$(cd "$2" && pwd); shift ;;
    --runs) runs=$2; shift ;;
    --output) out=$2; shift ;;
    *) common_option "$@"; shift $((used - 1)) ;;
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
# scene:footprint sub-cells (0: no footprint):packets (on, or off for one local ray at a time):EST rule:EST gate
configs="surface:2:on:after-hit:4 surface:4:on:after-hit:4 surface:4:on:after-hit:0 surface:4:on:after-hit:16
  surface:4:on:after-hit:64 surface:4:on:after-hit:256 background:4:on:after-hit:4 both:4:on:after-hit:4
  surface:0:on:after-hit:4 surface:0:on:first-blank:4 surface:4:off:after-hit:4 surface:0:off:after-hit:4
  surface:0:off:first-blank:4"
configs=$(echo $configs)
render() {  # render NAME SCENE SUB PACKETS EST RULE GATE [extra verender arguments]
  local name=$1 scene=$2 sub=$3 packets=$4 est=$5 rule=$6 gate=$7
  shift 7
  local footprint=(--footprint-subcells "$sub")
  [[ $sub == 0 ]] && footprint=(--footprint off)
  "$build/bin/verender" --volume "$ct" --labels "$dir/scene-labels.nrrd" --octree "$dir/scene.veoct" \
    --scene "$dir/$scene.json" --camera "$dir/path.json" --size 512x512 --threads 1 --est "$est" --hole-fill "$est" \
    --est-rule "$rule" --est-min-pixels "$gate" "${footprint[@]}" --packets "$packets" --output "$work/f-%04d.png" \
    --stats "$work/$name.json" "$@" 2>/dev/null
}
for ((r = 0; r <= runs; r++)); do  # run 0 writes depths for the accuracy columns and is not timed
  declare -A done_off=()
  for c in $configs; do
    IFS=: read -r scene sub packets rule gate <<<"$c"
    base=$scene:$sub:$packets
    depth=()
    if [[ $r == 0 ]]; then
      mkdir -p "$work/depth-$c" "$work/depth-$base"
      depth=(--depth "$work/depth-$c/d-%04d.exr")
    fi
    if [[ -z ${done_off[$base]:-} ]]; then
      off_depth=()
      [[ $r == 0 ]] && off_depth=(--depth "$work/depth-$base/d-%04d.exr")
      render "$base-off-$r" "$scene" "$sub" "$packets" off after-hit 4 "${off_depth[@]}"
      done_off[$base]=1
    fi
    render "$c-on-$r" "$scene" "$sub" "$packets" on "$rule" "$gate" "${depth[@]}"
    if [[ $r == 0 ]]; then
      "$build/bin/vecompare" --depth-tolerance-mm 0.01 --no-ssim --quiet --json "$work/$c-accuracy.json" \
        "$work/depth-$base/d-%04d.exr" "$work/depth-$c/d-%04d.exr" || true
      rm -rf "$work/depth-$c"
    fi
  done
  unset done_off
done
/usr/bin/python3 - "$work" "$runs" "$configs" "$out" <<'PY'
import json, statistics, sys
work, runs, configs, out = sys.argv[1], int(sys.argv[2]), sys.argv[3].split(), sys.argv[4]
pixels = 512 * 512
lines = ["| scene, footprint sub-cells, local rays, EST rule, gate | EST off: ms, rays/px | EST + recovery: ms, rays/px "
         "| time ratio | ns added per local ray saved; ns per local ray, EST off | packets a frame, EST off -> on "
         "| pixels off by > 0.01 mm, all frames |",
         "|---|---|---|---|---|---|---|"]
csv = ["scene,footprint_subcells,packets,rule,gate,frame,rays_off,rays_on,cpu_ms_off,cpu_ms_on"]
tradeoff = []
for c in configs:
    scene, sub, packets, rule, gate = c.split(":")
    base = f"{scene}:{sub}:{packets}"
    row, per_frame = [], []
    for name in (f"{base}-off", f"{c}-on"):
        docs = [json.load(open(f"{work}/{name}-{r}.json")) for r in range(1, runs + 1)]
        s = [d["summary"] for d in docs]
        row.append((statistics.median(x["cpu_ms"]["median"] for x in s), s[0]["local_rays_per_pixel"]["mean"],
                    s[0]["ray_packets"]["mean"]))
        # Rays per pixel are the same in every run; the CPU time of a frame is its median over the runs.
        per_frame.append([(f["index"], f["local_rays_per_pixel"], statistics.median(d["frames"][i]["cpu_ms"] for d in docs))
                          for i, f in enumerate(docs[0]["frames"])])
    (t_off, r_off, p_off), (t_on, r_on, p_on) = row
    # A packet costs about the same with one lane busy as with eight: rays EST saves pay only as packets saved.
    packet_counts = f"{p_off:.0f} -> {p_on:.0f} ({100 * (p_on / p_off - 1):+.1f} %)" if p_off > 0 else "one at a time"
    saved = (r_off - r_on) * pixels
    per_saved = f"{1e6 * (t_on - t_off) / saved:.0f}" if saved > 0 else "none saved"
    per_ray = 1e6 * t_off / (r_off * pixels)
    try:
        acc = json.load(open(f"{work}/{c}-accuracy.json"))
        wrong = sum(f["fail_pixels"] for f in acc["frames"])
        frames_wrong = sum(1 for f in acc["frames"] if f["fail_pixels"])
        accuracy = f"{wrong} in {frames_wrong} frames" if wrong else "0"
    except (OSError, ValueError, KeyError):
        accuracy = "not compared"
    how = "in packets" if packets == "on" else "one at a time"
    lines.append(f"| {scene}, {sub if sub != '0' else 'none'}, {how}, {rule}, {gate} | {t_off:.1f}, {r_off:.3f} "
                 f"| {t_on:.1f}, {r_on:.3f} | {t_on / t_off:.2f} | {per_saved}; {per_ray:.0f} | {packet_counts} | {accuracy} |")
    frames = [f"{off[0]} {off[1]:.4f} {on[1]:.4f} {off[2]:.2f} {on[2]:.2f}" for off, on in zip(*per_frame)]
    csv += [f"{scene},{sub},{packets},{rule},{gate}," + f.replace(" ", ",") for f in frames]
    # The per-frame chart's data: the wall over half- and quarter-cells.
    if scene == "surface" and sub in ("2", "4") and packets == "on" and rule == "after-hit" and gate == "4":
        open(f"{out}/wall-{sub}.dat", "w").write("\n".join(frames) + "\n")
    if scene == "surface" and sub == "4" and packets == "on" and rule == "after-hit":
        tradeoff.append((float(gate), r_on, t_on, r_off, t_off))
open(f"{out}/est-timing.md", "w").write("\n".join(lines) + "\n")
open(f"{out}/est-frames.csv", "w").write("\n".join(csv) + "\n")
tradeoff.sort()
with open(f"{out}/tradeoff.dat", "w") as f:
    f.write("".join(f"{g:g} {r:.4f} {t:.3f}\n" for g, r, t, _, _ in tradeoff))
    f.write("\n\n" + "".join(f"off {ro:.4f} {to:.3f}\n" for _, _, _, ro, to in tradeoff[:1]))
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
  gnuplot -e "data='$out/tradeoff.dat'; output='$out/est-tradeoff.png'; cost='CPU ms per frame (median)'" \
    "$here/scripts/est-tradeoff.gp"
fi
publish "$out/est-timing.md"
if [[ -f "$out/est-frames.png" ]]; then publish "$out/est-frames.png"; fi
