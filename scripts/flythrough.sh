#!/usr/bin/env bash
# The whole pipeline on a chest CT: segment the background objects, build the octree, make a camera path through
# the trachea, render the fly-through, write a contact sheet and, where ffmpeg is installed, a video.
#
#   scripts/flythrough.sh [--demo] [--build DIR] [--output DIR] [--frames N] [--size WxH] [--threads T]
#
# --demo: a short sequence (24 frames of 384x384), what `make demo` runs. Outputs in --output (default out/flythrough):
#   aorta.nrrd, blood-pool.nrrd, scene-labels.nrrd (+ .json names), scene.veoct, path.json, both.json (the scene),
#   frames/frame_NNNN.png, rays/rays_NNNN.png, stats.json, contact-sheet.png, flythrough.mp4 (with ffmpeg).
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
build=$here/build
out=$here/out/flythrough
frames=100
size=512x512
threads=0
ct=$here/testdata/chest-cta/ct.nii.gz
while [[ $# -gt 0 ]]; do
  case $1 in
    --demo) frames=24; size=384x384 ;;
    --build) build=$(cd "$2" && pwd); shift ;;
    --output) out=$2; shift ;;
    --frames) frames=$2; shift ;;
    --size) size=$2; shift ;;
    --threads) threads=$2; shift ;;
    -h|--help) sed -n '2,10p' "$0"; exit 0 ;;
    *) echo "flythrough.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
  esac
  shift
done
bin=$build/bin
data=$here/testdata/chest-cta
mkdir -p "$out"
step() { printf '== %s\n' "$*" >&2; }
t0=$(date +%s.%N)

step "segment, build the octree, make the camera path (scripts/prepare-scene.sh)"
"$here/scripts/prepare-scene.sh" chest-cta "$out" "$frames" "$build"

step "render $frames frames of $size"
"$bin/verender" --volume "$ct" --labels "$out/scene-labels.nrrd" --octree "$out/scene.veoct" --scene "$out/both.json" \
  --camera "$out/path.json" --size "$size" --threads "$threads" --output "$out/frames/frame_%04d.png" \
  --rays "$out/rays/rays_%04d.png" --stats "$out/stats.json"

step "contact sheet"
mapfile -t all < <(ls "$out"/frames/frame_*.png)
pick=()
n=${#all[@]}
count=$(( n < 12 ? n : 12 ))
for ((i = 0; i < count; ++i)); do pick+=("${all[$(( i * n / count ))]}"); done
montage "${pick[@]}" -tile 6x -geometry 192x192+2+2 -background '#202020' "$out/.contact-sheet.tmp.png"
mv "$out/.contact-sheet.tmp.png" "$out/contact-sheet.png"

if command -v ffmpeg >/dev/null 2>&1; then
  step "video"
  ffmpeg -loglevel error -y -framerate 12 -i "$out/frames/frame_%04d.png" -pix_fmt yuv420p "$out/.flythrough.tmp.mp4"
  mv "$out/.flythrough.tmp.mp4" "$out/flythrough.mp4"
fi
t1=$(date +%s.%N)
/usr/bin/env python3 - "$out/stats.json" "$t0" "$t1" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))["summary"]
print("flythrough: %d frames, median %.1f ms a frame (render only), %.2f local rays per pixel, %.1f s in all" % (
    s["frames"], s["time_ms"]["median"], s["local_rays_per_pixel"]["mean"], float(sys.argv[3]) - float(sys.argv[2])))
PY
echo "outputs in $out"
