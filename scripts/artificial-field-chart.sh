#!/usr/bin/env bash
# Charts the artificial iso-surfaces of `vesegment field` (paper section 4, last paragraph) against each other on a
# synthetic tumour: a sphere of radius 8 mm and 60 HU (noise 15 HU) inserted into chest-cta's right lung, touching
# the chest wall (muscle of 50-60 HU). Its true mask is the label, so only the field is on trial.
#
# For each field and threshold, `vesegment sweep` casts 2000 rays from the tumour's centre to the iso-surface and
# gives the enclosed volume and the angle between the surface normal and the ray: a sphere's ideal is 0 degrees,
# terracing (steps along voxel faces) shows as large angles.
#
# Fields: the paper's lift with offsets 100, 300, 1000 and 3000 HU, and the smoothed signed distance (sdf,
# vesegment's default: slope 4000 HU/mm, true boundary at threshold 0).
#
# Output (--output, default out/artificial-field): one table per field (sweep-*.tsv), summary.tsv (per field the
# threshold range keeping the volume within 5 % of the truth and the mean normal deviation there) and
# artificial-field.png (volume / true volume and normal deviation against the threshold).
# Usage: scripts/artificial-field-chart.sh [--build build] [--output out/artificial-field]
set -euo pipefail
cd "$(dirname "$0")/.."
build=build
out=out/artificial-field
while [[ $# -gt 0 ]]; do
  case "$1" in
    --build) build="$2"; shift 2 ;;
    --output) out="$2"; shift 2 ;;
    -h|--help) sed -n '2,18p' "$0"; exit 0 ;;
    *) echo "artificial-field-chart.sh: unknown argument $1" >&2; exit 2 ;;
  esac
done
tool="$build/bin/vesegment"
[[ -x "$tool" ]] || { echo "artificial-field-chart.sh: $tool not built (cmake --build $build --target vesegment)" >&2; exit 1; }
command -v gnuplot >/dev/null || { echo "artificial-field-chart.sh: gnuplot missing (apt-get install gnuplot-nox)" >&2; exit 1; }
mkdir -p "$out"
ct=testdata/chest-cta/ct.nii.gz
centre=16,84,42

"$tool" synth --input "$ct" --sphere "$centre" --radius-mm 8 --hu 60 --sphere-noise-hu 15 --seed 3 \
  --output "$out/tumour-ct.nrrd" --truth "$out/tumour-truth.nrrd" --report "$out/synth.json"
truth_ml=$(jq '.sphere.truth_voxels * 1.5 * 1.5 * 1.5 / 1000' "$out/synth.json")

fields=()
for offset in 100 300 1000 3000; do
  "$tool" field --input "$out/tumour-ct.nrrd" --labels "$out/tumour-truth.nrrd" --label 1 --method lift \
    --offset "$offset" --output "$out/lift-$offset.nrrd"
  # The lift's field is the whole scan: its centre in index coordinates is the scan's.
  "$tool" sweep --field "$out/lift-$offset.nrrd" --centre "$centre" --from -600 --to 1600 --steps 111 \
    --max-radius-mm 20 --output "$out/sweep-lift-$offset.tsv"
  fields+=("lift-$offset")
done
"$tool" field --input "$out/tumour-ct.nrrd" --labels "$out/tumour-truth.nrrd" --label 1 --method sdf \
  --output "$out/sdf.nrrd" --report "$out/sdf.json"
# The sdf is a sub-volume: give the centre in world millimetres.
world=$(jq -r '.object.bounding_box | [(.world_min[0]+.world_max[0])/2, (.world_min[1]+.world_max[1])/2,
               (.world_min[2]+.world_max[2])/2] | map(tostring) | join(",")' "$out/sdf.json")
"$tool" sweep --field "$out/sdf.nrrd" --world --centre "$world" --from -600 --to 1600 --steps 111 \
  --max-radius-mm 20 --output "$out/sweep-sdf.tsv"
fields+=(sdf)

{
  printf "# field\tthreshold_lo\tthreshold_hi\twidth_HU\tmean_normal_dev_deg_in_range\n"
  for f in "${fields[@]}"; do
    # The widest run of consecutive thresholds whose volume is within 5 % of the truth.
    awk -v f="$f" -v t="$truth_ml" '
      !/^#/ { ok = ($2 / t > 0.95 && $2 / t < 1.05);
              if (ok) { if (!run) { lo = $1; s = 0; k = 0 } run = 1; hi = $1; s += $4; k++;
                        if (hi - lo > best) { best = hi - lo; blo = lo; bhi = hi; bdev = s / k } }
              else run = 0 }
      END { if (best == "") printf "%s\tnone\tnone\t0\t-\n", f;
            else printf "%s\t%g\t%g\t%g\t%.2f\n", f, blo, bhi, best, bdev }' "$out/sweep-$f.tsv"
  done
} > "$out/summary.tsv"
column -t "$out/summary.tsv"

gnuplot <<EOF
set terminal pngcairo size 1100,900 font ",10"
set output "$out/artificial-field.png"
set multiplot layout 2,1 title "Synthetic tumour (r = 8 mm, 60 HU) touching the chest wall: artificial iso-surfaces"
set xlabel "threshold (HU)"
set ylabel "enclosed volume / true volume"
set yrange [0:2]
set grid
set key outside right
set object 1 rectangle from graph 0, first 0.95 to graph 1, first 1.05 fillcolor rgb "#e0f0e0" behind
plot for [f in "lift-100 lift-300 lift-1000 lift-3000 sdf"] "$out/sweep-".f.".tsv" using 1:(\$2/$truth_ml) \
     with lines lw 2 title f
unset object 1
set ylabel "normal deviation from radial (degrees, mean)"
set yrange [0:60]
plot for [f in "lift-100 lift-300 lift-1000 lift-3000 sdf"] "$out/sweep-".f.".tsv" using 1:4 with lines lw 2 title f
unset multiplot
EOF
echo "wrote $out/artificial-field.png and $out/summary.tsv"
