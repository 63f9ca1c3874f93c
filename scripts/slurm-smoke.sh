#!/usr/bin/env bash
# The documented Slurm job array (docs/verification.md, "Slurm job array") on a one-node cluster
# on this machine: a 12-sample sweep in 4 shards, merged, must equal the unsharded run byte for
# byte. On Debian 12, as root, with vsfc built (bash scripts/dev.sh test):
#   bash scripts/slurm-smoke.sh
# It installs slurm-wlm and munge if they are missing, writes a private slurm.conf (this host's
# name, CPUs and memory; ports 16817/16818, so a real cluster's daemons are not disturbed), starts
# munged, slurmctld and slurmd directly as background daemons (no systemd needed), submits the
# job script taken from the doc, waits, merges, compares, prints PASS or FAIL, and stops the
# daemons it started. Exit status: 0 PASS, 1 FAIL, 2 cannot run here.
# VSFC_BUILD_DIR: the build holding the vsfc binary (default: build/ in the checkout).
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=${VSFC_BUILD_DIR:-$root/build}
say() { echo "slurm-smoke: $*"; }
[ "$(id -u)" -eq 0 ] || { say "run as root (it installs packages and starts daemons)"; exit 2; }
[ -x "$build/vsfc" ] || { say "no $build/vsfc: build first (bash scripts/dev.sh test)"; exit 2; }

missing=()
for p in slurm-wlm munge; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || missing+=("$p")
done
if ((${#missing[@]})); then
  say "installing ${missing[*]}"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}" \
    >/dev/null
fi

work=$(mktemp -d /tmp/vsfc-slurm-smoke.XXXXXX)
export SLURM_CONF=$work/slurm.conf
started=()  # pids of the daemons this script started, stopped at exit
running() { [ -e "/proc/$1" ] && ! grep -q '^State:[[:space:]]*Z' "/proc/$1/status" 2>/dev/null; }
cleanup() {
  local p
  for p in "${started[@]}"; do kill "$p" 2>/dev/null || true; done
  for p in "${started[@]}"; do
    for _ in $(seq 50); do running "$p" || break; sleep 0.1; done
    kill -9 "$p" 2>/dev/null || true
    wait "$p" 2>/dev/null || true  # reaped: no zombie is left behind
  done
  ((${#started[@]})) && say "stopped the daemons it started (pids ${started[*]})"
  return 0
}
trap cleanup EXIT

# munge: a key if there is none, and munged unless one already answers.
if ! munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
  install -d -o munge -g munge -m 0700 /etc/munge /var/lib/munge /var/log/munge
  install -d -o munge -g munge -m 0755 /run/munge
  if [ ! -s /etc/munge/munge.key ]; then
    dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none
    chown munge:munge /etc/munge/munge.key
    chmod 0400 /etc/munge/munge.key
  fi
  # setpriv execs munged itself (runuser would fork), so $! is the daemon's pid.
  setpriv --reuid=munge --regid=munge --init-groups /usr/sbin/munged --foreground \
    >"$work/munged.log" 2>&1 &
  started+=($!)
  for _ in $(seq 50); do munge -n 2>/dev/null | unmunge >/dev/null 2>&1 && break; sleep 0.1; done
  munge -n | unmunge >/dev/null || { say "munged did not start"; cat "$work/munged.log"; exit 2; }
fi

host=$(hostname -s)
cpus=$(nproc)
mem=$(awk '/MemTotal/ { print int($2 / 1024 * 0.9) }' /proc/meminfo)
mkdir -p "$work/state" "$work/spool"
cat >"$SLURM_CONF" <<EOF
ClusterName=vsfcsmoke
SlurmctldHost=$host
SlurmctldPort=16817
SlurmdPort=16818
SlurmUser=root
AuthType=auth/munge
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/slurmctld.log
SlurmdLogFile=$work/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
MpiDefault=none
ReturnToService=2
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=smoke Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
say "one-node cluster: $host, $cpus CPUs, $mem MB, config $SLURM_CONF"
slurmctld -D -i >"$work/slurmctld.out" 2>&1 &
started+=($!)
slurmd -D >"$work/slurmd.out" 2>&1 &
started+=($!)
for _ in $(seq 100); do
  state=$(sinfo -h -n "$host" -o %T 2>/dev/null || true)
  [ "$state" = idle ] && break
  sleep 0.2
done
if [ "${state:-}" != idle ]; then
  say "the node did not come up (state '${state:-none}')"
  tail -n 20 "$work"/slurmctld.log "$work"/slurmd.log "$work"/*.out 2>/dev/null || true
  say FAIL
  exit 1
fi
say "node $host is idle"

# The job script exactly as docs/verification.md gives it, on 12 samples instead of 10000.
doc=$root/docs/verification.md
block() {  # the indented block after the first line of the doc containing $1
  awk -v m="$1" 'f && /^    / { print substr($0, 5); b = 1; next } b { exit } index($0, m) { f = 1 }' "$doc"
}
job=$(block "Slurm job array, submitted")
unsharded=$(block "the same CSV and report as the unsharded run")
merge='vsfc merge shard-*.csv -o samples.csv --report report.json'
grep -qF "$merge" "$doc" || { say "the doc no longer says: $merge"; exit 2; }
[ -n "$job" ] && [ -n "$unsharded" ] || { say "no job script or unsharded run in $doc"; exit 2; }
mkdir -p "$work/array" "$work/whole"
ln -s "$root/cases" "$work/array/cases"
ln -s "$root/cases" "$work/whole/cases"
printf '%s\n' "${job/--samples 10000/--samples 12}" >"$work/array/job.sh"
printf '%s\n' "${unsharded/--samples 10000/--samples 12}" >"$work/whole/run.sh"
export PATH=$build:$PATH
say "job script (from the doc):"
sed 's/^/    /' "$work/array/job.sh"

t0=$(date +%s.%N)
cd "$work/array"
status=0
timeout 600 sbatch --wait --array=1-4 --cpus-per-task=1 --output="$work/array/task-%a.log" \
  job.sh || status=$?
t1=$(date +%s.%N)
say "sbatch --wait --array=1-4 --cpus-per-task=1 job.sh: exit $status after" \
  "$(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.1f", b - a }') s"
for f in "$work"/array/task-*.log; do
  say "$(basename "$f"): $(tail -n 1 "$f")"
done
eval "$merge" || status=$?
cd "$work/whole"
bash -e run.sh >run.log 2>&1 || status=$?
tail -n 1 run.log | sed 's/^/slurm-smoke: unsharded: /'
if [ "$status" -eq 0 ] && cmp "$work/array/samples.csv" "$work/whole/samples.csv" &&
  cmp "$work/array/report.json" "$work/whole/report.json"; then
  say "merged CSV ($(wc -l <"$work/array/samples.csv") lines) and report equal the unsharded run's"
  say PASS
  rm -rf "$work"
  exit 0
fi
say "FAIL (files kept in $work)"
exit 1
