#!/usr/bin/env bash
# Mutation run over the verifier and the optimizer: each mutation below is a deliberate bug (a
# sign, a constant, a dropped term, an off-by-one tick) in src/verify or src/optimize. Each is
# applied to a copy of the tree, which is rebuilt (Release) and tested with the verify and
# optimize test binaries; a mutation is "killed" when a test fails (or the build breaks, which is
# reported separately). Prints one line per mutation and the kill rate. Not part of CI: it
# rebuilds once per mutation (about 2-4 minutes each on 2 cores).
#   bash scripts/mutate.sh            all mutations
#   bash scripts/mutate.sh 3 7        only mutations 3 and 7
# VSFC_MUTATE_DIR sets the scratch folder (default /tmp/vsfc-mutate).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
work=${VSFC_MUTATE_DIR:-/tmp/vsfc-mutate}
jobs=$(nproc)

# file | exact text | replacement | what it breaks  (no field may contain "|")
mutations=(
  "src/verify/certificate.cpp|R.r = L.u0 * (m.beta - A1);|R.r = L.u0 * (m.beta - 0.5 * A1);|reaching rate ignores half the inner loop"
  "src/verify/certificate.cpp|R.J = L.u0 * (m.beta + A1);|R.J = L.u0 * m.beta;|band drops the inner loop's term"
  "src/verify/certificate.cpp|b.steady_bound_N = 0.5 * (s.band + R.Finf);|b.steady_bound_N = 0.5 * s.band;|steady bound loses the ultimate error"
  "src/verify/certificate.cpp|R.J / m.beta * l1(m.c[j], Ft, dq)|0.5 * R.J / m.beta * l1(m.c[j], Ft, dq)|ultimate bound halves its sum"
  "src/verify/certificate.cpp|if (j % L.sample_every == 0) Fs = force;|Fs = force;|feed-forward sample refreshed every tick"
  "src/verify/certificate.cpp|const Row5 u = a + L.G * Fs;|const Row5 u = a;|feed-forward of the force dropped"
  "src/verify/certificate.cpp|Mc(1, 0) = -L.G * Ke;|Mc(1, 0) = -0.5 * L.G * Ke;|contact stiffness halved in the hold"
  "src/verify/certificate.cpp|const double fall = n * m.beta * L.u0 -|const double fall = (n + 1) * m.beta * L.u0 -|reaching fall counts one period too many"
  "src/verify/certificate.cpp|b.reaching_s = L.T_F * (1 + nr);|b.reaching_s = L.T_F * nr;|reaching time misses the step's alignment tick"
  "src/verify/certificate.cpp|b.settling_s = b.steady_from_s + L.T_f * std::log(2 * Y0 / (s.band - R.Finf)) + L.dt_row;|b.settling_s = b.steady_from_s + L.dt_row;|settling bound forgets the filter lag"
  "src/verify/certificate.cpp|low = std::min(low, std::min(0.0, sigma * m.c0[j] * hmax) - L_any[j]);|low = std::min(low, -L_any[j]);|contact-force bound ignores the reaching phase"
  "src/verify/certificate.cpp|std::abs(r.h[z]) > cert.band_h_N * (1 + 1e-6) + tol|std::abs(r.h[z]) > 2 * cert.band_h_N + tol|self-consistency check of the band loosened"
  "src/verify/certificate.cpp|need(c.tool.sensor == \"rigid\",|need(true,|certificate applies to a compliant sensor"
  "src/verify/certificate.cpp|need(std::abs(p.T_s[2] - p.T_f) <= 1e-12 * p.T_f,|need(true,|certificate applies with T_s != T_f"
  "src/verify/certificate.cpp|return sum + tail;|return sum;|l1 sum drops its rigorous tail"
  "src/verify/verify.cpp|out[static_cast<size_t>(i)] = SpecItem{value <= limit, value, limit};|out[static_cast<size_t>(i)] = SpecItem{value <= 1.1 * limit, value, limit};|spec limits 10 % loose"
  "src/verify/verify.cpp|set(0, s.settling_time_s ? *s.settling_time_s : kInf, sp.settling_deadline_s);|set(0, s.settling_time_s ? *s.settling_time_s : 0.0, sp.settling_deadline_s);|never settling passes"
  "src/verify/verify.cpp|rep.search_failed = s.best && (|rep.search_failed = false && s.best && (|a failing search point is not counted"
  "src/verify/verify.cpp|update(out.conditions[3], std::abs(prev->h[j]) - std::abs(row.h[j]), row.t);|update(out.conditions[3], std::abs(row.h[j]) - std::abs(prev->h[j]), row.t);|Sarpturk's margin sign flipped"
  "src/verify/verify.cpp|update(out.conditions[1], u0 * std::min(Ki * Ke, 2 * b - Ki * Ke) - dist, row.t);|update(out.conditions[1], u0 * std::min(Ki * Ke, 2 * b - Ki * Ke) + dist, row.t);|(22') distance term sign flipped"
  "src/verify/verify.cpp|(r.pass ? rep.passed : rep.failed) += 1;|rep.passed += 1;|failed samples counted as passed"
  "src/verify/verify.cpp|m = std::min(m, i >= 4 ? (it.value > 0 ? -it.value : 1.0) : (it.limit - it.value) / lim);|m = std::min(m, i >= 4 ? (it.value > 0 ? -it.value : 1.0) : (it.value - it.limit) / lim);|spec margin sign flipped"
  "src/verify/verify.cpp|out.pass = out.conditions[3].holds;\\n  out.spec|out.pass = true;\\n  out.spec|condition 4 does not decide"
  "src/verify/certificate.cpp|return std::max(c.simulate.duration_s, last + std::max(D / 0.9, D + c.spec.window_s));|return std::max(c.simulate.duration_s, last + D);|run too short to decide the spec"
  "src/verify/verify.cpp|  if (seed)\\n    x ^=|  if (false)\\n    x ^=|Sobol seed ignored"
  "src/verify/verify.cpp|if (!bad.empty()) out.pass = false;|(void)bad;|a contradiction does not fail the sample"
  "src/optimize/optimize.cpp|? std::clamp((*d.settling_s - d.deadline_s) / d.deadline_s, -1.0, 10.0)|? -1.0|deadline not a constraint"
  "src/optimize/optimize.cpp|e.g.push_back(ok ? std::clamp(-d.margin, -1.0, 10.0) : 1.0);|e.g.push_back(ok ? -1.0 : 1.0);|spec and condition 4 not a constraint"
  "src/optimize/optimize.cpp|else if (*dd.settling_s > dd.deadline_s)|else if (false)|re-check ignores the deadline"
  "src/verify/certificate.cpp|g = (st.bound - st.limit) / std::abs(st.limit);|g = -1;|certificate's violation always feasible"
  "src/optimize/optimize.cpp|std::sort(out.violators.begin(), out.violators.end(),|std::reverse(out.violators.begin(), out.violators.end());\n  if (false) std::sort(out.violators.begin(), out.violators.end(),|re-check violators not worst first"
)

rm -rf "$work"
mkdir -p "$work"
tar -C "$root" --exclude=./build --exclude=./.git --exclude=./out -cf - . | tar -C "$work" -xf -
tree="$work"
build="$work/build"
cmake -S "$tree" -B "$build" -DCMAKE_BUILD_TYPE=Release -DVSFC_BUILD_TESTS=ON -DVSFC_BUILD_BENCH=OFF \
  >/dev/null
targets=(test_verify test_optimize)
cmake --build "$build" -j "$jobs" --target "${targets[@]}" >/dev/null

# The fast tests first, the 300-point sweeps last: a mutation is killed at its first failure.
run_tests() {
  timeout 900 "$build/tests/test_verify" --gtest_brief=1 --gtest_filter='-*300Point*' \
    >/dev/null 2>&1 || return 1
  timeout 900 "$build/tests/test_optimize" --gtest_brief=1 >/dev/null 2>&1 || return 1
  timeout 1800 "$build/tests/test_verify" --gtest_brief=1 --gtest_filter='*300Point*' \
    >/dev/null 2>&1 || return 1
  return 0
}
echo "baseline: the unmutated tree"
run_tests || { echo "the unmutated tests fail: fix them first" >&2; exit 2; }

selected=("$@")
killed=0 total=0 broke=0
for i in "${!mutations[@]}"; do
  n=$((i + 1))
  if ((${#selected[@]})) && [[ ! " ${selected[*]} " =~ " $n " ]]; then continue; fi
  IFS='|' read -r file from to what <<<"${mutations[$i]}"
  orig="$work/orig.tmp"
  cp "$tree/$file" "$orig"
  if ! python3 - "$tree/$file" "$from" "$to" <<'EOF'
import sys
path, old, new = sys.argv[1], sys.argv[2].replace("\\n", "\n"), sys.argv[3].replace("\\n", "\n")
s = open(path).read()
if s.count(old) != 1:
    sys.exit(f"mutation text found {s.count(old)} times in {path}")
open(path, "w").write(s.replace(old, new))
EOF
  then
    echo "M$n: NOT APPLIED (text not found): $what"
    continue
  fi
  total=$((total + 1))
  if ! cmake --build "$build" -j "$jobs" --target "${targets[@]}" >/dev/null 2>&1; then
    result="killed (build breaks)"
    broke=$((broke + 1))
    killed=$((killed + 1))
  elif run_tests; then
    result="SURVIVED"
  else
    result="killed"
    killed=$((killed + 1))
  fi
  printf 'M%-3s %-22s %s (%s)\n' "$n" "$result" "$what" "$file"
  cp "$orig" "$tree/$file"
done
cmake --build "$build" -j "$jobs" --target "${targets[@]}" >/dev/null 2>&1 || true
echo "kill rate: $killed of $total mutations ($broke by a broken build)"
