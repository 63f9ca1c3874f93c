#!/usr/bin/env bash
# No-behaviour-change check for refactors: runs every shipped case through two builds of vsfc and
# compares what users get, byte for byte: the simulate summary JSON and trajectory CSV, and the
# verify report JSON and samples CSV (default sweep of each case, seed 1).
# The one key masked is the summary's "rtf" (simulated over wall-clock time: a timing, not a result).
#
#   scripts/behaviour-check.sh BASE_REF [NEW_VSFC]
#     BASE_REF  a git ref; built (vsfc target only, Release) in a temporary worktree
#     NEW_VSFC  the binary under test (default: build/vsfc of this checkout, rebuilt)
#   BASE_VSFC=path  use that binary for BASE_REF instead of building it (a cached base build)
#   IGNORE_COLUMNS=a,b  CSV columns (trajectory and samples) and summary/report JSON keys a
#                       change adds on purpose: removed from both sides before comparing
# Exit status 0: identical; 1: a difference (printed); 2: usage or build error.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
base_ref=${1:?usage: scripts/behaviour-check.sh BASE_REF [NEW_VSFC]}
jobs=$(nproc)
work=$(mktemp -d /tmp/vsfc-behaviour.XXXXXX)
trap 'git -C "$root" worktree remove --force "$work/src" >/dev/null 2>&1 || true; rm -rf "$work"' EXIT

if [[ -n ${BASE_VSFC:-} ]]; then
  base_vsfc=$BASE_VSFC
else
  git -C "$root" worktree add --detach "$work/src" "$base_ref" >/dev/null 2>&1 ||
    { echo "behaviour-check: cannot check out $base_ref" >&2; exit 2; }
  cmake -S "$work/src" -B "$work/build" -DCMAKE_BUILD_TYPE=Release -DVSFC_BUILD_TESTS=OFF \
    -DVSFC_BUILD_BENCH=OFF >/dev/null && cmake --build "$work/build" --target vsfc -j"$jobs" >/dev/null ||
    { echo "behaviour-check: building $base_ref failed" >&2; exit 2; }
  base_vsfc=$work/build/vsfc
fi
if [[ $# -ge 2 ]]; then
  new_vsfc=$2
else
  cmake -S "$root" -B "$root/build" -DCMAKE_BUILD_TYPE=Release >/dev/null
  cmake --build "$root/build" --target vsfc -j"$jobs" >/dev/null
  new_vsfc=$root/build/vsfc
fi

run_all() {  # $1 binary, $2 output folder
  mkdir -p "$2"
  for c in "$root"/cases/*.toml; do
    n=$(basename "$c" .toml)
    "$1" simulate "$c" --no-plot --summary "$2/$n.summary.json" -o "$2/$n.trajectory.csv" \
      >"$2/$n.simulate.txt" 2>&1 || echo "exit $?" >>"$2/$n.simulate.txt"
    sed -i -E 's/"rtf": *[^,}]*/"rtf": "MASKED"/' "$2/$n.summary.json" 2>/dev/null || true
    "$1" verify "$c" --seed 1 --report "$2/$n.verify.json" -o "$2/$n.samples.csv" \
      >/dev/null 2>&1 || echo "exit $?" >"$2/$n.verify.status"
  done
}
run_all "$base_vsfc" "$work/base"
run_all "$new_vsfc" "$work/new"
rm -f "$work"/{base,new}/*.simulate.txt  # wall times and progress: not compared
if [[ -n ${IGNORE_COLUMNS:-} ]]; then
  python3 - "$IGNORE_COLUMNS" "$work"/base "$work"/new <<'PY'
import csv, json, pathlib, sys
drop = set(sys.argv[1].split(","))
for d in sys.argv[2:]:
    for f in pathlib.Path(d).iterdir():
        if f.suffix == ".csv":
            rows = list(csv.reader(f.open()))
            if not rows: continue
            keep = [i for i, h in enumerate(rows[0]) if h not in drop]
            f.write_text("".join(",".join(r[i] for i in keep if i < len(r)) + "\n" for r in rows))
        elif f.suffix == ".json":
            def strip(o):
                if isinstance(o, dict): return {k: strip(v) for k, v in o.items() if k not in drop}
                if isinstance(o, list): return [strip(v) for v in o]
                return o
            f.write_text(json.dumps(strip(json.loads(f.read_text())), indent=2, sort_keys=True))
PY
fi
if diff -r "$work/base" "$work/new"; then
  echo "behaviour-check: $(ls "$work/new" | wc -l) files identical to $base_ref ($(ls "$root"/cases/*.toml | wc -l) cases)"
else
  echo "behaviour-check: outputs differ from $base_ref" >&2
  exit 1
fi
