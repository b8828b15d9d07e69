#!/usr/bin/env bash
# CI: a real single-node Slurm cluster (munged, slurmctld, slurmd on localhost, no systemd), a small
# sweep submitted as a job array whose tasks run `mazerl sweep run ... --shard auto --resume`, every
# task's state checked, the shards merged and compared with the unsharded sweep bit for bit (timing
# aside); then a stepped array (--array=0-6:2) that every task must refuse before any work; then the
# cluster is shut down. Needs root and apt (Debian 12: Slurm 22.05, munge 0.5). Usage:
#
#   bash .ci/slurm.sh                  # builds mazerl (cargo build) unless MAZERL names a binary
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD

D=${SLURM_CI_DIR:-/tmp/mazerl-slurm-ci}     # all cluster state, logs and sweep folders
H=$(hostname -s)
t0=$(date +%s%N)
stamp() { local ms=$(( ($(date +%s%N) - t0) / 1000000 )); printf '[slurm %3d.%03ds] %s\n' $((ms/1000)) $((ms%1000)) "$*"; }
fail() { echo "slurm.sh: FAILED: $*" >&2; exit 1; }

if [ -z "${MAZERL:-}" ]; then
  cargo build --quiet --bin mazerl
  MAZERL=$ROOT/target/debug/mazerl
fi
[ -x "$MAZERL" ] || fail "no mazerl binary at $MAZERL"
export MAZERL

# ---- install (about 13 s with apt-get update) ----
if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null || ! command -v munged >/dev/null; then
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends slurmctld slurmd slurm-client munge >/dev/null
  stamp "installed slurmctld slurmd slurm-client munge"
fi

# ---- fresh state (old state would bring back old jobs) ----
rm -rf "$D"
mkdir -p "$D"/ctld "$D"/slurmd "$D"/log "$D"/run "$D"/sweep /run/munge
chown slurm:slurm "$D"/ctld "$D"/log "$D"/run
chown munge:munge /run/munge; chmod 0755 /run/munge

# ---- munge ----
[ -s /etc/munge/munge.key ] || mungekey --create --keyfile=/etc/munge/munge.key
chown munge:munge /etc/munge/munge.key /var/log/munge /var/lib/munge
chmod 0400 /etc/munge/munge.key; chmod 0700 /var/log/munge
MUNGED_STARTED=0
if ! munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
  runuser -u munge -- /usr/sbin/munged
  MUNGED_STARTED=1
fi
for _ in $(seq 50); do munge -n 2>/dev/null | unmunge >/dev/null 2>&1 && break; sleep 0.1; done
munge -n | unmunge >/dev/null || fail "munged does not answer"
stamp "munged up"

# ---- slurm.conf ----
mkdir -p /etc/slurm
cat > /etc/slurm/slurm.conf <<EOF
ClusterName=mazerl-ci
SlurmctldHost=$H(127.0.0.1)
SlurmUser=slurm
AuthType=auth/munge
CredType=cred/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
ReturnToService=2
MailProg=/bin/true
MinJobAge=3600
StateSaveLocation=$D/ctld
SlurmdSpoolDir=$D/slurmd
SlurmctldPidFile=$D/run/slurmctld.pid
SlurmdPidFile=$D/run/slurmd.pid
SlurmctldLogFile=$D/log/slurmctld.log
SlurmdLogFile=$D/log/slurmd.log
NodeName=$H NodeAddr=127.0.0.1 CPUs=$(nproc) RealMemory=1000 State=UNKNOWN
PartitionName=debug Nodes=$H Default=YES MaxTime=INFINITE State=UP
EOF

# ---- daemons in the foreground (-D), so $! is each daemon's own pid ----
CTLD_PID= ; SLURMD_PID=
cleanup() {
  set +e
  scancel --quiet --user="$(id -un)" 2>/dev/null
  scontrol shutdown >/dev/null 2>&1
  for p in $SLURMD_PID $CTLD_PID; do
    for _ in $(seq 50); do kill -0 "$p" 2>/dev/null || break; sleep 0.1; done
    kill -0 "$p" 2>/dev/null && kill "$p"
  done
  [ "$MUNGED_STARTED" = 1 ] && munged --stop >/dev/null 2>&1
  stamp "cluster shut down"
}
trap cleanup EXIT

slurmctld -D >"$D/log/slurmctld.stdout" 2>&1 & CTLD_PID=$!
for _ in $(seq 100); do scontrol ping 2>/dev/null | grep -q 'is UP' && break; sleep 0.1; done
scontrol ping | grep -q 'is UP' || { cat "$D/log/slurmctld.log"; fail "slurmctld did not start"; }
slurmd -D >"$D/log/slurmd.stdout" 2>&1 & SLURMD_PID=$!
state=
for _ in $(seq 300); do
  state=$(sinfo -h -n "$H" -o %t 2>/dev/null || true)
  [ "$state" = idle ] && break
  case $state in down*|drain*) scontrol update nodename="$H" state=resume || true ;; esac
  sleep 0.1
done
[ "$state" = idle ] || { sinfo; tail -n 30 "$D/log/slurmd.log"; fail "the node never became idle"; }
stamp "slurmctld (pid $CTLD_PID) and slurmd (pid $SLURMD_PID) up, node idle"

# ---- the sweep: 2 cases x 2 schedules x 5 repeats = 20 runs on the 5x5 maze ----
SPEC=$D/sweep/ci.toml
cat > "$SPEC" <<EOF
algorithm = "q"
name = "slurm-ci"
seed = 13
repeats = 5
[fixed]
maze = "mazes/tiny-5x5.txt"
max_steps = 200
[cases]
alpha = [0.5, 0.9]
episodes = [30, 40]
[grid]
no_epsilon = [false, true]
EOF
export SPEC RESULTS=$D/sweep

# Submits array $1 running the sweep into $RESULTS/$2-<task id>; waits for it to leave the queue
# (not sbatch --wait, which polls slowly and can miss a failed task) and prints each task's record.
submit() {
  local array=$1 prefix=$2 jobid deadline
  jobid=$(sbatch --parsable --array="$array" --chdir="$ROOT" -o "$D/log/$prefix-%A_%a.log" --wrap \
    "\"\$MAZERL\" sweep run \"\$SPEC\" --out \"\$RESULTS/$prefix-\$SLURM_ARRAY_TASK_ID\" --shard auto --resume --backend cpu")
  deadline=$(( $(date +%s) + 300 ))
  while [ -n "$(squeue -h -j "$jobid" -o %i 2>/dev/null)" ]; do
    [ "$(date +%s)" -lt "$deadline" ] || { squeue; fail "array $jobid ($array) timed out"; }
    sleep 0.5
  done
  scontrol -o show job "$jobid"
}

records=$(submit 1-4 shard)
ntasks=$(grep -c . <<<"$records")
nok=$(grep -c 'JobState=COMPLETED .*ExitCode=0:0' <<<"$records" || true)
stamp "array 1-4: $ntasks tasks, $nok COMPLETED with ExitCode=0:0"
if [ "$ntasks" != 4 ] || [ "$nok" != 4 ]; then
  grep -o 'ArrayTaskId=[0-9]*\|JobState=[A-Z_]*\|ExitCode=[0-9:]*' <<<"$records" | paste - - -
  tail -n 20 "$D"/log/shard-*.log
  fail "not every task of the 1-4 array succeeded"
fi
"$MAZERL" sweep merge "$RESULTS/merged" "$RESULTS"/shard-1 "$RESULTS"/shard-2 "$RESULTS"/shard-3 "$RESULTS"/shard-4
"$MAZERL" sweep run "$SPEC" --out "$RESULTS/whole" --backend cpu
python3 - "$RESULTS/merged/runs.jsonl" "$RESULTS/whole/runs.jsonl" <<'EOF'
import json, sys
def canon(path):
    rows = []
    for line in open(path):
        r = json.loads(line)
        del r["timing"]
        rows.append((r["id"], json.dumps(r, sort_keys=True)))
    rows.sort()
    return rows
a, b = canon(sys.argv[1]), canon(sys.argv[2])
assert len(a) == 20, f"merged folder holds {len(a)} runs, not 20"
assert [i for i, _ in a] == list(range(20)), "merged ids are not 0..19 once each"
assert a == b, "merged shards differ from the unsharded sweep"
EOF
stamp "merged 4 shards equal the unsharded sweep (20 runs, every field but timing)"

# ---- a stepped array: tasks 0, 2, 4, 6 must each refuse before any work ----
records=$(submit 0-6:2 stepped)
ntasks=$(grep -c . <<<"$records")
nfailed=$(grep -c 'JobState=FAILED .*ExitCode=1:0' <<<"$records" || true)
stamp "array 0-6:2: $ntasks tasks, $nfailed FAILED with ExitCode=1:0"
[ "$ntasks" = 4 ] && [ "$nfailed" = 4 ] || { echo "$records"; fail "a task of the stepped array did not fail"; }
for log in "$D"/log/stepped-*.log; do
  grep -q -- '--array=0-3' "$log" || { cat "$log"; fail "$log does not name the fix"; }
done
if compgen -G "$RESULTS/stepped-*" >/dev/null; then fail "a stepped task made its folder"; fi
stamp "every task of the stepped array refused, naming --array=0-3, and made nothing"
echo "slurm.sh: OK"
