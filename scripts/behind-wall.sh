#!/usr/bin/env bash
# What lies behind the wall, before and after issue 38, measured and drawn:
#  - a chest phantom without contrast (vephantom chest) with its segmentation (lung vessels, nodule, aorta, bone):
#    every segment's pixels and mask-boundary pixels over the fly-through, as the pipeline showed them before (every
#    imported object at chest-cta's 150 HU) and now (scripts/flythrough.sh: vesegment scene's levels and fields);
#  - the demo path (chest-cta): on pixels with no object behind the wall, the composite frame's mean luminance against
#    the opaque wall's frame, with and without the wall's opening, and the share of pixels that show an object.
# Publishes behind-wall.md (the tables) and behind-wall-before-after.png (a frame of each, before and after).
#
#   scripts/behind-wall.sh [--build DIR] [--frames N] [--frame K] [--output DIR] [--results DIR|none]
set -euo pipefail
source "$(dirname "$0")/common.sh"  # here, build, results; usage, die, common_option, publish, stamp
frames=24
frame=16
out=$here/out/behind-wall
while [[ $# -gt 0 ]]; do
  case $1 in
    --frames) frames=$2; shift ;;
    --frame) frame=$2; shift ;;
    --output) out=$2; shift ;;
    *) common_option "$@"; shift $((used - 1)) ;;
  esac
  shift
done
bin=$build/bin
mkdir -p "$out"
size=384x384

# The phantom and its fly-through as the pipeline makes it now.
"$bin/vephantom" chest --output "$out/phantom" >&2
"$here/scripts/flythrough.sh" --ct "$out/phantom/ct.nrrd" --segmentation "$out/phantom/objects.seg.nrrd" \
  --frames "$frames" --size "$size" --samples 1 --output "$out/after" --build "$build" >&2
# Before: the segments imported and shown at 150 HU, masked, the wall semi-transparent everywhere (the scene the
# scripts wrote before lib/scene existed).
mkdir -p "$out/before"
"$bin/vesegment" import --input "$out/phantom/objects.seg.nrrd" --reference "$out/phantom/ct.nrrd" --threshold 150 \
  --output "$out/before/labels.nrrd" --scene-json "$out/before/objects.json" >&2
"$bin/vebuild-octree" --volume "$out/phantom/ct.nrrd" --labels "$out/before/labels.nrrd" --macro-cell 4 \
  --output "$out/before/scene.veoct" >&2
jq -s '.[0] as $after | .[1] | .surfaces = [$after.surfaces[0]] + .surfaces
       | .depth_cue = $after.depth_cue | .behind_wall_tint = $after.behind_wall_tint' \
  "$out/after/both.json" "$out/before/objects.json" >"$out/before/both.json"
"$bin/verender" --volume "$out/phantom/ct.nrrd" --labels "$out/before/labels.nrrd" --octree "$out/before/scene.veoct" \
  --scene "$out/before/both.json" --camera "$out/after/path.json" --size "$size" --output "$out/before/frame_%04d.png" \
  --stats "$out/before/stats.json" >&2

# The demo path: the composite with and without the wall's opening, and the opaque wall alone.
"$here/scripts/flythrough.sh" --demo --samples 1 --output "$out/demo" --build "$build" >&2
jq 'del(.wall_opening)' "$out/demo/both.json" >"$out/demo/both-unopened.json"
for s in both both-unopened surface; do
  "$bin/verender" --volume "$(ls -d "$out/demo"/ct* | head -1)" --labels "$out/demo/scene-labels.nrrd" \
    --octree "$out/demo/scene.veoct" --scene "$out/demo/$s.json" --camera "$out/demo/path.json" --size "$size" \
    --output "$out/demo/$s/f_%04d.png" --behind-wall "$out/demo/$s/b_%04d.exr" --stats "$out/demo/$s.stats.json" >&2
done

/usr/bin/python3 - "$out" "$frame" <<'PY'
import json, sys
import numpy as np
import OpenImageIO as oiio
out, frame = sys.argv[1], int(sys.argv[2])
def image(path):
    i = oiio.ImageInput.open(path)
    a = np.asarray(i.read_image(format=oiio.FLOAT))
    i.close()
    return a
lines = ["A chest phantom without contrast (`vephantom chest`, seed 1) and its segmentation, over the fly-through of "
         "`scripts/flythrough.sh` (frames 0 to end, 384x384): each segment's pixels and the share of them whose surface "
         "the mask's voxel steps drew (`mask_boundary_fraction`; a capped or smooth field has no voxel steps, and the "
         "last column gives the share of its surface cells that its smooth cap, not the scan, draws).", "",
         "| segment | before: pixels | before: mask-drawn | now: level | now: field | now: pixels | now: mask-drawn | now: surface cells the smooth cap draws |",
         "|---|---|---|---|---|---|---|---|"]
before = {s["name"]: s for s in json.load(open(out + "/before/stats.json"))["summary"]["surfaces"]}
after = {s["name"]: s for s in json.load(open(out + "/after/stats.json"))["summary"]["surfaces"]}
report = {o["name"]: o for o in json.load(open(out + "/after/scene-report.json"))["objects"]}
for name, o in report.items():
    b, a = before.get(name, {}), after[name]
    cap = "%.1f %%" % (100 * o["capped_share"]) if "capped_share" in o else ""
    lines.append("| %s | %d | %.1f %% | %.1f | %s | %d | %.1f %% | %s |" % (name, b.get("pixels", 0), 100 * b.get("mask_boundary_fraction", 0),
                 o["level"], o["field"], a["pixels"], 100 * a["mask_boundary_fraction"], cap))
lum = lambda a: 0.2126 * a[..., 0] + 0.7152 * a[..., 1] + 0.0722 * a[..., 2]
n = json.load(open(out + "/demo/surface.stats.json"))["summary"]["frames"]
sums = {"both": 0.0, "both-unopened": 0.0, "surface": 0.0}
shown, was = 0, 0
for f in range(n):
    behind = image(out + "/demo/both-unopened/b_%04d.exr" % f)[..., 0]
    none = ~np.isfinite(behind)
    for s in sums:
        sums[s] += lum(image(out + "/demo/%s/f_%04d.png" % (s, f)))[none].sum()
    was += np.isfinite(behind).sum()
    now = image(out + "/demo/both/b_%04d.exr" % f)[..., 0]
    reach = json.load(open(out + "/demo/both.json"))["wall_opening"]
    u = np.clip((now - reach["reach_mm"]) / reach["fade_mm"], 0, 1)
    shown += (np.isfinite(now) & (1 - u * u * (3 - 2 * u) >= 0.5)).sum()
lines += ["", "The demo path (chest-cta, %d frames of 384x384): on the pixels where no object lies behind the wall, the "
          "composite frame's mean luminance against the opaque wall's frame of the same camera; and the pixels that show "
          "an object behind the wall (open by half or more) against those that did before the wall's opening." % n, "",
          "| composite | luminance where nothing lies behind the wall | pixels showing an object behind the wall |", "|---|---|---|",
          "| the wall semi-transparent everywhere (before) | %.0f %% | %d |" % (100 * sums["both-unopened"] / sums["surface"], was),
          "| the wall open within reach (now) | **%.0f %%** | %d (**%.0f %%** of before) |" % (100 * sums["both"] / sums["surface"], shown, 100 * shown / was)]
open(out + "/behind-wall.md", "w").write("\n".join(lines) + "\n")
print("\n".join(lines))
PY
k=$(printf '%04d' "$frame")
montage -label 'phantom, before: objects at 150 HU' "$out/before/frame_$k.png" -label 'phantom, now: each at its own level' \
  "$out/after/frames/frame_$k.png" -label 'demo, before: the wall over nothing' "$out/demo/both-unopened/f_$k.png" \
  -label 'demo, now: open only within reach' "$out/demo/both/f_$k.png" -tile 4x1 -geometry +4+4 -font DejaVu-Sans -pointsize 14 \
  "$out/behind-wall-before-after.png"
publish "$out/behind-wall.md"
publish "$out/behind-wall-before-after.png"
