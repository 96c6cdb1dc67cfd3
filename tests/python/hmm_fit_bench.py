#!/usr/bin/env python3
"""The whole `exoteach hmm fit` process against hmmlearn 0.3.3's CategoricalHMM.fit, side by side.

    tests/bench/hmm_fit.sh [RUNS]      # builds exoteach, then runs this script
    python3 tests/python/hmm_fit_bench.py EXOTEACH [--runs 5] [--iterations 50] [--threads 1]

20 states, 32 symbols, 5 sequences of 3,000-3,800 symbols (17,000) sampled from a random model;
an ergodic and a left-right (band 2) initial model. Each run times, one after the other so that
they share the machine's load: `exoteach hmm fit` as a process (reading the JSON, fitting on
THREADS threads (default 1; hmmlearn's fit runs on one), scoring, writing the model), and
hmmlearn's `fit` alone (inside Python, after the import: in hmmlearn's favour), both running exactly ITERATIONS re-estimations (no early
stop). Prints the medians and their ratios, and fails unless every log-likelihood of the
iterations and every fitted probability agree to 1e-8.
"""

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from hmmlearn import hmm

N_STATES = 20
N_SYMBOLS = 32
LENGTHS = [3000, 3200, 3400, 3600, 3800]
BAND = 2
AGREEMENT = 1e-8


def stochastic(rng, rows, cols):
    x = 0.05 + rng.random((rows, cols))
    return x / x.sum(axis=1, keepdims=True)


def cases():
    rng = np.random.default_rng(2016)
    truth = hmm.CategoricalHMM(n_components=N_STATES, n_features=N_SYMBOLS, random_state=7)
    truth.startprob_ = stochastic(rng, 1, N_STATES)[0]
    truth.transmat_ = stochastic(rng, N_STATES, N_STATES)
    truth.emissionprob_ = stochastic(rng, N_STATES, N_SYMBOLS)
    sequences = [truth.sample(n, random_state=k)[0][:, 0].tolist() for k, n in enumerate(LENGTHS)]
    ergodic = {
        "pi": stochastic(rng, 1, N_STATES)[0],
        "a": stochastic(rng, N_STATES, N_STATES),
        "b": stochastic(rng, N_STATES, N_SYMBOLS),
    }
    a = np.zeros((N_STATES, N_STATES))
    for i in range(N_STATES):
        last = min(i + BAND, N_STATES - 1)
        a[i, i : last + 1] = 1.0 / (last - i + 1)
    pi = np.zeros(N_STATES)
    pi[0] = 1.0
    left_right = {"pi": pi, "a": a, "b": stochastic(rng, N_STATES, N_SYMBOLS)}
    return sequences, [("ergodic", ergodic), ("left-right", left_right)]


def hmmlearn_fit(init, sequences, iterations):
    """Fits a copy of `init`; returns (seconds of fit, model, log-likelihood of each iteration)."""
    model = hmm.CategoricalHMM(
        n_components=N_STATES,
        n_features=N_SYMBOLS,
        n_iter=iterations,
        tol=-np.inf,  # never stop early
        params="ste",
        init_params="",
    )
    model.startprob_ = init["pi"].copy()
    model.transmat_ = init["a"].copy()
    model.emissionprob_ = init["b"].copy()
    x = np.concatenate([np.asarray(s) for s in sequences]).reshape(-1, 1)
    start = time.perf_counter()
    model.fit(x, [len(s) for s in sequences])
    seconds = time.perf_counter() - start
    if model.monitor_.iter != iterations:
        sys.exit(f"hmmlearn ran {model.monitor_.iter} iterations, not {iterations}")
    return seconds, model, list(model.monitor_.history)


def exoteach_fit(exe, folder, iterations, threads):
    """Runs the process; returns (seconds of the whole process, fitted model, log-likelihoods)."""
    out = folder / "fitted.json"
    command = [
        exe, "hmm", "fit",
        "--model", str(folder / "init.json"),
        "--sequences", str(folder / "sequences.json"),
        "--iterations", str(iterations),
        "--threads", str(threads),
        "--out", str(out),
    ]
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        sys.exit(f"{' '.join(command)} failed: {done.stderr}")
    history = [float(line.split()[-1]) for line in done.stdout.splitlines() if line.startswith("iteration ")]
    return seconds, json.loads(out.read_text()), history


def disagreement(ours, ours_history, theirs, theirs_history):
    """The largest absolute difference of the fitted probabilities and relative one of the history."""
    pairs = [
        (np.asarray(ours["pi"]), theirs.startprob_),
        (np.asarray(ours["a"]), theirs.transmat_),
        (np.asarray(ours["b"]), theirs.emissionprob_),
    ]
    probabilities = max(float(np.max(np.abs(a - b))) for a, b in pairs)
    ours_history, theirs_history = np.asarray(ours_history), np.asarray(theirs_history)
    if ours_history.shape != theirs_history.shape:
        return probabilities, float("inf")
    history = float(np.max(np.abs(ours_history - theirs_history) / np.abs(theirs_history)))
    return probabilities, history


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("exoteach", help="the exoteach executable")
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--iterations", type=int, default=50)
    parser.add_argument("--threads", type=int, default=1, help="threads of exoteach's E-step (hmmlearn uses one)")
    args = parser.parse_args()

    import hmmlearn
    print(f"hmmlearn {hmmlearn.__version__} (implementation '{hmm.CategoricalHMM().implementation}'), numpy {np.__version__}")
    sequences, models = cases()
    print(f"{N_STATES} states, {N_SYMBOLS} symbols, {len(sequences)} sequences, {sum(map(len, sequences))} symbols, "
          f"{args.iterations} iterations, {args.runs} runs; hmmlearn on one thread, exoteach on {args.threads}")
    failed = False
    with tempfile.TemporaryDirectory(prefix="exoteach-hmmfit-") as tmp:
        folder = Path(tmp)
        (folder / "sequences.json").write_text(json.dumps(sequences))
        for name, init in models:
            (folder / "init.json").write_text(json.dumps({k: v.tolist() for k, v in init.items()}))
            ours = []
            theirs = []
            for _ in range(args.runs):
                seconds, fitted, history = exoteach_fit(args.exoteach, folder, args.iterations, args.threads)
                ours.append(seconds)
                seconds, reference, reference_history = hmmlearn_fit(init, sequences, args.iterations)
                theirs.append(seconds)
                probabilities, relative = disagreement(fitted, history, reference, reference_history)
                if not (probabilities <= AGREEMENT and relative <= AGREEMENT):
                    failed = True
            reference_median = statistics.median(theirs)
            print(f"{name}: hmmlearn fit median {reference_median:.3f} s (min {min(theirs):.3f}, max {max(theirs):.3f})")
            median = statistics.median(ours)
            print(f"{name}: exoteach hmm fit, whole process: median {median * 1e3:.1f} ms "
                  f"(min {min(ours) * 1e3:.1f}, max {max(ours) * 1e3:.1f}); "
                  f"{reference_median / median:.1f}x hmmlearn")
            print(f"{name}: agreement, largest |difference| of a fitted probability {probabilities:.1e}, "
                  f"of an iteration's log-likelihood (relative) {relative:.1e} (at most {AGREEMENT:.0e} required)")
    if failed:
        sys.exit("the fitted models or the log-likelihoods differ by more than 1e-8")


if __name__ == "__main__":
    main()
