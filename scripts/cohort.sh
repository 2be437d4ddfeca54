#!/usr/bin/env bash
# A fly-through of every scan of a cohort: scripts/flythrough.sh once a scan, the scans spread over cores or machines
# by GNU parallel, and a table of every scan's outcome (frames, coverage, the error of a scan that failed). A bad scan
# does not stop the others; its error line is in the table.
#
#   scripts/cohort.sh --list SCANS.txt --output DIR [--jobs N] [--sshlogin LOGINS] [--build DIR]
#                     [-- flythrough.sh options, e.g. --frames 50 --size 256x256 --threads 1]
#
# SCANS.txt: one scan a line, "PATH" or "PATH<TAB>NAME" (or PATH and NAME separated by spaces, when the path holds
# none); blank lines and lines starting with # are skipped; a relative PATH is taken from the list's folder. NAME
# (default: the file name without its extensions, or the folder's name) names the scan's output folder DIR/NAME and
# must be unique. --jobs: scans at a time on each machine (default 1: flythrough.sh already renders on every core).
# --sshlogin: GNU parallel's list of machines, e.g. "8/node1,8/node2,:" (':' is this one); the checkout, the scans
# and DIR must be at the same paths on every machine (a shared file system).
# Outputs: DIR/NAME/ (flythrough.sh's outputs, flythrough.log: its stderr, outcome.json) and DIR/summary.tsv,
# DIR/summary.md, DIR/summary.json with one row a scan: name, scan, status (ok or failed), exit code, frames,
# coverage (when flythrough.sh writes it; empty otherwise), seconds, error (the failing step's last line).
# Exit codes: 0 every scan ok, 1 one or more scans failed (the table says which and why), 2 wrong command line or an
# unreadable list.
set -euo pipefail
source "$(dirname "$0")/common.sh"  # here, build, results; usage, die, common_option, publish, stamp

# One scan: run by GNU parallel as `cohort.sh --one NAME SCAN DIR BUILD [flythrough options]`.
if [[ ${1:-} == --one ]]; then
  name=$2 scan=$3 dir=$4 build=$5
  shift 5
  out=$dir/$name
  rm -rf "$out"
  mkdir -p "$out"
  t0=$(date +%s.%N)
  code=0
  "$here/scripts/flythrough.sh" --ct "$scan" --output "$out" --build "$build" "$@" >"$out/flythrough.out" \
    2>"$out/flythrough.log" </dev/null || code=$?
  t1=$(date +%s.%N)
  python3 - "$out" "$name" "$scan" "$code" "$t0" "$t1" <<'PY'
import glob, json, os, sys
out, name, scan, code, t0, t1 = sys.argv[1:]
code = int(code)
frames = len(glob.glob(os.path.join(out, "frames", "frame_*.png")))
coverage = None
try:
    summary = json.load(open(os.path.join(out, "stats.json")))["summary"]
    frames = summary["frames"]
except (OSError, ValueError, KeyError):
    pass
try:
    # The wall's share seen within 20 mm of the path (flythrough.sh's coverage.json), in per cent.
    coverage = round(json.load(open(os.path.join(out, "coverage.json")))["coverage_percent"], 1)
except (OSError, ValueError, KeyError):
    pass
error = ""
if code != 0:
    # The failing step's own message: the last line of the log that is not a step heading.
    lines = [l.strip() for l in open(os.path.join(out, "flythrough.log"), errors="replace") if l.strip()]
    lines = [l for l in lines if not l.startswith("== ")]
    error = lines[-1] if lines else "flythrough.sh exited with %d and no message" % code
json.dump({"name": name, "scan": scan, "status": "ok" if code == 0 else "failed", "exit_code": code,
           "frames": frames, "coverage": coverage, "seconds": round(float(t1) - float(t0), 2), "error": error},
          open(os.path.join(out, "outcome.json"), "w"), indent=1)
PY
  exit 0
fi

list=
dir=
jobs=1
sshlogin=()
fly=()
while [[ $# -gt 0 ]]; do
  case $1 in
    --list) list=$2; shift ;;
    --output) dir=$2; shift ;;
    --jobs) jobs=$2; shift ;;
    --sshlogin) sshlogin=(--sshlogin "$2"); shift ;;
    --) shift; fly=("$@"); break ;;
    *) common_option "$@"; shift $((used - 1)) ;;
  esac
  shift
done
[[ -n $list && -n $dir ]] || { echo "cohort.sh: give --list SCANS.txt and --output DIR (see --help)" >&2; exit 2; }
[[ -r $list ]] || { echo "cohort.sh: $list: cannot read the scan list" >&2; exit 2; }
[[ $jobs =~ ^[1-9][0-9]*$ ]] || { echo "cohort.sh: --jobs $jobs: expected a positive number" >&2; exit 2; }
command -v parallel >/dev/null || { echo "cohort.sh: GNU parallel is not installed (make deps installs it)" >&2; exit 2; }
mkdir -p "$dir"
dir=$(cd "$dir" && pwd)

# The list as NAME<TAB>ABSOLUTE PATH, checked before anything runs.
jobs_file=$dir/.jobs.tsv
python3 - "$list" >"$jobs_file" <<'PY' || exit 2
import os, re, sys
path = sys.argv[1]
base = os.path.dirname(os.path.abspath(path))
seen = {}
for n, raw in enumerate(open(path, errors="replace"), 1):
    line = raw.rstrip("\n").rstrip("\r")
    if not line.strip() or line.lstrip().startswith("#"):
        continue
    parts = line.split("\t") if "\t" in line else line.split()
    if len(parts) > 2:
        sys.exit("cohort.sh: %s line %d: expected PATH or PATH<TAB>NAME, got %d fields" % (path, n, len(parts)))
    scan = os.path.join(base, parts[0].strip())
    name = parts[1].strip() if len(parts) == 2 else re.sub(r"\..*$", "", os.path.basename(scan.rstrip("/")))
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]*", name):
        sys.exit("cohort.sh: %s line %d: name %r: use letters, digits, '.', '_' and '-'" % (path, n, name))
    if name in seen:
        sys.exit("cohort.sh: %s line %d: name %s is also line %d's (give each scan its own NAME)" % (path, n, name, seen[name]))
    seen[name] = n
    print("%s\t%s" % (name, scan))
if not seen:
    sys.exit("cohort.sh: %s: no scans listed" % path)
PY
count=$(wc -l <"$jobs_file")
echo "cohort.sh: $count scans, $jobs at a time${sshlogin:+ on ${sshlogin[1]}}; logs in $dir/NAME/flythrough.log" >&2

# Each job records its own outcome and exits 0, so parallel runs every scan whatever the others do.
parallel --will-cite -q -j "$jobs" "${sshlogin[@]}" --colsep '\t' --joblog "$dir/.joblog" \
  "$here/scripts/cohort.sh" --one {1} {2} "$dir" "$build" "${fly[@]}" :::: "$jobs_file" || true

python3 - "$dir" "$jobs_file" <<'PY'
import json, os, sys
dir, jobs_file = sys.argv[1:]
rows = []
for line in open(jobs_file):
    name, scan = line.rstrip("\n").split("\t")
    try:
        rows.append(json.load(open(os.path.join(dir, name, "outcome.json"))))
    except (OSError, ValueError):
        rows.append({"name": name, "scan": scan, "status": "failed", "exit_code": None, "frames": 0, "coverage": None,
                     "seconds": None, "error": "no outcome recorded (the job did not run to its end; see %s/.joblog)" % dir})
cols = ["name", "scan", "status", "exit_code", "frames", "coverage", "seconds", "error"]
cell = lambda v: "" if v is None else str(v).replace("\t", " ").replace("\n", " ")
with open(os.path.join(dir, ".summary.tsv"), "w") as f:
    f.write("\t".join(cols) + "\n")
    for r in rows:
        f.write("\t".join(cell(r.get(c)) for c in cols) + "\n")
with open(os.path.join(dir, ".summary.md"), "w") as f:
    f.write("| " + " | ".join(cols) + " |\n|" + "---|" * len(cols) + "\n")
    for r in rows:
        f.write("| " + " | ".join(cell(r.get(c)).replace("|", "\\|") for c in cols) + " |\n")
failed = sum(r["status"] != "ok" for r in rows)
with open(os.path.join(dir, ".summary.json"), "w") as f:
    json.dump({"scans": len(rows), "ok": len(rows) - failed, "failed": failed, "rows": rows}, f, indent=1)
for ext in ("tsv", "md", "json"):
    os.replace(os.path.join(dir, ".summary." + ext), os.path.join(dir, "summary." + ext))
print("cohort.sh: %d of %d scans ok; table in %s/summary.md" % (len(rows) - failed, len(rows), dir), file=sys.stderr)
sys.exit(1 if failed else 0)
PY
