#!/usr/bin/env python3
"""vsfc's simulate() and the MuJoCo loop, one 5-s run each in turn, many times.

Both programs stay up (their models loaded, their memory warm) and wait for a line on stdin;
this driver asks one for a run, then the other, then the first again, so the two runs of a pair
are a few tens of milliseconds apart and see the same state of the VM. Both are pinned to the
same CPU, one CPU after the other: on this project's 2-core VM one vCPU can run at half the
speed of the other for minutes, and unpinned, each program tends to stay on the CPU it last ran
on, so the ratio measured the two vCPUs (0.8x in some pairs, 0.3x in others) more than the code.

Usage: side_by_side.py VSFC_SERVE CASE.toml MUJOCO_LOOP MODEL.xml Q1..Q6 [--pairs N] [--warmup N]
Prints every pair (ms) with --verbose, then the medians and the median of the per-pair ratios.
"""
import argparse
import os
import statistics
import subprocess
import sys
import tempfile


def ask(proc):
    """One run of proc; its wall time (s). Exits with the program's own message if it died."""
    try:
        proc.stdin.write("\n")
        proc.stdin.flush()
        line = proc.stdout.readline()
    except BrokenPipeError:
        line = ""
    if not line:
        proc.wait()
        proc.errors.seek(0)
        sys.exit(f"{proc.args[0]} ended (exit {proc.returncode}): {proc.errors.read().strip()}")
    return float(line)


def start(cmd):
    # stderr to a file: a pipe nobody reads would block the program once it filled
    errors = tempfile.TemporaryFile(mode="w+")
    proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=errors,
                            text=True)
    proc.errors = errors
    return proc


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("vsfc")
    ap.add_argument("case")
    ap.add_argument("loop")
    ap.add_argument("xml")
    ap.add_argument("q", nargs=6)
    ap.add_argument("--pairs", type=int, default=101)
    ap.add_argument("--warmup", type=int, default=3)
    ap.add_argument("--verbose", action="store_true")
    a = ap.parse_args()
    if a.pairs < 2 or a.warmup < 0:
        ap.error("--pairs must be at least 2 and --warmup at least 0")
    v = start([a.vsfc, a.case])
    m = start([a.loop, a.xml, "--q", *a.q, "--serve"])
    cpus = sorted(os.sched_getaffinity(0))
    all_r = []
    for cpu in cpus:
        for p in (v, m):
            os.sched_setaffinity(p.pid, {cpu})
        all_r += run_pairs(a, v, m, f"CPU {cpu}")
    for p in (v, m):
        p.stdin.close()
        p.wait()
    if len(cpus) > 1:
        print(f"all CPUs: median of the {len(all_r)} per-pair ratios {statistics.median(all_r):.3f}")


def run_pairs(a, v, m, where):
    for _ in range(a.warmup):  # first runs: the start-pose solve, caches of this CPU
        ask(v), ask(m)
    tv, tm = [], []
    for i in range(a.pairs):
        # Alternate which program goes first, so that neither always follows the other.
        if i % 2:
            y, x = ask(m), ask(v)
        else:
            x, y = ask(v), ask(m)
        tv.append(x)
        tm.append(y)
        if a.verbose:
            print(f"  pair {i:3d}: vsfc {1e3 * x:7.3f} ms  MuJoCo {1e3 * y:7.3f} ms  {x / y:.3f}")
    r = sorted(x / y for x, y in zip(tv, tm))
    q = statistics.quantiles(r, n=10)
    print(f"{where}: {a.pairs} pairs (after {a.warmup} warm-up pairs), one 5-s run each, alternated")
    print(f"  vsfc   median {1e3 * statistics.median(tv):.3f} ms  "
          f"(min {1e3 * min(tv):.3f}, max {1e3 * max(tv):.3f})")
    print(f"  MuJoCo median {1e3 * statistics.median(tm):.3f} ms  "
          f"(min {1e3 * min(tm):.3f}, max {1e3 * max(tm):.3f})")
    print(f"  ratio vsfc / MuJoCo: median of the pairs {statistics.median(r):.3f} "
          f"(10th to 90th percentile {q[0]:.3f} to {q[-1]:.3f}); "
          f"ratio of the medians {statistics.median(tv) / statistics.median(tm):.3f}")
    return r


if __name__ == "__main__":
    main()
