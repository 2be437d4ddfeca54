#!/usr/bin/env bash
#SBATCH --job-name=ve-flythrough
#SBATCH --array=0-7
#SBATCH --cpus-per-task=4
#SBATCH --mem=2G
#SBATCH --time=00:30:00
#SBATCH --output=ve-flythrough-%A_%a.out
# A fly-through's frames spread over a Slurm job array: each array task renders one shard (verender --shard I/N),
# then one merge step merges the shards' stats (verender merge-stats) and makes the contact sheet and the video.
# Frames, depth and id images come out byte-identical to one verender run over the same frames.
#
#   scripts/prepare-scene.sh SCAN SCENE 400                       # once: airway, path, objects, octree (or sbatch it)
#   jid=$(sbatch --parsable --array=0-15 scripts/flythrough.sbatch SCENE)
#   sbatch --dependency=afterok:$jid scripts/flythrough.sbatch --merge SCENE
#
#   scripts/flythrough.sbatch [--merge] [--build DIR] [--size WxH] [--samples S] [--threads T] [--frames A-B] SCENE
#                             [-- more verender options, e.g. --depth SCENE/depth/depth_%04d.exr]
#
# SCENE: what prepare-scene.sh wrote (ct*, scene-labels.nrrd if any, scene.veoct, both.json, path.json); it must be on
# a file system every node sees. Outputs: SCENE/frames/frame_NNNN.png, SCENE/shards/stats_I.json, and from the merge
# step SCENE/stats.json, SCENE/contact-sheet.png, SCENE/flythrough.mp4. Defaults: 512x512, 4 samples, threads from
# --cpus-per-task. The shard is SLURM_ARRAY_TASK_ID - SLURM_ARRAY_TASK_MIN of SLURM_ARRAY_TASK_COUNT, so any --array
# range works; the same --frames and verender options must go to every task. sbatch runs a copy of this script, so
# submit from the checkout's root (or set VE_HOME to it). Without Slurm, the body runs by hand with those variables
# set (tools/verender_shard_test.cpp does). Exit codes: verender's and merge-stats' (0 ok, 1 bad input, 2 usage).
set -euo pipefail
if [[ -n ${VE_HOME:-} ]]; then here=$VE_HOME
elif [[ -n ${SLURM_JOB_ID:-} && -n ${SLURM_SUBMIT_DIR:-} ]]; then here=$SLURM_SUBMIT_DIR
else here=$(cd "$(dirname "$0")/.." && pwd)
fi
build=$here/build
merge=0
size=512x512
samples=4
threads=${SLURM_CPUS_PER_TASK:-0}
frames=
scene=
extra=()
while [[ $# -gt 0 ]]; do
  case $1 in
    --merge) merge=1 ;;
    --build) build=$2; shift ;;
    --size) size=$2; shift ;;
    --samples) samples=$2; shift ;;
    --threads) threads=$2; shift ;;
    --frames) frames=$2; shift ;;
    --) shift; extra=("$@"); break ;;
    -h|--help) sed -n '9,26p' "$0"; exit 0 ;;
    -*) echo "flythrough.sbatch: unknown option $1 (see --help)" >&2; exit 2 ;;
    *) scene=$1 ;;
  esac
  shift
done
[[ -n $scene ]] || { echo "flythrough.sbatch: give the SCENE folder prepare-scene.sh wrote (see --help)" >&2; exit 2; }
[[ -f $scene/scene.veoct && -f $scene/path.json ]] ||
  { echo "flythrough.sbatch: $scene: no scene.veoct and path.json (run scripts/prepare-scene.sh first)" >&2; exit 1; }
bin=$build/bin

if (( merge )); then
  shopt -s nullglob
  shards=("$scene"/shards/stats_*.json)
  (( ${#shards[@]} > 0 )) || { echo "flythrough.sbatch: $scene/shards: no stats_*.json (did the array run?)" >&2; exit 1; }
  "$bin/verender" merge-stats --output "$scene/stats.json" "${shards[@]}"
  "$here/scripts/frames-to-video.sh" "$scene"
  echo "merged ${#shards[@]} shards in $scene" >&2
  exit 0
fi

: "${SLURM_ARRAY_TASK_ID:?not an array task: submit with sbatch --array, or use --merge}"
count=${SLURM_ARRAY_TASK_COUNT:?SLURM_ARRAY_TASK_COUNT unset}
shard=$(( SLURM_ARRAY_TASK_ID - ${SLURM_ARRAY_TASK_MIN:-0} ))
scan=$(ls -d "$scene"/ct* | head -1)
labels=()
[[ -f $scene/scene-labels.nrrd ]] && labels=(--labels "$scene/scene-labels.nrrd")
range=()
[[ -n $frames ]] && range=(--frames "$frames")
"$bin/verender" --volume "$scan" "${labels[@]}" --octree "$scene/scene.veoct" --scene "$scene/both.json" \
  --camera "$scene/path.json" --size "$size" --threads "$threads" --samples "$samples" "${range[@]}" \
  --shard "$shard/$count" --output "$scene/frames/frame_%04d.png" --stats "$scene/shards/stats_$shard.json" \
  "${extra[@]}"
