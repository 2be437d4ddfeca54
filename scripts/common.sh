# Sourced by the scripts (`source "$(dirname "$0")/common.sh"`): where the checkout and its build are, --help from
# the script's own header, the options every script takes, and publishing a result into scripts/results/ with the
# date, commit and machine it was measured on, so that the README can quote the latest.
#
# Sets: here (the checkout), build (here/build), results (here/scripts/results), script_name.
# Options common_option handles: --build DIR, --results DIR (none: publish nothing), -h/--help; anything else is
# refused with exit 2.

here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=$here/build
results=$here/scripts/results
script_name=$(basename "$0")

# The script's header (the comment block after the shebang), without its leading '# '.
usage() {
  awk 'NR == 1 { next } /^#/ { sub(/^# ?/, ""); print; next } { exit }' "$0"
}

die() {  # die CODE MESSAGE...
  local code=$1
  shift
  printf '%s: %s\n' "$script_name" "$*" >&2
  exit "$code"
}

# common_option "$@": one of the options every script takes, at $1 (its value at $2); sets `used` to the number of
# arguments it took, for the caller's `shift $((used - 1))` before its own `shift`.
common_option() {
  case $1 in
    --build)
      [[ $# -ge 2 ]] || die 2 "--build needs a folder"
      [[ -d $2 ]] || die 2 "--build $2: no such folder"
      build=$(cd "$2" && pwd)
      used=2 ;;
    --results)
      [[ $# -ge 2 ]] || die 2 "--results needs a folder, or none"
      results=$2
      used=2 ;;
    -h|--help) usage; exit 0 ;;
    *) die 2 "unknown option $1 (see --help)" ;;
  esac
}

# The machine a result was measured on, in one line.
machine() {
  local cpu
  cpu=$(awk -F': *' '/^model name/ { print $2; exit }' /proc/cpuinfo 2>/dev/null)
  printf '%s cores, %s, %s GiB' "$(nproc)" "${cpu:-unknown CPU}" "$(awk '/^MemTotal/ { printf "%d", $2 / 1048576 }' /proc/meminfo)"
}

# The commit measured, marked when the checkout's tracked files differ from it.
commit_id() {
  printf '%s%s' "$(git -C "$here" rev-parse --short HEAD 2>/dev/null || echo unknown)" \
    "$(git -C "$here" diff --quiet 2>/dev/null || echo ' (with local changes)')"
}

# The line that dates a result.
stamp() {
  printf 'date: %s, commit: %s, machine: %s\n' "$(date -u '+%Y-%m-%d %H:%M UTC')" "$(commit_id)" "$(machine)"
}

# publish FILE [NAME]: FILE into $results as NAME (default its own name), through a temporary file and a rename; a
# Markdown table gets a first line with its stamp. With --results none, nothing.
publish() {
  local file=$1 name=${2:-$(basename "$1")}
  [[ $results == none ]] && return 0
  [[ -f $file ]] || die 1 "$file: missing, nothing to publish"
  mkdir -p "$results"
  if [[ $name == *.md ]]; then  # a table says when, at which commit and where it was measured
    { printf 'Measured by scripts/%s: %s\n\n' "$script_name" "$(stamp)"; cat "$file"; } > "$results/.$name.tmp"
  else
    cp "$file" "$results/.$name.tmp"
  fi
  mv -f "$results/.$name.tmp" "$results/$name"
  echo "$script_name: published $results/$name" >&2
}
