"""``python -m exoteach_client``: a small command line over the client (the Rust ``exoteach``
command line is the full one).

    python -m exoteach_client [--instance NAME] [--root PATH] status
    python -m exoteach_client upload SKILL DEMO.csv...
    python -m exoteach_client train SKILL            (waits for the training to finish)
    python -m exoteach_client play SKILL [--speed X] [--follow [--assist A]]
    python -m exoteach_client hold | stop | reset | skills
    python -m exoteach_client track [--seconds S]    (tracking samples as CSV on stdout)
"""

from __future__ import annotations

import argparse
import sys

from .client import Client, ExoteachError
from .demo import DemoError
from .tracking import TrackingGaps

import exoteach_types as wire


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m exoteach_client", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--instance", default=wire.DEFAULT_INSTANCE, help="the daemon's instance")
    p.add_argument("--root", default=wire.default_root_path(), help="iceoryx2 root path")
    p.add_argument("--timeout", type=float, default=2.0, help="answer timeout, s")
    sub = p.add_subparsers(dest="command", required=True)
    sub.add_parser("status")
    sub.add_parser("skills")
    up = sub.add_parser("upload")
    up.add_argument("skill")
    up.add_argument("demos", nargs="+")
    tr = sub.add_parser("train")
    tr.add_argument("skill")
    tr.add_argument("--wait-seconds", type=float, default=120.0)
    pl = sub.add_parser("play")
    pl.add_argument("skill")
    pl.add_argument("--speed", type=float, default=1.0)
    pl.add_argument("--follow", action="store_true", help="follow the wearer's pace")
    pl.add_argument("--assist", type=float, default=None,
                    help="with --follow: 0 (transparent) ..= 1 (full tracking, the default)")
    for plain in ("hold", "stop", "reset"):
        sub.add_parser(plain)
    tk = sub.add_parser("track")
    tk.add_argument("--seconds", type=float, default=1.0)
    return p


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    try:
        with Client(args.instance, args.root, args.timeout) as daemon:
            if args.command == "status":
                s = daemon.status()
                fault = f" fault {s.fault_rule} joint {s.fault_joint}: {s.fault_reason}" \
                    if s.mode == "fault" else ""
                print(f"mode {s.mode} ready {int(s.ready)} clock {s.clock} sched {s.sched} "
                      f"cycles {s.cycles} overruns {s.overruns} skills {s.skill_count} "
                      f"training {s.training} {s.training_skill}{fault}")
            elif args.command == "skills":
                for k in daemon.skills():
                    print(f"{k.name} demos {k.demos} trained {int(k.trained)} "
                          f"duration_s {k.duration_s}")
            elif args.command == "upload":
                for path in args.demos:
                    print(f"{path}: {daemon.upload_csv(args.skill, path)}")
            elif args.command == "train":
                daemon.train(args.skill, wait=True, timeout=args.wait_seconds)
                print(f"trained {args.skill}")
            elif args.command == "play":
                print(f"mode {daemon.play(args.skill, args.speed, args.follow, args.assist)}")
            elif args.command in ("hold", "stop", "reset"):
                print(f"mode {getattr(daemon, args.command)()}")
            elif args.command == "track":
                gaps = TrackingGaps()
                for m in daemon.tracking(duration=args.seconds):
                    n = m.count
                    if gaps.received == 0:
                        print("seq,sim_time_s,mode," + ",".join(
                            f"{f}{j}" for f in ("q_des", "q", "tau") for j in range(n)))
                    gaps.see(m.seq)
                    values = [*m.q_des[:n], *m.q[:n], *m.tau[:n]]
                    print(f"{m.seq},{m.sim_time_ns * 1e-9!r},"
                          f"{wire.code_name(wire.Mode, m.mode)},"
                          + ",".join(repr(v) for v in values))
                print(gaps.summary(), file=sys.stderr)
    except (ExoteachError, DemoError, wire.WireError, OSError) as e:
        print(f"exoteach_client: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
