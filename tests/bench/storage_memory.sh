#!/usr/bin/env bash
# Memory of exoteachd while demonstrations pile up: the daemon as shipped (realtime clock,
# SCHED_FIFO and mlockall where allowed), UPLOADS (default 10) uploads of one demonstration of
# SAMPLES (default 600000) samples of exo4's four joints; after start-up, after each upload and
# after a restart on the full data folder, prints the daemon's locked (VmLck), resident (VmRSS)
# and peak resident (VmHWM) memory from /proc, and the time the restart took to answer `status`.
# Its own instance, iceoryx2 root and data folder, removed at the end.
#   tests/bench/storage_memory.sh [UPLOADS] [SAMPLES]
set -euo pipefail
cd "$(dirname "$0")/../.."
source tests/bench/configs.sh
top=$(pwd)
uploads=${1:-10}
samples=${2:-600000}
cargo build --release --quiet --bin exoteachd --bin exoteach
bin=${CARGO_TARGET_DIR:-$top/target}/release

dir=$(mktemp -d /tmp/exoteach-storagebench.XXXXXX)
instance="storagebench-$$"
trap 'rm -rf "$dir"' EXIT
bench_configs "$dir" "$instance"
python3 - "$dir/demo.csv" "$samples" <<'PY'
import math, sys
path, n = sys.argv[1], int(sys.argv[2])
with open(path, "w") as f:
    f.write("t,shoulder_flexion,shoulder_abduction,shoulder_rotation,elbow_flexion\n")
    for k in range(n):
        t = k / 1000.0
        s = math.sin(2 * math.pi * t / 5.0)
        f.write(f"{t!r},{0.4 + 0.3 * s!r},{0.3 + 0.1 * s!r},{0.1 * s!r},{0.9 + 0.4 * s!r}\n")
PY

daemon=
start() {
  "$bin/exoteachd" --config "$dir/exoteach.toml" 2>> "$dir/daemon.log" &
  daemon=$!
  local t0
  t0=$(date +%s.%N)
  for _ in $(seq 600); do
    "$bin/exoteach" status --config "$dir/exoteach.toml" --timeout-ms 100 > /dev/null 2>&1 && break
    sleep 0.05
  done
  echo "status answered $(python3 -c "print(f'{$(date +%s.%N) - $t0:.2f}')") s after start"
}
memory() {
  awk -v label="$1" '/^VmLck/ {l=$2} /^VmRSS/ {r=$2} /^VmHWM/ {h=$2}
    END {printf "%-22s VmLck %7.1f MiB  VmRSS %7.1f MiB  VmHWM %7.1f MiB\n", label, l/1024, r/1024, h/1024}' \
    "/proc/$daemon/status"
}
stop() {
  kill -TERM "$daemon"
  wait "$daemon" || echo "exoteachd exited with $?"
}

echo "demonstration: $samples samples, $(du -m "$dir/demo.csv" | cut -f1) MB of CSV"
start
memory "started"
for k in $(seq "$uploads"); do
  # The last chunk is answered once the file is on disk (fsync): allow a slow disk.
  "$bin/exoteach" upload reach "$dir/demo.csv" --config "$dir/exoteach.toml" --timeout-ms 60000 > /dev/null
  memory "after upload $k"
done
"$bin/exoteach" skills --config "$dir/exoteach.toml"
echo "data folder: $(du -sm "$dir/data" | cut -f1) MB"
stop
start
memory "restarted"
stop
grep -i "warn\|error" "$dir/daemon.log" | head -5 || true
