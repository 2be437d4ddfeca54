#!/usr/bin/env bash
# Runs every libFuzzer target in DIR for SECONDS each, starting from its seed corpus CORPUS/<target>/, and fails if
# any target finds a crash, a leak, a timeout or runs out of memory.
#   scripts/run-fuzzers.sh DIR CORPUS SECONDS [TARGET...]
# The fuzzers grow their corpus as they go; they work on a copy in a temporary folder (seeds plus the committed
# grown corpus CORPUS/corpus/<target>.tar.gz) so that the committed files stay small. Findings are kept in
# $FUZZ_ARTIFACTS (default DIR/../fuzz-artifacts), one folder per target, to be reproduced with `DIR/TARGET FILE`.
# With FUZZ_KEEP_CORPUS=FOLDER the grown corpus of each target is copied to FOLDER/<target>/ before the temporary
# folder goes, to pick new seeds from.
set -euo pipefail

if [[ $# -lt 3 ]]; then
  echo "usage: $0 FUZZER_DIR CORPUS_DIR SECONDS [TARGET...]" >&2
  exit 2
fi
dir=$1 corpus=$2 seconds=$3
shift 3
[[ -d "$dir" ]] || { echo "$0: $dir: no such folder (build with VE_FUZZ=ON first)" >&2; exit 2; }
[[ "$seconds" =~ ^[0-9]+$ && "$seconds" -gt 0 ]] || { echo "$0: SECONDS must be a positive integer" >&2; exit 2; }
artifacts=${FUZZ_ARTIFACTS:-$dir/../fuzz-artifacts}

if [[ $# -gt 0 ]]; then
  targets=("$@")
else
  targets=()
  for exe in "$dir"/*_fuzz; do
    [[ -x "$exe" && -f "$exe" ]] && targets+=("$(basename "$exe")")
  done
fi
[[ ${#targets[@]} -gt 0 ]] || { echo "$0: no *_fuzz executables in $dir" >&2; exit 2; }

work=$(mktemp -d "${TMPDIR:-/tmp}/ve-fuzz-run.XXXXXX")
trap 'rm -rf "$work"' EXIT

# UBSan findings count as crashes; leaks are reported by ASan at the end of each input's run.
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1}
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1}

failed=()
for t in "${targets[@]}"; do
  exe="$dir/$t"
  [[ -x "$exe" ]] || { echo "$0: $exe: not built" >&2; failed+=("$t (not built)"); continue; }
  mkdir -p "$work/$t" "$artifacts/$t"
  if [[ -d "$corpus/$t" ]]; then
    cp -R "$corpus/$t/." "$work/$t/"
  else
    echo "$t: no seed corpus in $corpus/$t, starting empty" >&2
  fi
  # The corpus earlier sessions grew, minimized with -merge=1: one archive a target, so that it starts where they
  # stopped instead of from the seeds.
  if [[ -f "$corpus/corpus/$t.tar.gz" ]]; then
    tar -xzf "$corpus/corpus/$t.tar.gz" -C "$work/$t"
  fi
  log="$work/$t.log"
  stamp="$work/$t.start"
  touch "$stamp"
  echo "$t: fuzzing for ${seconds}s from $(find "$work/$t" -type f | wc -l) seeds" >&2
  status=0
  "$exe" -max_total_time="$seconds" -rss_limit_mb=2048 -timeout=10 -print_final_stats=1 \
    -artifact_prefix="$artifacts/$t/" "$work/$t" >"$log" 2>&1 || status=$?
  found=$(find "$artifacts/$t" -maxdepth 1 -type f \( -name 'crash-*' -o -name 'leak-*' -o -name 'timeout-*' \
    -o -name 'oom-*' \) -newer "$stamp" 2>/dev/null | head -n 5)
  if [[ -n "${FUZZ_KEEP_CORPUS:-}" ]]; then
    mkdir -p "$FUZZ_KEEP_CORPUS/$t"
    cp -R "$work/$t/." "$FUZZ_KEEP_CORPUS/$t/"
  fi
  runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -n 1)
  cov=$(grep -o 'cov: [0-9]*' "$log" | tail -n 1 || true)
  if [[ $status -ne 0 || -n "$found" ]]; then
    echo "$t: FAILED (exit $status) after ${runs:-?} runs" >&2
    grep -E '^(==[0-9]+==ERROR|SUMMARY|.*runtime error|.*Test unit written|.*deadly signal|.*ALARM|.*out-of-memory)' \
      "$log" | head -n 20 >&2 || true
    cp "$log" "$artifacts/$t/last-run.log"
    echo "$t: log in $artifacts/$t/last-run.log${found:+, inputs: $found}" >&2
    failed+=("$t")
  else
    echo "$t: ok, ${runs:-?} runs, ${cov:-cov: ?}" >&2
  fi
done

if [[ ${#failed[@]} -gt 0 ]]; then
  echo "fuzzing found problems in: ${failed[*]}" >&2
  exit 1
fi
echo "fuzzing: ${#targets[@]} targets, ${seconds}s each, nothing found" >&2
