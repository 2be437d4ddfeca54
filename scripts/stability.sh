#!/usr/bin/env bash
# Where the methods break, as one report: the EST sweep (scripts/est-stability.sh: macro-cell sizes, EST with and
# without hole recovery, the paper's first-blank rule, the trachea path and random cameras) and the segmentation
# perturbation sweep (scripts/segmentation-stability.sh: markers moved up to 2 voxels, noise, and the known failure
# modes of threshold flooding, the plain watershed and a tumour on the heart wall).
#
#   scripts/stability.sh [--build DIR] [--output DIR] [--sizes "2 4 8 16"] [--cameras N] [--trials N] [--report-only]
#
# --report-only writes the report from OUTPUT/est and OUTPUT/segmentation as they are (after running the two
# scripts by hand, e.g. side by side).
# Outputs: OUTPUT/report.md linking OUTPUT/est/est-stability.png and OUTPUT/segmentation/stability.png, with both
# tables (default out/stability). Each part can be rerun alone with its own script.
set -euo pipefail
source "$(dirname "$0")/common.sh"  # here, build, results; usage, die, common_option, publish, stamp
out=$here/out/stability
sizes="2 4 8 16"
cameras=200
trials=3
report_only=0
while [[ $# -gt 0 ]]; do
  case $1 in
    --output) out=$2; shift ;;
    --sizes) sizes=$2; shift ;;
    --cameras) cameras=$2; shift ;;
    --trials) trials=$2; shift ;;
    --report-only) report_only=1 ;;
    *) common_option "$@"; shift $((used - 1)) ;;
  esac
  shift
done
mkdir -p "$out"
out=$(cd "$out" && pwd)
if [[ $report_only == 0 ]]; then
  "$here/scripts/est-stability.sh" --build "$build" --output "$out/est" --sizes "$sizes" --cameras "$cameras" > /dev/null
  (cd "$here" && scripts/segmentation-stability.sh --build "$build" --output "$out/segmentation" --trials "$trials")
fi
{
  echo "# Stability report, $(date -u +%Y-%m-%d), $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(nproc) cores"
  echo
  echo "## Early scan line termination (scripts/est-stability.sh)"
  echo
  echo "Wrong pixels: depth differs by more than 1e-4 mm from the same octree rendered with EST off."
  echo
  echo "![EST against macro-cell size](est/est-stability.png)"
  echo
  cat "$out/est/est-stability.md"
  echo
  echo "## Segmentation under perturbation (scripts/segmentation-stability.sh)"
  echo
  echo "![Dice against marker shift and noise](segmentation/stability.png)"
  echo
  echo '```'
  cat "$out/segmentation/stability.tsv"
  echo '```'
  echo
  echo "Known failure modes:"
  echo
  echo '```'
  cat "$out/segmentation/failure-modes.tsv"
  echo '```'
} > "$out/report.md"
echo "wrote $out/report.md" >&2
# In scripts/results the pictures sit beside the report, under their own names.
sed -e 's|(est/est-stability.png)|(est-stability.png)|' -e 's|(segmentation/stability.png)|(segmentation-stability.png)|' \
  "$out/report.md" > "$out/report-published.md"
publish "$out/report-published.md" stability-report.md
if [[ -f "$out/est/est-stability.png" ]]; then publish "$out/est/est-stability.png"; fi
if [[ -f "$out/segmentation/stability.png" ]]; then publish "$out/segmentation/stability.png" segmentation-stability.png; fi
