#!/usr/bin/env bash
# Early scan line termination in instructions: what a frame costs with and without EST, counted by callgrind, which
# gives the same count on every run where a noisy machine's timings differ by tens of per cent between runs. Only
# Renderer::render is counted (not reading the volume or writing the images), on the wall scene that
# scripts/bench-frames.sh (or scripts/prepare-scene.sh) prepared, 512x512, one thread, in the configurations of
# scripts/est-timing.sh that decide whether EST pays: quarter-cells (the default), half-cells and no footprint in
# packets, and one local ray at a time without a footprint (the paper's setting), each under the rules shown.
# Prints a Markdown table (also OUTPUT/est-instructions.md): instructions a frame, EST off beside on, the ratio, the
# local rays per pixel and the packets a frame. Then, over quarter-cells, EST's pixels-per-surface-cell gate swept
# (--est-min-pixels: 0 16 64 256 by default, beside the default gate of the runs above; EST in more or fewer
# macro-cells): a second table, and OUTPUT/est-instructions.png with instructions a frame against local rays per
# pixel at each gate, EST off beside them.
#
#   scripts/est-instructions.sh [--build DIR] [--scene-dir DIR] [--frames A-B] [--jobs N] [--gates "G ..."]
#                               [--output DIR]
#
# About four minutes a configuration for the 50 frames of the bench path; --jobs runs that many at once (the
# counts do not depend on it).
set -euo pipefail
source "$(dirname "$0")/common.sh"  # here, build, results; usage, die, common_option, publish, stamp
dir=$here/out/bench-frames/chest-cta
frames=
jobs=2
out=$here/out/est-instructions
gates="0 16 64 256"
while [[ $# -gt 0 ]]; do
  case $1 in
    --scene-dir) dir=$(cd "$2" && pwd); shift ;;
    --frames) frames=$2; shift ;;
    --jobs) jobs=$2; shift ;;
    --gates) gates=$2; shift ;;
    --output) out=$2; shift ;;
    *) common_option "$@"; shift $((used - 1)) ;;
  esac
  shift
done
command -v valgrind >/dev/null || { echo "est-instructions.sh: valgrind not found (apt-get install valgrind)" >&2; exit 1; }
for f in scene-labels.nrrd scene.veoct path.json surface.json; do
  [[ -f "$dir/$f" ]] || { echo "est-instructions.sh: $dir/$f missing (run scripts/bench-frames.sh first)" >&2; exit 1; }
done
[[ $jobs =~ ^[1-9][0-9]*$ ]] || { echo "est-instructions.sh: --jobs wants a positive number, not '$jobs'" >&2; exit 2; }
for g in $gates; do
  [[ $g =~ ^[0-9]+$ ]] || { echo "est-instructions.sh: --gates wants whole numbers of pixels, not '$g'" >&2; exit 2; }
done
ct=$here/testdata/chest-cta/ct.nii.gz
mkdir -p "$out"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# Footprint sub-cells (0: none):packets:EST:rule[:gate]; without a gate, verender's default.
runs="4:on:off:after-hit 4:on:on:after-hit 2:on:off:after-hit 2:on:on:after-hit 0:on:off:after-hit
  0:on:on:after-hit 0:on:on:first-blank 0:off:off:after-hit 0:off:on:first-blank"
for g in $gates; do runs+=" 4:on:on:after-hit:$g"; done
count() {  # count SUB PACKETS EST RULE [GATE]
  local sub=$1 packets=$2 est=$3 rule=$4 gate=${5:-} name=$1-$2-$3-$4${5:+-$5}
  local footprint=(--footprint-subcells "$sub") range=() gating=()
  [[ -n $gate ]] && gating=(--est-min-pixels "$gate")
  [[ $sub == 0 ]] && footprint=(--footprint off)
  [[ -n $frames ]] && range=(--frames "$frames")
  mkdir -p "$work/$name"
  valgrind --tool=callgrind --toggle-collect='ve::Renderer::render(*' --callgrind-out-file="$work/$name.cg" \
    "$build/bin/verender" --volume "$ct" --labels "$dir/scene-labels.nrrd" --octree "$dir/scene.veoct" \
    --scene "$dir/surface.json" --camera "$dir/path.json" "${range[@]}" --size 512x512 --threads 1 --est "$est" \
    --hole-fill "$est" --est-rule "$rule" "${gating[@]}" "${footprint[@]}" --packets "$packets" --output "$work/$name/f-%04d.png" \
    --stats "$work/$name.json" >"$work/$name.log" 2>&1 || { echo "est-instructions.sh: $name failed:" >&2; tail -3 "$work/$name.log" >&2; return 1; }
}
pids=()
for r in $runs; do
  IFS=: read -r sub packets est rule gate <<<"$r"
  count "$sub" "$packets" "$est" "$rule" "$gate" &
  pids+=($!)
  if ((${#pids[@]} >= jobs)); then
    wait "${pids[0]}"
    pids=("${pids[@]:1}")
  fi
done
for p in "${pids[@]}"; do wait "$p"; done
/usr/bin/python3 - "$work" "$out" "$(echo $runs)" <<'PY'
import json, re, sys
work, out, runs = sys.argv[1], sys.argv[2], sys.argv[3].split()
def measured(name):
    total = None
    for line in open(f"{work}/{name}.cg"):
        m = re.match(r"(?:summary|totals): (\d+)", line)
        if m:
            total = int(m.group(1))
    stats = json.load(open(f"{work}/{name}.json"))
    frames = stats["summary"]["frames"]
    s = stats["summary"]
    holes = sum(f.get("holes_filled", 0) for f in stats["frames"]) / frames
    return total / frames, s["local_rays_per_pixel"]["mean"], s["ray_packets"]["mean"], holes
lines = ["| footprint, local rays, EST rule | EST off: instructions a frame (M), rays/px, packets | EST + recovery: "
         "instructions (M), rays/px, packets | ratio |", "|---|---|---|---|"]
for r in runs:
    sub, packets, est, rule, *gate = r.split(":")
    if est == "off" or gate:
        continue
    off = measured(f"{sub}-{packets}-off-after-hit")
    on = measured(f"{sub}-{packets}-on-{rule}")
    fp = {"0": "none", "2": "half-cells", "4": "quarter-cells"}[sub]
    how = "in packets" if packets == "on" else "one at a time"
    pk = lambda p: f"{p:.0f}" if p > 0 else "-"
    lines.append(f"| {fp}, {how}, {rule} | {off[0] / 1e6:.1f}, {off[1]:.3f}, {pk(off[2])} "
                 f"| {on[0] / 1e6:.1f}, {on[1]:.3f}, {pk(on[2])} | {on[0] / off[0]:.3f} |")
# The sweep's runs and the default gate's (its stats say which gate that is), by gate.
def gate_of(name):
    return json.load(open(f"{work}/{name}.json"))["est_min_pixels"]
sweep = sorted([(float(r.split(":")[4]), "4-on-on-after-hit-" + r.split(":")[4]) for r in runs if r.count(":") == 4] +
               [(gate_of("4-on-on-after-hit"), "4-on-on-after-hit")])
if len(sweep) > 1:
    off = measured("4-on-off-after-hit")
    lines += ["", "Quarter-cells in packets, after-hit, EST's gate (--est-min-pixels) swept; EST off: "
              f"{off[0] / 1e6:.1f} M, {off[1]:.3f} rays/px, {off[2]:.0f} packets.", "",
              "| gate (pixels per surface cell) | instructions a frame (M) | ratio to EST off | rays/px | packets "
              "| holes filled a frame |", "|---|---|---|---|---|---|"]
    with open(f"{out}/tradeoff.dat", "w") as dat:
        for g, name in sweep:
            on = measured(name)
            lines.append(f"| {g:g}{' (default)' if name == '4-on-on-after-hit' else ''} | {on[0] / 1e6:.1f} | {on[0] / off[0]:.3f} | {on[1]:.3f} | {on[2]:.0f} | {on[3]:.1f} |")
            dat.write(f"{g:g} {on[1]:.4f} {on[0] / 1e6:.2f}\n")
        dat.write(f"\n\noff {off[1]:.4f} {off[0] / 1e6:.2f}\n")
open(f"{out}/est-instructions.md", "w").write("\n".join(lines) + "\n")
print("\n".join(lines))
PY
if [[ -n $gates ]] && command -v gnuplot >/dev/null; then
  gnuplot -e "data='$out/tradeoff.dat'; output='$out/est-instructions.png'; cost='instructions a frame of Renderer::render (M, callgrind)'" \
    "$here/scripts/est-tradeoff.gp"
fi
publish "$out/est-instructions.md"
if [[ -f "$out/est-instructions.png" ]]; then publish "$out/est-instructions.png"; fi
