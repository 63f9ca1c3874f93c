#!/usr/bin/env bash
# vsfc against the same loop on MuJoCo 2.2 (issue 14's speed target): the rigid-sensor paper
# case, tests/bench/cases/rigid-paper.toml. Reports the contact-force agreement, the MuJoCo RK4
# convergence (dt = T_P against T_P/2 and T_P/4), the median of 5 whole-process wall times of
# each program, the warm loops side by side (side_by_side.py), callgrind instruction counts (Ir)
# of each whole process, and the ratios.
# Usage: scripts/mujoco/compare.sh [RUNS]   (RUNS: timed runs of each, default 5)
# Env: VSFC (default build/vsfc, built in Release if missing), OUT (work directory, default a
# fresh mktemp -d), NO_CALLGRIND=1 to skip the instruction counts.
set -euo pipefail
cd "$(dirname "$0")/../.."
ROOT=$PWD
RUNS=${1:-5}
CASE=tests/bench/cases/rigid-paper.toml
XML=scripts/mujoco/puma560.xml
VSFC=${VSFC:-$ROOT/build/vsfc}
OUT=${OUT:-$(mktemp -d "${TMPDIR:-/tmp}/vsfc-mujoco.XXXXXX")}
mkdir -p "$OUT"

# 1. MuJoCo (Debian 12: libmujoco-dev 2.2.2)
if ! dpkg -s libmujoco-dev >/dev/null 2>&1; then
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO=sudo
  echo "installing libmujoco-dev" >&2
  $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y libmujoco-dev >/dev/null ||
    { $SUDO apt-get update >/dev/null && $SUDO env DEBIAN_FRONTEND=noninteractive \
      apt-get install -y libmujoco-dev >/dev/null; }
fi
gcc -O2 -Wall -Wextra -o "$OUT/loop" scripts/mujoco/loop.c -lmujoco -lm
gcc -O2 -Wall -Wextra -o "$OUT/model_check" scripts/mujoco/model_check.c -lmujoco -lm

# 2. vsfc (Release), if missing
if [ ! -x "$VSFC" ]; then
  cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DVSFC_BUILD_TESTS=OFF -DVSFC_BUILD_BENCH=OFF \
    >/dev/null
  cmake --build build -j2 --target vsfc >/dev/null
  VSFC=$ROOT/build/vsfc
fi

echo "== vsfc: HEAD $(git rev-parse HEAD) ($(git rev-parse --abbrev-ref HEAD)); last commit to" \
  "its sources $(git log -1 --format=%H -- src include cli cmake CMakeLists.txt); binary $VSFC"
echo "== $(dpkg-query -W -f='libmujoco-dev ${Version}' libmujoco-dev)," \
  "$(lscpu | grep 'Model name' | sed 's/  */ /g'), $(nproc) cores"

# 3. The model: puma560.xml against vsfc model puma560
echo "== model: MuJoCo's puma560.xml against vsfc model puma560"
python3 scripts/mujoco/make_puma560_xml.py --tool-mass 0 >"$OUT/bare.xml"
python3 scripts/mujoco/check_model.py "$VSFC" "$OUT/model_check" "$XML" "$OUT/bare.xml" 20
# puma560.xml is what make_puma560_xml.py writes
python3 scripts/mujoco/make_puma560_xml.py | cmp -s - "$XML" ||
  echo "WARNING: $XML differs from make_puma560_xml.py's output"

# 4. Agreement. The start state is vsfc's first row (full precision), at rest.
"$VSFC" simulate "$CASE" --no-plot -o "$OUT/vsfc.csv" >"$OUT/vsfc.txt"
read -r -a Q < <(python3 - "$OUT/vsfc.csv" <<'EOF'
import csv, sys
r = next(csv.DictReader(open(sys.argv[1])))
print(" ".join(r[f"q{i}_rad"] for i in range(1, 7)))
EOF
)
for s in 1 2 4; do
  "$OUT/loop" "$XML" --q "${Q[@]}" --substeps $s --out "$OUT/mujoco_dt$s.csv" 2>"$OUT/mujoco_dt$s.txt"
done
head -1 "$OUT/mujoco_dt1.txt"
# vsfc at tight tolerances: what its default tolerances leave
"$VSFC" simulate "$CASE" --no-plot -o "$OUT/vsfc_tight.csv" --set simulate.rtol=1e-12 \
  --set simulate.atol_q_rad=1e-14 --set simulate.atol_qd_rad_s=1e-12 >/dev/null
"$VSFC" simulate "$CASE" --no-plot -o "$OUT/vsfc_atol_qd.csv" --set simulate.atol_qd_rad_s=1e-10 \
  >/dev/null
maxdiff() {
  python3 - "$1" "$2" <<'EOF'
import csv, sys
a, b = ([(float(r["t_s"]), float(r["f_true_z_N"])) for r in csv.DictReader(open(f))]
        for f in sys.argv[1:3])
assert len(a) == len(b) and all(abs(x[0] - y[0]) < 1e-12 for x, y in zip(a, b)), "time grids differ"
d = [abs(x[1] - y[1]) for x, y in zip(a, b)]
i = max(range(len(d)), key=d.__getitem__)
print(f"{d[i]:.3e} N (at t = {a[i][0]:.4f} s, {len(d)} rows)")
EOF
}
echo "== contact force f_z, max |difference| over the run"
echo "  MuJoCo dt = T_P      vs vsfc (default tolerances):  $(maxdiff "$OUT/mujoco_dt1.csv" "$OUT/vsfc.csv")"
echo "  MuJoCo dt = T_P      vs vsfc rtol 1e-12, atol_q 1e-14, atol_qd 1e-12:  $(maxdiff "$OUT/mujoco_dt1.csv" "$OUT/vsfc_tight.csv")"
echo "  MuJoCo dt = T_P      vs vsfc atol_qd 1e-10 only:   $(maxdiff "$OUT/mujoco_dt1.csv" "$OUT/vsfc_atol_qd.csv")"
echo "  vsfc default         vs vsfc tight:                $(maxdiff "$OUT/vsfc.csv" "$OUT/vsfc_tight.csv")"
echo "== MuJoCo RK4 convergence"
echo "  dt = T_P   vs T_P/2: $(maxdiff "$OUT/mujoco_dt1.csv" "$OUT/mujoco_dt2.csv")"
echo "  dt = T_P/2 vs T_P/4: $(maxdiff "$OUT/mujoco_dt2.csv" "$OUT/mujoco_dt4.csv")"
echo "  dt = T_P   vs T_P/4: $(maxdiff "$OUT/mujoco_dt1.csv" "$OUT/mujoco_dt4.csv")"

# 5. Wall times of whole processes, alternating the two programs, both on the same CPU
now() { date +%s.%N; }
PIN=()
command -v taskset >/dev/null && PIN=(taskset -c "$(python3 -c 'import os; print(min(os.sched_getaffinity(0)))')")
: >"$OUT/wall_vsfc"
: >"$OUT/wall_mujoco"
: >"$OUT/loop_mujoco"
: >"$OUT/inproc_vsfc"
for ((i = 0; i < RUNS; ++i)); do
  t0=$(now)
  "${PIN[@]}" "$VSFC" simulate "$CASE" --no-plot -o "$OUT/x_vsfc.csv" >"$OUT/x_vsfc.txt"
  t1=$(now)
  "${PIN[@]}" "$OUT/loop" "$XML" --q "${Q[@]}" --out "$OUT/x_mujoco.csv" 2>"$OUT/x_mujoco.txt"
  t2=$(now)
  echo "$t1 - $t0" | bc -l >>"$OUT/wall_vsfc"
  echo "$t2 - $t1" | bc -l >>"$OUT/wall_mujoco"
  sed -n 's/^loop_wall_s=//p' "$OUT/x_mujoco.txt" >>"$OUT/loop_mujoco"
  sed -n 's/.*speed *\([0-9.e+-]*\) s wall.*/\1/p' "$OUT/x_vsfc.txt" >>"$OUT/inproc_vsfc"
done
median() { sort -g "$1" | awk '{a[NR] = $1} END {print (NR % 2) ? a[(NR + 1) / 2] : (a[NR / 2] + a[NR / 2 + 1]) / 2}'; }
WV=$(printf '%.4f' "$(median "$OUT/wall_vsfc")")
WM=$(printf '%.4f' "$(median "$OUT/wall_mujoco")")
echo "== wall time, median of $RUNS (s)"
echo "  vsfc   whole process $WV   (its own 'speed' line, simulate only: $(median "$OUT/inproc_vsfc"))"
echo "  MuJoCo whole process $WM   (5-s loop alone: $(median "$OUT/loop_mujoco"))"
echo "  ratio vsfc / MuJoCo  $(echo "$WV / $WM" | bc -l | xargs printf '%.2f')"

# 6. The loops alone, warm, side by side: both programs stay up and run one 5-s loop each in
# turn, pinned to the same CPU (each CPU in turn); the median of the per-pair ratios
# (side_by_side.py says why: one vCPU of this VM can run at half the other's speed).
SERVE=${SERVE:-$ROOT/build/tests/bench/serve_simulate}
if [ ! -x "$SERVE" ] && [ "$SERVE" = "$ROOT/build/tests/bench/serve_simulate" ]; then
  # tests/bench needs Google Benchmark (libbenchmark-dev, which the test command installs)
  cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DVSFC_BUILD_BENCH=ON >/dev/null 2>&1 &&
    cmake --build build -j2 --target serve_simulate >/dev/null 2>&1 || true
fi
if [ -x "$SERVE" ]; then
  echo "== the 5-s loop alone, warm, side by side (RUNS x 10 pairs on each CPU)"
  python3 scripts/mujoco/side_by_side.py "$SERVE" "$CASE" "$OUT/loop" "$XML" "${Q[@]}" \
    --pairs $((RUNS * 10)) | sed 's/^/  /'
else
  echo "== warm loops skipped: no $SERVE and it could not be built (it needs libbenchmark-dev;"
  echo "   bash scripts/dev.sh test installs it and builds it)"
fi

# 7. Instruction counts (Ir) of each whole process
if [ "${NO_CALLGRIND:-0}" != 1 ]; then
  ir() { "$@" 2>&1 >/dev/null | sed -n 's/.*Collected : *\([0-9]*\).*/\1/p' | tail -1; }
  IV=$(ir valgrind --tool=callgrind --callgrind-out-file="$OUT/callgrind.vsfc" \
    "$VSFC" simulate "$CASE" --no-plot -o "$OUT/cg_vsfc.csv")
  IM=$(ir valgrind --tool=callgrind --callgrind-out-file="$OUT/callgrind.mujoco" \
    "$OUT/loop" "$XML" --q "${Q[@]}" --out "$OUT/cg_mujoco.csv")
  echo "== callgrind, whole process (Ir)"
  echo "  vsfc   $IV"
  echo "  MuJoCo $IM"
  echo "  ratio vsfc / MuJoCo  $(echo "$IV / $IM" | bc -l | xargs printf '%.2f')"
fi
echo "== outputs in $OUT"
