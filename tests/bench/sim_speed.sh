#!/usr/bin/env bash
# Lockstep speed of `exoteach sim` on the shipped defaults: RUNS runs (default 5), each into its own
# folder (removed afterwards); prints each run's speed (simulated / wall seconds of the session),
# its share outside the cycles (mostly the daemon's training) and the digest, then the median speed.
# Every digest must be the same (lockstep): the script fails if they differ.
#   tests/bench/sim_speed.sh [RUNS] [extra sim arguments...]
set -euo pipefail
cd "$(dirname "$0")/../.."
runs=${1:-5}
shift || true
cargo build --release --quiet --bin exoteach --bin exoteachd --bin exoteach-plant
bin=${CARGO_TARGET_DIR:-$(pwd)/target}/release
work=$(mktemp -d /tmp/exoteach-simspeed.XXXXXX)
trap 'rm -rf "$work"' EXIT
speeds=()
digests=()
for i in $(seq 1 "$runs"); do
  summary=$("$bin/exoteach" sim --out "$work/run$i" "$@" 2>/dev/null | grep '^SUMMARY ')
  speed=$(sed -E 's/.*"speed":([0-9.e+-]+).*/\1/' <<<"$summary")
  digest=$(sed -E 's/.*"digest":"([0-9a-f]+)".*/\1/' <<<"$summary")
  outside=$(grep -E '^\| outside the cycles' "$work/run$i/report.md" | awk -F'|' '{print $4}' | tr -d ' ')
  printf 'run %d: %.1fx real time, outside the cycles %s, digest %.16s\n' "$i" "$speed" "$outside" "$digest"
  speeds+=("$speed")
  digests+=("$digest")
  rm -rf "$work/run$i"
done
median=$(printf '%s\n' "${speeds[@]}" | sort -g | awk '{v[NR]=$1} END {print (NR%2 ? v[(NR+1)/2] : (v[NR/2]+v[NR/2+1])/2)}')
printf 'median: %.1fx real time over %d runs\n' "$median" "$runs"
if [ "$(printf '%s\n' "${digests[@]}" | sort -u | wc -l)" -ne 1 ]; then
  echo "the digests differ: lockstep is not deterministic" >&2
  exit 1
fi
