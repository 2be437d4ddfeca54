#!/usr/bin/env bash
# Everything a fly-through needs from one chest CT, with no per-scan coordinates: the airway (vesegment airway), a
# camera path down it (vepath --airway), the background objects (a segmentation given, or competitive threshold
# growing of the three biggest objects, paper section 4), the octree, and the three scenes of the paper's table 1
# (surface only, background objects only, surface semi-transparent over the background).
#
#   scripts/prepare-scene.sh SCAN OUTDIR [FRAMES] [BUILD] [--to carina|left|right|end|X,Y,Z] [--return]
#                            [--segmentation SEG [--structures a,b,...] [--ml]]
#
# --segmentation: the background objects from a segmentation made elsewhere, with its names and colours (a 3D
# Slicer .seg.nrrd, a TotalSegmentator folder or --ml file, a label map; see vesegment import), instead of growing.
#
# SCAN is a volume file or DICOM folder; `chest-cta` and `lidc` name the bundled scans. Thresholds follow the scan's
# values: Hounsfield units (the wall at -500, objects grown from 300 down to 150; 1024 more for CT numbers stored
# without their rescale, as vesegment airway reports), or a display-windowed scan (air at
# its lowest value) with the same levels as fractions of its range. --to defaults to carina, and to the deepest
# branch end where the scan shows no carina.
# Outputs in OUTDIR: ct (a link), airway.nrrd and airway.json, path.json, scene-labels.nrrd, scene.veoct,
# surface.json, background.json, both.json.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
positional=()
to=carina
back=()
segmentation=
import_args=()
while [[ $# -gt 0 ]]; do
  case $1 in
    --to) to=$2; shift ;;
    --segmentation) segmentation=$2; shift ;;
    --structures) import_args+=(--structures "$2"); shift ;;
    --ml) import_args+=(--ml) ;;
    --return) back=(--return) ;;
    -h|--help) sed -n '2,19p' "$0"; exit 0 ;;
    *) positional+=("$1") ;;
  esac
  shift
done
scan=${positional[0]:?scan: a volume, a DICOM folder, chest-cta or lidc}
out=${positional[1]:?output folder}
frames=${positional[2]:-100}
build=${positional[3]:-$here/build}
bin=$build/bin
case $scan in
  chest-cta) scan=$here/testdata/chest-cta/ct.nii.gz ;;
  lidc) scan=$here/testdata/lidc-chest/ct.nrrd ;;
esac
mkdir -p "$out"

"$bin/vesegment" airway --input "$scan" --output "$out/airway.nrrd" --report "$out/airway.json"
if ! "$bin/vepath" --airway "$out/airway.nrrd" --to "$to" "${back[@]}" --frames "$frames" --output "$out/path.json" \
     2>"$out/.vepath.err"; then
  if [[ $to == carina || $to == left || $to == right ]] && grep -q "no carina" "$out/.vepath.err"; then
    echo "prepare-scene.sh: $(cat "$out/.vepath.err"); flying to the deepest branch end instead" >&2
    "$bin/vepath" --airway "$out/airway.nrrd" --to end "${back[@]}" --frames "$frames" --output "$out/path.json"
  else
    cat "$out/.vepath.err" >&2
    exit 1
  fi
fi
rm -f "$out/.vepath.err"

# Levels in the scan's own units.
read -r wall start stop object < <(python3 - "$out/airway.json" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
if r["hounsfield"]:
    hu = r.get("hounsfield_offset", 0)  # 1024 for CT numbers stored without their rescale
    print(-500 + hu, 300 + hu, 150 + hu, 150 + hu)
else:
    lo, hi = r["value_range"]
    f = lambda t: round(lo + t * (hi - lo), 3)
    print(f(0.08), f(0.63), f(0.43), f(0.47))
PY
)
if [[ -n $segmentation ]]; then
  # Shown at the objects' level, the scan's iso-surface inside each segment. (--refine would move each mask onto that
  # iso-contour; on TotalSegmentator's aorta it takes the mask-drawn pixels from 19.9 % to 6.7 %, but where a vessel
  # runs into a bright neighbour the refined band's edge draws speckles instead, so it is left to the user.)
  "$bin/vesegment" import --input "$segmentation" --reference "$scan" "${import_args[@]}" --threshold "$object" \
    --output "$out/scene-labels.nrrd" --scene-json "$out/imported-scene.json" --report "$out/import-report.json"
else
  step=$(python3 -c "print(round(($start - $stop) / 15, 3))")
  # 26-connected, so that an object takes every voxel above its level that a cell shares with it: its label then
  # ends where the scan is below the threshold, and its surface is the scan's own iso-surface, not the mask's.
  "$bin/vesegment" grow --input "$scan" --start "$start" --stop "$stop" --step "$step" --objects 3 --connectivity 26 \
    --output "$out/scene-labels.nrrd" --report "$out/grow-report.json"
fi
name=$(basename "$scan")
ln -sfn "$(cd "$(dirname "$scan")" && pwd)/$name" "$out/ct$( [[ -d $scan ]] && echo "" || echo ".${name#*.}")"
"$bin/vebuild-octree" --volume "$scan" --labels "$out/scene-labels.nrrd" --macro-cell 4 --output "$out/scene.veoct" \
  --report "$out/octree-report.json"
python3 - "$out" "$wall" "$object" <<'PY'
import json, sys
out, wall, level = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
airway = json.load(open(out + "/airway.json"))
objs = []
try:  # a segmentation made elsewhere: its segments, names and colours as vesegment import wrote them
    objs = json.load(open(out + "/imported-scene.json"))["surfaces"]
except FileNotFoundError:
    grown = json.load(open(out + "/grow-report.json"))["objects"]
    # Bone competes in the growing (so that the blood pool does not swallow the spine and ribs) but is not shown. On
    # a Hounsfield scan contrast-filled blood is homogeneous (chest-cta: median 450, 90th percentile 586 HU) while
    # bone mixes marrow with cortex (median 290-306, 90th percentile 613-691 HU): an object whose 90th percentile
    # lies 200 HU or more above its median is bone.
    colours = [[0.85, 0.12, 0.1], [0.2, 0.35, 0.9], [0.9, 0.8, 0.3]]
    for ob in grown:
        bone = airway["hounsfield"] and ob.get("value_p90", 0) - ob.get("value_median", 0) >= 200
        if bone or not ob.get("voxels"):
            continue
        objs.append({"name": "object %d" % ob["label"], "object": ob["label"], "threshold": level,
                     "color": colours[len(objs) % len(colours)], "opacity": 1.0})
surface = {"name": "airway wall", "object": 0, "threshold": wall, "color": [1.0, 0.85, 0.75]}
# Tuned on the demo's frames (lib/render/README.md): a facing opacity of 0.1 left the tube hard to see, 0.25 hid the
# thin vessels; on the demo path a tint to 20 mm would colour 64 % of the pixels that show an object behind the wall
# (the median lies 15.6 mm behind it): this one marks those within 3 mm (2.5 %), fading by 8 mm (16 %).
WALL_OPACITY = {"facing": 0.2, "edge": 0.9, "exponent": 1.5}
DEPTH_CUE = {"near_mm": 10, "far_mm": 100}
TINT = {"color": [1.0, 0.9, 0.2], "near_mm": 3, "far_mm": 8}
# The tint must not look like an object of the scene (a yellow segment of a segmentation, say): yellow, unless an
# object's colour lies within 0.5 of it (RGB distance); then the one of a few strong colours furthest from them all.
def farthest(colours, candidates):
    gap = lambda c: min([sum((a - b) ** 2 for a, b in zip(c, o)) ** 0.5 for o in colours] or [2.0])
    return candidates[0] if gap(candidates[0]) >= 0.5 else max(candidates, key=gap)
TINT["color"] = farthest([o["color"] for o in objs], [[1.0, 0.9, 0.2], [0.2, 0.9, 1.0], [0.3, 1.0, 0.3], [1.0, 0.3, 1.0]])
def write(name, surfaces, **cues):
    json.dump(dict({"surfaces": surfaces, "background": [0, 0, 0]}, **cues), open("%s/%s.json" % (out, name), "w"),
              indent=1)
write("surface", [dict(surface, opacity=1.0)])
write("background", objs)
# The composite view (lib/render/README.md): the wall clear where it faces the eye and dense where seen edge-on, so
# that it reads as a tube; colours fading with distance; objects close behind the wall tinted (a needle's reach).
write("both", [dict(surface, opacity=WALL_OPACITY)] + objs, depth_cue=DEPTH_CUE, behind_wall_tint=TINT)
PY
echo "prepared $scan in $out" >&2
