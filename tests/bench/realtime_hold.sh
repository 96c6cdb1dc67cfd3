#!/usr/bin/env bash
# Spurious watchdog faults of a realtime hold: exoteachd (its shipped [realtime] set-up: SCHED_FIFO
# 80, mlockall) and exoteach-plant (its shipped [realtime]: SCHED_FIFO 70, mlockall) on the wall
# clock with the shipped 20 ms watchdog, holding a posture for SECONDS (default 600). Every fault
# is counted and printed with its reason, then reset and the hold resumed. Prints the faults, the
# loop's lateness and overruns and the plant's report (stale commands, command timeouts, its own
# overruns). Its own instance and iceoryx2 root, removed at the end.
#   tests/bench/realtime_hold.sh [SECONDS]     PROFILE=checked uses that build instead of release
set -euo pipefail
cd "$(dirname "$0")/../.."
source tests/bench/configs.sh
top=$(pwd)
secs=${1:-600}
profile=${PROFILE:-release}
cargo build --profile "$profile" --quiet --bin exoteachd --bin exoteach --bin exoteach-plant
bin=${CARGO_TARGET_DIR:-$top/target}/$profile
dir=$(mktemp -d /tmp/exoteach-rthold.XXXXXX)
instance="rthold-$$"
bench_configs "$dir" "$instance"
cli() { "$bin/exoteach" "$@" --config "$dir/exoteach.toml"; }
field() { python3 -c "import json,sys; s=json.load(sys.stdin); print(s[sys.argv[1]])" "$1"; }

steal() { awk '/^cpu / {print $9}' /proc/stat; }   # jiffies the hypervisor took from this VM

"$bin/exoteachd" --config "$dir/exoteach.toml" 2> "$dir/daemon.log" &
daemon=$!
plant=$daemon
cleanup() {
  kill -TERM "$plant" "$daemon" 2> /dev/null || true
  wait "$plant" "$daemon" 2> /dev/null || true
  rm -rf "$dir"
  # iceoryx2 keeps one management segment per instance after its last node is gone.
  rm -f "/dev/shm/$instance".*
}
trap cleanup EXIT
# The plant only once the daemon answers: a plant stepping without commands lets the arm fall.
for _ in $(seq 200); do
  cli status --timeout-ms 100 > /dev/null 2>&1 && break
  sleep 0.05
done
"$bin/exoteach-plant" run --config "$dir/plant.toml" 2> "$dir/plant.log" &
plant=$!
for _ in $(seq 200); do
  [ "$(cli status --json --timeout-ms 100 2> /dev/null | field ready 2> /dev/null)" = "True" ] && break
  sleep 0.05
done
faults=0
steal_start=$(steal)
start=$SECONDS
end=$((SECONDS + secs))
while [ "$SECONDS" -lt "$end" ]; do
  status=$(cli status --json)
  case "$(field mode <<< "$status")" in
    fault)
      faults=$((faults + 1))
      echo "fault $faults at $((SECONDS - start)) s: $(field fault <<< "$status")"
      cli reset > /dev/null || echo "reset refused"
      ;;
    idle) cli hold > /dev/null || echo "hold refused" ;;
  esac
  sleep 1
done
cli status --json > "$dir/status.json"
echo "steal: $(( ($(steal) - steal_start) * 1000 / $(getconf CLK_TCK) )) ms of CPU taken by the hypervisor"
kill -TERM "$plant"
wait "$plant" || true
python3 - "$dir/status.json" "$secs" "$faults" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
l = s["lateness_ns"]
print(f"realtime hold {sys.argv[2]} s: faults={sys.argv[3]} sched={s['sched']} rt={s.get('rt')} "
      f"cycles={s['cycles']} overruns={s['overruns']} lateness median={l['median']/1000:.1f}us "
      f"p99={l['p99']/1000:.1f}us max={l['max']/1000:.1f}us")
PY
echo "plant: $(grep -o 'stopped .*' "$dir/plant.log" || echo 'no report')"
grep -h "warn" "$dir/daemon.log" "$dir/plant.log" || true
