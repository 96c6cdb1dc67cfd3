#!/usr/bin/env python3
"""DTW barycenter averaging (tslearn) of the learner's baseline demonstrations.

Reads daemon/learn/tests/data/baseline/<path>_demo<r>.csv and human_<case>_demo<r>.csv (written by the Rust test
daemon/learn/tests/it/learn_baseline.rs, header `t,shoulder,elbow`) and writes
daemon/learn/tests/data/baseline/<path>_dba.csv (header `k,shoulder,elbow`, 400 points, 50 iterations),
the reference the Rust test compares the learner with, and for the human-like sets also
human_<case>_dba_default.csv, DBA with tslearn's default settings. The demonstrations are used as recorded (with their rests), as a user
of DBA would; DBA needs no trimming.

Regenerate (from the repository root):
    pip install tslearn
    EXOTEACH_WRITE_BASELINE=1 cargo test -p exoteach-learn --test it learn_baseline::committed   # only if the demos change
    EXOTEACH_WRITE_BASELINE=1 cargo test -p exoteach-learn --test it learn_human::committed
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
# Human-like sets of daemon/learn/tests/it/learn_human.rs: (name, demonstrations).
HUMAN = (("human_exo4_50hz_imu", 5), ("human_planar_50hz_imu", 10))
BARYCENTER_SIZE = 400
MAX_ITER = 50


def read_demo(path, joints=("shoulder", "elbow")):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if joints is not None and rows[0] != ["t", *joints]:
        sys.exit(f"{path}: line 1: expected header t,{','.join(joints)}, found {','.join(rows[0])}")
    return rows[0][1:], np.array([[float(v) for v in r[1:]] for r in rows[1:]])


def write_dba(out, joints, series, **settings):
    """DBA of `series` written to `out`; `settings` for tslearn (none: its defaults)."""
    dataset = to_time_series_dataset(series)
    barycenter = dtw_barycenter_averaging(dataset, **settings)
    with open(out, "w", newline="") as f:
        f.write("k," + ",".join(joints) + "\n")
        for k, row in enumerate(barycenter):
            f.write(f"{k}," + ",".join(repr(float(v)) for v in row) + "\n")
    print(f"{out}: DBA of {len(series)} demonstrations, {len(barycenter)} points")


def main():
    settings = dict(barycenter_size=BARYCENTER_SIZE, max_iter=MAX_ITER, tol=1e-7)
    for name in PATHS:
        series = [read_demo(DATA / f"{name}_demo{r}.csv")[1] for r in range(DEMOS)]
        write_dba(DATA / f"{name}_dba.csv", ["shoulder", "elbow"], series, **settings)
    for name, demos in HUMAN:
        read = [read_demo(DATA / f"{name}_demo{r}.csv", None) for r in range(demos)]
        joints, series = read[0][0], [q for _, q in read]
        write_dba(DATA / f"{name}_dba.csv", joints, series, **settings)
        # As a user would call it: tslearn's defaults (as many points as the longest
        # demonstration, 30 iterations).
        write_dba(DATA / f"{name}_dba_default.csv", joints, series)


if __name__ == "__main__":
    main()
