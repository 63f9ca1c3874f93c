#!/usr/bin/env bash
# The installed package, as a user of the libraries sees it: `cmake --install` of a built tree
# into a temporary prefix, then examples/ configured against it (find_package(vsfc)) in a
# separate build folder, built and run. Run by .ci/run after the tests; a developer can run it
# after `bash scripts/dev.sh test` (or any build). VSFC_BUILD_DIR as in scripts/dev.sh.
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=${VSFC_BUILD_DIR:-$root/build}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

cmake --install "$build" --prefix "$tmp/prefix" >/dev/null
# The package must name every module (the example links only two of them).
targets=$(find "$tmp/prefix" -name vsfcTargets.cmake)
for m in util model dynamics plant control sim run case io verify optimize core; do
  grep -q "add_library(vsfc::$m " "$targets" || { echo "check-install: no vsfc::$m in $targets" >&2; exit 1; }
done
"$tmp/prefix/bin/vsfc" --version

cmake -S "$root/examples" -B "$tmp/examples" -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$tmp/prefix" >/dev/null
cmake --build "$tmp/examples" -j "$(nproc)"
"$tmp/examples/step_controller"
echo "check-install: installed package and examples/ OK"
