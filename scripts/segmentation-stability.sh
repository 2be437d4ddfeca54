#!/usr/bin/env bash
# How stable is vesegment's watershed-from-markers, and where do the simpler methods of the paper's section 4 fail?
#
# 1. Perturbation: every marker moved by a random offset of up to S voxels on each axis (S = 0, 1, 2) and Gaussian
#    noise of SD N HU added to the scan (N = 0, 25, 50, 100), a few trials each, for
#      - the aorta of chest-cta from testdata/chest-cta/aorta-markers-hand.json, Dice against ref-aorta.nii.gz;
#      - a synthetic tumour (r 8 mm, 60 HU, noise 15 HU) in the right lung touching the chest wall, with markers in
#        the lung around it and a competitor in the wall, Dice against the inserted sphere.
#    -> stability.tsv and stability.png (Dice against the marker shift, one line per noise level).
# 2. Known failure modes -> failure-modes.tsv:
#      - a plain threshold flood from a seed in the aorta (one ConnectedThreshold-like level) leaks into the heart
#        and the pulmonary arteries, whatever the threshold: its volume is several times the aorta's;
#      - the plain watershed (no markers) never yields the aorta as one basin, at any merge level;
#      - a tumour touching the heart wall is lost to markers (it floods the heart) unless a competitor marker
#        sits in the soft tissue next to it.
# Usage: scripts/segmentation-stability.sh [--build build] [--output out/segmentation-stability] [--trials 3]
set -euo pipefail
cd "$(dirname "$0")/.."
build=build
out=out/segmentation-stability
trials=3
while [[ $# -gt 0 ]]; do
  case "$1" in
    --build) build="$2"; shift 2 ;;
    --output) out="$2"; shift 2 ;;
    --trials) trials="$2"; shift 2 ;;
    -h|--help) sed -n '2,19p' "$0"; exit 0 ;;
    *) echo "segmentation-stability.sh: unknown argument $1" >&2; exit 2 ;;
  esac
done
tool="$build/bin/vesegment"
[[ -x "$tool" ]] || { echo "segmentation-stability.sh: $tool not built (cmake --build $build --target vesegment)" >&2; exit 1; }
for c in gnuplot jq python3; do
  command -v "$c" >/dev/null || { echo "segmentation-stability.sh: $c missing" >&2; exit 1; }
done
mkdir -p "$out"
work="$out/work"
mkdir -p "$work"
ct=testdata/chest-cta/ct.nii.gz
ref=testdata/chest-cta/ref-aorta.nii.gz
aorta_markers=testdata/chest-cta/aorta-markers-hand.json

dice() { "$tool" dice "$@" | jq -r .dice; }

# Moves every marker by a random integer offset in [-S, S] on each axis, kept inside the volume (python3 stdlib).
perturb() {  # markers.json shift seed size_x,size_y,size_z > out.json
  python3 - "$@" <<'PY'
import json, random, sys
src, shift, seed, size = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), [int(x) for x in sys.argv[4].split(",")]
doc = json.load(open(src))
rng = random.Random(seed)
for m in doc["markers"]:
    m["point"] = [min(max(p + rng.randint(-shift, shift), 0), n - 1) for p, n in zip(m["point"], size)]
json.dump(doc, sys.stdout)
PY
}

# The tumour case of tools/vesegment_test.cpp: lung markers 14 mm out from the centre, four competitors in the
# chest wall beside the contact (one alone is lost when a 2-voxel shift carries it out of the thin wall).
cat > "$work/tumour-markers.json" <<'EOF'
{"coordinates": "index", "markers": [
  {"label": 1, "point": [16, 84, 42], "radius_mm": 2},
  {"label": 2, "point": [11, 79, 47], "radius_mm": 1.5}, {"label": 2, "point": [7, 84, 42], "radius_mm": 1.5},
  {"label": 2, "point": [9, 84, 49], "radius_mm": 1.5}, {"label": 2, "point": [11, 89, 37], "radius_mm": 1.5},
  {"label": 2, "point": [9, 91, 42], "radius_mm": 1.5}, {"label": 2, "point": [11, 89, 47], "radius_mm": 1.5},
  {"label": 2, "point": [16, 77, 49], "radius_mm": 1.5}, {"label": 2, "point": [16, 84, 51], "radius_mm": 1.5},
  {"label": 2, "point": [16, 91, 35], "radius_mm": 1.5}, {"label": 2, "point": [16, 93, 42], "radius_mm": 1.5},
  {"label": 2, "point": [16, 91, 49], "radius_mm": 1.5}, {"label": 2, "point": [21, 79, 37], "radius_mm": 1.5},
  {"label": 2, "point": [23, 77, 42], "radius_mm": 1.5}, {"label": 2, "point": [21, 79, 47], "radius_mm": 1.5},
  {"label": 2, "point": [23, 84, 35], "radius_mm": 1.5}, {"label": 2, "point": [23, 84, 49], "radius_mm": 1.5},
  {"label": 2, "point": [21, 89, 37], "radius_mm": 1.5}, {"label": 2, "point": [21, 89, 47], "radius_mm": 1.5},
  {"label": 3, "point": [12, 79, 37], "radius_mm": 1.5},
  {"label": 3, "point": [13, 82, 34], "radius_mm": 1.5}, {"label": 3, "point": [9, 80, 38], "radius_mm": 1.5},
  {"label": 3, "point": [16, 78, 36], "radius_mm": 1.5}]}
EOF
size=120,126,164

echo "1/2: perturbation ($trials trials per cell)" >&2
printf "# case\tshift_vox\tnoise_hu\tmean_dice\tmin_dice\n" > "$out/stability.tsv"
for noise in 0 25 50 100; do
  for t in $(seq 1 "$trials"); do
    "$tool" synth --input "$ct" --noise-hu "$noise" --seed "$t" --output "$work/ct-$noise-$t.nrrd"
    "$tool" synth --input "$ct" --sphere 16,84,42 --radius-mm 8 --hu 60 --sphere-noise-hu 15 --noise-hu "$noise" \
      --seed "$t" --output "$work/tumour-$noise-$t.nrrd" --truth "$work/truth.nrrd"
  done
  for shift in 0 1 2; do
    for case in aorta tumour; do
      scores=()
      for t in $(seq 1 "$trials"); do
        if [[ $case == aorta ]]; then
          perturb "$aorta_markers" "$shift" "$t" "$size" > "$work/m.json"
          "$tool" markers --input "$work/ct-$noise-$t.nrrd" --markers "$work/m.json" --keep 1 --output "$work/seg.nrrd"
          scores+=("$(dice "$work/seg.nrrd:1" "$ref:1")")
        else
          perturb "$work/tumour-markers.json" "$shift" "$t" "$size" > "$work/m.json"
          "$tool" markers --input "$work/tumour-$noise-$t.nrrd" --markers "$work/m.json" --keep 1 --output "$work/seg.nrrd"
          scores+=("$(dice "$work/seg.nrrd:1" "$work/truth.nrrd:1")")
        fi
      done
      printf "%s\n" "${scores[@]}" | awk -v c="$case" -v s="$shift" -v n="$noise" \
        '{ sum += $1; if (NR == 1 || $1 < mn) mn = $1 } END { printf "%s\t%d\t%d\t%.4f\t%.4f\n", c, s, n, sum / NR, mn }' \
        >> "$out/stability.tsv"
      tail -1 "$out/stability.tsv" >&2
    done
  done
  rm -f "$work"/ct-"$noise"-*.nrrd "$work"/tumour-"$noise"-*.nrrd
done

echo "2/2: failure modes" >&2
{
  printf "# failure mode\tsetting\tdice\tvolume_ml\tnote\n"
  # A plain threshold flood from a seed in the ascending aorta.
  echo '{"coordinates": "index", "seeds": [{"point": [52, 45, 100]}]}' > "$work/aorta-seed.json"
  for t in 100 150 200 250 300; do
    "$tool" grow --input "$ct" --seeds "$work/aorta-seed.json" --start "$t" --stop "$t" --step 1 \
      --output "$work/flood.nrrd" --report "$work/flood.json"
    printf "threshold flood from the aorta\t>= %s HU\t%s\t%.1f\taorta is %.1f ml\n" "$t" \
      "$(dice "$work/flood.nrrd:1" "$ref:1")" "$(jq '.objects[0].volume_ml' "$work/flood.json")" \
      "$(jq -n '72810 * 1.5 * 1.5 * 1.5 / 1000')"
  done
  # The plain watershed: the best single basin against the aorta.
  for level in 0.01 0.02 0.05 0.1 0.2; do
    "$tool" watershed --input "$ct" --sigma-mm 1.5 --level "$level" --output "$work/ws.nrrd" --report "$work/ws.json"
    best=$("$tool" dice "$work/ws.nrrd" "$ref:1" --best)
    printf "plain watershed, best single basin\tlevel %s\t%s\t-\t%s basins\n" "$level" "$(jq -r .dice <<<"$best")" \
      "$(jq .basins "$work/ws.json")"
  done
  # A tumour touching the heart wall, with and without a competitor marker in the wall.
  "$tool" synth --input "$ct" --sphere 103,57,80 --radius-mm 8 --hu 60 --sphere-noise-hu 15 --seed 3 \
    --output "$work/heart-tumour.nrrd" --truth "$work/heart-truth.nrrd"
  python3 - "$work" <<'PY'
import json, sys
lung = [[98, 52, 85], [96, 57, 87], [98, 62, 75], [96, 64, 80], [98, 62, 85], [103, 48, 80], [103, 50, 87],
        [103, 57, 71], [103, 57, 89], [103, 64, 73], [103, 66, 80], [103, 64, 87], [108, 52, 75], [110, 50, 80],
        [108, 52, 85], [110, 57, 73], [112, 57, 80], [110, 57, 87], [108, 62, 75], [110, 64, 80], [108, 62, 85]]
ms = [{"label": 1, "point": [103, 57, 80], "radius_mm": 4}] + [{"label": 2, "point": p, "radius_mm": 1.5} for p in lung]
json.dump({"coordinates": "index", "markers": ms}, open(sys.argv[1] + "/heart-lung-only.json", "w"))
ms.append({"label": 3, "point": [98, 54, 75], "radius_mm": 1.5})  # the myocardium beside the contact
json.dump({"coordinates": "index", "markers": ms}, open(sys.argv[1] + "/heart-with-wall.json", "w"))
PY
  for m in heart-lung-only heart-with-wall; do
    "$tool" markers --input "$work/heart-tumour.nrrd" --markers "$work/$m.json" --keep 1 --output "$work/seg.nrrd" \
      --report "$work/seg.json"
    printf "tumour touching the heart wall\t%s markers\t%s\t%.2f\ttruth %.2f ml\n" "$m" \
      "$(dice "$work/seg.nrrd:1" "$work/heart-truth.nrrd:1")" "$(jq '.objects[0].volume_ml' "$work/seg.json")" \
      "$(jq -n '4 / 3 * 3.14159265 * 512 / 1000')"
  done
} > "$out/failure-modes.tsv"
column -t -s $'\t' "$out/failure-modes.tsv"

gnuplot <<EOF
set terminal pngcairo size 1100,500 font ",10"
set output "$out/stability.png"
set multiplot layout 1,2 title "Watershed from markers: Dice against marker shift and added noise ($trials trials, mean)"
set xlabel "largest marker shift per axis (voxels)"
set ylabel "Dice"
set xtics 0,1,2
set yrange [0.7:1]
set grid
set key bottom left
set title "aorta (chest-cta, ref-aorta)"
plot for [n in "0 25 50 100"] "< awk '\$1 == \"aorta\" && \$3 == " . n . "' $out/stability.tsv" using 2:4 \
     with linespoints lw 2 title "noise " . n . " HU"
set title "synthetic tumour touching the chest wall"
plot for [n in "0 25 50 100"] "< awk '\$1 == \"tumour\" && \$3 == " . n . "' $out/stability.tsv" using 2:4 \
     with linespoints lw 2 title "noise " . n . " HU"
unset multiplot
EOF
rm -rf "$work"
echo "wrote $out/stability.tsv, $out/stability.png and $out/failure-modes.tsv" >&2
