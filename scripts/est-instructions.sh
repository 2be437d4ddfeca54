#!/usr/bin/env bash
# Early scan line termination in instructions: what a frame costs with and without EST, counted by callgrind, which
# gives the same count on every run where a noisy machine's timings differ by tens of per cent between runs. Only
# Renderer::render is counted (not reading the volume or writing the images), on the wall scene that
# scripts/bench-frames.sh (or scripts/prepare-scene.sh) prepared, 512x512, one thread, in the configurations of
# scripts/est-timing.sh that decide whether EST pays: quarter-cells (the default), half-cells and no footprint in
# packets, and one local ray at a time without a footprint (the paper's setting), each under the rules shown.
# Prints a Markdown table (also OUTPUT/est-instructions.md): instructions a frame, EST off beside on, the ratio, the
# local rays per pixel and the packets a frame.
#
#   scripts/est-instructions.sh [--build DIR] [--scene-dir DIR] [--frames A-B] [--jobs N] [--output DIR]
#
# About four minutes a configuration for the 50 frames of the bench path; --jobs runs that many at once (the
# counts do not depend on it).
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
build=$here/build
dir=$here/out/bench-frames/chest-cta
frames=
jobs=2
out=$here/out/est-instructions
while [[ $# -gt 0 ]]; do
  case $1 in
    --build) build=$(cd "$2" && pwd); shift ;;
    --scene-dir) dir=$(cd "$2" && pwd); shift ;;
    --frames) frames=$2; shift ;;
    --jobs) jobs=$2; shift ;;
    --output) out=$2; shift ;;
    -h|--help) sed -n '2,14p' "$0"; exit 0 ;;
    *) echo "est-instructions.sh: unknown option $1" >&2; exit 2 ;;
  esac
  shift
done
command -v valgrind >/dev/null || { echo "est-instructions.sh: valgrind not found (apt-get install valgrind)" >&2; exit 1; }
for f in scene-labels.nrrd scene.veoct path.json surface.json; do
  [[ -f "$dir/$f" ]] || { echo "est-instructions.sh: $dir/$f missing (run scripts/bench-frames.sh first)" >&2; exit 1; }
done
[[ $jobs =~ ^[1-9][0-9]*$ ]] || { echo "est-instructions.sh: --jobs wants a positive number, not '$jobs'" >&2; exit 2; }
ct=$here/testdata/chest-cta/ct.nii.gz
mkdir -p "$out"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# footprint sub-cells (0: none):packets:EST:rule
runs="4:on:off:after-hit 4:on:on:after-hit 2:on:off:after-hit 2:on:on:after-hit 0:on:off:after-hit
  0:on:on:after-hit 0:on:on:first-blank 0:off:off:after-hit 0:off:on:first-blank"
count() {  # count SUB PACKETS EST RULE
  local sub=$1 packets=$2 est=$3 rule=$4 name=$1-$2-$3-$4
  local footprint=(--footprint-subcells "$sub") range=()
  [[ $sub == 0 ]] && footprint=(--footprint off)
  [[ -n $frames ]] && range=(--frames "$frames")
  mkdir -p "$work/$name"
  valgrind --tool=callgrind --toggle-collect='ve::Renderer::render(*' --callgrind-out-file="$work/$name.cg" \
    "$build/bin/verender" --volume "$ct" --labels "$dir/scene-labels.nrrd" --octree "$dir/scene.veoct" \
    --scene "$dir/surface.json" --camera "$dir/path.json" "${range[@]}" --size 512x512 --threads 1 --est "$est" \
    --hole-fill "$est" --est-rule "$rule" "${footprint[@]}" --packets "$packets" --output "$work/$name/f-%04d.png" \
    --stats "$work/$name.json" >"$work/$name.log" 2>&1 || { echo "est-instructions.sh: $name failed:" >&2; tail -3 "$work/$name.log" >&2; return 1; }
}
pids=()
for r in $runs; do
  IFS=: read -r sub packets est rule <<<"$r"
  count "$sub" "$packets" "$est" "$rule" &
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
    return total / frames, s["local_rays_per_pixel"]["mean"], s["ray_packets"]["mean"]
lines = ["| footprint, local rays, EST rule | EST off: instructions a frame (M), rays/px, packets | EST + recovery: "
         "instructions (M), rays/px, packets | ratio |", "|---|---|---|---|"]
for r in runs:
    sub, packets, est, rule = r.split(":")
    if est == "off":
        continue
    off = measured(f"{sub}-{packets}-off-after-hit")
    on = measured(f"{sub}-{packets}-on-{rule}")
    fp = {"0": "none", "2": "half-cells", "4": "quarter-cells"}[sub]
    how = "in packets" if packets == "on" else "one at a time"
    pk = lambda p: f"{p:.0f}" if p > 0 else "-"
    lines.append(f"| {fp}, {how}, {rule} | {off[0] / 1e6:.1f}, {off[1]:.3f}, {pk(off[2])} "
                 f"| {on[0] / 1e6:.1f}, {on[1]:.3f}, {pk(on[2])} | {on[0] / off[0]:.3f} |")
open(f"{out}/est-instructions.md", "w").write("\n".join(lines) + "\n")
print("\n".join(lines))
PY
