#!/usr/bin/env bash
# The console's load on the control loop: the daemon (holding a posture) and the plant on the wall
# clock for SECONDS (default 30), once alone and once with `exoteach console` serving CLIENTS
# (default 20) live streams (curl on /api/stream, loopback only). Prints, per run, the loop's
# wake-up lateness (median, p99, max), overruns and cycles, and with the console the frames each
# stream received per second (median, min). Each run has its own instance and root and removes them.
#   [FIFO_PRIORITY=80] tests/bench/console_load.sh [SECONDS] [CLIENTS]
set -euo pipefail
cd "$(dirname "$0")/../.."
source tests/bench/configs.sh
top=$(pwd)
secs=${1:-30}
clients=${2:-20}
profile=${PROFILE:-release}
cargo build --profile "$profile" --quiet --bin exoteachd --bin exoteach --bin exoteach-plant
bin=${CARGO_TARGET_DIR:-$top/target}/$profile

run() {
  local streams=$1 label=$2
  local dir instance port
  dir=$(mktemp -d /tmp/exoteach-consolebench.XXXXXX)
  instance="consolebench-$$-$streams"
  port=$((18000 + RANDOM % 2000))
  bench_configs "$dir" "$instance" "${FIFO_PRIORITY:-0}"
  "$bin/exoteachd" --config "$dir/exoteach.toml" 2> "$dir/daemon.log" &
  local daemon=$!
  for _ in $(seq 100); do
    "$bin/exoteach" status --config "$dir/exoteach.toml" --timeout-ms 100 > /dev/null 2>&1 && break
    sleep 0.05
  done
  "$bin/exoteach-plant" run --config "$dir/plant.toml" 2> "$dir/plant.log" &
  local plant=$!
  local console="" curls=()
  if [ "$streams" -gt 0 ]; then
    "$bin/exoteach" console --config "$dir/exoteach.toml" --listen "127.0.0.1:$port" 2> "$dir/console.log" &
    console=$!
    for _ in $(seq 100); do
      curl -s -o /dev/null "http://127.0.0.1:$port/api/skills" && break
      sleep 0.05
    done
  fi
  sleep 1
  "$bin/exoteach" hold --config "$dir/exoteach.toml" > /dev/null
  for k in $(seq "$streams"); do
    curl -s -N --max-time "$secs" "http://127.0.0.1:$port/api/stream" > "$dir/stream-$k.txt" &
    curls+=($!)
  done
  sleep "$secs"
  "$bin/exoteach" status --json --config "$dir/exoteach.toml" > "$dir/status.json"
  for c in "${curls[@]}"; do wait "$c" || true; done
  [ -n "$console" ] && kill -TERM "$console" && wait "$console" || true
  kill -TERM "$plant" "$daemon"
  wait "$daemon" || echo "exoteachd exited with $?"
  wait "$plant" || true
  python3 - "$dir" "$label" "$streams" "$secs" <<'PY'
import glob, json, statistics, sys
d, label, streams, secs = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4])
s = json.load(open(f"{d}/status.json"))
l = s["lateness_ns"]
line = (f"{label:>22}: mode={s['mode']} cycles={s['cycles']} overruns={s['overruns']} "
        f"lateness median={l['median']/1000:.1f}us p99={l['p99']/1000:.1f}us max={l['max']/1000:.1f}us")
if streams:
    rates = [sum(1 for x in open(f) if x.startswith("data:")) / secs for f in glob.glob(f"{d}/stream-*.txt")]
    line += f" frames/s per stream median={statistics.median(rates):.1f} min={min(rates):.1f} (n={len(rates)})"
print(line)
PY
  rm -rf "$dir"
  rm -f "/dev/shm/$instance".*
}

# FIFO_PRIORITY=80 runs the loop as shipped (SCHED_FIFO 80, mlockall); by default SCHED_OTHER.
echo "exoteachd realtime (fifo_priority ${FIFO_PRIORITY:-0}), $secs s per run"
run 0 "without the console"
run "$clients" "console, $clients streams"
