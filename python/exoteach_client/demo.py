"""A demonstration as the daemon stores it: joint names, times (s) and angles (rad).

``Demo.read_csv`` follows the rules of the Rust reader (``exoteach_learn::demo``): header
``t,<joint names>``, one row of numbers per sample with as many fields as the header, time
strictly increasing, finite values, blank lines only at the end, at least ``MIN_SAMPLES``
samples; errors name the file, the line and the rule. Joint names also follow the wire's rules
(at most 8 joints, names without whitespace, commas or quotes, at most 31 bytes), which the
daemon would otherwise refuse at upload. Lines, spaces, a byte order mark and numbers are read
as Rust reads them (``str::lines``, ``str::trim``, the ``f64`` grammar with exact rounding), so
a CSV uploaded from Python is stored byte for byte like one uploaded by ``exoteach upload``.
"""

from __future__ import annotations

import math
import re
from typing import Optional, Sequence

import exoteach_types as wire

__all__ = ["Demo", "DemoError", "MIN_SAMPLES"]

# The fewest samples a demonstration may have (``exoteach_learn::demo::MIN_SAMPLES``).
MIN_SAMPLES = 5

# Rust's f64 grammar (`str::parse::<f64>`): no underscores, no hex, no surrounding spaces.
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?\Z")
_NON_FINITE = re.compile(r"[+-]?(?:inf|infinity|nan)\Z", re.IGNORECASE)

# What Rust's `str::trim` removes (`char::is_whitespace`); Python's `str.strip()` also removes
# U+001C..U+001F.
_WHITESPACE = ("\t\n\x0b\x0c\r \x85\xa0\u1680\u2000\u2001\u2002\u2003\u2004\u2005\u2006"
               "\u2007\u2008\u2009\u200a\u2028\u2029\u202f\u205f\u3000")


def _lines(text: str) -> list:
    """The lines of ``text`` as Rust's ``str::lines`` gives them: split at "\\n" only (not at
    "\\r", form feeds or other separators ``str.splitlines`` knows), a "\\r" before it dropped."""
    pieces = text.split("\n")
    last = pieces.pop()
    lines = [p[:-1] if p.endswith("\r") else p for p in pieces]
    if last:
        lines.append(last)
    return lines


class DemoError(ValueError):
    """A demonstration breaks a rule; the message names the file, the line and the rule."""


class Demo:
    """Joint names, times ``t`` (s, strictly increasing) and rows ``q[i]`` of joint angles."""

    def __init__(self, joints: Sequence[str], t: Sequence[float],
                 q: Sequence[Sequence[float]], source: str = "demonstration"):
        self.joints = [str(j) for j in joints]
        self.t = [float(v) for v in t]
        self.q = [[float(v) for v in row] for row in q]
        self.source = source
        self._check()

    def _error(self, where: str, rule: str) -> DemoError:
        return DemoError(f"{self.source}: {where}: {rule}")

    @staticmethod
    def _check_joints(joints: Sequence[str]) -> None:
        if not 1 <= len(joints) <= wire.MAX_JOINTS:
            raise ValueError(f"{len(joints)} joints; 1 to {wire.MAX_JOINTS} are allowed")
        for i, name in enumerate(joints):
            wire.check_joint_name(name, i)
            if name in joints[:i]:
                raise ValueError(f"joint {name!r} appears twice")

    def _check(self) -> None:
        try:
            Demo._check_joints(self.joints)
        except ValueError as e:
            raise self._error("joints", str(e)) from None
        if len(self.q) != len(self.t):
            raise self._error("samples", "one row of angles per time is needed")
        if len(self.t) < MIN_SAMPLES:
            raise self._error("samples", f"{len(self.t)} samples: a demonstration needs at "
                                         f"least {MIN_SAMPLES}")
        previous = -math.inf
        for i, (ts, row) in enumerate(zip(self.t, self.q)):
            if len(row) != len(self.joints):
                raise self._error(f"sample {i}", f"{len(row)} angles for "
                                                 f"{len(self.joints)} joints")
            if not all(math.isfinite(v) for v in (ts, *row)):
                raise self._error(f"sample {i}", "values must be finite")
            if ts <= previous:
                raise self._error(f"sample {i}", f"time {ts} does not increase (previous "
                                                 f"{previous})")
            previous = ts

    def __len__(self) -> int:
        return len(self.t)

    @staticmethod
    def parse_csv(text: str, source: str = "demonstration") -> "Demo":
        """Parses the daemon's demonstration CSV."""
        def err(line: int, rule: str) -> DemoError:
            return DemoError(f"{source}: line {line}: {rule}")

        # A UTF-8 byte order mark (spreadsheet exports write one) is not part of the header.
        if text.startswith("\ufeff"):
            text = text[1:]
        lines = _lines(text)
        if not lines:
            raise DemoError(f"{source}: the file is empty")
        header = [f.strip(_WHITESPACE) for f in lines[0].split(",")]
        if header[0] != "t":
            raise err(1, f"the first column must be `t`, found {header[0]!r}")
        joints = header[1:]
        try:
            Demo._check_joints(joints)
        except ValueError as e:
            raise err(1, str(e)) from None
        t, q = [], []
        blank_at = None
        for number, line in enumerate(lines[1:], start=2):
            if not line.strip(_WHITESPACE):
                blank_at = blank_at or number
                continue
            if blank_at is not None:
                raise err(blank_at, "blank line between samples")
            fields = line.split(",")
            if len(fields) != len(joints) + 1:
                raise err(number, f"expected {len(joints) + 1} fields, found {len(fields)}")
            values = []
            for column, field in enumerate(fields):
                name = "t" if column == 0 else joints[column - 1]
                text_value = field.strip(_WHITESPACE)
                if _NON_FINITE.match(text_value):
                    raise err(number, f"column {name}: value is not finite")
                if not _NUMBER.match(text_value):
                    raise err(number, f"column {name}: {text_value!r} is not a number")
                values.append(float(text_value))
            if t and values[0] <= t[-1]:
                raise err(number, f"time {values[0]} does not increase (previous {t[-1]})")
            t.append(values[0])
            q.append(values[1:])
        return Demo(joints, t, q, source)

    @staticmethod
    def read_csv(path: str) -> "Demo":
        """Reads a demonstration CSV file."""
        # newline="": the line endings as written, for _lines to split as Rust does.
        try:
            with open(path, encoding="utf-8", newline="") as f:
                text = f.read()
        except (OSError, UnicodeDecodeError) as e:
            raise DemoError(f"{path}: cannot read: {e}") from None
        return Demo.parse_csv(text, str(path))

    @staticmethod
    def from_array(joints: Sequence[str], samples, t: Optional[Sequence[float]] = None,
                   source: str = "array") -> "Demo":
        """From a numpy array (or nested sequences): shape (N, 1 + joints) with time first, or
        with ``t`` given, shape (N, joints). Values are taken as float64, exactly."""
        rows = [list(map(float, row)) for row in samples]
        if t is None:
            if any(len(r) != len(joints) + 1 for r in rows):
                raise DemoError(f"{source}: rows must have 1 + {len(joints)} columns "
                                "(time, then one per joint)")
            return Demo(joints, [r[0] for r in rows], [r[1:] for r in rows], source)
        return Demo(joints, list(map(float, t)), rows, source)

    def to_csv(self) -> str:
        """The daemon's CSV (shortest round-trip decimals, so reading it back is exact)."""
        out = ["t," + ",".join(self.joints)]
        out.extend(",".join(repr(v) for v in (ts, *row)) for ts, row in zip(self.t, self.q))
        return "\n".join(out) + "\n"
