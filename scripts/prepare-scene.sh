#!/usr/bin/env bash
# Segments a bundled scan's background objects, builds the octree, makes the camera path and writes the three scenes
# of the paper's table 1 (surface only, background objects only, surface semi-transparent over the background).
#
#   scripts/prepare-scene.sh chest-cta|lidc OUTDIR [FRAMES] [BUILD]
#
# chest-cta: aorta by watershed-from-markers (testdata/chest-cta/aorta-markers-hand.json), heart and pulmonary arteries by
#   competitive threshold growing from one seed, the airway wall at -500 HU, the path from vepath along the trachea.
# lidc: the three biggest objects grown from 160 down to 110 (contrast vessels and bone in this windowed scan), the
#   wall at 20, the path from the peers' endoscopic camera moved 10 mm along its view (the trachea is a clean tube for
#   only about 30 mm in this scan).
# Outputs in OUTDIR: ct (a link), scene-labels.nrrd, scene.veoct, path.json, surface.json, background.json, both.json.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
data=${1:?data set: chest-cta or lidc}
out=${2:?output folder}
frames=${3:-100}
build=${4:-$here/build}
bin=$build/bin
mkdir -p "$out"
case $data in
  chest-cta)
    ct=$here/testdata/chest-cta/ct.nii.gz
    "$bin/vesegment" markers --input "$ct" --markers "$here/testdata/chest-cta/aorta-markers-hand.json" --keep 1 \
      --output "$out/aorta.nrrd" --report "$out/aorta-report.json"
    "$bin/vesegment" grow --input "$ct" --start 300 --stop 150 --step 10 --seeds "$here/testdata/chest-cta/blood-pool-seed.json" \
      --output "$out/blood-pool.nrrd" --report "$out/blood-pool-report.json"
    "$bin/vesegment" merge "$out/aorta.nrrd:1" "$out/blood-pool.nrrd:1" --names aorta,blood-pool --output "$out/scene-labels.nrrd"
    "$bin/vepath" --lumen-from-ct "$ct" --air-below -900 --coordinates index --from 46.4,58.8,162 --to 44.4,73.2,123 \
      --frames "$frames" --output "$out/path.json"
    wall=-500; objects="1:150:0.85,0.12,0.1 2:150:0.2,0.35,0.9"
    ;;
  lidc)
    ct=$here/testdata/lidc-chest/ct.nrrd
    "$bin/vesegment" grow --input "$ct" --start 160 --stop 110 --step 10 --objects 3 --output "$out/scene-labels.nrrd" \
      --report "$out/grow-report.json"
    python3 "$here/scripts/peer_camera.py" "$here/scripts/cameras/lidc-endo.json" 1.40625,1.40625,2.5 "$out/path.json" \
      "$frames" 10
    wall=20; objects="1:120:0.85,0.12,0.1 2:120:0.2,0.35,0.9 3:120:0.9,0.8,0.3"
    ;;
  *) echo "prepare-scene.sh: unknown data set $data" >&2; exit 2 ;;
esac
ln -sf "$ct" "$out/ct${ct##*/ct}"
"$bin/vebuild-octree" --volume "$ct" --labels "$out/scene-labels.nrrd" --macro-cell 4 --output "$out/scene.veoct" \
  --report "$out/octree-report.json"
python3 - "$out" "$wall" $objects <<'PY'
import json, sys
out, wall = sys.argv[1], float(sys.argv[2])
objs = []
for spec in sys.argv[3:]:
    label, thr, col = spec.split(":")
    objs.append({"name": "object " + label, "object": int(label), "threshold": float(thr),
                 "color": [float(c) for c in col.split(",")], "opacity": 1.0})
surface = {"name": "airway wall", "object": 0, "threshold": wall, "color": [1.0, 0.85, 0.75]}
def write(name, surfaces):
    json.dump({"surfaces": surfaces, "background": [0, 0, 0]}, open("%s/%s.json" % (out, name), "w"), indent=1)
write("surface", [dict(surface, opacity=1.0)])
write("background", objs)
write("both", [dict(surface, opacity=0.35)] + objs)
PY
echo "prepared $data in $out" >&2
