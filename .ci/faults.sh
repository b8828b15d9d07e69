#!/usr/bin/env bash
# CI: fault injection on `mazerl sweep run`. Every trial must end identical to the uninterrupted
# sweep on every field but timing (lines sorted by id):
#   - kill -9 at $KILLS (default 20) random moments, each followed by --resume (odd trials kill the
#     resume too, at another random moment, before the final resume);
#   - the same for a halving and a PBT sweep ($SEARCH_KILLS each, default 8), whose runs go on
#     from state files saved at each rung or interval;
#   - SIGINT: exit 130, then --resume;
#   - a full disk: a small tmpfs in a private mount namespace (unshare -m, needs root): a clear
#     error, then the same --resume after the tmpfs grows;
#   - two concurrent writers on one folder: the second is refused, naming the first one's pid;
#   - kill -9 during `sweep merge`: the folder is whole or refused in one line, never short;
#   - SIGINT between batches (runs of one dispatch each): exit 130 before the next batch, then
#     --resume to the uninterrupted result;
#   - every file output of every command into a FIFO whose reader was started first
#     (`cat f > got &`): the reader gets what a regular file gets, and nothing hangs;
#   - endless inputs (/dev/zero as a maze, as a spec's maze, as a spec): refused at the size limit.
# Usage: bash .ci/faults.sh   (builds mazerl with cargo unless MAZERL names a binary)
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
KILLS=${KILLS:-20}
D=${FAULTS_DIR:-/tmp/mazerl-faults}
fail() { echo "faults.sh: FAILED: $*" >&2; exit 1; }
say() { echo "[faults] $*"; }

if [ -z "${MAZERL:-}" ]; then
  cargo build --quiet --bin mazerl
  MAZERL=$ROOT/target/debug/mazerl
fi
export MAZERL_BACKEND=cpu
rm -rf "$D"; mkdir -p "$D"

"$MAZERL" maze gen --width 21 --height 21 --seed 3 --out "$D/maze.txt" 2>/dev/null
SPEC=$D/faults.toml
cat > "$SPEC" <<EOF
algorithm = "q"
name = "faults"
seed = 17
repeats = 8
[fixed]
maze = "$D/maze.txt"
episodes = 150
max_steps = 2000
[grid]
alpha = [0.3, 0.9]
no_epsilon = [false, true]
EOF

canon() {  # canon DIR: runs.jsonl without timing, sorted by id, one run once
  python3 - "$1/runs.jsonl" <<'EOF'
import json, sys
rows = []
for line in open(sys.argv[1]):
    r = json.loads(line)
    del r["timing"]
    rows.append((r["id"], json.dumps(r, sort_keys=True)))
rows.sort()
ids = [i for i, _ in rows]
assert len(ids) == len(set(ids)), "a run appears twice"
for _, r in rows:
    print(r)
EOF
}
same() {  # same DIR WHAT: DIR equals the reference
  canon "$1" > "$1.canon" || fail "$2: unreadable runs.jsonl"
  cmp -s "$1.canon" "$D/ref.canon" || fail "$2: differs from the uninterrupted sweep"
}

t0=$(date +%s%N)
"$MAZERL" sweep run "$SPEC" --out "$D/ref" --batch 2 2>/dev/null
ms=$(( ($(date +%s%N) - t0) / 1000000 ))
canon "$D/ref" > "$D/ref.canon"
[ "$(wc -l < "$D/ref.canon")" = 32 ] || fail "the reference sweep does not hold 32 runs"
say "reference: 32 runs in $ms ms"

# Starts the sweep of spec $3 (default $SPEC) into $1 in the background, kills it with signal $2
# after a random delay below $4 ms (default: the reference run's time), and returns its exit status.
interrupt() {
  local out=$1 sig=$2 spec=${3:-$SPEC} t=${4:-$ms} pid delay rc
  "$MAZERL" sweep run "$spec" --out "$out" --batch 2 --resume 2>>"$D/log" &
  pid=$!
  delay=$(awk -v ms="$t" -v r="$RANDOM" 'BEGIN { printf "%.3f", r / 32768 * ms / 1000 }')
  sleep "$delay"
  kill "-$sig" "$pid" 2>/dev/null || true
  rc=0; wait "$pid" 2>/dev/null || rc=$?
  echo "$rc"
}

killed=0
for i in $(seq 1 "$KILLS"); do
  out=$D/kill-$i
  rc=$(interrupt "$out" KILL)
  [ "$rc" = 137 ] && killed=$((killed + 1))
  [ $((i % 2)) = 1 ] && interrupt "$out" KILL >/dev/null
  "$MAZERL" sweep run "$SPEC" --out "$out" --batch 3 --resume 2>>"$D/log" || fail "resume after kill $i"
  same "$out" "kill -9 trial $i"
done
[ "$killed" -ge $((KILLS / 2)) ] || fail "only $killed of $KILLS kills hit a running sweep; slow the spec"
say "kill -9: $KILLS trials ($killed killed mid-run), each resumed to the uninterrupted result"

# Halving and PBT keep their agents in state files between boundaries: a kill at any moment,
# then --resume, must end with the records of the uninterrupted sweep and no state left behind.
SEARCH_KILLS=${SEARCH_KILLS:-8}
for kind in halving pbt; do
  S=$D/$kind.toml
  {
    printf 'algorithm = "q"\nname = "%s"\nseed = 23\nrepeats = 2\n' "$kind"
    printf '[fixed]\nmaze = "%s"\nepisodes = 150\nmax_steps = 2000\n' "$D/maze.txt"
    printf '[sample]\ncount = 16\nalpha = { low = 0.1, high = 1.0 }\nepsilon = { low = 0.01, high = 0.5, log = true }\n'
    if [ "$kind" = halving ]; then
      printf '[schedule]\nkind = "halving"\nrungs = [30, 80]\nkeep = 0.5\n'
    else
      printf '[schedule]\nkind = "pbt"\ninterval = 30\nquantile = 0.25\n'
    fi
  } > "$S"
  t0=$(date +%s%N)
  "$MAZERL" sweep run "$S" --out "$D/$kind-ref" --batch 2 2>>"$D/log" || fail "$kind reference sweep"
  t=$(( ($(date +%s%N) - t0) / 1000000 ))
  canon "$D/$kind-ref" > "$D/$kind-ref.canon"
  [ "$(wc -l < "$D/$kind-ref.canon")" = 32 ] || fail "the $kind reference sweep does not hold 32 runs"
  killed=0
  for i in $(seq 1 "$SEARCH_KILLS"); do
    out=$D/$kind-kill-$i
    rc=$(interrupt "$out" KILL "$S" "$t")
    [ "$rc" = 137 ] && killed=$((killed + 1))
    [ $((i % 2)) = 1 ] && interrupt "$out" KILL "$S" "$t" >/dev/null
    "$MAZERL" sweep run "$S" --out "$out" --batch 3 --resume 2>>"$D/log" || fail "$kind: resume after kill $i"
    canon "$out" > "$out.canon"
    cmp -s "$out.canon" "$D/$kind-ref.canon" || fail "$kind kill -9 trial $i: differs from the uninterrupted sweep"
    [ ! -e "$out/state" ] || fail "$kind kill -9 trial $i: $out/state left behind"
  done
  [ "$killed" -ge $((SEARCH_KILLS / 2)) ] || fail "$kind: only $killed of $SEARCH_KILLS kills hit a running sweep"
  say "kill -9 of a $kind sweep: $SEARCH_KILLS trials ($killed killed mid-run, reference $t ms), each resumed to the uninterrupted result"
done

out=$D/sigint
"$MAZERL" sweep run "$SPEC" --out "$out" --batch 2 2>>"$D/log" &
pid=$!
for _ in $(seq 200); do [ -s "$out/runs.jsonl" ] && break; sleep 0.01; done
kill -INT "$pid"
rc=0; wait "$pid" || rc=$?
[ "$rc" = 130 ] || fail "SIGINT: exit $rc, not 130"
"$MAZERL" sweep run "$SPEC" --out "$out" --resume 2>>"$D/log" || fail "resume after SIGINT"
same "$out" "SIGINT"
say "SIGINT: exit 130, resumed to the uninterrupted result"

# A full disk: the first run fills a 48 KiB tmpfs, the resume runs after it grows to 8 MiB.
unshare -m bash -euc '
  mkdir -p "$0/disk"
  mount -t tmpfs -o size=48k tmpfs "$0/disk"
  rc=0; "$1" sweep run "$2" --out "$0/disk/out" --batch 2 2>"$0/full.err" || rc=$?
  [ "$rc" != 0 ] || { echo "a full disk was not reported"; exit 1; }
  grep -q "No space left" "$0/full.err" || { cat "$0/full.err"; exit 1; }
  [ "$(grep -c . "$0/full.err")" -le 3 ] || { cat "$0/full.err"; exit 1; }
  mount -o remount,size=8m "$0/disk"
  "$1" sweep run "$2" --out "$0/disk/out" --resume 2>>"$0/log"
  cp -r "$0/disk/out" "$0/full"
' "$D" "$MAZERL" "$SPEC" || fail "full disk"
same "$D/full" "full disk"
say "full disk: $(tail -n 1 "$D/full.err")"
say "full disk: resumed after space was freed to the uninterrupted result"

out=$D/two
"$MAZERL" sweep run "$SPEC" --out "$out" --batch 1 2>>"$D/log" &
pid=$!
for _ in $(seq 500); do [ "$(cat "$out/.mazerl.lock" 2>/dev/null)" = "$pid" ] && break; sleep 0.01; done
rc=0; msg=$("$MAZERL" sweep run "$SPEC" --out "$out" --resume 2>&1) || rc=$?
wait "$pid" || fail "the first writer failed"
[ "$rc" = 1 ] && grep -q "in use by another mazerl process (pid $pid)" <<<"$msg" || fail "second writer: rc $rc: $msg"
same "$out" "two writers"
say "two writers: the second refused: $(grep error <<<"$msg")"
# SIGINT between batches: 2000 runs of 5 episodes, one batch each, so every batch ends in one
# dispatch and only the check between batches can see the flag.
SHORT=$D/short.toml
cat > "$SHORT" <<EOF
algorithm = "q"
name = "short"
seed = 5
repeats = 2000
[fixed]
maze = "$D/maze.txt"
episodes = 5
max_steps = 50
EOF
out=$D/short
"$MAZERL" sweep run "$SHORT" --out "$out" --batch 1 2>>"$D/log" &
pid=$!
for _ in $(seq 1000); do [ "$(cat "$out/runs.jsonl" 2>/dev/null | wc -l)" -ge 3 ] && break; sleep 0.01; done
kill -INT "$pid"
rc=0; wait "$pid" || rc=$?
kept=$(wc -l < "$out/runs.jsonl")
[ "$rc" = 130 ] || fail "SIGINT between batches: exit $rc with $kept of 2000 runs, not 130"
[ "$kept" -lt 2000 ] || fail "SIGINT between batches: all 2000 runs trained"
"$MAZERL" sweep run "$SHORT" --out "$out" --resume --batch 1000 2>>"$D/log" || fail "resume after SIGINT between batches"
"$MAZERL" sweep run "$SHORT" --out "$D/short-ref" --batch 1000 2>>"$D/log" || fail "short reference sweep"
canon "$out" > "$out.canon"
canon "$D/short-ref" > "$D/short-ref.canon"
cmp -s "$out.canon" "$D/short-ref.canon" || fail "SIGINT between batches: differs from the uninterrupted sweep"
say "SIGINT between batches: exit 130 with $kept of 2000 runs kept, resumed to the uninterrupted result"

# kill -9 during a merge: two shards of 40,000 one-episode runs merged, killed at $MERGE_KILLS
# random moments within the uninterrupted merge's time. Each killed folder must be whole (the
# last file was on disk) or refused by `sweep summary` in one line, never summarised short.
MSPEC=$D/merge.toml
cat > "$MSPEC" <<EOF
algorithm = "q"
name = "merge-kill"
seed = 9
repeats = 20000
[fixed]
maze = "$D/maze.txt"
episodes = 1
max_steps = 5
[grid]
alpha = [0.5, 0.9]
EOF
for k in 0 1; do
  "$MAZERL" sweep run "$MSPEC" --out "$D/mshard-$k" --shard "$k/2" --batch 4096 2>>"$D/log" || fail "merge shard $k"
done
t0=$(date +%s%N)
"$MAZERL" sweep merge "$D/mref" "$D/mshard-0" "$D/mshard-1" 2>>"$D/log" || fail "reference merge"
mms=$(( ($(date +%s%N) - t0) / 1000000 ))
MERGE_KILLS=${MERGE_KILLS:-6}
refused=0
for i in $(seq 1 "$MERGE_KILLS"); do
  out=$D/mkill-$i
  "$MAZERL" sweep merge "$out" "$D/mshard-0" "$D/mshard-1" 2>>"$D/log" &
  pid=$!
  sleep "$(awk -v ms="$mms" -v r="$RANDOM" 'BEGIN { printf "%.3f", r / 32768 * ms / 1000 }')"
  kill -KILL "$pid" 2>/dev/null || true
  rc=0; wait "$pid" 2>/dev/null || rc=$?
  src=0; msg=$("$MAZERL" sweep summary "$out" 2>&1) || src=$?
  if [ "$src" = 0 ]; then
    # Whole (the kill may land after the last file is on disk, before the process ends).
    grep -q "40000 of 40000 runs" <<<"$msg" || fail "merge kill $i (exit $rc) summarised short: $msg"
    cmp -s "$out/runs.jsonl" "$D/mref/runs.jsonl" || fail "merge kill $i (exit $rc): runs.jsonl differs from the whole merge"
  else
    [ "$(grep -c . <<<"$msg")" = 1 ] || fail "merge kill $i: not one line: $msg"
    grep -q "MERGE_IN_PROGRESS\|manifest.json" <<<"$msg" || fail "merge kill $i: $msg"
    refused=$((refused + 1))
  fi
done
[ "$refused" -ge 1 ] || fail "every one of $MERGE_KILLS merges finished before its kill; kill sooner"
say "kill -9 during merge: $MERGE_KILLS trials within a $mms ms merge, $refused refused in one line, the rest whole"

# Every file output of every command into a FIFO whose reader (started first) reads until end of
# file: it must get what a regular file gets, and the command must not hang.
M=$D/maze.txt
fifo_outputs=(
  "maze gen --width 9 --height 9 --seed 2 --out @"
  "maze show $M --png @"
  "maze show $M --svg @"
  "maze solve $M --save-v @"
  "train q --maze $M --agents 2 --episodes 20 --save-q @"
  "train dqn --maze $M --agents 2 --iterations 10 --hidden 5 --save-q @"
  "train dqn --maze $M --agents 2 --iterations 10 --hidden 5 --save-weights @"
)
for cmd in "${fifo_outputs[@]}"; do
  # shellcheck disable=SC2086 # the command is split into its words on purpose
  "$MAZERL" ${cmd//@/$D/regular.out} >/dev/null 2>>"$D/log" || fail "$cmd into a file"
  rm -f "$D/out.fifo" "$D/got"
  mkfifo "$D/out.fifo"
  cat "$D/out.fifo" > "$D/got" &
  reader=$!
  rc=0
  # shellcheck disable=SC2086
  timeout 60 "$MAZERL" ${cmd//@/$D/out.fifo} >/dev/null 2>>"$D/log" || rc=$?
  # A reader still waiting for a writer is stopped, so the script itself cannot hang.
  sleep 0.2
  kill "$reader" 2>/dev/null || true
  wait "$reader" 2>/dev/null || true
  [ "$rc" = 0 ] || fail "$cmd into a FIFO: exit $rc (124: hung)"
  cmp -s "$D/got" "$D/regular.out" \
    || fail "$cmd into a FIFO: the reader got $(wc -c < "$D/got") of $(wc -c < "$D/regular.out") bytes"
done
say "FIFO outputs: ${#fifo_outputs[@]} outputs, each read whole by a reader started first"

# Endless inputs: refused at the size limit, in one line naming the file and the limit.
printf 'algorithm = "q"\n[fixed]\nmaze = "/dev/zero"\n' > "$D/zero-maze.toml"
for args in "maze info /dev/zero|64 MiB" "sweep run $D/zero-maze.toml --out $D/zero|64 MiB" \
  "sweep run /dev/zero --out $D/zero|16 MiB"; do
  rc=0
  # shellcheck disable=SC2086
  msg=$(timeout 20 "$MAZERL" ${args%|*} 2>&1) || rc=$?
  { [ "$rc" = 1 ] && grep -q "/dev/zero" <<<"$msg" && grep -q "${args#*|}" <<<"$msg"; } \
    || fail "${args%|*}: exit $rc (124: still reading): $msg"
done
say "endless inputs: $(timeout 20 "$MAZERL" maze info /dev/zero 2>&1 || true)"
echo "faults.sh: OK"
