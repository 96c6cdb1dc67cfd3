#!/usr/bin/env bash
# The realtime loop's deadlines while holding, beside the machine's own: first `cyclictest`
# (Debian's rt-tests: SCHED_FIFO 80, mlockall, one 1 kHz thread per CPU, CYCLICTEST_SECONDS,
# default 30; 0 skips it) measures what the bare clock's wake-ups cost on this machine; then
# exoteachd (its shipped [realtime] set-up: SCHED_FIFO 80, mlockall, spinning the last 150 us)
# and exoteach-plant (SCHED_FIFO 70, mlockall) on the wall clock with the shipped 20 ms watchdog
# hold a posture for SECONDS (default 60). Every fault is counted and printed with its reason,
# then reset and the hold resumed. Prints the load, the hypervisor's steal, the loop's lateness
# (median, p99, max) and overruns per 10,000 cycles, the plant's own (the same figures of its
# step loop), and the targets (p99 <= 50 us, <= 1 overrun per 10,000 cycles).
# Its own instance and iceoryx2 root, removed at the end.
#   tests/bench/realtime_hold.sh [SECONDS]     PROFILE=checked uses that build instead of release
#   PIN=1: the daemon's loop on CPU 1, the plant's on CPU 0 ([realtime] cpu of each)
#   PLANT_SPIN_US=N: the plant sleeps to N us before each deadline, then spins ([realtime] spin_us)
set -euo pipefail
cd "$(dirname "$0")/../.."
source tests/bench/configs.sh
top=$(pwd)
secs=${1:-60}
ct_secs=${CYCLICTEST_SECONDS:-30}
profile=${PROFILE:-release}
cargo build --profile "$profile" --quiet --bin exoteachd --bin exoteach --bin exoteach-plant
bin=${CARGO_TARGET_DIR:-$top/target}/$profile
dir=$(mktemp -d /tmp/exoteach-rthold.XXXXXX)
instance="rthold-$$"
bench_configs "$dir" "$instance"
if [ "${PIN:-0}" = 1 ]; then
  sed -i -e "s|^# cpu = 1 .*|cpu = 1|" "$dir/exoteach.toml"
  sed -i -e "s|^# cpu = 0$|cpu = 0|" "$dir/plant.toml"
fi
sed -i -e "s|^spin_us = 0|spin_us = ${PLANT_SPIN_US:-0}|" "$dir/plant.toml"
echo "load before: $(uptime)"
if [ "$ct_secs" -gt 0 ]; then
  if command -v cyclictest > /dev/null; then
    # The bare clock: what the machine adds to any 1 kHz SCHED_FIFO wake-up (us).
    cyclictest --mlockall --priority=80 --interval=1000 --threads=2 --affinity \
        --duration="$ct_secs" --quiet --histogram=5000 > "$dir/cyclictest.txt" 2>&1
    python3 - "$dir/cyclictest.txt" "$ct_secs" <<'PY'
import sys
rows, tags = [], {}
for line in open(sys.argv[1]):
    if line.startswith("#"):
        if ":" in line:
            key, _, value = line[1:].partition(":")
            tags[key.strip()] = value.split()
        continue
    fields = line.split()
    if fields and fields[0].isdigit():
        rows.append([int(f) for f in fields])
for cpu in range(len(rows[0]) - 1 if rows else 0):
    total = int(tags["Total"][cpu])
    seen, p50, p99 = 0, None, None
    for row in rows:
        seen += row[cpu + 1]
        if p50 is None and seen >= 0.5 * total:
            p50 = row[0]
        if p99 is None and seen >= 0.99 * total:
            p99 = row[0]
    over = int(tags.get("Histogram Overflows", ["0"] * 8)[cpu])
    late = sum(row[cpu + 1] for row in rows if row[0] >= 1000) + over
    print(f"cyclictest {sys.argv[2]} s, CPU {cpu}: {total} wake-ups, latency median={p50}us "
          f"p99={p99 if p99 is not None else '>5000'}us max={int(tags['Max Latencies'][cpu])}us, "
          f"{late} over 1 ms ({late * 10000 / max(total, 1):.1f} per 10,000)")
PY
  else
    echo "cyclictest: not installed (apt-get install -y rt-tests); the machine's share is not measured"
  fi
fi
steal() { awk '/^cpu / {print $9}' /proc/stat; }   # jiffies the hypervisor took from this VM
start_system
faults=0
steal_start=$(steal)
start=$SECONDS
end=$((SECONDS + secs))
last_overruns=
while [ "$SECONDS" -lt "$end" ]; do
  status=$(cli status --json)
  overruns=$(field overruns <<< "$status")
  # A stall of 20 ms or more shows as a jump of 20 or more missed periods within a second.
  if [ -n "$last_overruns" ] && [ $((overruns - last_overruns)) -ge 20 ]; then
    echo "stall at $((SECONDS - start)) s: $((overruns - last_overruns)) periods missed within a second"
  fi
  last_overruns=$overruns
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
python3 - "$dir/status.json" "$secs" "$faults" "$dir/plant.log" <<'PY'
import json, re, sys
s = json.load(open(sys.argv[1]))
l = s["lateness_ns"]
cycles, overruns = s["cycles"], s["overruns"]
print(f"daemon loop, hold {sys.argv[2]} s: faults={sys.argv[3]} sched={s['sched']} rt={s.get('rt')} "
      f"cycles={cycles} lateness median={l['median']/1000:.1f}us p99={l['p99']/1000:.1f}us "
      f"max={l['max']/1000:.1f}us overruns={overruns} ({overruns * 10000 / max(cycles, 1):.2f} per 10,000)")
report = re.search(r"stopped (.*)", open(sys.argv[4]).read())
if report:
    p = dict(kv.split("=", 1) for kv in report.group(1).split() if "=" in kv)
    steps, pover = int(p["steps"]), int(p["overruns"])
    print(f"plant step loop:        steps={steps} lateness median={p['median_lateness_us']}us "
          f"p99={p['p99_lateness_us']}us max={p['max_lateness_us']}us overruns={pover} "
          f"({pover * 10000 / max(steps, 1):.2f} per 10,000) stale_commands={p['stale_commands']} "
          f"command_timeouts={p['command_timeouts']}")
else:
    print("plant: no report")
target = l["p99"] <= 50_000 and overruns * 10000 <= cycles
print(f"targets (p99 <= 50 us, <= 1 overrun per 10,000 cycles): {'met' if target else 'not met'}")
PY
echo "load after: $(uptime)"
grep -h "warn" "$dir/daemon.log" "$dir/plant.log" || true
