#!/usr/bin/env bash
# Resident and locked memory of exoteachd holding and playing: the daemon and the plant as shipped
# (realtime clock; FIFO_PRIORITY, default 80, SCHED_FIFO with mlockall; 0: SCHED_OTHER without
# mlockall, which shows what each thread's stack really touches), holding for 3 s, then 3 uploaded
# demonstrations of a 4 s reach trained and played. Prints VmRSS/VmLck/VmHWM holding, playing and
# after playing, and the breakdown of the resident memory by mapping: the binary, the libraries,
# each iceoryx2 segment, each thread's stack, the heap and the other anonymous memory.
# Its own instance, iceoryx2 root and data folder, removed at the end.
#   tests/bench/daemon_memory.sh            FIFO_PRIORITY=0 tests/bench/daemon_memory.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
source tests/bench/configs.sh
top=$(pwd)
fifo=${FIFO_PRIORITY:-80}
cargo build --release --quiet --bin exoteachd --bin exoteach --bin exoteach-plant
bin=${CARGO_TARGET_DIR:-$top/target}/release
dir=$(mktemp -d /tmp/exoteach-memory.XXXXXX)
instance="memory-$$"
bench_configs "$dir" "$instance" "$fifo"
start_system

# VmRSS/VmLck of the daemon, and its resident memory by mapping (kB from /proc/PID/smaps; a
# thread's stack is the mapping its stack pointer, from /proc/PID/task/TID/syscall, lies in).
report() {
  python3 - "$daemon" "$1" "$instance" <<'PY'
import os, sys
pid, label, instance = sys.argv[1], sys.argv[2], sys.argv[3]
status = dict(l.split(":", 1) for l in open(f"/proc/{pid}/status"))
mib = lambda kb: f"{kb / 1024:6.2f} MiB"
kb = lambda key: int(status[key].split()[0])
print(f"{label}: VmRSS {mib(kb('VmRSS'))}  VmLck {mib(kb('VmLck'))}  VmHWM {mib(kb('VmHWM'))}")
stacks = {}
for tid in os.listdir(f"/proc/{pid}/task"):
    name = open(f"/proc/{pid}/task/{tid}/comm").read().strip()
    fields = open(f"/proc/{pid}/task/{tid}/syscall").read().split()
    if len(fields) >= 3:
        stacks[int(fields[-2], 16)] = name
groups = {}
def add(group, rss):
    groups[group] = groups.get(group, 0) + rss
mapping = None
for line in open(f"/proc/{pid}/smaps"):
    head = line.split()
    if "-" in head[0] and len(head) >= 5 and not head[0].endswith(":"):
        lo, hi = (int(x, 16) for x in head[0].split("-"))
        path = head[5] if len(head) > 5 else ""
        size = (hi - lo) // 1024
        if path.startswith("/dev/shm/"):
            kind = "data" if path.endswith(".data") else "management"
            group = f"iceoryx2 {kind} segment of {size} kB" if kind == "data" else "iceoryx2 management segments"
        elif path.endswith("/exoteachd"):
            group = "binary (exoteachd)"
        elif ".so" in path:
            group = "libraries"
        elif path == "[heap]":
            group = "heap (main arena)"
        elif path == "[stack]":
            group = "stack of exoteachd (main thread)"
        else:
            thread = next((n for sp, n in stacks.items() if lo <= sp < hi), None)
            group = f"stack of {thread} ({size} kB mapping)" if thread else "other anonymous (iceoryx2 ports, buffers)"
        mapping = group
    elif head[0] == "Rss:" and mapping is not None:
        add(mapping, int(head[1]))
for group, rss in sorted(groups.items(), key=lambda g: -g[1]):
    if rss >= 16:
        print(f"  {mib(rss)}  {group}")
PY
}

# Under load a SCHED_OTHER start may fault on the watchdog: reset first.
[ "$(cli status --json | field mode)" = "fault" ] && cli reset > /dev/null
cli hold > /dev/null
sleep 3
report "holding"
python3 - "$dir" <<'PY'
import math, sys
for d in range(3):
    with open(f"{sys.argv[1]}/demo{d}.csv", "w") as f:
        f.write("t,shoulder_flexion,shoulder_abduction,shoulder_rotation,elbow_flexion\n")
        for k in range(4000):
            t = k / 1000.0
            s = 0.5 - 0.5 * math.cos(math.pi * t / 4.0) + 0.01 * d * math.sin(3 * t)
            f.write(f"{t!r},{0.1 + 0.6 * s!r},{0.2 + 0.2 * s!r},{0.05 * s!r},{0.5 + 0.6 * s!r}\n")
PY
for d in 0 1 2; do cli upload reach "$dir/demo$d.csv" --timeout-ms 60000 > /dev/null; done
cli train-skill reach --timeout-ms 60000 > /dev/null
report "trained, holding"
cli play reach
sleep 2
report "playing ($(cli status --json | field mode))"
for _ in $(seq 100); do
  [ "$(cli status --json | field mode)" != "play" ] && break
  sleep 0.1
done
report "after playing"
grep -h "warn\|error" "$dir/daemon.log" "$dir/plant.log" || true
