#!/usr/bin/env bash
# How the pipeline scales with the scan's size: chest-cta (2.5 M voxels) beside a clinical-size stand-in made from
# it (scripts/resample_scan.py, with 20 HU of noise: 0.5 mm isotropic, 66 M voxels; 512 x 512 x 306, 80 M voxels, the
# size of issue 40's targets; with --clinical also 512 x 512 x 600, 157 M voxels). Every step runs as its own process under /usr/bin/time: vesegment airway, markers (the 120
# hand-placed aorta markers, moved onto the finer grid), grow, merge, vebuild-octree, vepath, verender (40 frames of
# 512x512, 2 threads), and the whole of scripts/flythrough.sh (100 frames of 512x512 and the video, 2 threads). The
# peers in the same run on the same scans: VTK's flying edges (2 threads) and Embree (BVH build and 512x512 frames
# on the endoscopic camera, 2 threads) from /work/shared/peers/render, built here from its sources.
#
#   scripts/bench-scale.sh [--clinical] [--no-peers] [--samples N] [--repeats N] [--build DIR] [--work DIR]
#                          [--results DIR] [--peers DIR]
#
# --samples: flythrough.sh's rays a pixel (default adaptive, its own default; 4 takes about 2.7 times its render
# time on the demo path).
# --repeats: runs of each step but flythrough.sh (once), the median kept (default 3): a step of 50 ms on chest-cta is
# a few ticks of /usr/bin/time, and one run of it can be off by half.
#
# Writes RESULTS/bench-scale.md and RESULTS/bench-scale.json (default scripts/results): per scan and step the wall
# time, CPU time (user + sys), peak memory, time per voxel, and the ratio of time per voxel to chest-cta's; the
# peers' times; the machine and its load at the start and the end. Scans and outputs go to WORK (default
# /tmp/ve-bench-scale; the resampled scans are reused when present, about 3 GB in all). Needs /usr/bin/python3
# with numpy and nibabel (make deps); for the peers it installs libvtk9-dev and libembree-dev. Exit 1 when a
# step fails (its log is named).
set -euo pipefail
source "$(dirname "$0")/common.sh"  # here, build, results; usage, die, common_option, publish, stamp
work=${TMPDIR:-/tmp}/ve-bench-scale
peers=/work/shared/peers/render
clinical=0
with_peers=1
fly_samples=adaptive
repeats=3
while [[ $# -gt 0 ]]; do
  case $1 in
    --clinical) clinical=1 ;;
    --no-peers) with_peers=0 ;;
    --samples) fly_samples=$2; shift ;;
    --repeats) repeats=$2; shift ;;
    --work) work=$2; shift ;;
    --peers) peers=$2; shift ;;
    *) common_option "$@"; shift $((used - 1)) ;;
  esac
  shift
done
[[ $repeats =~ ^[1-9][0-9]*$ ]] || die 2 "--repeats wants a positive number, not '$repeats'"
bin=$build/bin
for t in vesegment vepath vebuild-octree verender; do
  [[ -x $bin/$t ]] || { echo "bench-scale.sh: $bin/$t missing (build first: make build)" >&2; exit 1; }
done
mkdir -p "$work" "$results"
work=$(cd "$work" && pwd)
raw=$work/raw.tsv
: >"$raw"
small=$here/testdata/chest-cta/ct.nii.gz
markers=$here/testdata/chest-cta/aorta-markers-hand.json
env_file=$work/env.txt
{
  echo "date: $(date -u '+%Y-%m-%d %H:%M UTC')"
  echo "commit: $(commit_id)"
  echo "machine: $(machine)"
  echo "load at start: $(cut -d' ' -f1-3 /proc/loadavg)"
  echo "flythrough samples: $fly_samples"
  echo "runs a step (the median kept; flythrough.sh once): $repeats"
} >"$env_file"
note() { printf '== %s\n' "$*" >&2; }

# The stand-ins, made here from the bundled scan (reused when already made).
scans=("chest-cta:$small")
make_scan() {  # name, resample_scan.py size options
  local name=$1 file=$work/$1.nii.gz
  shift
  if [[ ! -s $file ]]; then
    note "resampling chest-cta to $name"
    /usr/bin/python3 "$here/scripts/resample_scan.py" "$small" "$file.tmp.nii.gz" "$@" --noise-hu 20 --seed 1 >&2
    mv "$file.tmp.nii.gz" "$file"
  fi
  scans+=("$name:$file")
}
make_scan chest-0.5mm --spacing-mm 0.5
make_scan chest-512x512x306 --shape 512,512,306
(( clinical )) && make_scan chest-512x512x600 --shape 512,512,600

# One step as its own process, run --repeats times (flythrough.sh once): the line of the run with the median wall
# time into the raw table, or exit 1 naming the log.
step() {  # scan, step, voxels, command...
  local scan=$1 name=$2 voxels=$3
  shift 3
  local log=$work/$scan/$name.log runs=$repeats
  [[ $name == flythrough.sh ]] && runs=1
  note "$scan: $name"
  : >"$work/times.txt"
  for ((r = 0; r < runs; ++r)); do
    if ! /usr/bin/time -f '%e %U %S %M' -o "$work/time.txt" "$@" >"$log" 2>&1; then
      echo "bench-scale.sh: $scan: $name failed; see $log" >&2
      tail -3 "$log" >&2
      exit 1
    fi
    cat "$work/time.txt" >>"$work/times.txt"
  done
  read -r wall user sys rss_kb < <(sort -n -k1,1 "$work/times.txt" | sed -n "$(( (runs + 1) / 2 ))p")
  printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$scan" "$name" "$voxels" "$wall" "$user" "$sys" "$rss_kb" >>"$raw"
}

for entry in "${scans[@]}"; do
  scan=${entry%%:*} ct=${entry#*:}
  out=$work/$scan
  rm -rf "$out"
  mkdir -p "$out"
  read -r voxels scaled_markers < <(/usr/bin/python3 - "$ct" "$small" "$markers" "$out/markers.json" <<'PY'
import json, sys
import nibabel as nib
ct, small, markers, out = sys.argv[1:]
shape, old = nib.load(ct).shape, nib.load(small).shape
# resample_scan.py keeps the first and last voxel centres, so an index moves by (new - 1) / (old - 1) on each axis.
f = [(n - 1) / (o - 1) for n, o in zip(shape, old)]
m = json.load(open(markers))
for p in m["markers"]:
    p["point"] = [round(v * s, 3) for v, s in zip(p["point"], f)]
json.dump(m, open(out, "w"))
print(shape[0] * shape[1] * shape[2], out)
PY
)
  step "$scan" airway "$voxels" "$bin/vesegment" airway --input "$ct" --output "$out/airway.nrrd" --report "$out/airway.json"
  step "$scan" markers "$voxels" "$bin/vesegment" markers --input "$ct" --markers "$scaled_markers" --keep 1 \
    --output "$out/aorta.nrrd"
  step "$scan" grow "$voxels" "$bin/vesegment" grow --input "$ct" --start 300 --stop 150 --step 10 --objects 3 \
    --connectivity 26 --output "$out/grow.nrrd" --report "$out/grow.json"
  step "$scan" merge "$voxels" "$bin/vesegment" merge "$out/aorta.nrrd:1" "$out/grow.nrrd" "$out/airway.nrrd" \
    --output "$out/merged.nrrd"
  # The fly-through's scene as vesegment scene makes it (its objects, levels and cues), not one written here.
  step "$scan" scene "$voxels" "$bin/vesegment" scene --input "$ct" --airway "$out/airway.nrrd" --output-dir "$out/scene"
  fields=()
  [[ -f $out/scene/fields.json ]] && fields=(--fields "$out/scene/fields.json")
  step "$scan" vebuild-octree "$voxels" "$bin/vebuild-octree" --volume "$ct" --labels "$out/scene/scene-labels.nrrd" \
    "${fields[@]}" --macro-cell 4 --output "$out/scene.veoct"
  step "$scan" vepath "$voxels" "$bin/vepath" --airway "$out/airway.nrrd" --to end --frames 40 --output "$out/path.json"
  step "$scan" verender "$voxels" "$bin/verender" --volume "$ct" --labels "$out/scene/scene-labels.nrrd" --octree "$out/scene.veoct" \
    --scene "$out/scene/both.json" --camera "$out/path.json" --size 512x512 --threads 2 \
    --output "$out/frames/frame_%04d.png" --stats "$out/stats.json"
  step "$scan" flythrough.sh "$voxels" "$here/scripts/flythrough.sh" --ct "$ct" --frames 100 --size 512x512 \
    --threads 2 --samples "$fly_samples" --build "$build" --output "$out/flythrough"
  /usr/bin/python3 -c 'import json, sys; s = json.load(open(sys.argv[1]))["summary"]; print(s["time_ms"]["median"])' \
    "$out/stats.json" >"$out/frame_ms.txt"
done

peer_raw=$work/peers.tsv
: >"$peer_raw"
if (( with_peers )); then
  if [[ ! -f $peers/CMakeLists.txt ]]; then
    echo "bench-scale.sh: $peers: no peer sources; --no-peers to skip them" >&2
    exit 1
  fi
  # The peers' own Debian packages (their README), installed when missing as for `make deps`.
  "$here/scripts/install-deps.sh" libvtk9-dev libembree-dev libpng-dev zlib1g-dev
  note "building the peers from $peers"
  if ! { cmake -S "$peers" -B "$work/peer-build" -DCMAKE_BUILD_TYPE=Release && cmake --build "$work/peer-build" -j 2; } \
       >"$work/peer-build.log" 2>&1; then
    echo "bench-scale.sh: the peers do not build (libvtk9-dev, libembree-dev?); see $work/peer-build.log" >&2
    exit 1
  fi
  for entry in "${scans[@]}"; do
    scan=${entry%%:*} ct=${entry#*:}
    note "$scan: peers"
    # The peers' cameras are in mm = index x spacing, the same place on every resampling of chest-cta.
    "$work/peer-build/vtk_bench" extract "$ct" "$scan" -500 --threads 2 --reps 3 --mc-reps 0 \
      --mesh-out "$work/$scan/peer.mesh" 2>"$work/$scan/peer-extract.log" | grep '^RESULT' >>"$peer_raw"
    "$work/peer-build/embree_bench" "$work/$scan/peer.mesh" "$scan" -500 --cams "$peers/cameras/chest-cta-endo.json" \
      --threads 2 --frames 10 --warmup 3 --builds 3 --out "$work/$scan" 2>"$work/$scan/peer-embree.log" |
      grep '^RESULT' >>"$peer_raw"
    rm -f "$work/$scan/peer.mesh"
  done
fi
echo "load at end: $(cut -d' ' -f1-3 /proc/loadavg)" >>"$env_file"

/usr/bin/python3 - "$raw" "$peer_raw" "$env_file" "$work" "$results" <<'PY'
import json, os, sys
raw, peer_raw, env_file, work, results = sys.argv[1:]
env = dict(l.rstrip("\n").split(": ", 1) for l in open(env_file) if ": " in l)
rows = []
for line in open(raw):
    scan, step, voxels, wall, user, sys_, rss = line.rstrip("\n").split("\t")
    voxels, wall, cpu = int(voxels), float(wall), float(user) + float(sys_)
    rows.append({"scan": scan, "step": step, "voxels": voxels, "wall_s": wall, "cpu_s": round(cpu, 2),
                 "peak_mib": round(int(rss) / 1024, 1), "wall_ns_per_voxel": round(wall / voxels * 1e9, 2),
                 "cpu_ns_per_voxel": round(cpu / voxels * 1e9, 2)})
base = {r["step"]: r for r in rows if r["scan"] == "chest-cta"}
for r in rows:
    b = base.get(r["step"])
    r["ratio_per_voxel_to_chest_cta"] = round(r["wall_ns_per_voxel"] / b["wall_ns_per_voxel"], 2) if b and b["wall_s"] > 0 else None
    r["cpu_ratio_per_voxel_to_chest_cta"] = round(r["cpu_ns_per_voxel"] / b["cpu_ns_per_voxel"], 2) if b and b["cpu_s"] > 0 else None
frame_ms = {}
for scan in {r["scan"] for r in rows}:
    try:
        frame_ms[scan] = float(open(os.path.join(work, scan, "frame_ms.txt")).read())
    except (OSError, ValueError):
        pass
peers = []
for line in open(peer_raw):
    fields = dict(f.split("=", 1) for f in line.rstrip("\n").split("\t")[1:] if "=" in f)
    peers.append(fields)
json.dump({"env": env, "steps": rows, "verender_median_frame_ms": frame_ms, "peers": peers},
          open(os.path.join(results, "bench-scale.json"), "w"), indent=1)
md = ["# Scaling of the pipeline with the scan's size (scripts/bench-scale.sh)", ""]
md += ["%s: %s  " % (k, v) for k, v in env.items()]
md += ["", "Each step is one process (/usr/bin/time), the run with the median wall time of its runs: wall and CPU (user + sys) time, peak memory; time per voxel; its "
       "ratio to chest-cta's (the target: at most 1.3). verender renders 40 frames of 512x512 with 2 threads; "
       "flythrough.sh is the whole fly-through (its own airway, path, growing and octree, 100 frames of 512x512 with "
       "%s samples a pixel and 2 threads, contact sheet, video). Wall times count the machine's other load; CPU "
       "times much less so." % env.get("flythrough samples", "adaptive"), "",
       "| scan | voxels | step | wall s | CPU s | peak MiB | wall ns/voxel | ratio | CPU ratio |", "|---|---|---|---|---|---|---|---|---|"]
fmt = lambda v: "" if v is None else str(v)
for r in rows:
    md.append("| %s | %.1f M | %s | %.2f | %.2f | %.0f | %.2f | %s | %s |" % (
        r["scan"], r["voxels"] / 1e6, r["step"], r["wall_s"], r["cpu_s"], r["peak_mib"], r["wall_ns_per_voxel"],
        fmt(r["ratio_per_voxel_to_chest_cta"]), fmt(r["cpu_ratio_per_voxel_to_chest_cta"])))
md += ["", "verender's median time a frame (its --stats, render only): " +
       ", ".join("%s %.1f ms" % (s, v) for s, v in sorted(frame_ms.items())), ""]
if peers:
    md += ["Peers in the same run (/work/shared/peers/render, threshold -500, 2 threads):", "",
           "| peer | scan | extraction ms | BVH build ms | frame ms (endoscopic camera) | triangles | peak MiB |",
           "|---|---|---|---|---|---|---|"]
    for p in peers:
        md.append("| %s | %s | %s | %s | %s | %s | %s |" % (p.get("peer"), p.get("data"), p.get("extract_ms_med", ""),
                  p.get("bvh_total_ms_med", ""), p.get("frame_ms_med", ""), p.get("triangles", ""), p.get("peak_rss_mib", "")))
open(os.path.join(results, "bench-scale.md"), "w").write("\n".join(md) + "\n")
print("\n".join(md))
PY
