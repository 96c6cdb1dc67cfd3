#!/usr/bin/env bash
# Lockstep speed of `exoteach sim` on the shipped defaults: RUNS runs (default 5), each into its own
# folder (removed afterwards); prints each run's speed (simulated / wall seconds of the session),
# its share outside the cycles (mostly the daemon's training) and the digest, then the median speed.
# Every digest must be the same (lockstep): the script fails if they differ.
#   tests/bench/sim_speed.sh [RUNS] [extra sim arguments...]
# Comparisons, interleaved run by run so that both sides see the same machine load:
#   BASE_BIN=DIR   also runs DIR/exoteach (with its own exoteachd and exoteach-plant beside it,
#                  for example a copy of target/release made before a change) with the same
#                  arguments, and prints both medians and their ratio. The digests of both
#                  sides must be the same as well.
set -euo pipefail
cd "$(dirname "$0")/../.."
runs=${1:-5}
shift || true
cargo build --release --quiet --bin exoteach --bin exoteachd --bin exoteach-plant
bin=${CARGO_TARGET_DIR:-$(pwd)/target}/release
work=$(mktemp -d /tmp/exoteach-simspeed.XXXXXX)
trap 'rm -rf "$work"' EXIT

# median of the arguments
median() {
  printf '%s\n' "$@" | sort -g | awk '{v[NR]=$1} END {print (NR%2 ? v[(NR+1)/2] : (v[NR/2]+v[NR/2+1])/2)}'
}

# one run: LABEL PROGRAM ARGS...; prints its line and sets speed and digest
run_one() {
  local label=$1 program=$2
  shift 2
  local summary outside
  summary=$("$program" sim --out "$work/run" "$@" 2>/dev/null | grep '^SUMMARY ')
  speed=$(sed -E 's/.*"speed":([0-9.e+-]+).*/\1/' <<<"$summary")
  digest=$(sed -E 's/.*"digest":"([0-9a-f]+)".*/\1/' <<<"$summary")
  outside=$(grep -E '^\| outside the cycles' "$work/run/report.md" | awk -F'|' '{print $4}' | tr -d ' ')
  printf '%s run %d: %.1fx real time, outside the cycles %s, digest %.16s\n' \
    "$label" "$i" "$speed" "$outside" "$digest"
  rm -rf "$work/run"
}

base=
if [ -n "${BASE_BIN:-}" ]; then
  base="$BASE_BIN/exoteach"
  [ -x "$base" ] || { echo "BASE_BIN: $base is not a program" >&2; exit 2; }
fi
speeds=()
base_speeds=()
digests=()
for i in $(seq 1 "$runs"); do
  run_one this "$bin/exoteach" "$@"
  speeds+=("$speed")
  digests+=("$digest")
  [ -n "$base" ] || continue
  run_one base "$base" "$@"
  base_speeds+=("$speed")
  digests+=("$digest")
done
this=$(median "${speeds[@]}")
printf 'median: %.1fx real time over %d runs\n' "$this" "$runs"
if [ "${#base_speeds[@]}" -gt 0 ]; then
  that=$(median "${base_speeds[@]}")
  printf 'base median: %.1fx real time over %d runs; this / base: %.2f\n' \
    "$that" "$runs" "$(awk -v a="$this" -v b="$that" 'BEGIN {print a / b}')"
fi
if [ "$(printf '%s\n' "${digests[@]}" | sort -u | wc -l)" -ne 1 ]; then
  echo "the digests differ: lockstep is not deterministic" >&2
  exit 1
fi
