#!/usr/bin/env bash
# Speed against accuracy: for each method, intersection method, macro-cell size and EST setting, the median frame time
# against the error versus --method reference (mean and max depth error in mm, percentage of wrong pixels, PSNR of the
# colour image, all through vecompare), on the committed trachea path of chest-cta, surface scene. CSV and a PNG chart
# with the Pareto front (no other configuration both faster and more accurate) marked.
#
#   scripts/speed-vs-accuracy.sh [--build DIR] [--output DIR] [--frames A-B] [--size WxH] [--chart-only]
set -euo pipefail
source "$(dirname "$0")/common.sh"  # here, build, results; usage, die, common_option, publish, stamp
out=$here/out/speed-vs-accuracy
frames=0-17
size=512x512
chart_only=0
while [[ $# -gt 0 ]]; do
  case $1 in
    --output) out=$2; shift ;;
    --frames) frames=$2; shift ;;
    --size) size=$2; shift ;;
    --chart-only) chart_only=1 ;;
    *) common_option "$@"; shift $((used - 1)) ;;
  esac
  shift
done
bin=$build/bin
ct=$here/testdata/chest-cta/ct.nii.gz
path=$here/testdata/chest-cta/trachea-path.json
mkdir -p "$out"
if [[ $chart_only == 0 ]]; then  # --chart-only: the table and chart again from the CSV
echo '{"surfaces": [{"name": "airway wall", "object": 0, "threshold": -500, "color": [1, 0.85, 0.75]}]}' > "$out/scene.json"
for n in 2 4 8; do "$bin/vebuild-octree" --volume "$ct" --macro-cell $n --output "$out/octree-$n.veoct" 2>/dev/null; done
render() {  # name, then verender options
  local name=$1; shift
  mkdir -p "$out/$name"
  "$bin/verender" --volume "$ct" --scene "$out/scene.json" --camera "$path" --frames "$frames" --size "$size" --threads 2 \
    --output "$out/$name/c_%04d.png" --depth "$out/$name/d_%04d.exr" --stats "$out/$name/stats.json" "$@"
}
render reference --octree "$out/octree-4.veoct" --method reference
echo "name,method,intersection,n,est,footprint_subcells,time_ms_median,cpu_ms_median,local_rays_per_pixel,depth_mean_mm,depth_max_mm,wrong_percent,psnr" > "$out/speed-vs-accuracy.csv"
measure() {  # name, method, intersection, n, est, fp, then verender options
  local name=$1 method=$2 x=$3 n=$4 est=$5 fp=$6; shift 6
  echo "== $name" >&2
  render "$name" --octree "$out/octree-$n.veoct" --method "$method" --intersection "$x" --est "$est" --hole-fill "$est" "$@"
  "$bin/vecompare" --quiet --depth-tolerance-mm 0.01 --no-ssim "$out/reference/d_%04d.exr" "$out/$name/d_%04d.exr" \
    --json "$out/$name/depth.json" || true
  "$bin/vecompare" --quiet --no-ssim "$out/reference/c_%04d.png" "$out/$name/c_%04d.png" --json "$out/$name/colour.json" || true
  python3 - "$out/$name" "$name" "$method" "$x" "$n" "$est" "$fp" >> "$out/speed-vs-accuracy.csv" <<'PY'
import json, sys
d, name, method, x, n, est, fp = sys.argv[1:]
s = json.load(open(d + "/stats.json"))["summary"]
def frames(f):
    j = json.load(open(f))
    return j["frames"] if isinstance(j, dict) and "frames" in j else j
dep, col = frames(d + "/depth.json"), frames(d + "/colour.json")
mean = sum(f["mean_error"] for f in dep) / len(dep)
mx = max(f["max_error"] for f in dep)
wrong = sum(f["fail_percent"] for f in dep) / len(dep)
psnr = sum(200.0 if f["psnr"] is None else min(f["psnr"], 200.0) for f in col) / len(col)  # identical: null (infinite)
print("%s,%s,%s,%s,%s,%s,%.2f,%.2f,%.4f,%.6f,%.6f,%.5f,%.2f" % (name, method, x, n, est, fp, s["time_ms"]["median"],
      s["cpu_ms"]["median"], s["local_rays_per_pixel"]["mean"], mean, mx, wrong, psnr))
PY
}
for method in cell conventional; do
  for x in exact neubauer linear; do
    for n in 2 4 8; do
      for est in off on; do
        [[ $method == conventional && ( $n != 4 || $est == on ) ]] && continue
        if [[ $method == cell ]]; then
          measure "$method-$x-n$n-est$est" $method $x $n $est 2 --footprint-subcells 2
        else
          measure "$method-$x-n$n-est$est" $method $x $n $est -
        fi
      done
    done
  done
done
# The footprint (exact): none, from cells, half-cells (above) and quarter-cells, with and without EST;
# the default picks none, cells or the sub-cells per macro-cell by its open pixels per surface cell, the "fixed" runs
# use the sub-cells in every macro-cell.
for fp in off 1 4 2fixed 4fixed; do
  for est in off on; do
    if [[ $fp == off ]]; then
      measure "cell-exact-n4-est$est-nofootprint" cell exact 4 $est off --footprint off
    elif [[ $fp == *fixed ]]; then
      measure "cell-exact-n4-est$est-fp$fp" cell exact 4 $est ${fp%fixed} --footprint-subcells ${fp%fixed} \
        --footprint-min-pixels 0 --subcell-min-pixels 0
    else
      measure "cell-exact-n4-est$est-fp$fp" cell exact 4 $est $fp --footprint-subcells $fp
    fi
  done
done
fi
python3 - "$out" <<'PY'
import csv, sys
out = sys.argv[1]
rows = list(csv.DictReader(open(out + "/speed-vs-accuracy.csv")))
for r in rows:
    r["t"] = float(r["cpu_ms_median"]); r["e"] = float(r["wrong_percent"]) + 1e-6
front = [r for r in rows if not any(o["t"] <= r["t"] and o["e"] <= r["e"] and (o["t"] < r["t"] or o["e"] < r["e"]) for o in rows)]
with open(out + "/all.dat", "w") as f:
    for r in rows: f.write("%f %f %s\n" % (r["t"], r["e"], r["name"]))
for family in ("exact", "neubauer", "linear", "conventional"):
    with open(out + "/all-%s.dat" % family, "w") as f:
        for r in rows:
            mine = r["method"] == "conventional" if family == "conventional" else (r["method"] == "cell" and r["intersection"] == family)
            if mine: f.write("%f %f %s\n" % (r["t"], r["e"], r["name"]))
with open(out + "/front.dat", "w") as f:
    for r in sorted(front, key=lambda r: r["t"]): f.write("%f %f %s\n" % (r["t"], r["e"], r["name"]))
with open(out + "/speed-vs-accuracy.md", "w") as f:
    f.write("| configuration | cpu ms (median) | wall ms (median) | local rays per pixel | mean depth error mm | max depth error mm | wrong pixels %% | PSNR dB | Pareto |\n|---|---|---|---|---|---|---|---|---|\n")
    for r in sorted(rows, key=lambda r: r["t"]):
        f.write("| %s | %s | %s | %s | %s | %s | %s | %s | %s |\n" % (r["name"], r["cpu_ms_median"], r["time_ms_median"], r["local_rays_per_pixel"], r["depth_mean_mm"],
                r["depth_max_mm"], r["wrong_percent"], r["psnr"], "yes" if r in front else ""))
PY
if command -v gnuplot >/dev/null; then
  # One colour per intersection method, conventional casting hollow; only the Pareto front is labelled.
  gnuplot <<EOF2
set terminal pngcairo size 1000,640 font ",10"
set output "$out/speed-vs-accuracy.png"
set title "chest-cta trachea path, surface at -500 HU: CPU time per frame against pixels wrong versus the reference"
set xlabel "CPU ms per frame (median, 2 threads)"; set ylabel "pixels with depth off by more than 0.01 mm (%)"
set logscale y; set grid; set key outside right top
plot "$out/all-exact.dat" using 1:2 with points pt 7 ps 1.2 lc rgb "#1b9e77" title "cell, exact", \\
     "$out/all-neubauer.dat" using 1:2 with points pt 7 ps 1.2 lc rgb "#d95f02" title "cell, Neubauer", \\
     "$out/all-linear.dat" using 1:2 with points pt 7 ps 1.2 lc rgb "#7570b3" title "cell, linear", \\
     "$out/all-conventional.dat" using 1:2 with points pt 6 ps 1.5 lc rgb "black" title "conventional", \\
     "$out/front.dat" using 1:2 with linespoints lw 2 lc rgb "red" pt 1 title "Pareto front", \\
     "" using 1:2:3 with labels font ",8" left offset 1,0.6 notitle
EOF2
fi
publish "$out/speed-vs-accuracy.md"
if [[ -f "$out/speed-vs-accuracy.png" ]]; then publish "$out/speed-vs-accuracy.png"; fi
cat "$out/speed-vs-accuracy.md"
