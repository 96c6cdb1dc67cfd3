"""The Python mirror of exoteach's wire contract (the Rust crate `shared-types`).

Every message is a `ctypes.Structure` with the same name, field order, field types, size,
alignment and iceoryx2 type name (`type_name()`, e.g. ``"exoteach::JointState"``) as its
`#[repr(C)]` Rust twin, so a Python program using the official iceoryx2 bindings can open the
daemon's services. ``shared-types/tests/python_layout.rs`` compares every size, alignment and
field offset with the Rust structs in `cargo test`, so the two cannot drift.

The rules (see the Rust crate's docs): codes are ``u32`` values of the enums below (0 is never
valid); text is UTF-8 terminated by NUL in a fixed byte array, zero-filled after it; joint data
is a ``[f64; MAX_JOINTS]`` array plus the ``count`` of joints used (entries beyond it are 0).
"""

from __future__ import annotations

import ctypes
import enum
import math
import os
import re
import stat
import unicodedata
from typing import Sequence

__all__ = [
    "MAX_JOINTS", "SKILL_NAME_CAP", "JOINT_NAME_CAP", "REASON_CAP", "DEMO_CHUNK_SAMPLES",
    "MAX_DEMO_SAMPLES", "PLAY_SPEED_MIN", "PLAY_SPEED_MAX", "PLAY_FLAG_FOLLOW", "PLAY_FLAGS", "DEFAULT_INSTANCE",
    "INSTANCE_NAME_MAX", "SYSTEM_RUNTIME_DIR", "runtime_dir", "default_root_path",
    "RequestKind", "ResponseCode", "Mode", "FaultRule", "Clock", "SchedMode",
    "TrainingState", "FollowStatus",
    "JointState", "JointCommand", "InteractionTorque", "ControlRequest", "ControlResponse",
    "DemoChunk", "DemoAck", "DaemonStatus", "TrackingSample", "MESSAGES", "CODES",
    "WireError", "read_text", "write_text", "check_skill_name", "check_joint_name",
    "check_instance", "ServiceNames", "Fnv1a64", "split_demo", "request",
]

# Capacities and limits (shared_types::*).
MAX_JOINTS = 8
SKILL_NAME_CAP = 32
JOINT_NAME_CAP = 32
REASON_CAP = 128
DEMO_CHUNK_SAMPLES = 128
MAX_DEMO_SAMPLES = 600_000
PLAY_SPEED_MIN = 0.05
PLAY_SPEED_MAX = 4.0
PLAY_FLAG_FOLLOW = 1
PLAY_FLAGS = PLAY_FLAG_FOLLOW
# shared_types::services and shared_types::runtime.
DEFAULT_INSTANCE = "exoteach"
INSTANCE_NAME_MAX = 48
SYSTEM_RUNTIME_DIR = "/run/exoteach"


def runtime_dir() -> str:
    """The runtime folder of exoteach, by the rule of ``shared_types::runtime::runtime_dir``:
    ``$RUNTIME_DIRECTORY`` (systemd), else /run/exoteach if it is this user's (or we are root),
    else ``$XDG_RUNTIME_DIR/exoteach``, else ``/tmp/exoteach-<uid>``."""
    systemd = os.environ.get("RUNTIME_DIRECTORY", "")
    if systemd.startswith("/"):
        return systemd
    uid = os.geteuid()
    try:
        st = os.lstat(SYSTEM_RUNTIME_DIR)
        if stat.S_ISDIR(st.st_mode) and (st.st_uid == uid or uid == 0):
            return SYSTEM_RUNTIME_DIR
    except OSError:
        pass
    xdg = os.environ.get("XDG_RUNTIME_DIR", "")
    if xdg.startswith("/"):
        return os.path.join(xdg, "exoteach")
    return f"/tmp/exoteach-{uid}"


def default_root_path() -> str:
    """The iceoryx2 root path when none is given: ``<runtime folder>/iceoryx2``, as in Rust."""
    return os.path.join(runtime_dir(), "iceoryx2")


class WireError(ValueError):
    """A value breaks a rule of the wire contract; the message names the field and the rule."""


# ---------------------------------------------------------------------------------------------
# Codes (shared_types::codes): the values carried in u32 fields.


class RequestKind(enum.IntEnum):
    """What a ControlRequest asks for (``ControlRequest.kind``)."""

    STATUS = 1
    HOLD = 2
    STOP = 3
    RESET = 4
    TEACH = 5
    TEACH_STOP = 6
    TRAIN = 7
    PLAY = 8
    SKILL_INFO = 9
    CANCEL_UPLOAD = 10


class ResponseCode(enum.IntEnum):
    """The outcome of a request (``ControlResponse.code``, ``DemoAck.code``)."""

    OK = 1
    REFUSED = 2
    INVALID_REQUEST = 3
    NOT_FOUND = 4
    BUSY = 5
    INTERNAL_ERROR = 6
    CHECKSUM_MISMATCH = 7
    COUNT_MISMATCH = 8
    OUT_OF_ORDER = 9
    LIMIT_REACHED = 10


class Mode(enum.IntEnum):
    """The daemon's mode."""

    IDLE = 1
    HOLD = 2
    TEACH = 3
    PLAY = 4
    FAULT = 5


class FaultRule(enum.IntEnum):
    """Which safety rule put the daemon in fault (``DaemonStatus.fault_rule``)."""

    NONE = 1
    POSITION_LIMIT = 2
    VELOCITY_LIMIT = 3
    STATE_TIMEOUT = 4
    NON_FINITE = 5
    INVALID_MESSAGE = 6
    EMERGENCY_STOP = 7
    POSITION_JUMP = 8
    SEQUENCE_REPEAT = 9
    VELOCITY_MISMATCH = 10


class Clock(enum.IntEnum):
    """How the control loop is clocked (``DaemonStatus.clock``)."""

    REALTIME = 1
    LOCKSTEP = 2


class SchedMode(enum.IntEnum):
    """The scheduling the control thread obtained (``DaemonStatus.sched``)."""

    FIFO = 1
    OTHER = 2


class TrainingState(enum.IntEnum):
    """The state of the training worker (``DaemonStatus.training``)."""

    IDLE = 1
    RUNNING = 2
    FAILED = 3
    DONE = 4


class FollowStatus(enum.IntEnum):
    """What a following playback does (``DaemonStatus.follow``): off, following, waiting for the
    wearer, or yielded (the reference paused, the arm held softly) and why."""

    OFF = 1
    FOLLOWING = 2
    WAITING = 3
    YIELDED_TORQUE = 4
    YIELDED_ERROR = 5


CODES = (RequestKind, ResponseCode, Mode, FaultRule, Clock, SchedMode, TrainingState,
         FollowStatus)


def code_name(enum_type: type[enum.IntEnum], value: int) -> str:
    """The snake_case name of a code as the Rust side prints it (``"teach_stop"``), or
    ``"unknown(<value>)"``."""
    try:
        return enum_type(value).name.lower()
    except ValueError:
        return f"unknown({value})"


# ---------------------------------------------------------------------------------------------
# Messages. Field order, types and padding exactly as in the Rust structs.

_u8, _u32, _i32, _u64, _f64 = (
    ctypes.c_uint8, ctypes.c_uint32, ctypes.c_int32, ctypes.c_uint64, ctypes.c_double,
)
_Joints = _f64 * MAX_JOINTS
_SkillName = _u8 * SKILL_NAME_CAP
_JointName = _u8 * JOINT_NAME_CAP
_Reason = _u8 * REASON_CAP


class _Message(ctypes.Structure):
    """Base of the messages: the iceoryx2 type name and a few conveniences."""

    _type_name_ = ""

    @classmethod
    def type_name(cls) -> str:
        """The iceoryx2 type name, as `#[type_name]` of the Rust struct."""
        return cls._type_name_

    def to_bytes(self) -> bytes:
        """The message's bytes, exactly as they travel."""
        return ctypes.string_at(ctypes.addressof(self), ctypes.sizeof(self))

    @classmethod
    def from_bytes(cls, data: bytes):
        """A message copied from its wire bytes (``len(data)`` must be the message size)."""
        if len(data) != ctypes.sizeof(cls):
            raise WireError(f"{cls.__name__}: {len(data)} bytes, expected {ctypes.sizeof(cls)}")
        return cls.from_buffer_copy(data)

    def copy(self):
        """A copy (to keep a message after its iceoryx2 sample is released)."""
        return type(self).from_buffer_copy(self)


def _message(name: str, fields: list[tuple[str, object]], doc: str):
    cls = type(name, (_Message,), {"_fields_": fields, "_type_name_": f"exoteach::{name}",
                                    "__doc__": doc})
    return cls


JointState = _message("JointState", [
    ("seq", _u64), ("stamp_ns", _u64), ("sim_time_ns", _u64), ("count", _u32),
    ("overruns", _u32), ("q", _Joints), ("dq", _Joints), ("tau_applied", _Joints),
], "The plant's state after a step (plant/state).")

JointCommand = _message("JointCommand", [
    ("seq", _u64), ("stamp_ns", _u64), ("state_seq", _u64), ("count", _u32), ("pad0", _u32),
    ("tau", _Joints),
], "A torque command from the daemon (plant/command).")

InteractionTorque = _message("InteractionTorque", [
    ("seq", _u64), ("stamp_ns", _u64), ("state_seq", _u64), ("count", _u32), ("pad0", _u32),
    ("tau", _Joints),
], "The human's hand on the exoskeleton, as joint torques (plant/interaction).")

ControlRequest = _message("ControlRequest", [
    ("seq", _u64), ("stamp_ns", _u64), ("arg", _u64), ("value", _f64), ("assist", _f64),
    ("kind", _u32), ("flags", _u32), ("skill", _SkillName),
], "A request to the daemon (control).")

ControlResponse = _message("ControlResponse", [
    ("seq", _u64), ("stamp_ns", _u64), ("request_seq", _u64), ("value", _f64), ("code", _u32),
    ("mode", _u32), ("skill_index", _u32), ("skill_count", _u32), ("skill_demos", _u32),
    ("skill_trained", _u32), ("skill", _SkillName), ("reason", _Reason),
], "The daemon's answer to a ControlRequest (control).")

DemoChunk = _message("DemoChunk", [
    ("seq", _u64), ("stamp_ns", _u64), ("upload_id", _u64), ("checksum", _u64),
    ("chunk_index", _u32), ("last", _u32), ("total_samples", _u32), ("n_samples", _u32),
    ("count", _u32), ("pad0", _u32), ("skill", _SkillName),
    ("joint_names", _JointName * MAX_JOINTS), ("t", _f64 * DEMO_CHUNK_SAMPLES),
    ("q", _Joints * DEMO_CHUNK_SAMPLES),
], "One chunk of a demonstration upload (demos).")

DemoAck = _message("DemoAck", [
    ("seq", _u64), ("stamp_ns", _u64), ("upload_id", _u64), ("chunk_index", _u32),
    ("code", _u32), ("samples_received", _u32), ("pad0", _u32), ("reason", _Reason),
], "The daemon's answer to a DemoChunk (demos).")

DaemonStatus = _message("DaemonStatus", [
    ("seq", _u64), ("stamp_ns", _u64), ("sim_time_ns", _u64), ("cycles", _u64),
    ("overruns", _u64), ("command_failures", _u64), ("lateness_median_ns", _u64),
    ("lateness_p99_ns", _u64), ("lateness_max_ns", _u64), ("state_age_ns", _u64),
    ("mode", _u32), ("fault_joint", _i32), ("fault_rule", _u32), ("clock", _u32),
    ("sched", _u32), ("ready", _u32),
    ("training", _u32), ("skill_count", _u32), ("count", _u32), ("follow", _u32),
    ("training_progress", _f64), ("active_skill", _SkillName), ("training_skill", _SkillName),
    ("fault_reason", _Reason),
], "The daemon's status (status, about 50 Hz, history 1).")

TrackingSample = _message("TrackingSample", [
    ("seq", _u64), ("stamp_ns", _u64), ("sim_time_ns", _u64), ("state_seq", _u64),
    ("mode", _u32), ("count", _u32), ("q_des", _Joints), ("dq_des", _Joints), ("q", _Joints),
    ("dq", _Joints), ("tau", _Joints), ("phase", _f64), ("phase_estimate", _f64),
], "What the control loop did in one cycle (tracking, every cycle).")

MESSAGES = (JointState, JointCommand, InteractionTorque, ControlRequest, ControlResponse,
            DemoChunk, DemoAck, DaemonStatus, TrackingSample)


# ---------------------------------------------------------------------------------------------
# Text fields (shared_types::text).

_SKILL_RE = re.compile(r"[A-Za-z0-9_-]+\Z")
_INSTANCE_RE = _SKILL_RE


def read_text(field: Sequence[int], name: str = "text") -> str:
    """The text of a NUL-terminated field (the bytes before the first NUL, as UTF-8)."""
    data = bytes(field)
    end = data.find(b"\0")
    if end < 0:
        raise WireError(f"field `{name}`: text is not NUL-terminated within its {len(data)} bytes")
    try:
        return data[:end].decode("utf-8")
    except UnicodeDecodeError as e:
        raise WireError(f"field `{name}`: text is not valid UTF-8") from e


def write_text(text: str, cap: int, name: str = "text", truncate: bool = False) -> bytes:
    """``text`` as a zero-filled field of ``cap`` bytes. Too long: an error, or with
    ``truncate`` the longest prefix of whole characters that fits."""
    data = text.encode("utf-8")
    if b"\0" in data:
        if not truncate:
            raise WireError(f"field `{name}`: text contains a NUL byte")
        data = data.split(b"\0", 1)[0]
    if len(data) >= cap:
        if not truncate:
            raise WireError(
                f"field `{name}`: text is longer than the field's capacity minus its NUL "
                f"terminator ({cap - 1} bytes)")
        data = data[: cap - 1].decode("utf-8", errors="ignore").encode("utf-8")
    return data + bytes(cap - len(data))


def check_skill_name(name: str, field: str = "skill") -> None:
    """The skill naming rule (the Rust ``shared_types::text::check_skill_name``): 1 to 31 bytes of
    ``[A-Za-z0-9_-]``, the first a letter or a digit."""
    if not name:
        raise WireError(f"field `{field}`: name is empty")
    if len(name.encode("utf-8")) >= SKILL_NAME_CAP:
        raise WireError(f"field `{field}`: name is longer than the field's capacity minus its "
                        "NUL terminator")
    if not _SKILL_RE.match(name) or not name.isascii():
        raise WireError(f"field `{field}`: skill names use only A-Z a-z 0-9 _ -")
    if not name[0].isalnum():
        raise WireError(f"field `{field}`: skill names start with a letter or a digit")


def check_joint_name(name: str, index: int = 0, field: str = "joint_names") -> None:
    """The joint naming rule: 1 to 31 bytes of UTF-8 without control characters, whitespace,
    commas or double quotes (joint names are CSV column headers)."""
    where = f"field `{field}[{index}]`"
    if not name:
        raise WireError(f"{where}: name is empty")
    if len(name.encode("utf-8")) >= JOINT_NAME_CAP:
        raise WireError(f"{where}: name is longer than the field's capacity minus its NUL "
                        "terminator")
    if any(unicodedata.category(c) == "Cc" or c.isspace() or c in ',"' for c in name):
        raise WireError(f"{where}: joint names contain no control characters, whitespace, "
                        "commas or quotes")


def check_instance(name: str) -> None:
    """The instance naming rule: 1 to 48 bytes of ``[A-Za-z0-9_-]``."""
    if not name:
        raise WireError(f"instance name {name!r}: must not be empty")
    if len(name) > INSTANCE_NAME_MAX:
        raise WireError(f"instance name {name!r}: must have at most 48 bytes")
    if not _INSTANCE_RE.match(name) or not name.isascii():
        raise WireError(f"instance name {name!r}: may use only A-Z a-z 0-9 _ -")


class ServiceNames:
    """The names of an instance's services (shared_types::services::ServiceNames)."""

    def __init__(self, instance: str = DEFAULT_INSTANCE):
        check_instance(instance)
        self.instance = instance

    def _name(self, service: str) -> str:
        return f"{self.instance}/{service}"

    def plant_state(self) -> str:
        """pub-sub JointState, plant -> daemon."""
        return self._name("plant/state")

    def plant_command(self) -> str:
        """pub-sub JointCommand, daemon -> plant."""
        return self._name("plant/command")

    def plant_interaction(self) -> str:
        """pub-sub InteractionTorque, teacher -> plant."""
        return self._name("plant/interaction")

    def control(self) -> str:
        """req-resp ControlRequest -> ControlResponse."""
        return self._name("control")

    def demos(self) -> str:
        """req-resp DemoChunk -> DemoAck."""
        return self._name("demos")

    def status(self) -> str:
        """pub-sub DaemonStatus, about 50 Hz, history 1."""
        return self._name("status")

    def tracking(self) -> str:
        """pub-sub TrackingSample, every control cycle."""
        return self._name("tracking")


# ---------------------------------------------------------------------------------------------
# Requests (ControlRequest::encode).

_NEEDS_SKILL = {RequestKind.TEACH, RequestKind.TRAIN, RequestKind.PLAY}
_USES_ARG = {RequestKind.SKILL_INFO, RequestKind.CANCEL_UPLOAD}


def request(kind: RequestKind, seq: int = 0, stamp_ns: int = 0, skill: str = "",
            speed: float = 0.0, arg: int = 0, follow: bool = False,
            assist: float | None = None) -> ControlRequest:
    """A ControlRequest that obeys the same rules as ``ControlRequest::encode``: a skill exactly
    for teach, train and play; a speed in PLAY_SPEED_MIN..=PLAY_SPEED_MAX, ``follow`` and an
    ``assist`` in 0..=1 (default 1, exactly 1 unless following) only for play; an integer
    argument only for skill_info and cancel_upload."""
    kind = RequestKind(kind)
    msg = ControlRequest()
    msg.seq, msg.stamp_ns, msg.kind = seq, stamp_ns, int(kind)
    if kind in _NEEDS_SKILL:
        check_skill_name(skill)
        ctypes.memmove(msg.skill, write_text(skill, SKILL_NAME_CAP, "skill"), SKILL_NAME_CAP)
    elif skill:
        raise WireError("field `skill`: must be empty for this request kind")
    if kind == RequestKind.PLAY:
        if not math.isfinite(speed):
            raise WireError("field `value[0]`: value is not finite (NaN or infinite)")
        if not PLAY_SPEED_MIN <= speed <= PLAY_SPEED_MAX:
            raise WireError("field `value[0]`: play speed must lie in "
                            "PLAY_SPEED_MIN..=PLAY_SPEED_MAX (0.05..=4)")
        msg.value = speed
        assist = 1.0 if assist is None else assist
        if not math.isfinite(assist):
            raise WireError("field `assist[0]`: value is not finite (NaN or infinite)")
        if not 0.0 <= assist <= 1.0:
            raise WireError("field `assist[0]`: assist must lie in 0..=1 "
                            "(0 = transparent, 1 = full tracking)")
        if not follow and assist != 1.0:
            raise WireError("field `assist`: must be 1 for a fixed-pace playback "
                            "(assist blends the following mode)")
        msg.assist = assist
        msg.flags = PLAY_FLAG_FOLLOW if follow else 0
    elif speed:
        raise WireError("field `value`: must be 0 for this request kind")
    elif follow or assist is not None:
        raise WireError("field `flags`: must be 0 for this request kind")
    if kind in _USES_ARG:
        msg.arg = arg
    elif arg:
        raise WireError("field `arg`: must be 0 for this request kind")
    return msg


# ---------------------------------------------------------------------------------------------
# Demonstration upload (shared_types::demo).


class Fnv1a64:
    """FNV-1a 64, fed sample by sample as the demonstration checksum defines."""

    OFFSET_BASIS = 0xCBF29CE484222325
    PRIME = 0x100000001B3
    _MASK = (1 << 64) - 1

    def __init__(self) -> None:
        self.value = self.OFFSET_BASIS

    def bytes(self, data: bytes) -> None:
        """Feeds bytes."""
        h, prime, mask = self.value, self.PRIME, self._MASK
        for b in data:
            h = ((h ^ b) * prime) & mask
        self.value = h

    def sample(self, t: float, q: Sequence[float]) -> None:
        """Feeds one sample: ``t`` then each angle, as little-endian IEEE 754 bytes."""
        import struct

        self.bytes(struct.pack(f"<{1 + len(q)}d", t, *q))


def split_demo(upload_id: int, skill: str, joints: Sequence[str], t: Sequence[float],
               q: Sequence[Sequence[float]]) -> list[DemoChunk]:
    """Splits a demonstration into DemoChunks exactly as ``DemoChunk::split`` does (``q[i]``
    holds the joint angles of sample ``i``); ``seq`` and ``stamp_ns`` are left 0 for the sender.
    Checks what the daemon checks: names, counts, finite values, strictly increasing time."""
    count = len(joints)
    if not 1 <= count <= MAX_JOINTS:
        raise WireError(f"field `count`: {count} is outside the allowed range 1..={MAX_JOINTS}")
    total = len(t)
    if not 1 <= total <= MAX_DEMO_SAMPLES:
        raise WireError(f"field `total_samples`: {total} is outside the allowed range "
                        f"1..={MAX_DEMO_SAMPLES}")
    if len(q) != total:
        raise WireError("field `q`: must have one row per time sample")
    check_skill_name(skill)
    for i, name in enumerate(joints):
        check_joint_name(name, i)
        if name in joints[:i]:
            raise WireError(f"field `joint_names[{i}]`: joint names must be unique")
    header = DemoChunk()
    header.upload_id = upload_id
    header.total_samples = total
    header.count = count
    ctypes.memmove(header.skill, write_text(skill, SKILL_NAME_CAP, "skill"), SKILL_NAME_CAP)
    for i, name in enumerate(joints):
        ctypes.memmove(header.joint_names[i], write_text(name, JOINT_NAME_CAP, "joint_names"),
                       JOINT_NAME_CAP)
    hasher = Fnv1a64()
    n_chunks = -(-total // DEMO_CHUNK_SAMPLES)
    chunks = []
    previous = -math.inf
    for index in range(n_chunks):
        chunk = header.copy()
        start = index * DEMO_CHUNK_SAMPLES
        part = range(start, min(start + DEMO_CHUNK_SAMPLES, total))
        chunk.chunk_index = index
        chunk.last = 1 if index + 1 == n_chunks else 0
        chunk.n_samples = len(part)
        for s, i in enumerate(part):
            ts = float(t[i])
            row = [float(v) for v in q[i]]
            if len(row) != count:
                raise WireError("field `q`: every row must have one angle per joint")
            if not math.isfinite(ts):
                raise WireError(f"field `t[{i}]`: value is not finite (NaN or infinite)")
            if ts <= previous:
                raise WireError(f"field `t[{i}]`: times must increase strictly")
            for j, v in enumerate(row):
                if not math.isfinite(v):
                    raise WireError(f"field `q[{i}][{j}]`: value is not finite (NaN or infinite)")
            previous = ts
            chunk.t[s] = ts
            for j, v in enumerate(row):
                chunk.q[s][j] = v
            hasher.sample(ts, row)
        chunk.checksum = hasher.value
        chunks.append(chunk)
    return chunks
