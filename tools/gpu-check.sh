#!/usr/bin/env bash
# First light on a GPU: the adapter, the parity tests against it, and `mazerl bench --backend gpu`
# at the sizes of docs/performance.md's predictions, in one JSON with the adapter beside each figure.
#
#   tools/gpu-check.sh --build            here (Rust toolchain): fill .device/ (git-ignored) with the
#                                         release mazerl, the integration-test binary, the Vulkan
#                                         loader package and this script
#   bash tools/gpu-check.sh [--quick]     on the GPU machine, in the repository root with .device/
#                                         beside it: no toolchain needed, results in $OUT (default
#                                         /tmp/gpu-check): gpu-check.json, gpu-tests.log, bench-*.err
#
# The GPU machine needs the NVIDIA driver only: when no Vulkan loader is installed, the one in
# .device/ is unpacked (dpkg -x, as ../shared/device/README.md says) and the NVIDIA ICD named. A
# machine with any other Vulkan driver (lavapipe included, for trying the flow) works the same way;
# a software adapter's rows are marked `"software": true` and say nothing about a GPU's speed.
# --quick: small sizes and one timed run a row (tries the whole flow in a few minutes on lavapipe).
# GPU_CHECK_TEST_TIMEOUT, GPU_CHECK_BENCH_TIMEOUT: seconds allowed to the tests and to each bench
# invocation (default 240 and 150). Exit status: 0 when the tests passed and every bench part ran.
set -uo pipefail

# Run as tools/gpu-check.sh or as its copy .device/gpu-check.sh: either way the repository root is
# one folder up and .device/ sits in it.
root=$(cd "$(dirname "$0")/.." && pwd)
dev="$root/.device"

# Shell-quoted JSON string of $1 (backslash, quote and control characters escaped).
json_str() {
  local s=$1
  s=${s//\\/\\\\}
  s=${s//\"/\\\"}
  s=${s//$'\t'/\\t}
  s=${s//$'\r'/\\r}
  s=${s//$'\n'/\\n}
  printf '"%s"' "$(printf '%s' "$s" | tr -d '\000-\010\013\014\016-\037')"
}

build() {
  set -e
  cd "$root"
  local shared=${MAZERL_DEVICE_SHARED:-}
  if [ -z "$shared" ]; then
    for d in "$root/../shared/device" "$root/../../shared/device" /work/shared/device; do
      if ls "$d"/libvulkan1_*.deb >/dev/null 2>&1; then shared=$d; break; fi
    done
  fi
  if [ -z "$shared" ] || ! ls "$shared"/libvulkan1_*.deb >/dev/null 2>&1; then
    echo "gpu-check --build: no libvulkan1_*.deb found; set MAZERL_DEVICE_SHARED to the folder that has it" >&2
    exit 2
  fi
  if ! git check-ignore -q .device; then
    echo "gpu-check --build: .device is not git-ignored here; add /.device to .gitignore first" >&2
    exit 2
  fi
  echo "== cargo build --release --bin mazerl"
  cargo build --release --bin mazerl
  echo "== cargo test --workspace --no-run (profile test, as CI builds them; the integration tests are target it)"
  local exe
  exe=$(cargo test --workspace --no-run --message-format=json 2>/dev/null \
    | python3 -c 'import json,sys
for l in sys.stdin:
    try: m=json.loads(l)
    except Exception: continue
    if m.get("reason")=="compiler-artifact" and m.get("executable") and m["target"]["name"]=="it":
        print(m["executable"])')
  if [ -z "$exe" ] || [ ! -x "$exe" ]; then
    echo "gpu-check --build: the integration-test binary was not built (run cargo test --test it --no-run)" >&2
    exit 1
  fi
  rm -rf "$dev"
  mkdir -p "$dev"
  cp target/release/mazerl "$dev/mazerl"
  mkdir -p "$dev/tests"
  cp "$exe" "$dev/tests/it"
  strip "$dev/mazerl" "$dev/tests/it" 2>/dev/null || true
  cp "$shared"/libvulkan1_*.deb "$dev/"
  cp "$root/tools/gpu-check.sh" "$dev/gpu-check.sh"
  # ../shared/device/README.md's entry point.
  printf '#!/usr/bin/env bash\nexec bash "$(dirname "$0")/gpu-check.sh" "$@"\n' > "$dev/on-gpu.sh"
  # Tests find mazes and golden files through CARGO_MANIFEST_DIR, baked in at compile time.
  printf '%s\n' "$root" > "$dev/build_root"
  {
    echo "commit $(git rev-parse HEAD)$(git diff --quiet HEAD -- src shaders tests Cargo.toml Cargo.lock || echo ' (uncommitted changes)')"
    echo "built $(date -u +%Y-%m-%dT%H:%M:%SZ) on $(uname -n)"
    rustc --version
  } > "$dev/manifest"
  du -sh "$dev"
  echo "carry .device (git-ignored) and run in the repository root: bash tools/gpu-check.sh"
}

run() {
  local quick=$1
  local out=${OUT:-/tmp/gpu-check}
  mkdir -p "$out"
  cd "$root"
  for f in mazerl tests/it build_root; do
    if [ ! -e "$dev/$f" ]; then
      echo "gpu-check: $dev/$f is missing; build it on a machine with Rust: tools/gpu-check.sh --build" >&2
      exit 2
    fi
  done
  # Vulkan: the loader from .device when none is installed, and the NVIDIA ICD when it is there.
  if ! ldconfig -p 2>/dev/null | grep -q 'libvulkan\.so\.1'; then
    for f in "$dev"/libvulkan1_*.deb; do
      [ -e "$f" ] && dpkg -x "$f" / && ldconfig
    done
  fi
  local icd=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
  if [ -z "${VK_DRIVER_FILES:-}" ] && [ -e "$icd" ]; then
    export VK_DRIVER_FILES=$icd
  fi
  export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/tmp/xdg-runtime}"
  mkdir -p "$XDG_RUNTIME_DIR" && chmod 700 "$XDG_RUNTIME_DIR"
  # The tests' baked-in repository path points here when it does not exist on this machine.
  local broot
  broot=$(cat "$dev/build_root")
  if [ ! -e "$broot" ]; then
    mkdir -p "$(dirname "$broot")" && ln -s "$root" "$broot"
  fi

  echo "== adapter"
  local smi="" devices
  if command -v nvidia-smi >/dev/null; then
    smi=$(nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader 2>&1)
    echo "$smi"
  fi
  devices=$("$dev/mazerl" devices --json 2> "$out/devices.err")
  local devices_rc=$?
  echo "$devices"
  # The adapter `--backend gpu` takes: the first hardware one, else the first one listed.
  local adapter="" software=true name="" line
  while IFS= read -r line; do
    case $line in
      *'"name": "'*) name=${line#*\"name\": \"}; name=${name%\",} ;;
      *'"software": false'*) if [ "$software" = true ]; then adapter=$name; software=false; fi ;;
      *'"software": true'*) [ -z "$adapter" ] && adapter=$name ;;
    esac
  done <<< "$devices"
  { [ -n "$smi" ] && echo "$smi"; echo "$devices"; } > "$out/info.txt"
  if [ "$devices_rc" -ne 0 ] || [ -z "$adapter" ]; then
    echo "gpu-check: no GPU adapter found ($(cat "$out/devices.err")); is the driver's Vulkan ICD installed?" >&2
  fi

  echo "== parity tests, MAZERL_REQUIRE_GPU=1"
  # Every test that runs a kernel on the GPU against the CPU path: the parity modules, the learners'
  # snapshots and the RNG.
  local filters=(dqn_parity:: env_parity:: q_parity:: learner:: rng::)
  local t0 t1 tests_rc
  t0=$(date +%s)
  MAZERL_REQUIRE_GPU=1 timeout "${GPU_CHECK_TEST_TIMEOUT:-240}" "$dev/tests/it" "${filters[@]}" > "$out/gpu-tests.log" 2>&1
  tests_rc=$?
  t1=$(date +%s)
  local summary passed failed ignored
  summary=$(grep -m1 '^test result:' "$out/gpu-tests.log" || echo "test result: none (exit $tests_rc)")
  passed=$(echo "$summary" | sed -n 's/.* \([0-9]*\) passed.*/\1/p')
  failed=$(echo "$summary" | sed -n 's/.* \([0-9]*\) failed.*/\1/p')
  ignored=$(echo "$summary" | sed -n 's/.* \([0-9]*\) ignored.*/\1/p')
  echo "$summary ($((t1 - t0)) s)"
  grep -E '^test .* FAILED$|panicked' "$out/gpu-tests.log" | head -20

  echo "== mazerl bench --backend gpu"
  # The sizes of docs/performance.md's predictions: Q-learning and env stepping at 65,536 and
  # 262,144; DQN at 64, 450 (Table 5's RL reading) and 1024 networks, h = 10, 20 and 30.
  local parts
  if [ "$quick" = 1 ]; then
    parts=("--sizes 4096 --dqn-sizes 4 --dqn-hidden 10" "--sizes 1 --dqn-sizes 4 --dqn-hidden 30")
    parts=("${parts[@]/%/ --quick}")
  else
    parts=("--sizes 65536,262144 --dqn-sizes 1 --dqn-hidden 10"
      "--sizes 1 --dqn-sizes 64,450,1024 --dqn-hidden 10"
      "--sizes 1 --dqn-sizes 64,450,1024 --dqn-hidden 20"
      "--sizes 1 --dqn-sizes 64,450,1024 --dqn-hidden 30")
  fi
  local rows="" errors="" i=0 p brc bench_failed=0
  for p in "${parts[@]}"; do
    i=$((i + 1))
    echo "-- mazerl bench --backend gpu --json $p"
    # shellcheck disable=SC2086 # $p is a list of options
    timeout "${GPU_CHECK_BENCH_TIMEOUT:-150}" "$dev/mazerl" bench --backend gpu --json $p \
      > "$out/bench-$i.json" 2> "$out/bench-$i.err"
    brc=$?
    grep -v '^note:' "$out/bench-$i.err" | tail -20
    if [ "$brc" -eq 0 ]; then
      local body
      body=$(sed 's/^\[//; s/\]$//' "$out/bench-$i.json")
      [ -n "$body" ] && rows=${rows:+$rows,}$body
    else
      bench_failed=1
      local why="exit $brc"
      [ "$brc" -eq 124 ] && why="timed out after ${GPU_CHECK_BENCH_TIMEOUT:-150} s"
      errors=${errors:+$errors,}"{\"options\":$(json_str "--backend gpu $p"),\"error\":$(json_str "$why: $(tail -3 "$out/bench-$i.err")")}"
    fi
  done

  {
    echo "{"
    echo "  \"schema\": \"mazerl-gpu-check/1\","
    echo "  \"adapter\": $(json_str "$adapter"),"
    echo "  \"software\": $software,"
    echo "  \"nvidia_smi\": $(json_str "$smi"),"
    echo "  \"build\": $(json_str "$(cat "$dev/manifest" 2>/dev/null)"),"
    echo "  \"host\": $(json_str "$(uname -n); $(nproc) cores; $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')"),"
    echo "  \"date\": \"$(date -u +%Y-%m-%dT%H:%M:%SZ)\","
    echo "  \"devices\": ${devices:-null},"
    echo "  \"tests\": {\"command\": $(json_str "MAZERL_REQUIRE_GPU=1 .device/tests/it ${filters[*]}"), \"exit\": $tests_rc, \"passed\": ${passed:-0}, \"failed\": ${failed:-0}, \"ignored\": ${ignored:-0}, \"seconds\": $((t1 - t0)), \"adapter\": $(json_str "$adapter"), \"log\": \"gpu-tests.log\"},"
    echo "  \"bench\": [$rows],"
    echo "  \"bench_errors\": [$errors]"
    echo "}"
  } > "$out/gpu-check.json"
  echo "== wrote $out/gpu-check.json"
  if [ "$tests_rc" -ne 0 ] || [ "$bench_failed" -ne 0 ] || [ -z "$adapter" ]; then
    exit 1
  fi
}

case "${1:-}" in
  --build) build ;;
  --quick) run 1 ;;
  "") run 0 ;;
  -h | --help) sed -n '2,18p' "$0" | sed 's/^# \{0,1\}//' ;;
  *)
    echo "gpu-check: unknown option '$1' (use --build, --quick or none)" >&2
    exit 2
    ;;
esac
