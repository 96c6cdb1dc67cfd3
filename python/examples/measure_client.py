#!/usr/bin/env python3
"""Measure the Python client against a running daemon: control-request round trips and how many
tracking samples a Python subscriber loses at the daemon's rate.

    python3 python/examples/measure_client.py [--instance NAME] [--root PATH]
        [--requests N] [--seconds S]

Prints the median and 99th percentile round trip of N `status` requests, then the tracking
samples received over S seconds and the ones missing (gaps in their sequence numbers).
"""

import argparse
import time

from exoteach_client import Client, TrackingGaps
from exoteach_types import RequestKind


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--instance", default="exoteach")
    p.add_argument("--root", default=None, help="iceoryx2 root path (default: the daemon's)")
    p.add_argument("--requests", type=int, default=500)
    p.add_argument("--seconds", type=float, default=10.0)
    args = p.parse_args()
    with Client(args.instance, args.root, timeout=5.0) as daemon:
        s = daemon.status()
        print(f"daemon: mode {s.mode}, clock {s.clock}, sched {s.sched}")
        rtt = []
        for _ in range(args.requests):
            t0 = time.perf_counter_ns()
            daemon.ask(RequestKind.STATUS)
            rtt.append((time.perf_counter_ns() - t0) / 1e3)
        rtt.sort()
        print(f"control round trip, {len(rtt)} requests: median {rtt[len(rtt) // 2]:.0f} us, "
              f"p99 {rtt[int(len(rtt) * 0.99)]:.0f} us")
        gaps = TrackingGaps()
        start = time.monotonic()
        for sample in daemon.tracking(duration=args.seconds):
            gaps.see(sample.seq)
        elapsed = time.monotonic() - start
        print(f"tracking over {elapsed:.1f} s: {gaps.summary()} "
              f"({gaps.received / elapsed:.0f} samples/s)")


if __name__ == "__main__":
    main()
