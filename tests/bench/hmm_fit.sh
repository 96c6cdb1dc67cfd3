#!/usr/bin/env bash
# The whole `exoteach hmm fit` process against hmmlearn 0.3.3's fit (ergodic and left-right, 20
# states, 32 symbols, 17,000 symbols, 50 iterations, no early stop): medians of RUNS runs
# (default 5), the ratios, and a check that both give the same model to 1e-8.
#   tests/bench/hmm_fit.sh [RUNS] [extra arguments of tests/python/hmm_fit_bench.py, e.g. --threads 2]
# PYTHON names an interpreter with numpy and hmmlearn==0.3.3 (tests/python/bench-requirements.txt).
set -euo pipefail
cd "$(dirname "$0")/../.."
runs=${1:-5}
shift || true
cargo build --release --quiet --bin exoteach
bin=${CARGO_TARGET_DIR:-$(pwd)/target}/release
"${PYTHON:-python3}" tests/python/hmm_fit_bench.py "$bin/exoteach" --runs "$runs" "$@"
