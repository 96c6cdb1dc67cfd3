#!/usr/bin/env python3
"""Teach a running exoteachd a skill from Python, train it, play it and watch it track.

    python3 python/examples/upload_train_play.py [--instance NAME] [--root PATH]
        [--skill NAME] [DEMO.csv ...]

With CSV files it uploads those; without, it makes three demonstrations of a reach with numpy
(a minimum-jerk rise of every joint, at three speeds, with rests of different lengths), so the
daemon learns one motion from differently timed examples. Then it trains the skill, plays it,
records the tracking stream while the skill plays and prints the RMS tracking error per joint
and any samples lost (from the sequence numbers).

Needs: pip install iceoryx2==0.10.0 numpy, and exoteach_types / exoteach_client importable
(pip install shared-types/python python, or PYTHONPATH=shared-types/python:python).
"""

import argparse
import sys

import numpy as np

from exoteach_client import Client, TrackingGaps


def synthetic_demos(joints: int, start, goal):
    """Three reaches of the same path: 1.2 s, 1.6 s and 2.0 s of motion, rests of 0.1-0.4 s."""
    demos = []
    for duration, rest in ((1.2, 0.1), (1.6, 0.3), (2.0, 0.4)):
        t = np.arange(0.0, duration + 2 * rest, 0.002)
        s = np.clip((t - rest) / duration, 0.0, 1.0)
        shape = 10 * s**3 - 15 * s**4 + 6 * s**5  # minimum jerk, 0 -> 1
        q = start[None, :] + shape[:, None] * (goal - start)[None, :]
        demos.append(np.column_stack([t, q[:, :joints]]))
    return demos


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--instance", default="exoteach")
    p.add_argument("--root", default=None, help="iceoryx2 root path (default: the daemon's)")
    p.add_argument("--skill", default="py-reach")
    p.add_argument("--speed", type=float, default=1.0)
    p.add_argument("--joints", default="shoulder_flexion,shoulder_abduction,shoulder_rotation,"
                   "elbow_flexion", help="joint names of synthetic demonstrations")
    p.add_argument("demos", nargs="*", help="demonstration CSV files (t,<joints>)")
    args = p.parse_args()

    with Client(args.instance, args.root, timeout=5.0) as daemon:
        status = daemon.status()
        print(f"daemon: mode {status.mode}, ready {status.ready}, clock {status.clock}, "
              f"{status.joints} joints, {status.skill_count} skills")
        if args.demos:
            for path in args.demos:
                print(f"upload {path}: {daemon.upload_csv(args.skill, path)}")
        else:
            joints = args.joints.split(",")
            start = np.array([0.0, 0.2, 0.0, 0.5])
            goal = np.array([0.8, 0.5, 0.3, 1.4])
            for i, demo in enumerate(synthetic_demos(len(joints), start, goal)):
                print(f"upload synthetic demo {i}: {daemon.upload_array(args.skill, joints, demo)}")
        daemon.train(args.skill, wait=True)
        info = {k.name: k for k in daemon.skills()}[args.skill]
        print(f"trained {info.name}: {info.demos} demonstrations, {info.duration_s:.3f} s")

        print(f"play: mode {daemon.play(args.skill, args.speed)}")
        gaps = TrackingGaps()
        errors = []
        # The approach, the trajectory at the chosen speed, and a little of the final hold.
        for sample in daemon.tracking(duration=info.duration_s / args.speed + 2.0):
            gaps.see(sample.seq)
            n = sample.count
            if sample.mode == 4:  # Mode.PLAY
                errors.append(np.array(sample.q_des[:n]) - np.array(sample.q[:n]))
        if errors:
            rms = np.sqrt(np.mean(np.square(errors), axis=0))
            print("RMS tracking error (rad): " + " ".join(f"{v:.4f}" for v in rms))
        print(gaps.summary())
        print(f"hold: mode {daemon.hold()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
