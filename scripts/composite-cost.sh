#!/usr/bin/env bash
# What the composite view's cues cost a frame, in instructions (callgrind, the same count on every run where a noisy
# machine's timings differ by tens of per cent): the bench path's wall-over-objects scene as it was before them (the
# wall at a constant opacity of 0.35, no cues; the distance behind the wall is always measured), then with
# view-dependent opacity, depth cueing, the behind-wall tint and the wall's opening one at a time, the first three
# together (the composite view before the wall's opening), and all four (the scene vesegment scene writes). Only Renderer::render is counted, 512x512, one thread. --baseline BIN adds a run of
# another verender (e.g. one built before the cues) on the constant-opacity scene.
# Prints a Markdown table (also OUTPUT/composite-cost.md): instructions a frame, the ratio to the constant scene, local
# rays per pixel.
#
#   scripts/composite-cost.sh [--build DIR] [--scene-dir DIR] [--frames A-B] [--jobs N] [--baseline BIN]
#                             [--output DIR]
#
# About 1.5 minutes a configuration for 10 frames; --jobs runs that many at once (the counts do not depend on it).
set -euo pipefail
source "$(dirname "$0")/common.sh"  # here, build, results; usage, die, common_option, publish, stamp
dir=$here/out/bench-frames/chest-cta
frames=0-9
jobs=2
baseline=
out=$here/out/composite-cost
while [[ $# -gt 0 ]]; do
  case $1 in
    --scene-dir) dir=$(cd "$2" && pwd); shift ;;
    --frames) frames=$2; shift ;;
    --jobs) jobs=$2; shift ;;
    --baseline) baseline=$2; shift ;;
    --output) out=$2; shift ;;
    *) common_option "$@"; shift $((used - 1)) ;;
  esac
  shift
done
command -v valgrind >/dev/null || { echo "composite-cost.sh: valgrind not found (apt-get install valgrind)" >&2; exit 1; }
for f in scene-labels.nrrd scene.veoct path.json both.json; do
  [[ -f "$dir/$f" ]] || { echo "composite-cost.sh: $dir/$f missing (run scripts/bench-frames.sh first)" >&2; exit 1; }
done
[[ $jobs =~ ^[1-9][0-9]*$ ]] || { echo "composite-cost.sh: --jobs wants a positive number, not '$jobs'" >&2; exit 2; }
ct=$(ls "$dir"/ct.* | head -1)
mkdir -p "$out"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# The scene variants, from both.json: its cues taken out, and put back one at a time.
/usr/bin/python3 - "$dir/both.json" "$work" <<'PY'
import json, sys
both, work = json.load(open(sys.argv[1])), sys.argv[2]
wall = both["surfaces"][0]["opacity"]
cues = {k: both.pop(k) for k in ("depth_cue", "behind_wall_tint", "wall_opening") if k in both}
both["surfaces"][0]["opacity"] = 0.35
def write(name, opacity, **extra):
    s = json.loads(json.dumps(both))
    s["surfaces"][0]["opacity"] = opacity
    s.update(extra)
    json.dump(s, open(f"{work}/{name}.json", "w"))
write("constant", 0.35)
write("view-opacity", wall)
if "depth_cue" in cues: write("depth-cue", 0.35, depth_cue=cues["depth_cue"])
if "behind_wall_tint" in cues: write("tint", 0.35, behind_wall_tint=cues["behind_wall_tint"])
if "wall_opening" in cues:
    write("opening", 0.35, wall_opening=cues["wall_opening"])
    write("three", wall, **{k: v for k, v in cues.items() if k != "wall_opening"})
write("all", wall, **cues)
PY
# Valgrind 3.19 tells its guest the CPU has RDTSCP but cannot run it, and libhwy (OpenImageIO's libjxl) times itself
# with it when it loads: a stand-in for that one function, preloaded, lets verender start under callgrind.
preload=()
if [[ $(ldd "$build/bin/verender") == *libhwy* ]]; then
  printf '#include <stdint.h>\nuint64_t _ZN3hwy8platform15TimerResolutionEv(void) { return 1; }\n' >"$work/hwy-timer.c"
  cc -shared -fPIC -O2 -o "$work/hwy-timer.so" "$work/hwy-timer.c"
  preload=(env "LD_PRELOAD=$work/hwy-timer.so")
fi
runs="constant view-opacity depth-cue tint opening three all"
[[ -n $baseline ]] && runs+=" baseline"
count() {  # count NAME
  local name=$1 bin=$build/bin/verender scene=$work/$1.json
  [[ $name == baseline ]] && bin=$baseline scene=$work/constant.json
  [[ -f $scene ]] || return 0
  mkdir -p "$work/$name"
  "${preload[@]}" valgrind --tool=callgrind --toggle-collect='ve::Renderer::render(*' --callgrind-out-file="$work/$name.cg" \
    "$bin" --volume "$ct" --labels "$dir/scene-labels.nrrd" --octree "$dir/scene.veoct" --scene "$scene" \
    --camera "$dir/path.json" --frames "$frames" --size 512x512 --threads 1 --output "$work/$name/f-%04d.png" \
    --stats "$work/$name.stats.json" >"$work/$name.log" 2>&1 ||
    { echo "composite-cost.sh: $name failed:" >&2; tail -3 "$work/$name.log" >&2; return 1; }
}
pids=()
for r in $runs; do
  count "$r" &
  pids+=($!)
  if ((${#pids[@]} >= jobs)); then
    wait "${pids[0]}"
    pids=("${pids[@]:1}")
  fi
done
for p in "${pids[@]}"; do wait "$p"; done
/usr/bin/python3 - "$work" "$out" "$frames" "$runs" <<'PY'
import json, os, re, sys
work, out, frames, runs = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4].split()
what = {"constant": "wall at a constant 0.35, no cues (before)", "view-opacity": "+ view-dependent opacity",
        "depth-cue": "+ depth cueing", "tint": "+ behind-wall tint", "opening": "+ the wall's opening",
        "three": "opacity, cueing and tint (the composite view before the wall's opening)",
        "all": "all four (vesegment scene's both.json)",
        "baseline": "constant scene, --baseline verender"}
def measured(name):
    total = None
    for line in open(f"{work}/{name}.cg"):
        m = re.match(r"(?:summary|totals): (\d+)", line)
        if m:
            total = int(m.group(1))
    s = json.load(open(f"{work}/{name}.stats.json"))["summary"]
    return total / s["frames"], s["local_rays_per_pixel"]["mean"], s["frames"]
done = [r for r in runs if os.path.exists(f"{work}/{r}.cg")]
base = measured("constant")
lines = [f"Bench path frames {frames}, 512x512, one thread, instructions of Renderer::render (callgrind).", "",
         "| scene | instructions a frame (M) | ratio | local rays per pixel |", "|---|---|---|---|"]
for r in done:
    m = measured(r)
    lines.append(f"| {what[r]} | {m[0] / 1e6:.1f} | {m[0] / base[0]:.3f} | {m[1]:.3f} |")
open(f"{out}/composite-cost.md", "w").write("\n".join(lines) + "\n")
print("\n".join(lines))
PY
publish "$out/composite-cost.md"
