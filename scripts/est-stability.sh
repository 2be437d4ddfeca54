#!/usr/bin/env bash
# Early scan line termination, measured (issue: EST with its critical region and hole recovery). For each macro-cell
# size from 2 to 16 and for EST off, EST on without recovery, EST on with recovery, and the paper's literal rule
# (a line stops at its first blank pixel) with recovery: local rays per pixel, frame time, holes recovered, and the
# pixels whose depth differs from EST off, on the committed trachea path of chest-cta and on 200 random cameras
# (inside the trachea and outside the body, random thresholds). A table (Markdown, CSV) and charts (PNG).
#
#   scripts/est-stability.sh [--build DIR] [--output DIR] [--sizes "2 4 8 16"] [--cameras N]
set -euo pipefail
source "$(dirname "$0")/common.sh"  # here, build, results; usage, die, common_option, publish, stamp
out=$here/out/est-stability
sizes="2 3 4 6 8 12 16"
cameras=200
while [[ $# -gt 0 ]]; do
  case $1 in
    --output) out=$2; shift ;;
    --sizes) sizes=$2; shift ;;
    --cameras) cameras=$2; shift ;;
    *) common_option "$@"; shift $((used - 1)) ;;
  esac
  shift
done
bin=$build/bin
ct=$here/testdata/chest-cta/ct.nii.gz
mkdir -p "$out"
# Random cameras: half inside the trachea (jittered around the committed path, looking anywhere ahead), half outside
# the body looking at the volume's centre; thresholds drawn per group of 10 cameras.
python3 - "$here/testdata/chest-cta/trachea-path.json" "$out" "$cameras" <<'PY'
import json, math, random, sys
path = json.load(open(sys.argv[1]))["frames"]
out, n = sys.argv[2], int(sys.argv[3])
rng = random.Random(20261214)
groups = []
for g in range(max(1, n // 10)):
    inside = g % 2 == 0
    thr = rng.uniform(-800, -300) if inside else rng.uniform(-400, 300)
    frames = []
    for _ in range(10):
        if inside:
            f = rng.choice(path)
            eye = [f["eye"][i] + rng.uniform(-2, 2) for i in range(3)]
            d = [f["look_at"][i] - f["eye"][i] + rng.uniform(-4, 4) for i in range(3)]
            look = [eye[i] + d[i] for i in range(3)]
            up = [rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1)]
        else:
            t, p = rng.uniform(0, 2 * math.pi), rng.uniform(-1, 1)
            r = 260
            c = [60, 63, 82]
            eye = [c[0] + r * math.cos(t) * math.sqrt(1 - p * p), c[1] + r * math.sin(t) * math.sqrt(1 - p * p), c[2] + r * p]
            look = [c[i] + rng.uniform(-20, 20) for i in range(3)]
            up = [0, 0, 1] if abs(p) < 0.9 else [0, 1, 0]
        frames.append({"eye": eye, "look_at": look, "up": up, "fov_deg": rng.uniform(40, 90)})
    json.dump({"coordinates": "index", "frames": frames}, open("%s/random-%02d.json" % (out, g), "w"))
    groups.append({"camera": "random-%02d.json" % g, "threshold": thr})
groups.insert(0, {"camera": "trachea", "threshold": -500})
json.dump(groups, open(out + "/groups.json", "w"), indent=1)
PY
cp "$here/testdata/chest-cta/trachea-path.json" "$out/trachea"
echo "n,config,group,threshold,frames,local_rays_per_pixel,time_ms_median,cpu_ms_median,holes_filled,wrong_pixels,pixels" > "$out/est-stability.csv"
ngroups=$(python3 -c "import json; print(len(json.load(open('$out/groups.json'))))")
for n in $sizes; do
  "$bin/vebuild-octree" --volume "$ct" --macro-cell "$n" --output "$out/octree-$n.veoct" 2>/dev/null
  for ((g = 0; g < ngroups; ++g)); do
    read -r cam thr < <(python3 -c "import json; g=json.load(open('$out/groups.json'))[$g]; print(g['camera'], g['threshold'])")
    printf '{"surfaces": [{"object": 0, "threshold": %s}]}\n' "$thr" > "$out/scene-$g.json"
    size=256x256
    [[ $cam == trachea ]] && size=512x512
    for cfg in off on-nofill on-fill firstblank-fill quarter-on-fill; do
      case $cfg in
        off) flags=(--est off) ;;
        quarter-on-fill) flags=(--est on --hole-fill on) ;;
        on-nofill) flags=(--est on --hole-fill off) ;;
        on-fill) flags=(--est on --hole-fill on) ;;
        firstblank-fill) flags=(--est on --hole-fill on --est-rule first-blank) ;;
      esac
      # Half-cells (the committed results were made over them), quarter-cells for the configuration named so.
      flags+=(--footprint-subcells "$([[ $cfg == quarter-on-fill ]] && echo 4 || echo 2)")
      d=$out/n$n/$g/$cfg
      mkdir -p "$d"
      "$bin/verender" --volume "$ct" --octree "$out/octree-$n.veoct" --scene "$out/scene-$g.json" --camera "$out/$cam" \
        --size $size --threads 2 "${flags[@]}" --output "$d/f_%04d.png" --depth "$d/d_%04d.exr" --stats "$d/stats.json"
      wrong=0
      if [[ $cfg != off ]]; then
        "$build/bin/vecompare" --quiet --depth-tolerance-mm 1e-4 --no-ssim "$out/n$n/$g/off/d_%04d.exr" "$d/d_%04d.exr" \
          --json "$d/compare.json" || true
        wrong=$(python3 -c "
import json; d=json.load(open('$d/compare.json')); fr=d['frames'] if isinstance(d,dict) and 'frames' in d else d
print(sum(f.get('fail_pixels',0) for f in fr))")
      fi
      python3 - "$d/stats.json" "$n" "$cfg" "$g" "$thr" "$wrong" "$size" >> "$out/est-stability.csv" <<'PY'
import json, sys
s = json.load(open(sys.argv[1])); m = s["summary"]
w, h = (int(v) for v in sys.argv[7].split("x"))
print("%s,%s,%s,%s,%d,%.4f,%.2f,%.2f,%d,%s,%d" % (sys.argv[2], sys.argv[3], sys.argv[4], sys.argv[5], m["frames"],
      m["local_rays_per_pixel"]["mean"], m["time_ms"]["median"], m["cpu_ms"]["median"],
      sum(f["holes_filled"] for f in s["frames"]), sys.argv[6], w * h * m["frames"]))
PY
    done
  done
done
python3 - "$out" <<'PY'
import csv, sys, collections
out = sys.argv[1]
rows = list(csv.DictReader(open(out + "/est-stability.csv")))
agg = collections.OrderedDict()
for r in rows:
    key = (int(r["n"]), r["config"], "trachea" if r["group"] == "0" else "random")
    a = agg.setdefault(key, {"rays": [], "time": [], "holes": 0, "wrong": 0, "pixels": 0})
    a["rays"].append(float(r["local_rays_per_pixel"])); a["time"].append(float(r["time_ms_median"]))
    a["holes"] += int(r["holes_filled"]); a["wrong"] += int(r["wrong_pixels"]); a["pixels"] += int(r["pixels"])
with open(out + "/est-stability.md", "w") as f:
    f.write("| N | EST | cameras | local rays per pixel | frame ms (median of medians) | holes filled | wrong pixels | wrong % |\n")
    f.write("|---|---|---|---|---|---|---|---|\n")
    for (n, cfg, cams), a in agg.items():
        t = sorted(a["time"])[len(a["time"]) // 2]
        f.write("| %d | %s | %s | %.3f | %.1f | %d | %d | %.4f |\n" % (n, cfg, cams, sum(a["rays"]) / len(a["rays"]), t,
                a["holes"], a["wrong"], 100.0 * a["wrong"] / a["pixels"]))
with open(out + "/chart.dat", "w") as f:
    for cfg in ("off", "on-nofill", "on-fill", "firstblank-fill", "quarter-on-fill"):
        f.write("# %s\n" % cfg)
        for (n, c, cams), a in agg.items():
            if c == cfg and cams == "trachea":
                f.write("%d %.4f %.6f\n" % (n, sum(a["rays"]) / len(a["rays"]), 100.0 * a["wrong"] / a["pixels"]))
        f.write("\n\n")
PY
# Where recovery leaves pixels wrong: every such frame with its worst pixel, and the worst frames marked.
python3 - "$out" "$sizes" <<'PY' > "$out/wrong-pixels.tsv"
import json, os, sys
out, sizes = sys.argv[1], sys.argv[2].split()
groups = json.load(open(out + "/groups.json"))
for n in sizes:
    for g in range(len(groups)):
        for cfg in ("on-fill", "quarter-on-fill"):
            path = "%s/n%s/%d/%s/compare.json" % (out, n, g, cfg)
            if not os.path.exists(path):
                continue
            for f in json.load(open(path))["frames"]:
                if f.get("fail_pixels", 0) > 0:
                    x, y = f["max_error_pixel"]
                    err = f["max_error"]
                    print("\t".join(str(v) for v in (n, cfg, g, groups[g]["camera"], "%.0f" % groups[g]["threshold"],
                          f["frame"][2:6], f["fail_pixels"], f.get("nonfinite_mismatch_pixels", 0), x, y,
                          "%.3f" % err if err is not None else "no hit under EST")))
PY
{
  echo "| N | recovery over | camera group | threshold | frame | wrong pixels | of them with no hit under EST | worst pixel (x, y) | worst depth difference (mm) | marked |"
  echo "|---|---|---|---|---|---|---|---|---|---|"
  k=0
  sort -t$'\t' -k7,7nr "$out/wrong-pixels.tsv" | while IFS=$'\t' read -r n cfg g cam thr frame fail nonfinite x y err; do
    mark=""
    if ((k < 4)) && command -v oiiotool >/dev/null; then
      # The EST-off frame with the worst pixel boxed: the place recovery missed, in its surroundings.
      mark="wrong-n$n-$cfg-$g-$frame.png"
      oiiotool "$out/n$n/$g/off/f_$frame.png" --box:color=1,0,0 $((x - 6)),$((y - 6)),$((x + 6)),$((y + 6)) \
        -o "$out/$mark" 2>/dev/null || mark=""
    fi
    k=$((k + 1))
    over="half-cells, chosen per macro-cell"
    [[ $cfg == quarter-on-fill ]] && over="quarter-cells"
    echo "| $n | $over | ${cam%.json} $g | $thr | $frame | $fail | $nonfinite | ($x, $y) | $err | $mark |"
  done
} > "$out/wrong-pixels.md"
if command -v gnuplot >/dev/null; then
  gnuplot <<EOF2
set terminal pngcairo size 1100,450 font ",10"
set output "$out/est-stability.png"
set multiplot layout 1,2 title "EST on the chest-cta trachea path: cost and error by macro-cell size"
set xlabel "macro-cell size N"; set ylabel "local rays per pixel"; set key top left; set grid
plot "$out/chart.dat" index 0 using 1:2 with linespoints title "EST off", \\
     "" index 1 using 1:2 with linespoints title "EST, no recovery", \\
     "" index 2 using 1:2 with linespoints title "EST + recovery", \\
     "" index 3 using 1:2 with linespoints title "first-blank rule + recovery", \\
     "" index 4 using 1:2 with linespoints title "EST + recovery, quarter-cell footprint"
set ylabel "pixels wrong against EST off (%)"; set logscale y; set yrange [1e-5:*]
plot "$out/chart.dat" index 1 using 1:(\$3 > 0 ? \$3 : 1e-5) with linespoints title "EST, no recovery", \\
     "" index 2 using 1:(\$3 > 0 ? \$3 : 1e-5) with linespoints title "EST + recovery", \\
     "" index 3 using 1:(\$3 > 0 ? \$3 : 1e-5) with linespoints title "first-blank rule + recovery", \\
     "" index 4 using 1:(\$3 > 0 ? \$3 : 1e-5) with linespoints title "EST + recovery, quarter-cell footprint"
unset multiplot
EOF2
fi
cat "$out/est-stability.md"
echo; echo "Pixels recovery left wrong ($out/wrong-pixels.md):"; cat "$out/wrong-pixels.md"
