#!/usr/bin/env python3
"""DTW barycenter averaging (tslearn) of the learner's baseline demonstrations.

Reads daemon/tests/data/baseline/<path>_demo<r>.csv (written by the Rust test
daemon/tests/learn_baseline.rs, header `t,shoulder,elbow`) and writes
daemon/tests/data/baseline/<path>_dba.csv (header `k,shoulder,elbow`), the reference the Rust test
compares the learner with. The demonstrations are used as recorded (with their rests), as a user
of DBA would; DBA needs no trimming.

Regenerate (from the repository root):
    pip install tslearn
    EXOTEACH_WRITE_BASELINE=1 cargo test -p exoteach --test learn_baseline committed   # only if the demos change
    python3 tests/python/dba_baseline.py
"""

import csv
import pathlib
import sys

import numpy as np
from tslearn.barycenters import dtw_barycenter_averaging
from tslearn.utils import to_time_series_dataset

DATA = pathlib.Path(__file__).resolve().parents[2] / "daemon" / "tests" / "data" / "baseline"
PATHS = ("circle", "broken_line")
DEMOS = 5
BARYCENTER_SIZE = 400
MAX_ITER = 50


def read_demo(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if rows[0] != ["t", "shoulder", "elbow"]:
        sys.exit(f"{path}: line 1: expected header t,shoulder,elbow, found {','.join(rows[0])}")
    return np.array([[float(v) for v in r[1:]] for r in rows[1:]])


def main():
    for name in PATHS:
        series = [read_demo(DATA / f"{name}_demo{r}.csv") for r in range(DEMOS)]
        dataset = to_time_series_dataset(series)
        barycenter = dtw_barycenter_averaging(
            dataset, barycenter_size=BARYCENTER_SIZE, max_iter=MAX_ITER, tol=1e-7
        )
        out = DATA / f"{name}_dba.csv"
        with open(out, "w", newline="") as f:
            f.write("k,shoulder,elbow\n")
            for k, (a, b) in enumerate(barycenter):
                f.write(f"{k},{float(a)!r},{float(b)!r}\n")
        print(f"{out}: DBA of {DEMOS} demonstrations, {BARYCENTER_SIZE} points")


if __name__ == "__main__":
    main()
