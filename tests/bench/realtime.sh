#!/usr/bin/env bash
# Realtime timing of exoteachd's control loop: the daemon (holding a posture) and the plant both on
# the wall clock for SECONDS (default 60), once with SCHED_FIFO (the loop at priority 80 with
# mlockall, the plant at 70 through chrt) and once without; prints the loop's wake-up lateness (median, p99, max), overruns, cycles and the
# daemon's resident memory. Each run has its own instance and iceoryx2 root and removes them.
#   tests/bench/realtime.sh [SECONDS]
set -euo pipefail
cd "$(dirname "$0")/../.."
source tests/bench/configs.sh
top=$(pwd)
secs=${1:-60}
cargo build --release --quiet --bin exoteachd --bin exoteach --bin exoteach-plant
bin=${CARGO_TARGET_DIR:-$top/target}/release

run() {
  local fifo=$1 label=$2
  local dir instance
  dir=$(mktemp -d /tmp/exoteach-rtbench.XXXXXX)
  instance="rtbench-$$-$fifo"
  bench_configs "$dir" "$instance" "$fifo"
  "$bin/exoteachd" --config "$dir/exoteach.toml" 2> "$dir/daemon.log" &
  local daemon=$!
  for _ in $(seq 100); do
    "$bin/exoteach" status --config "$dir/exoteach.toml" --timeout-ms 100 > /dev/null 2>&1 && break
    sleep 0.05
  done
  # With SCHED_FIFO the plant gets it too (below the daemon's loop), where chrt is allowed.
  local chrt=()
  if [ "$fifo" -gt 0 ] && chrt -f 70 true 2> /dev/null; then chrt=(chrt -f 70); fi
  "${chrt[@]}" "$bin/exoteach-plant" run --config "$dir/plant.toml" 2> "$dir/plant.log" &
  local plant=$!
  sleep 1
  "$bin/exoteach" hold --config "$dir/exoteach.toml" > /dev/null
  sleep "$secs"
  "$bin/exoteach" status --json --config "$dir/exoteach.toml" > "$dir/status.json"
  local rss hwm
  rss=$(awk '/VmRSS/ {print $2}' "/proc/$daemon/status")
  hwm=$(awk '/VmHWM/ {print $2}' "/proc/$daemon/status")
  kill -TERM "$plant" "$daemon"
  wait "$daemon" || echo "exoteachd exited with $?"
  wait "$plant" || true
  python3 - "$dir/status.json" "$label" "$rss" "$hwm" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
l = s["lateness_ns"]
print(f"{sys.argv[2]:>14}: sched={s['sched']} mode={s['mode']} cycles={s['cycles']} overruns={s['overruns']} "
      f"lateness median={l['median']/1000:.1f}us p99={l['p99']/1000:.1f}us max={l['max']/1000:.1f}us "
      f"rss={int(sys.argv[3])/1024:.1f}MiB peak={int(sys.argv[4])/1024:.1f}MiB")
if s["fault"]:
    print(f"{'':>14}  fault: {s['fault']}")
PY
  grep -h "warning" "$dir/daemon.log" || true
  rm -rf "$dir"
  # iceoryx2 keeps one management segment per instance after its last node is gone.
  rm -f "/dev/shm/$instance".*
}

echo "exoteachd realtime, $secs s per run"
run 80 "SCHED_FIFO"
run 0 "SCHED_OTHER"
