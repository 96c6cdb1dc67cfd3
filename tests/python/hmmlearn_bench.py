#!/usr/bin/env python3
"""Times one Baum-Welch iteration of hmmlearn 0.3.3's CategoricalHMM on the data of
daemon/learn/benches/hmm.rs (the same models and sequences, read from the JSON file that bench writes).

    cargo bench -p exoteach-learn --bench hmm          # writes target/hmm_bench_data.json
    python3 tests/python/hmmlearn_bench.py [target/hmm_bench_data.json] [--repeats 15]

Prints, per case, the median time of `fit` with n_iter=1 (one E-step over all sequences, each of its
own length, and one M-step; the model is re-initialised from the same parameters before each run)
and the total log-likelihood after that iteration, to compare with the Rust bench's cross-check line.
"""

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from hmmlearn import hmm


def model_from(init, n_iter):
    n_states = len(init["pi"])
    n_symbols = len(init["b"][0])
    model = hmm.CategoricalHMM(
        n_components=n_states,
        n_features=n_symbols,
        n_iter=n_iter,
        tol=0.0,
        params="ste",
        init_params="",
        implementation="log",
    )
    model.startprob_ = np.array(init["pi"])
    model.transmat_ = np.array(init["a"])
    model.emissionprob_ = np.array(init["b"])
    return model


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    default = Path(__file__).resolve().parents[2] / "target" / "hmm_bench_data.json"
    parser.add_argument("data", nargs="?", default=str(default))
    parser.add_argument("--repeats", type=int, default=15)
    args = parser.parse_args()
    try:
        data = json.loads(Path(args.data).read_text())
    except (OSError, ValueError) as error:
        sys.exit(f"{args.data}: cannot read the bench data ({error}); run `cargo bench -p exoteach-learn --bench hmm` first")

    import hmmlearn
    print(f"hmmlearn {hmmlearn.__version__}, numpy {np.__version__}")
    for case in data["cases"]:
        sequences = case["sequences"]
        x = np.concatenate([np.asarray(s, dtype=int) for s in sequences]).reshape(-1, 1)
        lengths = [len(s) for s in sequences]
        times = []
        for _ in range(args.repeats):
            model = model_from(case["init"], 1)
            start = time.perf_counter()
            model.fit(x, lengths)
            times.append(time.perf_counter() - start)
        after = model.score(x, lengths)
        print(
            f"{case['name']}: {len(lengths)} sequences, {len(x)} symbols, "
            f"{len(case['init']['pi'])} states, {len(case['init']['b'][0])} symbols; "
            f"one Baum-Welch iteration: median {statistics.median(times) * 1e3:.2f} ms "
            f"(min {min(times) * 1e3:.2f}, max {max(times) * 1e3:.2f}, {args.repeats} runs); "
            f"log-likelihood after 1 iteration {after!r}"
        )


if __name__ == "__main__":
    main()
