#!/usr/bin/env bash
# The README's figure of the composite view: one frame of the demo fly-through as it was (the wall at a constant
# opacity of 0.35, no cues, one ray a pixel) and as `make demo` renders it now (view-dependent opacity, depth cueing,
# the behind-wall tint, 4 rays a pixel), side by side, with the distance behind the wall of the same frame as a
# colour map, and the legends of the map and of the tint.
#
#   scripts/composite-figure.sh [--demo DIR] [--frame N] [--build DIR] [--output PNG]
#
# --demo: the outputs of `scripts/flythrough.sh --demo` (default out/demo; run first). Default frame 8, output
# scripts/results/composite-before-after.png.
set -euo pipefail
source "$(dirname "$0")/common.sh"  # here, build, results; usage, die, common_option, publish, stamp
demo=$here/out/demo
frame=8
output=$here/scripts/results/composite-before-after.png
while [[ $# -gt 0 ]]; do
  case $1 in
    --demo) demo=$(cd "$2" && pwd); shift ;;
    --frame) frame=$2; shift ;;
    --output) output=$2; shift ;;
    *) common_option "$@"; shift $((used - 1)) ;;
  esac
  shift
done
for f in both.json path.json scene-labels.nrrd scene.veoct; do
  [[ -f $demo/$f ]] || { echo "composite-figure.sh: $demo/$f missing (run scripts/flythrough.sh --demo)" >&2; exit 1; }
done
ct=$(ls -d "$demo"/ct* | head -1)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
size=384
/usr/bin/python3 - "$demo/both.json" "$work/before.json" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
s["surfaces"][0]["opacity"] = 0.35
for k in ("depth_cue", "behind_wall_tint"):
    s.pop(k, None)
json.dump(s, open(sys.argv[2], "w"))
PY
render() {  # render SCENE NAME SAMPLES [more options]
  local scene=$1 name=$2 samples=$3
  shift 3
  "$build/bin/verender" --volume "$ct" --labels "$demo/scene-labels.nrrd" --octree "$demo/scene.veoct" --scene "$scene" \
    --camera "$demo/path.json" --frames "$frame" --size ${size}x${size} --samples "$samples" --output "$work/$name.png" \
    --stats "$work/$name.stats.json" "$@"
}
render "$work/before.json" before 1
render "$demo/both.json" after 4 --behind-wall "$work/behind.exr"
# As text: OpenImageIO 2.4 writes FITS with its rows out of order, and numpy reads no EXR.
oiiotool --dumpdata "$work/behind.exr" >"$work/behind.txt"
# The distance as a colour map (black: no object behind the wall), its legend, and the tint's legend drawn with the
# scene's own tint and first object's colour.
/usr/bin/python3 - "$work" "$demo/both.json" "$size" <<'PY'
import json, sys
import numpy as np
work, scene, size = sys.argv[1], json.load(open(sys.argv[2])), int(sys.argv[3])
def read_dump(path):  # oiiotool --dumpdata: "Pixel (x, y): value" a line after a header line
    values, w, h = {}, 0, 0
    for line in open(path):
        line = line.strip()
        if line.startswith("Pixel ("):
            xy, v = line[len("Pixel ("):].split("):")
            x, y = (int(c) for c in xy.split(","))
            values[(x, y)] = float(v)
            w, h = max(w, x + 1), max(h, y + 1)
    img = np.full((h, w), np.inf)
    for (x, y), v in values.items():
        img[y, x] = v
    return img
def write_ppm(path, rgb):
    rgb = (np.clip(rgb, 0, 1) * 255 + 0.5).astype(np.uint8)
    with open(path, "wb") as f:
        f.write(b"P6 %d %d 255\n" % (rgb.shape[1], rgb.shape[0]))
        f.write(rgb.tobytes())
# Near is hot: white-yellow under 2 mm through orange and red to dark violet at 20 mm and beyond.
stops_mm = [0, 2, 5, 10, 20]
stops_rgb = np.array([[1, 1, 0.75], [1, 0.85, 0.2], [0.95, 0.4, 0.1], [0.6, 0.1, 0.35], [0.2, 0.05, 0.35]])
def colour(d):
    d = np.clip(d, 0, stops_mm[-1])
    return np.stack([np.interp(d, stops_mm, stops_rgb[:, c]) for c in range(3)], axis=-1)
behind = read_dump(f"{work}/behind.txt")
finite = np.isfinite(behind)
img = np.where(finite[..., None], colour(np.where(finite, behind, 0)), 0.0)
write_ppm(f"{work}/behind.ppm", img)
bar = np.linspace(0, 20, size)[None, :].repeat(16, axis=0)
write_ppm(f"{work}/behind-legend.ppm", colour(bar))
tint = scene.get("behind_wall_tint")
if tint:
    obj = np.array(scene["surfaces"][1]["color"]) if len(scene["surfaces"]) > 1 else np.array([1, 1, 1])
    d = np.linspace(0, 2 * tint["far_mm"] - tint["near_mm"], size)
    w = np.clip((tint["far_mm"] - d) / (tint["far_mm"] - tint["near_mm"]), 0, 1)[:, None]
    strip = obj[None, :] * (1 - w) + np.array(tint["color"])[None, :] * w
    write_ppm(f"{work}/tint-legend.ppm", strip[None, :, :].repeat(16, axis=0))
    open(f"{work}/tint.txt", "w").write("%g %g %g\n" % (tint["near_mm"], tint["far_mm"], d[-1]))
s = json.load(open(f"{work}/after.stats.json"))["frames"][0]["behind_wall"]
open(f"{work}/nearest.txt", "w").write(
    "nearest %.1f mm (%s, pixel %d, %d)" % (s["nearest_mm"], s["name"], s["x"], s["y"]) if s["nearest_mm"] is not None
    else "no object behind the wall")
PY
font=DejaVu-Sans
label() {  # label IMAGE TEXT OUT: TEXT under IMAGE
  convert "$1" -background '#202020' -fill white -font "$font" -pointsize 14 -gravity center label:"$2" -append "$3"
}
# A legend bar with tick labels at given millimetres over its range [0, MAX].
legend() {  # legend BAR MAX "TICKS" TITLE OUT
  local bar=$1 max=$2 ticks=$3 title=$4 out=$5 draw=()
  for t in $ticks; do
    local x
    x=$(/usr/bin/python3 -c "print(round($t / $max * ($size - 1)))")
    local at=$((x > 6 ? x - 6 : 0))
    ((x > size - 24)) && at=$((size - 6 * ${#t} - 4))
    draw+=(-draw "line $x,16 $x,21" -draw "text $at,23 '${t}'")
  done
  convert "$bar" -background '#202020' -gravity north -extent ${size}x40 -fill white -stroke none -font "$font" \
    -pointsize 12 -gravity northwest "${draw[@]}" "$work/ticks.png"
  convert "$work/ticks.png" -background '#202020' -fill white -font "$font" -pointsize 13 -gravity center \
    label:"$title" -append "$out"
}
label "$work/before.png" "before: wall at opacity 0.35, one ray a pixel" "$work/a.png"
label "$work/after.png" "after: view-dependent wall, depth cue, tint, 4 rays" "$work/b.png"
label "$work/behind.ppm" "behind the wall: $(cat "$work/nearest.txt")" "$work/c.png"
legend "$work/behind-legend.ppm" 20 "0 2 5 10 15 20" "distance behind the wall (mm): black, nothing behind it" "$work/l1.png"
panels=("$work/a.png" "$work/b.png" "$work/c.png")
if [[ -f $work/tint.txt ]]; then
  read -r near far max <"$work/tint.txt"
  legend "$work/tint-legend.ppm" "$max" "0 $near $far $(/usr/bin/python3 -c "print(round($max))")" \
    "tint (mm behind the wall): full under $near, fading to the object's own colour by $far" "$work/l2.png"
  convert -size ${size}x8 xc:'#202020' "$work/blank.png"
  montage "$work/a.png" "$work/b.png" "$work/c.png" "$work/blank.png" "$work/l2.png" "$work/l1.png" \
    -tile 3x -geometry +3+3 -background '#202020' "$work/sheet.png"
else
  montage "${panels[@]}" -tile 3x -geometry +3+3 -background '#202020' "$work/sheet.png"
fi
mkdir -p "$(dirname "$output")"
mv "$work/sheet.png" "$output"
echo "wrote $output (frame $frame: $(cat "$work/nearest.txt"))"
