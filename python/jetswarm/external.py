"""Your own controller on the swarm (protocol 3.3, docs/PYTHON.md "Your own controller"): ``Swarm.external``,
``get_poses``, ``set_velocities`` and ``step``, at Robotarium's level. The Swarm's methods delegate here.

A step is ONE ``cmd/velocity`` message for every robot named (never latched; latest wins). It goes out on a socket of
its own, from the caller's thread, at once: not through the background thread's 10 ms poll. Each robot applies its
entry through its own safety filter, wheel and acceleration limits; no entry within the cmd/external's timeout stops
it (mode ``external_waiting``); an e-stop stops it and ends the external task (send ``external()`` again after the
resume).
"""
from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Optional

import zmq

from jetswarm import checks as ck
from jetswarm import messages as m
from jetswarm.checks import Refused

if TYPE_CHECKING:  # pragma: no cover
    from jetswarm.swarm import Command, Swarm

try:
    import numpy as _np
except ImportError:  # pragma: no cover - the plain-list path is tested by hiding numpy
    _np = None

MAX_RATE_HZ = 1000.0  # step()'s rate: a robot's control loop runs at 50-100 Hz; more is only load


@dataclass(frozen=True)
class StepReport:
    """What one ``step()`` did: the step's ``seq``, the monotonic time it was sent, and how late the call came
    (``late_s`` > 0: the caller's loop took longer than a period since the last step's tick: an overrun)."""

    seq: int
    sent_s: float
    late_s: float

    @property
    def overrun(self) -> bool:
        return self.late_s > 0.0


@dataclass(frozen=True)
class StepStats:
    """The steps this Swarm sent, the overruns among them and the worst lateness (s), like Robotarium's report."""

    steps: int
    overruns: int
    worst_late_s: float


def new_source_id() -> int:
    """A sender's id for cmd/velocity: 64 random bits, never 0 (a robot compares seqs within one source)."""
    return m.random_id()


def pose_columns(what: str, frame: Optional[m.Poses], ids: Any, default_ids: list[int]):
    """Robotarium's 3xN of ``frame`` in the order of ``ids`` (None: ``default_ids``, else the frame's by id); NaN
    columns for robots not in it. A numpy array where numpy is installed, else a list of three lists."""
    by_id = frame.by_id() if frame is not None else {}
    ids = (default_ids or sorted(by_id)) if ids is None else ck.robot_ids(what, "ids", ids)
    rows: list[list[float]] = [[], [], []]
    for i in ids:
        r = by_id.get(i)
        pose = (r.x_m, r.y_m, r.heading_rad) if r is not None else (math.nan,) * 3
        for row, v in zip(rows, pose):
            row.append(v)
    if _np is not None:
        return _np.array(rows, dtype=float).reshape(3, len(ids))
    return rows


def checked_external(robots: Any, group: Any, timeout_s: Any, si_offset_m: Any) -> m.ExternalCmd:
    """external()'s arguments checked (Refused, naming the argument) into its cmd/external (seq 0)."""
    what = "external"
    robots = ck.unique_robot_ids(what, "robots", robots)
    group = ck.group(what, group)
    timeout_s = ck.number(what, "timeout_s", timeout_s, ck.MIN_COMMAND_TIMEOUT_S, ck.MAX_COMMAND_TIMEOUT_S, unit="s")
    si_offset_m = ck.number(what, "si_offset_m", si_offset_m, ck.MIN_SI_OFFSET_M, ck.MAX_SI_OFFSET_M, unit="m")
    return m.ExternalCmd(robots, group, timeout_s, si_offset_m)


def checked_step(ids: Any, v: Any, w: Any, vx: Any, vy: Any) -> tuple[str, list[m.VelocityEntry]]:
    """set_velocities' arguments checked (Refused, naming the argument) into a step: (kind, entries)."""
    what = "set_velocities"
    ids = ck.unique_robot_ids(what, "ids", ids)
    kind, a_name, b_name, a, b = External._kind(what, v, w, vx, vy)
    b_bound = ck.MAX_TURN_RATE_RADPS if kind == m.UNICYCLE else ck.MAX_VELOCITY_MPS
    a = ck.numbers_of(what, a_name, a, len(ids), ck.MAX_VELOCITY_MPS, "m/s")
    b = ck.numbers_of(what, b_name, b, len(ids), b_bound, "rad/s" if kind == m.UNICYCLE else "m/s")
    return kind, [m.VelocityEntry(i, x, y) for i, x, y in zip(ids, a, b)]


class External:
    """The external-control state of one Swarm: its source id, step seq, the step set, pacing and its socket."""

    def __init__(self, swarm: "Swarm"):
        self._swarm = swarm
        self.source = new_source_id()
        self._seq = 0
        self._members: list[int] = []  # of the last external(): get_poses()'s default order
        self._step: Optional[tuple[str, list[m.VelocityEntry]]] = None
        self._lock = threading.Lock()  # the socket and the step's fields: step() may be called from any one thread
        self._sock: Optional[zmq.Socket] = None
        self._tick_s: Optional[float] = None  # when the last step() returned (its period's start)
        self._steps = 0
        self._overruns = 0
        self._worst_late_s = 0.0

    # -- cmd/external ---------------------------------------------------------------------------------------------

    def external(self, robots: Any, group: Any, timeout_s: Any, si_offset_m: Any) -> "Command":
        what = "external"
        cmd = checked_external(robots, group, timeout_s, si_offset_m)
        robots = list(cmd.members)
        s = self._swarm
        s._discovered()
        known = set(s.robots())
        for i in robots:
            if i not in known:
                raise Refused(f"{what}: unknown robot {i} (no state or pose heard from it)")
        with self._lock:
            self._socket()  # connected now: the first step goes out to a connection already up
        self._members = list(robots)
        return s._submit(cmd, None)

    # -- poses ----------------------------------------------------------------------------------------------------

    def get_poses(self, ids: Any):
        """3xN (x, y, heading) in the order of ``ids``; NaN columns for robots not in the newest frame."""
        return pose_columns("get_poses", self._swarm.poses(), ids, self._members)

    # -- cmd/velocity ---------------------------------------------------------------------------------------------

    def set_velocities(self, ids: Any, v: Any, w: Any, vx: Any, vy: Any) -> None:
        step = checked_step(ids, v, w, vx, vy)
        with self._lock:
            self._step = step

    @staticmethod
    def _kind(what: str, v: Any, w: Any, vx: Any, vy: Any) -> tuple[str, str, str, Any, Any]:
        """Which of the three forms was given: (ids, v, w), (ids, dxu) with dxu 2xN, or (ids, vx=, vy=)."""
        if vx is not None or vy is not None:
            if v is not None or w is not None:
                raise Refused(f"{what}: give either v and w (unicycle) or vx and vy (single integrator), not both")
            if vx is None or vy is None:
                raise Refused(f"{what}: 'vx' and 'vy' go together (a single integrator's world velocity)")
            return m.SINGLE_INTEGRATOR, "vx", "vy", vx, vy
        if v is None:
            raise Refused(f"{what}: give v and w (unicycle), a 2xN 'dxu', or vx= and vy= (single integrator)")
        if w is None:  # Robotarium's set_velocities(ids, dxu): rows v and w
            rows = ck.bounded_list(what, "dxu", v, 3, "2xN (a v row and a w row) when w is not given")
            if len(rows) != 2:
                raise Refused(f"{what}: 'dxu' must be 2xN (a v row and a w row) when w is not given, got "
                              f"{len(rows)} row(s)")
            return m.UNICYCLE, "dxu[0]", "dxu[1]", rows[0], rows[1]
        return m.UNICYCLE, "v", "w", v, w

    def step(self, rate_hz: Any) -> StepReport:
        what = "step"
        rate_hz = ck.number(what, "rate_hz", rate_hz, 0.0, MAX_RATE_HZ, lo_open=True, unit="Hz")
        period = 1.0 / rate_hz
        with self._lock:
            if self._step is None:
                raise Refused(f"{what}: nothing to send: call set_velocities(ids, v, w) first")
            kind, entries = self._step
            now = time.monotonic()
            target = None if self._tick_s is None else self._tick_s + period
            late = 0.0 if target is None else max(0.0, now - target)
            self._seq += 1
            cmd = m.VelocityCmd(self.source, self._seq, now, kind, entries)
            self._send(cmd)
            self._count(late)
            report = StepReport(self._seq, now, late)
        # The next period starts at the tick: a full period after the first step; after an overrun at once (no pause,
        # the schedule restarts from now); else one period after the last tick, whatever the caller took.
        tick = now + period if target is None else now if late > 0.0 else target
        pause = tick - time.monotonic()
        if pause > 0:
            time.sleep(pause)
        with self._lock:
            self._tick_s = tick
        return report

    def _count(self, late: float) -> None:
        self._steps += 1
        if late > 0.0:
            self._overruns += 1
            self._worst_late_s = max(self._worst_late_s, late)

    def stats(self) -> StepStats:
        with self._lock:
            return StepStats(self._steps, self._overruns, self._worst_late_s)

    def _send(self, cmd: m.VelocityCmd) -> None:
        topic, payload = m.encode(cmd)
        try:
            self._socket().send_multipart([topic, payload], zmq.NOBLOCK)
        except zmq.Again:
            pass  # a step is worthless once the next exists: never queued behind a full pipe

    def _socket(self) -> zmq.Socket:
        """The step socket (a PUB on the broker's frontend(s)), made on first use."""
        if self._sock is None:
            s = self._swarm
            if s._closed:
                raise RuntimeError("the connection is closed")
            sock = s._socket(zmq.PUB, s._curve)
            frontends = [e.strip() for e in s.frontend.split(",") if e.strip()]
            if len(frontends) > 1:
                sock.setsockopt(zmq.IMMEDIATE, 1)  # only to brokers that are up, as the command socket
            for e in frontends:
                sock.connect(e)
            self._sock = sock
        return self._sock

