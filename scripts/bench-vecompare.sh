#!/usr/bin/env bash
# Whole-process time of vecompare against OpenImageIO's idiff on generated image pairs: 512x512 and
# 4096x4096, 8-bit RGB PNG and half-float RGB EXR. Runs alternate between the two tools so that a change in
# machine load hits both alike; prints the median wall time and the median CPU time (user + system) of each and
# the ratios vecompare / idiff (below 1: faster). CPU time is the steadier figure on a shared machine; at
# 512x512 both tools spend most of it loading the same ~260 shared libraries that OpenImageIO links.
#
#   scripts/bench-vecompare.sh [--build DIR] [--runs N] [--sizes "512 4096"] [--keep DIR]
set -euo pipefail

build=build
runs=11
sizes="512 4096"
keep=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    --build) build="$2"; shift 2 ;;
    --runs) runs="$2"; shift 2 ;;
    --sizes) sizes="$2"; shift 2 ;;
    --keep) keep="$2"; shift 2 ;;
    -h|--help) sed -n '2,6p' "$0"; exit 0 ;;
    *) echo "bench-vecompare: unknown argument $1" >&2; exit 2 ;;
  esac
done

vecompare="$build/bin/vecompare"
[[ -x "$vecompare" ]] || { echo "bench-vecompare: $vecompare not built (cmake --build $build --target vecompare)" >&2; exit 1; }
for tool in idiff oiiotool; do
  command -v "$tool" >/dev/null || { echo "bench-vecompare: $tool missing (make deps installs openimageio-tools)" >&2; exit 1; }
done

if [[ -n "$keep" ]]; then
  work="$keep"
  mkdir -p "$work"
else
  work=$(mktemp -d)
  trap 'rm -rf "$work"' EXIT
fi

# A smooth picture with render-like grain, and the same picture with a little more noise: most pixels differ
# slightly, as two renders of one frame do.
make_pair() {  # size ext format
  local s=$1 ext=$2 fmt=$3
  local a="$work/a_${s}.$ext" b="$work/b_${s}.$ext"
  [[ -f "$a" && -f "$b" ]] && return
  oiiotool --pattern fill:topleft=0.1,0.2,0.3:topright=0.9,0.5,0.1:bottomleft=0.2,0.8,0.6:bottomright=0.7,0.3,0.9 \
      "${s}x${s}" 3 --pattern noise:type=gaussian:mean=0:stddev=0.02:seed=1 "${s}x${s}" 3 --add \
      -d "$fmt" -o "$a"
  oiiotool "$a" --pattern noise:type=uniform:min=-0.006:max=0.006:seed=2 "${s}x${s}" 3 --add -d "$fmt" -o "$b"
}

now_ms() { date +%s%3N; }

# Runs a command quietly; sets rc and cpu_ms (user + system of the command, from bash's own timer).
timed() {
  local TIMEFORMAT='%3U %3S' out
  set +e
  out=$( { time "$@" >/dev/null 2>&1; } 2>&1 )
  rc=$?
  set -e
  # `time` reports the command's status through the group; the last line is the timing.
  out=${out##*$'\n'}
  cpu_ms=$(awk -v u="${out% *}" -v s="${out#* }" 'BEGIN { printf "%d", (u + s) * 1000 }')
}

median() { sort -n | awk '{ v[NR] = $1 } END { if (NR % 2) print v[(NR + 1) / 2]; else print (v[NR / 2] + v[NR / 2 + 1]) / 2 }'; }

printf '%-18s %10s %14s %6s %13s %17s %6s\n' "pair" "idiff (s)" "vecompare (s)" "ratio" "idiff cpu (s)" "vecompare cpu (s)" "ratio"
for s in $sizes; do
  for kind in png:uint8 exr:half; do
    ext=${kind%%:*}
    fmt=${kind##*:}
    make_pair "$s" "$ext" "$fmt"
    a="$work/a_${s}.$ext"
    b="$work/b_${s}.$ext"
    t_idiff=()
    t_ve=()
    c_idiff=()
    c_ve=()
    for ((i = 0; i < runs; i++)); do
      t0=$(now_ms)
      timed idiff -q "$a" "$b"
      rc_idiff=$rc
      c_idiff+=("$cpu_ms")
      t1=$(now_ms)
      timed "$vecompare" -q "$a" "$b"
      rc_ve=$rc
      c_ve+=("$cpu_ms")
      t2=$(now_ms)
      if [[ $rc_idiff -ne $rc_ve ]]; then
        echo "bench-vecompare: exit codes differ on $a $b: idiff $rc_idiff, vecompare $rc_ve" >&2
        exit 1
      fi
      t_idiff+=($((t1 - t0)))
      t_ve+=($((t2 - t1)))
    done
    m_idiff=$(printf '%s\n' "${t_idiff[@]}" | median)
    m_ve=$(printf '%s\n' "${t_ve[@]}" | median)
    mc_idiff=$(printf '%s\n' "${c_idiff[@]}" | median)
    mc_ve=$(printf '%s\n' "${c_ve[@]}" | median)
    awk -v name="${s}x${s} $ext" -v i="$m_idiff" -v v="$m_ve" -v ci="$mc_idiff" -v cv="$mc_ve" \
      'BEGIN { printf "%-18s %10.3f %14.3f %6.2f %13.3f %17.3f %6.2f\n", name, i / 1000, v / 1000, v / i, ci / 1000, cv / 1000, cv / ci }'
  done
done
echo "(median of $runs runs each; $(nproc) cores, load average $(cut -d' ' -f1-3 /proc/loadavg))"
