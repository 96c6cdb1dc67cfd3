"""A client of a running ``exoteachd`` over iceoryx2 (PyPI's official ``iceoryx2`` bindings).

It opens the daemon's services exactly as the Rust command line does (the daemon creates them;
clients only open them with the payload types of the ctypes mirror ``exoteach_types``) and
validates what it reads. One ``Client`` is one iceoryx2 node; use it from one thread.

    with Client() as daemon:                  # instance "exoteach", root default_root_path()
        print(daemon.status().mode)
        daemon.upload_csv("reach", "demo1.csv")
        daemon.train("reach", wait=True)
        daemon.play("reach", speed=1.0)
        for sample in daemon.tracking(duration=2.0):
            print(sample.seq, list(sample.q[: sample.count]))
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from typing import Iterator, Optional, Sequence

import iceoryx2 as iox2

import exoteach_types as wire
from exoteach_types import (
    Clock, FaultRule, Mode, RequestKind, ResponseCode, SchedMode, TrainingState,
)

from .demo import Demo

__all__ = ["Client", "Status", "SkillInfo", "ExoteachError", "NoDaemon", "Refused"]


class ExoteachError(Exception):
    """Something a client asked for did not happen; the message says what and why."""


class NoDaemon(ExoteachError):
    """No daemon answers on the instance (its services do not exist, or it does not reply)."""


class Refused(ExoteachError):
    """The daemon answered with a code other than ``ok``; nothing changed on its side."""

    def __init__(self, what: str, code: int, reason: str):
        self.code = code
        self.reason = reason
        super().__init__(f"{what} {wire.code_name(ResponseCode, code)}: {reason}")


@dataclasses.dataclass(frozen=True)
class Status:
    """The daemon's status, decoded (``DaemonStatus``); ``raw`` keeps the message."""

    mode: str
    ready: bool
    fault_joint: Optional[int]
    fault_rule: str
    fault_reason: str
    clock: str
    sched: str
    training: str
    training_skill: str
    training_progress: float
    active_skill: str
    skill_count: int
    joints: int
    cycles: int
    overruns: int
    lateness_median_ns: int
    lateness_p99_ns: int
    lateness_max_ns: int
    state_age_ns: int
    sim_time_ns: int
    seq: int
    stamp_ns: int
    raw: wire.DaemonStatus = dataclasses.field(repr=False, compare=False)

    @staticmethod
    def decode(msg: wire.DaemonStatus) -> "Status":
        """Checks the message as ``DaemonStatus::validate`` does and decodes it."""
        codes = [(Mode, msg.mode, "mode"), (FaultRule, msg.fault_rule, "fault_rule"),
                 (Clock, msg.clock, "clock"), (SchedMode, msg.sched, "sched"),
                 (TrainingState, msg.training, "training")]
        for enum_type, value, field in codes:
            try:
                enum_type(value)
            except ValueError:
                raise wire.WireError(f"field `{field}`: unknown code {value}") from None
        if msg.ready not in (0, 1):
            raise wire.WireError(f"field `ready`: {msg.ready} is outside the allowed range 0..=1")
        if not 1 <= msg.count <= wire.MAX_JOINTS:
            raise wire.WireError(f"field `count`: {msg.count} is outside the allowed range "
                                 f"1..={wire.MAX_JOINTS}")
        if msg.fault_joint != -1 and not 0 <= msg.fault_joint < msg.count:
            raise wire.WireError(f"field `fault_joint`: {msg.fault_joint} is not a joint")
        if not (math.isfinite(msg.training_progress) and 0.0 <= msg.training_progress <= 1.0):
            raise wire.WireError("field `training_progress[0]`: must lie in 0..=1")
        return Status(
            mode=wire.code_name(Mode, msg.mode), ready=msg.ready == 1,
            fault_joint=None if msg.fault_joint == -1 else msg.fault_joint,
            fault_rule=wire.code_name(FaultRule, msg.fault_rule),
            fault_reason=wire.read_text(msg.fault_reason, "fault_reason"),
            clock=wire.code_name(Clock, msg.clock),
            sched=wire.code_name(SchedMode, msg.sched),
            training=wire.code_name(TrainingState, msg.training),
            training_skill=wire.read_text(msg.training_skill, "training_skill"),
            training_progress=msg.training_progress,
            active_skill=wire.read_text(msg.active_skill, "active_skill"),
            skill_count=msg.skill_count, joints=msg.count, cycles=msg.cycles,
            overruns=msg.overruns, lateness_median_ns=msg.lateness_median_ns,
            lateness_p99_ns=msg.lateness_p99_ns, lateness_max_ns=msg.lateness_max_ns,
            state_age_ns=msg.state_age_ns, sim_time_ns=msg.sim_time_ns, seq=msg.seq,
            stamp_ns=msg.stamp_ns, raw=msg.copy())


@dataclasses.dataclass(frozen=True)
class SkillInfo:
    """One of the daemon's skills (the answer to a ``skill_info`` request)."""

    name: str
    demos: int
    trained: bool
    duration_s: float


def _validate_tracking(msg: wire.TrackingSample) -> None:
    """``TrackingSample::validate``: a known mode, a count in range, finite values."""
    try:
        Mode(msg.mode)
    except ValueError:
        raise wire.WireError(f"field `mode`: unknown code {msg.mode}") from None
    n = msg.count
    if not 1 <= n <= wire.MAX_JOINTS:
        raise wire.WireError(f"field `count`: {n} is outside the allowed range "
                             f"1..={wire.MAX_JOINTS}")
    for field in ("q_des", "dq_des", "q", "dq", "tau"):
        values = getattr(msg, field)
        for i in range(n):
            if not math.isfinite(values[i]):
                raise wire.WireError(f"field `{field}[{i}]`: value is not finite")


def monotonic_ns() -> int:
    """``CLOCK_MONOTONIC`` in ns: the clock of every message's ``stamp_ns``."""
    return time.clock_gettime_ns(time.CLOCK_MONOTONIC)


class Client:
    """A connection to the daemon of one iceoryx2 instance.

    ``instance`` and ``root_path`` must be the daemon's (its configuration's ``instance`` and
    ``[ipc] root_path``); ``timeout`` (s) bounds every wait for an answer.
    """

    def __init__(self, instance: str = wire.DEFAULT_INSTANCE,
                 root_path: Optional[str] = None, timeout: float = 2.0):
        if root_path is None:
            root_path = wire.default_root_path()
        self.names = wire.ServiceNames(instance)
        self.root_path = root_path
        self.timeout = timeout
        config = iox2.config.default()
        settings = config.global_cfg
        settings.prefix = iox2.FileName.new(instance + ".")
        settings.root_path = iox2.Path.new(root_path.rstrip("/") + "/")
        os.makedirs(root_path, mode=0o700, exist_ok=True)
        self._node = (iox2.NodeBuilder.new()
                      .name(iox2.NodeName.new(f"exoteach-py-{os.getpid()}"))
                      .config(config)
                      .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
                      .create(iox2.ServiceType.Ipc))
        self._seq = 0
        self._control = None
        self._demos = None
        self._status = None
        self._upload_counter = 0

    # -- lifetime ---------------------------------------------------------------------------

    def close(self) -> None:
        """Releases the ports and the node (also done when the object is collected)."""
        for port in ("_control", "_demos", "_status"):
            obj = getattr(self, port, None)
            if obj is not None:
                obj.delete()
            setattr(self, port, None)
        self._node = None

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- ports ------------------------------------------------------------------------------

    def _no_daemon(self, why: str) -> NoDaemon:
        return NoDaemon(f"no exoteachd answers on instance {self.names.instance!r} "
                        f"(root {self.root_path}): {why}")

    def _open_pub_sub(self, name: str, payload):
        try:
            return (self._node.service_builder(iox2.ServiceName.new(name))
                    .publish_subscribe(payload).open())
        except iox2.PublishSubscribeOpenError as e:
            raise self._no_daemon(f"cannot open {name!r} ({e!r}; is it running?)") from None

    def _open_req_resp(self, name: str, request, response):
        try:
            return (self._node.service_builder(iox2.ServiceName.new(name))
                    .request_response(request, response).open())
        except iox2.RequestResponseOpenError as e:
            raise self._no_daemon(f"cannot open {name!r} ({e!r}; is it running?)") from None

    def _control_client(self):
        if self._control is None:
            service = self._open_req_resp(self.names.control(), wire.ControlRequest,
                                          wire.ControlResponse)
            self._control = service.client_builder().create()
        return self._control

    def _demos_client(self):
        if self._demos is None:
            service = self._open_req_resp(self.names.demos(), wire.DemoChunk, wire.DemoAck)
            self._demos = service.client_builder().create()
        return self._demos

    def _status_subscriber(self):
        if self._status is None:
            service = self._open_pub_sub(self.names.status(), wire.DaemonStatus)
            self._status = service.subscriber_builder().create()
        return self._status

    def _wait_response(self, pending, payload, what: str):
        deadline = time.monotonic() + self.timeout
        while True:
            response = pending.receive()
            if response is not None:
                msg = payload.from_buffer_copy(response.payload().contents)
                response.delete()
                return msg
            if time.monotonic() > deadline:
                raise self._no_daemon(f"no answer to {what} within {self.timeout} s")
            time.sleep(0.0002)

    # -- control requests -------------------------------------------------------------------

    def ask(self, kind: RequestKind, skill: str = "", speed: float = 0.0,
            arg: int = 0, follow: bool = False,
            assist: Optional[float] = None) -> wire.ControlResponse:
        """Sends one control request and returns the daemon's answer, whatever its code."""
        client = self._control_client()
        self._seq += 1
        msg = wire.request(kind, self._seq, monotonic_ns(), skill, speed, arg, follow, assist)
        pending = client.send_copy(msg)
        answer = self._wait_response(pending, wire.ControlResponse,
                                     wire.code_name(RequestKind, kind))
        pending.delete()
        try:
            ResponseCode(answer.code)
            Mode(answer.mode)
        except ValueError:
            raise wire.WireError(f"the daemon's answer has an unknown code {answer.code} or "
                                 f"mode {answer.mode}") from None
        return answer

    def request(self, kind: RequestKind, skill: str = "", speed: float = 0.0,
                arg: int = 0, follow: bool = False,
                assist: Optional[float] = None) -> wire.ControlResponse:
        """Like ``ask``, but raises ``Refused`` (with the daemon's reason) unless it is ``ok``."""
        answer = self.ask(kind, skill, speed, arg, follow, assist)
        if answer.code != ResponseCode.OK:
            raise Refused(wire.code_name(RequestKind, kind), answer.code,
                          wire.read_text(answer.reason, "reason"))
        return answer

    def _mode(self, kind: RequestKind, skill: str = "", speed: float = 0.0) -> str:
        return wire.code_name(Mode, self.request(kind, skill, speed).mode)

    def hold(self) -> str:
        """Hold the current posture; returns the new mode."""
        return self._mode(RequestKind.HOLD)

    def stop(self) -> str:
        """Go to idle; returns the new mode."""
        return self._mode(RequestKind.STOP)

    def reset(self) -> str:
        """Leave fault; returns the new mode."""
        return self._mode(RequestKind.RESET)

    def teach(self, skill: str) -> str:
        """Start recording a demonstration of ``skill`` (gravity compensation)."""
        return self._mode(RequestKind.TEACH, skill)

    def teach_stop(self) -> str:
        """Stop recording and store the demonstration."""
        return self._mode(RequestKind.TEACH_STOP)

    def play(self, skill: str, speed: float = 1.0, follow: bool = False,
             assist: Optional[float] = None) -> str:
        """Play a trained skill at ``speed`` times the taught speed; with ``follow``, starting at
        that pace and following the wearer, with ``assist`` in 0..=1 (default 1 = full tracking,
        0 = gravity compensation only). Returns the new mode."""
        answer = self.request(RequestKind.PLAY, skill, speed, follow=follow, assist=assist)
        return wire.code_name(Mode, answer.mode)

    def train(self, skill: str, wait: bool = False, timeout: float = 120.0) -> Optional[Status]:
        """Starts training ``skill`` on the daemon's worker; with ``wait``, returns the status
        once the training is done (raises ``ExoteachError`` if it failed or took too long)."""
        before = monotonic_ns()
        self.request(RequestKind.TRAIN, skill)
        if not wait:
            return None
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            status = self.status(after_ns=before)
            if status.training_skill == skill and status.training in ("done", "failed"):
                if status.training == "failed":
                    raise ExoteachError(f"training {skill!r} failed (see the daemon's log)")
                return status
            before = status.stamp_ns + 1
        raise ExoteachError(f"training {skill!r} did not finish within {timeout} s")

    def skills(self) -> list[SkillInfo]:
        """The daemon's skills in name order."""
        out = []
        index = 0
        while True:
            answer = self.ask(RequestKind.SKILL_INFO, arg=index)
            if answer.code == ResponseCode.NOT_FOUND:
                return out
            if answer.code != ResponseCode.OK:
                raise Refused("skill_info", answer.code, wire.read_text(answer.reason))
            out.append(SkillInfo(wire.read_text(answer.skill, "skill"), answer.skill_demos,
                                 answer.skill_trained == 1, answer.value))
            index += 1

    # -- status and tracking ----------------------------------------------------------------

    def status(self, after_ns: int = 0) -> Status:
        """The newest status the daemon published (at or after ``after_ns``, monotonic)."""
        subscriber = self._status_subscriber()
        deadline = time.monotonic() + self.timeout
        newest = None
        while True:
            while True:
                sample = subscriber.receive()
                if sample is None:
                    break
                msg = wire.DaemonStatus.from_buffer_copy(sample.payload().contents)
                sample.delete()
                if msg.stamp_ns >= after_ns:
                    newest = msg
            if newest is not None:
                return Status.decode(newest)
            if time.monotonic() > deadline:
                raise self._no_daemon(f"no status within {self.timeout} s")
            time.sleep(0.002)

    def tracking(self, duration: Optional[float] = None, count: Optional[int] = None,
                 poll: float = 0.002) -> Iterator[wire.TrackingSample]:
        """Yields every tracking sample (one per control cycle, validated copies) from now on,
        for ``duration`` seconds or ``count`` samples, or until the caller stops iterating.
        The subscriber buffers the service's 4096 samples (4 s at 1 kHz): drain faster than
        that, or samples are lost (``seq`` shows the gaps; ``TrackingGaps`` counts them)."""
        service = self._open_pub_sub(self.names.tracking(), wire.TrackingSample)
        buffer = service.static_config.subscriber_max_buffer_size
        subscriber = service.subscriber_builder().buffer_size(buffer).create()
        end = None if duration is None else time.monotonic() + duration
        yielded = 0
        try:
            while end is None or time.monotonic() < end:
                got = False
                while True:
                    sample = subscriber.receive()
                    if sample is None:
                        break
                    got = True
                    msg = wire.TrackingSample.from_buffer_copy(sample.payload().contents)
                    sample.delete()
                    _validate_tracking(msg)
                    yield msg
                    yielded += 1
                    if count is not None and yielded >= count:
                        return
                if not got:
                    time.sleep(poll)
        finally:
            subscriber.delete()

    # -- demonstration upload ---------------------------------------------------------------

    def upload(self, skill: str, demo: Demo) -> str:
        """Uploads one demonstration losslessly (chunks, stop and wait, cumulative checksum);
        returns the daemon's final reason (for example the stored file). Nothing is stored
        unless every chunk is accepted."""
        client = self._demos_client()
        self._upload_counter += 1
        upload_id = (((os.getpid() & 0xFFFFFFFF) << 32)
                     ^ (monotonic_ns() & 0xFFFFFFFF) ^ self._upload_counter)
        chunks = wire.split_demo(upload_id, skill, demo.joints, demo.t, demo.q)
        reason = ""
        for seq, chunk in enumerate(chunks):
            chunk.seq = seq
            chunk.stamp_ns = monotonic_ns()
            pending = client.send_copy(chunk)
            ack = self._wait_response(pending, wire.DemoAck, "an upload chunk")
            pending.delete()
            reason = wire.read_text(ack.reason, "reason")
            if ack.code != ResponseCode.OK:
                raise Refused(f"upload (chunk {chunk.chunk_index})", ack.code, reason)
        return reason

    def upload_csv(self, skill: str, path: str) -> str:
        """Uploads a demonstration CSV (``t,<joint names>``, the daemon's format)."""
        return self.upload(skill, Demo.read_csv(path))

    def upload_array(self, skill: str, joints: Sequence[str], samples,
                     t: Optional[Sequence[float]] = None) -> str:
        """Uploads a demonstration from an array: ``samples`` of shape (N, 1 + joints) with time
        in the first column, or with ``t`` given, shape (N, joints)."""
        return self.upload(skill, Demo.from_array(joints, samples, t))
