#!/usr/bin/env bash
# vsfc's one entry point for newcomers and CI, on Debian 12 (as root, or with sudo):
#   bash scripts/dev.sh demo    install what is missing, build the tool (Release), run the main job
#   bash scripts/dev.sh test    install what is missing, build (Release), run the test suite
#   bash scripts/dev.sh bench   build and run the benchmarks (Release; not part of the tests)
# VSFC_BUILD_DIR overrides the build folder (default: build/ in the checkout).
set -euo pipefail

cmd=${1:-demo}
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=${VSFC_BUILD_DIR:-$root/build}
jobs=$(nproc)

# Every dependency is a Debian package. The tool's own are enough for `demo`; KDL is a test-only
# oracle, GNU parallel runs the documented sharded-sweep recipe in the tests, python3 runs
# scripts/check-layers.py (the LayerRules test).
tool_packages=(
  cmake g++ make
  libeigen3-dev libsundials-dev libnlopt-cxx-dev libcli11-dev libfmt-dev libtomlplusplus-dev
  nlohmann-json3-dev liburdfdom-dev
)
test_packages=(liborocos-kdl-dev libgtest-dev libgmock-dev libbenchmark-dev parallel python3)

# install_missing PACKAGE...: apt-get install those not installed yet.
install_missing() {
  local missing=() p
  for p in "$@"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || missing+=("$p")
  done
  ((${#missing[@]} == 0)) && return 0
  echo "vsfc: installing ${missing[*]}"
  local sudo=()
  [ "$(id -u)" -ne 0 ] && sudo=(sudo)
  "${sudo[@]}" apt-get update -qq
  DEBIAN_FRONTEND=noninteractive "${sudo[@]}" apt-get install -y -qq --no-install-recommends \
    "${missing[@]}" >/dev/null
}

# One build folder serves all commands. `test` and `bench` configure it with the tests and
# benchmarks on and build everything. `demo` builds only the vsfc target; on a folder that does
# not exist yet it configures with them off, so that a fresh clone compiles the tool alone and
# needs no test packages. A later `test` turns them on in the same folder and reuses the tool's
# objects; a later `demo` leaves whatever the folder has configured.
build_all() {
  cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Release -DVSFC_BUILD_TESTS=ON \
    -DVSFC_BUILD_BENCH=ON >/dev/null
  cmake --build "$build" -j "$jobs"
}

build_tool() {
  local fresh=()
  [ -f "$build/CMakeCache.txt" ] || fresh=(-DCMAKE_BUILD_TYPE=Release -DVSFC_BUILD_TESTS=OFF
                                           -DVSFC_BUILD_BENCH=OFF)
  cmake -S "$root" -B "$build" "${fresh[@]}" >/dev/null
  cmake --build "$build" -j "$jobs" --target vsfc
}

case "$cmd" in
  demo)
    install_missing "${tool_packages[@]}"
    build_tool
    # Main job: the paper's Fig. 4 experiment (the embedded default case), with its plots.
    mkdir -p "$root/out"
    "$build/vsfc" simulate -o "$root/out/fig4-trajectory.csv" --summary "$root/out/fig4-summary.json" \
      --plot "$root/out/fig4"
    echo "vsfc: plots in $root/out/fig4-force.svg, fig4-h.svg, fig4-lyapunov.svg"
    ;;
  test)
    install_missing "${tool_packages[@]}" "${test_packages[@]}"
    build_all
    ctest --test-dir "$build" --output-on-failure -j "$jobs"
    # The cases' own expectations (settling, overshoot, chattering, certificate, sweeps).
    "$build/vsfc" check "$root"/cases/*.toml
    # A short tuning of a 7-joint arm, and its tuned case's own hold-out check.
    "$build/vsfc" optimize "$root/cases/iiwa14-table.toml" --quiet \
      -o "$build/iiwa14-table-tuned.toml"
    "$build/vsfc" check "$build/iiwa14-table-tuned.toml"
    # A loopback run of the UR5 through its joint-position interface against vsfc plant, lock-step
    # (--pace max): the run's log equals simulate's trajectory (tests/run/runner_test.cpp asserts
    # it); analyze reports it.
    ur5="$root/cases/ur5-table-position.toml"
    "$build/vsfc" plant "$ur5" --listen udp://127.0.0.1:47391 --profile soft --pace max &
    plant=$!
    "$build/vsfc" run "$ur5" --robot udp://127.0.0.1:47391 --profile soft \
      --log "$build/ur5-position-run.csv"
    wait "$plant"
    "$build/vsfc" analyze "$build/ur5-position-run.csv"
    ;;
  bench)
    install_missing "${tool_packages[@]}" "${test_packages[@]}"
    build_all
    for b in bench_dynamics bench_simulate bench_verify bench_optimize bench_run; do
      "$build/tests/bench/$b" --benchmark_repetitions=10 --benchmark_report_aggregates_only=true
    done
    ;;
  *)
    echo "usage: bash scripts/dev.sh demo|test|bench" >&2
    exit 2
    ;;
esac
