#!/usr/bin/env bash
# Self-test of scripts/slurm-study.sbatch on a real Slurm: a single-node cluster on
# this machine, a small study as a 4-task job array, the merge chained with
# --dependency=afterok, the accounting checked, and the merged results.csv diffed
# byte for byte against an unsharded run.
#
#   scripts/slurm-selftest.sh            # from anywhere; needs root for apt-get
#
# - Installs Debian's Slurm and MUNGE (slurmctld slurmd slurm-client munge) when
#   slurmctld is missing (apt-get update only if the first install fails).
# - Writes a minimal cgroup-free slurm.conf (proctrack/linuxproc, task/none,
#   select/cons_tres, accounting_storage/none, jobcomp/filetxt) for this host under
#   target/slurm-selftest/, on ports 16817/16818 so a real cluster's are not taken.
# - Starts munged (unless one already runs), slurmctld and slurmd, and stops the
#   daemons it started (by their PIDs) on exit, whatever the outcome.
# - Builds firmware-sim in release (or uses $SALATR_BIN).
# - Leaves its files in target/slurm-selftest/ (config, logs, job outputs).
#
# The default study, anova, trains its packs on the fly as most studies do, so the
# shards merge only if each trains the same packs byte for byte (their digests are
# part of the job's identity); correlation, the default before, trains none.
#
# Environment: SLURM_SELFTEST_STUDY (default anova), SLURM_SELFTEST_RUNS (1),
# SLURM_SELFTEST_TIMEOUT (seconds to wait for the jobs, default 900).
# Exit status 0 only if every job COMPLETED with exit code 0:0 and the CSVs match.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
cd "$repo"
study=${SLURM_SELFTEST_STUDY:-anova}
runs=${SLURM_SELFTEST_RUNS:-1}
timeout=${SLURM_SELFTEST_TIMEOUT:-900}
tasks=4
work="$repo/target/slurm-selftest"
t0=$(date +%s)
say() { printf '[slurm-selftest %4ss] %s\n' "$(($(date +%s) - t0))" "$*"; }
die() { say "FAIL: $*"; exit 1; }
trap 'say "FAIL: line $LINENO: $BASH_COMMAND exited $?"' ERR

# --- install -------------------------------------------------------------------
if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null || ! command -v sbatch >/dev/null ||
  ! command -v munged >/dev/null; then
  say "installing slurmctld slurmd slurm-client munge (apt-get)"
  export DEBIAN_FRONTEND=noninteractive
  pkgs=(slurmctld slurmd slurm-client munge)
  apt-get install -y --no-install-recommends "${pkgs[@]}" >"$repo/target/slurm-apt.log" 2>&1 ||
    { apt-get update >>"$repo/target/slurm-apt.log" 2>&1 &&
      apt-get install -y --no-install-recommends "${pkgs[@]}" >>"$repo/target/slurm-apt.log" 2>&1; } ||
    die "apt-get install ${pkgs[*]} failed (log: target/slurm-apt.log)"
fi
say "$(slurmctld -V)"

# --- the binary ------------------------------------------------------------------
# Without $SALATR_BIN the jobs find target/release/firmware-sim through
# $SLURM_SUBMIT_DIR (sbatch runs from the repository root): that lookup is tested.
if [ -n "${SALATR_BIN:-}" ]; then
  bin=$SALATR_BIN
  export SALATR_BIN
else
  say "cargo build --release -p firmware-sim"
  cargo build --release --locked -q -p firmware-sim
  bin="$repo/target/release/firmware-sim"
fi
[ -x "$bin" ] || die "$bin is not an executable"

# --- configuration ---------------------------------------------------------------
rm -rf "$work"
mkdir -p "$work"/{state,spool,log,out}
host=$(hostname -s)
cpus=$(nproc)
mem_mb=$(awk '/MemTotal/ {print int($2 / 1024 * 0.8)}' /proc/meminfo)
export SLURM_CONF="$work/slurm.conf"
cat >"$SLURM_CONF" <<EOF
# Written by scripts/slurm-selftest.sh: one node, this host, no cgroups, no database.
ClusterName=salatr-selftest
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=16817
SlurmdPort=16818
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/log/slurmctld.log
SlurmdLogFile=$work/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
# A merge whose array failed is cancelled (and accounted), not left pending.
DependencyParameters=kill_invalid_depend
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/filetxt
JobCompLoc=$work/jobcomp.txt
MpiDefault=none
ReturnToService=2
SlurmdTimeout=60
InactiveLimit=0
MinJobAge=600
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem_mb State=UNKNOWN
PartitionName=selftest Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF

# --- daemons ---------------------------------------------------------------------
started=()
stop() {
  local pid
  for pid in "${started[@]}"; do kill "$pid" 2>/dev/null || true; done
  for pid in "${started[@]}"; do
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
  done
}
trap stop EXIT

munge_socket=/run/munge/munge.socket.2
if ! munge -n >/dev/null 2>&1; then
  [ -s /etc/munge/munge.key ] || die "/etc/munge/munge.key is missing (the munge package creates it)"
  mkdir -p /run/munge
  chown munge:munge /run/munge 2>/dev/null || true
  say "starting munged"
  if id munge >/dev/null 2>&1; then
    runuser -u munge -- munged --foreground >"$work/log/munged.log" 2>&1 &
  else
    munged --foreground --force >"$work/log/munged.log" 2>&1 &
  fi
  started+=($!)
  for _ in $(seq 50); do munge -n >/dev/null 2>&1 && break; sleep 0.1; done
  munge -n | unmunge >/dev/null || die "munged does not answer on $munge_socket (log: $work/log/munged.log)"
fi
say "starting slurmctld and slurmd (SLURM_CONF=$SLURM_CONF)"
slurmctld -D -i -f "$SLURM_CONF" >"$work/log/slurmctld.out" 2>&1 &
started+=($!)
slurmd -D -f "$SLURM_CONF" >"$work/log/slurmd.out" 2>&1 &
started+=($!)
for _ in $(seq 100); do
  state=$(sinfo -h -n "$host" -o %T 2>/dev/null || true)
  [ "$state" = idle ] && break
  sleep 0.2
done
[ "$state" = idle ] || die "node $host is '${state:-unknown}', not idle (logs: $work/log/)"
say "node $host idle ($cpus CPUs)"

# --- jobs ------------------------------------------------------------------------
# The sbatch script's #SBATCH defaults are for a real cluster (4 CPUs, 8G per
# task); the command line overrides them for this node.
common=(--parsable --chdir="$repo" --cpus-per-task=1 --mem=512M --time=00:30:00 --output="$work/log/%x-%A_%a.out")
array=$(sbatch "${common[@]}" --job-name=selftest-study --array=0-$((tasks - 1)) \
  scripts/slurm-study.sbatch "$study" "$work/out" --runs "$runs")
merge=$(sbatch "${common[@]}" --job-name=selftest-merge --dependency=afterok:"$array" \
  scripts/slurm-study.sbatch --merge "$work/out")
say "submitted array job $array (study $study, --runs $runs, $tasks tasks) and merge job $merge (afterok)"

deadline=$(($(date +%s) + timeout))
while squeue -h -j "$array,$merge" 2>/dev/null | grep -q .; do
  [ "$(date +%s)" -lt "$deadline" ] || { squeue -j "$array,$merge" || true; scancel "$array" "$merge" || true; die "jobs still queued or running after ${timeout}s"; }
  sleep 1
done
say "jobs left the queue"

# --- accounting ------------------------------------------------------------------
# jobcomp/filetxt writes one line per finished job (each array task is one job).
for _ in $(seq 50); do
  [ "$(grep -c . "$work/jobcomp.txt" 2>/dev/null || echo 0)" -ge $((tasks + 1)) ] && break
  sleep 0.1
done
[ -s "$work/jobcomp.txt" ] || die "no job completion records in $work/jobcomp.txt"
field() { tr ' ' '\n' | { grep "^$1=" || true; } | head -1 | cut -d= -f2-; }
bad=0
while IFS= read -r line; do
  id=$(field JobId <<<"$line"); name=$(field Name <<<"$line"); st=$(field JobState <<<"$line")
  ec=$(field ExitCode <<<"$line"); task=$(field ArrayTaskId <<<"$line")
  printf '  job %-4s %-16s task %-4s %-10s exit %s\n' "$id" "$name" "${task:--}" "$st" "$ec"
  { [ "$st" = COMPLETED ] && [ "$ec" = 0:0 ]; } || bad=1
done <"$work/jobcomp.txt"
n_study=$(grep -c 'Name=selftest-study ' "$work/jobcomp.txt" || true)
n_merge=$(grep -c 'Name=selftest-merge ' "$work/jobcomp.txt" || true)
[ "$n_study" -eq "$tasks" ] && [ "$n_merge" -eq 1 ] ||
  die "accounting has $n_study study tasks and $n_merge merge jobs (want $tasks and 1)"
tasks_seen=$(grep "Name=selftest-study .*ArrayJobId=$array " "$work/jobcomp.txt" | grep -o 'ArrayTaskId=[0-9]*' | cut -d= -f2 | sort -n | tr '\n' ' ')
[ "$tasks_seen" = "$(seq -s ' ' 0 $((tasks - 1))) " ] || die "array $array accounted tasks '$tasks_seen', want 0..$((tasks - 1))"
[ "$bad" -eq 0 ] || die "a job did not complete with exit code 0:0 (logs: $work/log/)"
# The merge started only after every array task had ended.
last_task_end=$(grep 'Name=selftest-study ' "$work/jobcomp.txt" | grep -o 'EndTime=[^ ]*' | cut -d= -f2 | sort | tail -1)
merge_start=$(grep 'Name=selftest-merge ' "$work/jobcomp.txt" | grep -o 'StartTime=[^ ]*' | cut -d= -f2)
[[ ! "$merge_start" < "$last_task_end" ]] || die "merge started at $merge_start, before the last task ended ($last_task_end)"
say "accounting: $tasks array tasks and the merge COMPLETED, exit 0:0; merge started $merge_start >= last task end $last_task_end"

# --- the unsharded run -------------------------------------------------------------
say "unsharded run: firmware-sim study $study --runs $runs"
"$bin" study "$study" --out "$work/whole" --runs "$runs" >"$work/log/whole.out" 2>&1 ||
  die "the unsharded run failed (log: $work/log/whole.out)"
[ -s "$work/out/merged/results.csv" ] || die "no merged results.csv in $work/out/merged"
cmp "$work/whole/results.csv" "$work/out/merged/results.csv" ||
  { diff -u "$work/whole/results.csv" "$work/out/merged/results.csv" | head -20; die "merged results.csv differs from the unsharded run"; }
say "merged results.csv ($(wc -l <"$work/whole/results.csv") lines) is byte-identical to the unsharded run"
# The unsharded run trained its own packs. Of the tasks, one trained each set of
# packs into the shared pack cache (the others waited on its lock) and every other
# task read that set from it.
sets_that() { sed -n "s/^ *packs \([^:]*\): .* $1 the pack cache.*/\1/p" "$work"/log/selftest-study-*.out | sort; }
trained=$(sets_that "trained into")
read_sets=$(sets_that "read from")
if [ -n "$trained" ]; then
  [ -z "$(printf '%s\n' "$trained" | uniq -d)" ] ||
    die "a set of packs was trained by more than one task (the pack cache's lock): $(printf '%s\n' "$trained" | uniq -c | tr '\n' ';')"
  expected=$(for s in $trained; do for _ in $(seq $((tasks - 1))); do echo "$s"; done; done | sort)
  [ "$read_sets" = "$expected" ] ||
    die "expected each set of packs read by $((tasks - 1)) tasks, got: $(printf '%s\n' "$read_sets" | uniq -c | tr '\n' ';')"
  say "each of $(printf '%s\n' "$trained" | wc -l) sets of packs trained by one of $tasks tasks into $work/out/pack-cache and read by the other $((tasks - 1))"
else
  say "the study trains no packs"
fi
say "passed"
