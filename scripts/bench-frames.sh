#!/usr/bin/env bash
# Whole-frame benchmark: 512x512 frames along the trachea fly-throughs of chest-cta and lidc-chest, for the paper's
# three scenes, cell against conventional casting, 1 and 2 threads; median, min and max frame time and local rays per
# pixel; the anti-aliasing's cost, --samples adaptive and 4 beside one ray a pixel, with the adaptive frames' error
# against the full samples. With --peers, the peers of ../shared/peers/render run in the same session (about 4 minutes) and their
# frame times for the same endoscopic cameras, and the cost of a threshold change, are printed beside ours.
#
#   scripts/bench-frames.sh [--build DIR] [--output DIR] [--frames N] [--peers]
#
# Outputs: OUTPUT/bench-frames.csv and OUTPUT/bench-frames.md (default out/bench-frames). The machine has 2 noisy
# cores: compare the ratios within one run, and cpu_ms (CPU time of the render threads) beside the wall time.
set -euo pipefail
source "$(dirname "$0")/common.sh"  # here, build, results; usage, die, common_option, publish, stamp
out=$here/out/bench-frames
frames=50
peers=0
while [[ $# -gt 0 ]]; do
  case $1 in
    --output) out=$2; shift ;;
    --frames) frames=$2; shift ;;
    --peers) peers=1 ;;
    *) common_option "$@"; shift $((used - 1)) ;;
  esac
  shift
done
bin=$build/bin
mkdir -p "$out"
rows=()
for data in chest-cta lidc; do
  dir=$out/$data
  [[ -f $dir/scene.veoct && -f $dir/path.json ]] || "$here/scripts/prepare-scene.sh" "$data" "$dir" "$frames" "$build"
  ct=$(ls "$dir"/ct.* | head -1)
  python3 "$here/scripts/peer_camera.py" "$here/scripts/cameras/$data-endo.json" \
    "$( [[ $data == lidc ]] && echo 1.40625,1.40625,2.5 || echo 1.5,1.5,1.5 )" "$dir/peer-endo.json" 10 0
  for scene in surface background both; do
    for method in cell conventional; do
      for threads in 1 2; do
        label=$data/$scene/$method/$threads
        echo "== $label" >&2
        "$bin/verender" --volume "$ct" --labels "$dir/scene-labels.nrrd" --octree "$dir/scene.veoct" --scene "$dir/$scene.json" \
          --camera "$dir/path.json" --size 512x512 --method "$method" --threads "$threads" \
          --output "$dir/frames/$scene-$method-$threads-%04d.png" --stats "$dir/stats-$scene-$method-$threads.json"
        rows+=("$label=$dir/stats-$scene-$method-$threads.json")
      done
    done
    label=$data/$scene/cell+est/2
    "$bin/verender" --volume "$ct" --labels "$dir/scene-labels.nrrd" --octree "$dir/scene.veoct" --scene "$dir/$scene.json" \
      --camera "$dir/path.json" --size 512x512 --threads 2 --est on --hole-fill on \
      --output "$dir/frames/$scene-est-%04d.png" --stats "$dir/stats-$scene-est.json"
    rows+=("$label=$dir/stats-$scene-est.json")
  done
  # Anti-aliasing (issue 40): --samples adaptive and its reference, the full --samples 4, beside one ray a pixel (the
  # cell/2 rows above), 2 threads; vecompare counts the adaptive frames' pixels more than 2/255 and 16/255 off the
  # full ones (the thresholds half a level above, as vecompare compares in float; a failing pixel is not also counted
  # as warning, as in idiff).
  for scene in background both; do
    for samples in 4 adaptive; do
      "$bin/verender" --volume "$ct" --labels "$dir/scene-labels.nrrd" --octree "$dir/scene.veoct" --scene "$dir/$scene.json" \
        --camera "$dir/path.json" --size 512x512 --threads 2 --samples "$samples" \
        --output "$dir/frames/$scene-samples-$samples-%04d.png" --stats "$dir/stats-$scene-samples-$samples.json"
      rows+=("$data/$scene/cell-samples-$samples/2=$dir/stats-$scene-samples-$samples.json")
    done
    "$bin/vecompare" "$dir/frames/$scene-samples-adaptive-%04d.png" "$dir/frames/$scene-samples-4-%04d.png" -q --no-ssim \
      --warn "$(awk 'BEGIN { print 2.5 / 255 }')" --fail "$(awk 'BEGIN { print 16.5 / 255 }')" --failpercent 100 \
      --json "$dir/adaptive-against-4-$scene.json" || true
    jq -r -s --arg name "$data/$scene" '(.[0].summary.cpu_ms.median) as $one | (.[1].summary.cpu_ms.median) as $adaptive
      | (.[2].summary.cpu_ms.median) as $full | ([.[1].frames[].sampled_pixels] | add / length / (512 * 512) * 100) as $sampled
      | (.[3].frames | map(.fail_pixels) | add) as $fail | (.[3].frames | map(.warn_pixels) | add + $fail) as $warn
      | (.[3].frames | map(.width * .height) | add) as $pixels | (.[3].frames | map(.max_error) | max * 255 | round) as $worst
      | "| \($name) | \($one * 100 | round / 100) | \($adaptive * 100 | round / 100) (\($adaptive / $one * 100 | round / 100)) | \($full * 100 | round / 100) (\($full / $one * 100 | round / 100)) | \($sampled * 100 | round / 100) | \(100 - $warn / $pixels * 100 | . * 1000 | round / 1000) | \($fail) | \($worst) |"' \
      "$dir/stats-$scene-cell-2.json" "$dir/stats-$scene-samples-adaptive.json" "$dir/stats-$scene-samples-4.json" \
      "$dir/adaptive-against-4-$scene.json" >> "$out/anti-aliasing.txt"
  done
  # The wall-over-objects scene as it was before the composite view's cues (the wall at a constant 0.35), beside
  # both.json's: what view-dependent opacity, depth cueing and the behind-wall tint cost (lib/render/README.md).
  python3 - "$dir/both.json" "$dir/both-constant.json" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
s["surfaces"][0]["opacity"] = 0.35
for k in ("depth_cue", "behind_wall_tint"):
    s.pop(k, None)
json.dump(s, open(sys.argv[2], "w"))
PY
  for threads in 1 2; do
    "$bin/verender" --volume "$ct" --labels "$dir/scene-labels.nrrd" --octree "$dir/scene.veoct" --scene "$dir/both-constant.json" \
      --camera "$dir/path.json" --size 512x512 --threads "$threads" --output "$dir/frames/both-constant-$threads-%04d.png" \
      --stats "$dir/stats-both-constant-$threads.json"
    rows+=("$data/both-constant-0.35/cell/$threads=$dir/stats-both-constant-$threads.json")
  done
  # The peers' endoscopic camera, surface only, for the side-by-side with Embree.
  for threads in 1 2; do
    "$bin/verender" --volume "$ct" --labels "$dir/scene-labels.nrrd" --octree "$dir/scene.veoct" --scene "$dir/surface.json" \
      --camera "$dir/peer-endo.json" --size 512x512 --threads "$threads" --output "$dir/frames/peer-endo-%04d.png" \
      --depth "$dir/frames/peer-endo-%04d.exr" --stats "$dir/stats-peer-endo-$threads.json"
    rows+=("$data/peer-endo-camera/cell/$threads=$dir/stats-peer-endo-$threads.json")
  done
  # A threshold change: the same octree, a new threshold, one frame; the first frame pays for refilling the caches.
  python3 - "$dir/surface.json" "$dir/surface-shifted.json" <<'PY'
import json, sys
s = json.load(open(sys.argv[1])); s["surfaces"][0]["threshold"] += 50
json.dump(s, open(sys.argv[2], "w"))
PY
  start=$(date +%s%N)
  "$bin/verender" --volume "$ct" --labels "$dir/scene-labels.nrrd" --octree "$dir/scene.veoct" --scene "$dir/surface-shifted.json" \
    --camera "$dir/peer-endo.json" --frames 0 --size 512x512 --threads 2 --output "$dir/frames/shifted.png" \
    --stats "$dir/stats-shifted.json"
  end=$(date +%s%N)
  echo "$data threshold change: whole process (load, octree check, first frame) $(( (end - start) / 1000000 )) ms" \
    >> "$out/threshold-change.txt"
  rows+=("$data/threshold-change-first-frame/cell/2=$dir/stats-shifted.json")
done
python3 "$here/scripts/summarize_stats.py" "${rows[@]}" > "$out/bench-frames.csv"
{
  echo "# Whole-frame benchmark, $(date -u +%Y-%m-%d), $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(nproc) cores"
  echo
  echo "Load at the end: $(cut -d' ' -f1-3 /proc/loadavg). 512x512, $frames frames per sequence. Times in ms."
  echo
  echo "| data / scene / method / threads | frames | median | min | max | cpu median | local rays per pixel |"
  echo "|---|---|---|---|---|---|---|"
  tail -n +2 "$out/bench-frames.csv" | while IFS=, read -r l f med mn mx mean cpu rays holes; do
    echo "| $l | $f | $med | $mn | $mx | $cpu | $rays |"
  done
  echo
  echo "Anti-aliasing, 2 threads: CPU time a frame (median, ms; in brackets the times one ray a pixel's), the pixels"
  echo "adaptive samples cast the 4 rays for, and the adaptive frames against the full --samples 4 (vecompare):"
  echo
  echo "| data / scene | one ray | adaptive | 4 samples | pixels sampled % | within 2/255 % | pixels > 16/255 | worst /255 |"
  echo "|---|---|---|---|---|---|---|---|"
  cat "$out/anti-aliasing.txt"
  echo
  cat "$out/threshold-change.txt"
} > "$out/bench-frames.md"
rm -f "$out/threshold-change.txt" "$out/anti-aliasing.txt"

if [[ $peers == 1 ]]; then
  # A writable copy; its camera finder looks for the scans in ../../data, which the bundled testdata provides.
  work=$(mktemp -d)
  mkdir -p "$work/peers"
  cp -r "$here/../shared/peers/render" "$work/peers/render"
  chmod -R u+w "$work/peers/render"
  ln -s "$here/testdata" "$work/data"
  (cd "$work/peers/render" && BUILD="$work/build" WORK="$work/work" CTA="$here/testdata/chest-cta/ct.nii.gz" LIDC="$here/testdata/lidc-chest/ct.nrrd" ./run.sh) \
    > "$out/peers.log" 2>&1 || echo "peers run failed, see $out/peers.log" >&2
  cp "$work/peers/render/results/raw.tsv" "$out/peers-raw.tsv" 2>/dev/null || true
  python3 - "$out/peers-raw.tsv" >> "$out/bench-frames.md" <<'PY'
import sys
rows = [dict(kv.split("=", 1) for kv in line.rstrip("\n").split("\t")) for line in open(sys.argv[1]) if line.strip()]
print("\n## Peers in the same session (../shared/peers/render)\n")
print("| peer | data | thr | camera | threads | frame ms median | extraction ms | BVH ms |")
print("|---|---|---|---|---|---|---|---|")
fe = {(r["data"], r["thr"], r["threads"]): r.get("extract_ms_med", "") for r in rows if r["peer"] == "vtk-flyingedges3d"}
for r in rows:
    if r["peer"].startswith("embree") and r.get("camera", "").endswith("endo"):
        print("| %s | %s | %s | %s | %s | %s | %s | %s |" % (r["peer"], r["data"], r["thr"], r["camera"], r["threads"],
              r.get("frame_ms_med"), fe.get((r["data"], r["thr"], r["threads"]), ""), r.get("bvh_total_ms_med")))
PY
  rm -rf "$work"
fi
publish "$out/bench-frames.md"
cat "$out/bench-frames.md"
