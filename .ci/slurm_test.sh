#!/usr/bin/env bash
# A real one-node Slurm cluster on localhost for CI: munged, slurmctld and slurmd with state,
# spool and logs in a temporary folder. Submits a 4-task array through
# `ridepop slurm evaluate --submit`, checks the merged CSV equals the single-process run byte
# for byte, then removes one shard, checks that `merge` names it and that resubmitting that
# task alone completes the set; then makes one task fail for real and checks that the
# afterok merge is cancelled, the report job names the shard and a rerun completes it.
# Stops every daemon it started, by pid. Under CI=true it fails if the cluster cannot start;
# elsewhere it skips with a message.
set -euo pipefail
cd "$(dirname "$0")/.."
RIDEPOP="$PWD/target/release/ridepop"
fail_or_skip() {
  if [ "${CI:-}" = "true" ]; then echo "slurm test: $1" >&2; exit 1; fi
  echo "slurm test skipped: $1" >&2; exit 0
}
if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
  if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null; then
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq && apt-get install -y -qq slurm-wlm munge >/dev/null
  fi
fi
command -v slurmctld >/dev/null && command -v munged >/dev/null || fail_or_skip "slurm-wlm and munge are not installed"
[ -x "$RIDEPOP" ] || cargo build --release -q

T="$(mktemp -d /tmp/ridepop-slurm.XXXXXX)"
PIDS=()
cleanup() {
  for p in "${PIDS[@]}"; do kill "$p" 2>/dev/null || true; done
  for p in "${PIDS[@]}"; do
    for _ in $(seq 50); do kill -0 "$p" 2>/dev/null || break; sleep 0.1; done
    kill -9 "$p" 2>/dev/null || true
  done
  rm -rf "$T"
}
trap cleanup EXIT
mkdir -p "$T"/{state,spool,log,munge,work}
HOST="$(hostname -s)"
CPUS="$(nproc)"
MEM="$(awk '/MemTotal/ {print int($2 / 1024 / 2)}' /proc/meminfo)"

# munge: a private key and socket (no system service needed).
dd if=/dev/urandom of="$T/munge/munge.key" bs=1024 count=1 status=none
chmod 600 "$T/munge/munge.key"
munged --force --key-file="$T/munge/munge.key" --socket="$T/munge/munge.socket" \
  --pid-file="$T/munge/munged.pid" --log-file="$T/log/munged.log" --seed-file="$T/munge/seed" \
  || fail_or_skip "munged did not start: $(cat "$T/log/munged.log" 2>/dev/null)"
for _ in $(seq 50); do [ -s "$T/munge/munged.pid" ] && break; sleep 0.1; done
PIDS+=("$(cat "$T/munge/munged.pid")")

cat > "$T/slurm.conf" <<CONF
ClusterName=ridepop-ci
SlurmctldHost=$HOST
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$T/munge/munge.socket
CredType=cred/munge
SlurmctldPort=16817
SlurmdPort=16818
StateSaveLocation=$T/state
SlurmdSpoolDir=$T/spool
SlurmctldPidFile=$T/slurmctld.pid
SlurmdPidFile=$T/slurmd.pid
SlurmctldLogFile=$T/log/slurmctld.log
SlurmdLogFile=$T/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SchedulerType=sched/builtin
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
MpiDefault=none
ReturnToService=2
NodeName=$HOST CPUs=$CPUS RealMemory=$MEM State=UNKNOWN
PartitionName=ci Nodes=$HOST Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF="$T/slurm.conf"
slurmctld -f "$SLURM_CONF" || fail_or_skip "slurmctld did not start: $(tail -5 "$T/log/slurmctld.log" 2>/dev/null)"
for _ in $(seq 50); do [ -s "$T/slurmctld.pid" ] && break; sleep 0.1; done
PIDS+=("$(cat "$T/slurmctld.pid")")
slurmd -f "$SLURM_CONF" || fail_or_skip "slurmd did not start: $(tail -5 "$T/log/slurmd.log" 2>/dev/null)"
for _ in $(seq 50); do [ -s "$T/slurmd.pid" ] && break; sleep 0.1; done
PIDS+=("$(cat "$T/slurmd.pid")")
for _ in $(seq 100); do
  sinfo -h -o %t 2>/dev/null | grep -qE '^(idle|mix|alloc)' && break
  sleep 0.2
done
sinfo -h -o %t | grep -qE '^(idle|mix|alloc)' || fail_or_skip "the node did not come up: $(sinfo 2>&1; tail -5 "$T/log/slurmd.log")"

# The job: 11 designs × 2 speeds × 2 seeds, 4 shards.
cd "$T/work"
{ echo "k_s,c_s,label"; for i in $(seq 0 10); do echo "$((12000 + 2000 * i)),$((400 + 50 * i)),d$i"; done; } > d.csv
FLAGS=(--designs d.csv --backend cpu --duration 0.3 --speed 60,90 --road-seed 0..1)
"$RIDEPOP" evaluate "${FLAGS[@]}" --out single.csv --quiet
# The work folder's name has a space, as users' paths do: every script line and #SBATCH
# option has to quote it.
ids="$("$RIDEPOP" slurm evaluate --shards 4 --submit --workdir "$T/work/job 1" "${FLAGS[@]}" --log-every 0 --out merged.csv)"
array_id="$(echo "$ids" | awk '/array job/ {print $3}')"
merge_id="$(echo "$ids" | awk '/merge job/ {print $3}')"
report_id="$(echo "$ids" | awk '/report job/ {print $3}')"
echo "slurm test: submitted array $array_id, merge $merge_id and report $report_id"
wait_for() {
  for _ in $(seq 600); do
    squeue -h -j "$1" 2>/dev/null | grep -q . || return 0
    sleep 0.2
  done
  echo "slurm test: job $1 did not finish: $(squeue; tail -20 "$T/log/slurmctld.log")" >&2
  return 1
}
wait_for "$array_id"
wait_for "$merge_id"
wait_for "$report_id"
[ ! -e "job 1/logs/report.log" ] || { echo "slurm test: the report job ran although every task succeeded" >&2; exit 1; }
cmp single.csv merged.csv || { echo "slurm test: merged CSV differs from the single-process run" >&2; cat "job 1"/logs/*.log >&2; exit 1; }
[ -e "job 1/logs/part-1.log" ] || { echo "slurm test: no task log in the folder with a space: $(ls -R "$T/work" 2>&1)" >&2; exit 1; }
grep -q "runs (100 %)" "job 1/logs/part-1.log" || { echo "slurm test: the task log has no progress line: $(cat "job 1/logs/part-1.log")" >&2; exit 1; }
echo "slurm test: merged CSV equals the single-process run"

# Lose shard 3: merge names it; resubmitting that task alone completes the set.
rm "job 1/part-3.csv" "job 1/part-3.csv.manifest.json"
if bash "job 1/merge.sh" > merge.out 2>&1; then echo "slurm test: merge accepted a missing shard" >&2; exit 1; fi
grep -q "shard 3/4" merge.out || { echo "slurm test: merge did not name shard 3: $(cat merge.out)" >&2; exit 1; }
again="$(sbatch --parsable --array=3 "job 1/array.sh")"
wait_for "$again"
rm merged.csv
bash "job 1/merge.sh"
cmp single.csv merged.csv || { echo "slurm test: the resubmitted set differs" >&2; exit 1; }
echo "slurm test: merge named the missing shard; resubmitting task 3 completed the set"

# A task that really fails (its output path is a folder): the afterok merge never runs and
# Slurm cancels it, the report job names the shard; rerunning it and then the merge completes.
mkdir -p job2/part-2.csv
ids="$("$RIDEPOP" slurm evaluate --shards 4 --submit --workdir "$T/work/job2" "${FLAGS[@]}" --out merged2.csv)"
for id in $(echo "$ids" | awk '/job/ {print $3}'); do wait_for "$id"; done
merge2="$(echo "$ids" | awk '/merge job/ {print $3}')"
scontrol show job "$merge2" | grep -q "JobState=CANCELLED" || { echo "slurm test: the merge job of the failed run was not cancelled: $(scontrol show job "$merge2")" >&2; exit 1; }
[ ! -e merged2.csv ] || { echo "slurm test: the merge ran although task 2 failed" >&2; exit 1; }
grep -q "shard 2/4" job2/logs/report.log || { echo "slurm test: the report did not name shard 2: $(cat job2/logs/report.log 2>&1)" >&2; exit 1; }
rmdir job2/part-2.csv
again="$(sbatch --parsable --array=2 job2/array.sh)"
merge_again="$(sbatch --parsable --dependency=afterok:"$again" job2/merge.sh)"
wait_for "$again"
wait_for "$merge_again"
cmp single.csv merged2.csv || { echo "slurm test: the set completed after the failure differs" >&2; exit 1; }
echo "slurm test: a failed task cancelled the merge, the report named it, the rerun completed the set"
echo "slurm: 1 passed, 0 failed"
