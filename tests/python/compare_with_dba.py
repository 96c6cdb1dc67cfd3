#!/usr/bin/env python3
"""How close `exoteach train` + `exoteach generate` come to your demonstrations, against DTW
barycenter averaging (tslearn's `dtw_barycenter_averaging`, default settings) of the same files.

    pip install tslearn
    cargo build --release
    python3 tests/python/compare_with_dba.py DEMO.csv DEMO.csv ... [--exoteach target/release/exoteach]

Prints, for the generated trajectory (at `generate`'s default rate, the demonstrations', and
resampled to DBA's number of points) and for DBA, averaged over the demonstrations (each used
whole, as recorded):
  dtw      tslearn's `dtw`: the root of the summed squared joint-space error along the optimal
           alignment (grows with the number of samples of both curves);
  dtw_rms  the same alignment's root mean squared error per step;
  length   the joint-space path length (rad), against the mean of the demonstrations' own.
DBA's barycenter is free to visit each demonstration's own postures (its path is usually longer
than any demonstration's), which a trajectory a robot tracks is not.
"""

import argparse
import csv
import pathlib
import subprocess
import sys
import tempfile

import numpy as np
from tslearn.barycenters import dtw_barycenter_averaging
from tslearn.metrics import dtw_path
from tslearn.utils import to_time_series_dataset

ROOT = pathlib.Path(__file__).resolve().parents[2]


def read_demo(path):
    """(joint names, samples x joints) of a `t,<joints>` CSV with `#` comment lines."""
    with open(path, newline="") as f:
        rows = [r for r in csv.reader(f) if r and not r[0].lstrip().startswith("#")]
    if not rows or rows[0][0] != "t":
        sys.exit(f"{path}: line 1: expected a header t,<joints>")
    return rows[0][1:], np.array([[float(v) for v in r[1:]] for r in rows[1:]])


def alignment(x, y):
    """Summed squared error along the optimal DTW alignment of x and y, and its length."""
    path, _ = dtw_path(x, y)
    i, j = np.array(path).T
    return float(np.sum((x[i] - y[j]) ** 2)), len(path)


def figures(curve, demos):
    costs = [alignment(curve, d) for d in demos]
    return {
        "dtw": np.mean([np.sqrt(c) for c, _ in costs]),
        "dtw_rms": np.mean([np.sqrt(c / n) for c, n in costs]),
        "length": float(np.sum(np.linalg.norm(np.diff(curve, axis=0), axis=1))),
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("demos", nargs="+", type=pathlib.Path)
    parser.add_argument("--exoteach", type=pathlib.Path, default=ROOT / "target/release/exoteach")
    args = parser.parse_args()
    if len(args.demos) < 2:
        sys.exit("give at least two demonstrations")
    read = [read_demo(p) for p in args.demos]
    joints = read[0][0]
    for p, (names, _) in zip(args.demos, read):
        if names != joints:
            sys.exit(f"{p}: joints {names} differ from {args.demos[0]}'s {joints}")
    demos = [q for _, q in read]
    with tempfile.TemporaryDirectory() as tmp:
        skill, traj = pathlib.Path(tmp, "skill.toml"), pathlib.Path(tmp, "traj.csv")
        for command in (
            [args.exoteach, "train", *args.demos, "--out", skill],
            [args.exoteach, "generate", skill, "--out", traj],
        ):
            done = subprocess.run(command, capture_output=True, text=True)
            if done.returncode != 0:
                sys.exit(f"{' '.join(map(str, command))}: {done.stderr.strip()}")
        _, generated = read_demo(traj)
    generated = generated[:, : len(joints)]
    barycenter = dtw_barycenter_averaging(to_time_series_dataset(demos))
    barycenter = barycenter[~np.isnan(barycenter).any(axis=1)]
    own = np.mean([figures(d, [d])["length"] for d in demos])
    print(f"{len(demos)} demonstrations of {', '.join(joints)}; their mean path length {own:.3f} rad")
    # The generated trajectory at DBA's number of points, linear between its samples (the
    # summed dtw grows with the number of points of either curve).
    u, v = np.linspace(0, 1, len(generated)), np.linspace(0, 1, len(barycenter))
    equal = np.column_stack([np.interp(v, u, generated[:, k]) for k in range(len(joints))])
    dba = figures(barycenter, demos)
    for label, curve in (("generate", generated), ("resampled", equal), ("DBA", barycenter)):
        f = figures(curve, demos)
        print(
            f"{label:<10} {len(curve):6d} samples  dtw {f['dtw']:.4f} ({f['dtw'] / dba['dtw']:.2f}x)"
            f"  dtw_rms {1e3 * f['dtw_rms']:.3f} mrad ({f['dtw_rms'] / dba['dtw_rms']:.2f}x)"
            f"  length {f['length']:.3f} rad"
        )


if __name__ == "__main__":
    main()
