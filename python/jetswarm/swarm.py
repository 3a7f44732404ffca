"""The connection to a running swarm through swarm-broker: what the robots report, and the operator's commands
with delivery confirmation (the protocol swarmctl speaks: docs/PROTOCOL.md sections 4 and 4a).

One background thread owns both ZeroMQ sockets: a SUB on the broker's backend (poses, obstacles, states) and an
XPUB on its frontend (commands; unlike a PUB it tells when the broker's subscription has arrived, so the first
copy is not lost to the slow joiner). Commands are republished (every 0.5 s, the e-stop every 0.1 s) until every
expected robot's state echoes their ``seq``, like operator/delivery's CommandTracker.
"""
from __future__ import annotations

import collections
import dataclasses
import logging
import math
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Iterable, Iterator, Optional, Sequence, Union

import zmq
import zmq.utils.z85

from jetswarm import checks as ck
from jetswarm import clock_sync as cs
from jetswarm import external as ex
from jetswarm import fusion as fu
from jetswarm import messages as m
from jetswarm.checks import Limits, Refused
from jetswarm.delivery import (  # noqa: F401 (re-exported: jetswarm.swarm's names as before the split)
    COMMAND_REPEAT_FOR_S, DISCOVER_S, ESTOP_REPEAT_EVERY_S, REPEAT_EVERY_S, Command, EstopLatch, NotConfirmed,
    WaitTimeout, _Pending)
from jetswarm.feeds import _Feed
from jetswarm.keys import CurveKeys, read_key_file  # noqa: F401

DEFAULT_FRONTEND = "tcp://127.0.0.1:5555"  # bus::kDefaultFrontend
DEFAULT_BACKEND = "tcp://127.0.0.1:5556"  # bus::kDefaultBackend
_log = logging.getLogger("jetswarm")
HWM = 1000  # bus::SocketOptions' default high-water marks



@dataclass(frozen=True)
class CameraHealth:
    """One camera as this connection sees it (Swarm.cameras)."""

    clock_offset_s: Optional[float]  # added to its stamps to get this PC's monotonic clock (None: none yet)
    clock_outliers: int  # its frames refused: stamped far from its recent offset
    disagreements: int  # its sightings refused: another camera saw that robot elsewhere at the same time


class Swarm:
    """A connection to the swarm; use ``jetswarm.connect(...)`` (a context manager)."""

    def __init__(self, frontend: str = DEFAULT_FRONTEND, backend: str = DEFAULT_BACKEND,
                 curve: Optional[CurveKeys] = None, limits: Limits = Limits()):
        self.frontend = ck.endpoints("connect", "frontend", frontend)
        self.backend = ck.endpoints("connect", "backend", backend)
        if curve is not None and not isinstance(curve, CurveKeys):
            raise Refused(f"connect: 'curve' must be a jetswarm.CurveKeys or None, got {curve!r}")
        self.limits = ck.limits("connect", limits)
        self._curve = curve
        self._lock = threading.Lock()
        self._changed = threading.Condition(self._lock)
        self._closed = False
        self._ready = False  # the broker's subscription reached the command socket
        self._poses: Optional[m.Poses] = None
        # Several cameras (docs/ARCHITECTURE.md): one pose per robot and one entry per obstacle, by the C++ rule.
        self._frame_fusion = fu.FrameFusion()
        self._clocks = cs.CameraClocks()  # each camera's stamps on this clock first, as the robots map them
        self._camera_frames: dict[int, tuple[m.Poses, float]] = {}  # camera -> (its newest frame fused, arrival)
        self._obstacle_fusion = fu.ObstacleFusion()
        self._obstacles: Optional[m.Obstacles] = None
        self._estop: Optional[m.EstopCmd] = None
        self._estop_latch = EstopLatch()  # the brokers' e-stop words merged: engages a resume must name
        self._states: dict[int, tuple[m.State, float]] = {}
        self._error_since: dict[int, dict[str, list]] = {}  # robot -> error part -> [first heard, still reported]
        self._pose_ids: dict[int, float] = {}
        self._pending: list[_Pending] = []
        self._last_seq = 0
        self._rejected: collections.Counter = collections.Counter()
        self._pose_feed = _Feed(self._changed, latest_only=True)
        self._state_feed = _Feed(self._changed, latest_only=False)
        self._ctx = zmq.Context()
        self._pub = self._socket(zmq.XPUB, curve)
        self._sub = self._socket(zmq.SUB, curve)
        # Several brokers (a standby pair, docs/PROTOCOL.md 1a): comma-separated lists, each endpoint connected; the
        # second copy of every message is dropped (_duplicate), and the command socket queues only to connections
        # that are up, as the C++ clients do.
        frontends = [e.strip() for e in frontend.split(",") if e.strip()] or [frontend]
        backends = [e.strip() for e in backend.split(",") if e.strip()] or [backend]
        self._seen: Optional[collections.OrderedDict] = collections.OrderedDict() if len(backends) > 1 else None
        try:
            if len(frontends) > 1:
                self._pub.setsockopt(zmq.IMMEDIATE, 1)
            for e in frontends:
                self._pub.connect(e)
            for e in backends:
                self._sub.connect(e)
        except zmq.ZMQError as e:
            self._ctx.destroy(linger=0)
            raise ValueError(f"cannot connect to the broker ({frontend}, {backend}): {e}") from None
        for prefix in (m.POSES_TOPIC, m.OBSTACLES_TOPIC, m.STATE_PREFIX, m.ESTOP_TOPIC):
            self._sub.setsockopt(zmq.SUBSCRIBE, prefix.encode())
        self._connected_s = time.monotonic()
        self._thread = threading.Thread(target=self._run, name="jetswarm-bus", daemon=True)
        self._thread.start()
        self._external = ex.External(self)

    def _socket(self, kind: int, curve: Optional[CurveKeys]) -> zmq.Socket:
        s = self._ctx.socket(kind)
        s.setsockopt(zmq.LINGER, 0)
        s.setsockopt(zmq.SNDHWM, HWM)
        s.setsockopt(zmq.RCVHWM, HWM)
        if curve is not None:
            s.curve_serverkey = curve.server_public.encode()
            s.curve_publickey = curve.public.encode()
            s.curve_secretkey = curve.secret.encode()
        return s

    # -- context manager ------------------------------------------------------------------------------------------

    def __enter__(self) -> "Swarm":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Stops the background thread and closes the sockets (commands in flight stay latched in the broker)."""
        with self._changed:
            if self._closed:
                return
            self._closed = True
            self._changed.notify_all()
        self._thread.join(timeout=5)
        self._ctx.destroy(linger=0)

    # -- the background thread ------------------------------------------------------------------------------------

    def _run(self) -> None:
        poller = zmq.Poller()
        poller.register(self._sub, zmq.POLLIN)
        poller.register(self._pub, zmq.POLLIN)
        while not self._closed:
            try:
                poller.poll(10)
                self._drain_pub()
                self._drain_sub()
                self._publish_due()
            except zmq.ZMQError:
                if self._closed:
                    return
                raise

    def _drain_pub(self) -> None:
        while True:
            try:
                frame = self._pub.recv(zmq.NOBLOCK)
            except zmq.Again:
                return
            if frame[:1] == b"\x01":
                with self._changed:
                    self._ready = True

    def _duplicate(self, topic: bytes, msg) -> bool:
        """True for a copy of a message already received through another broker: its (source, seq) among the last
        64 of its source (the C++ DuplicateFilter's rule; at most 512 sources, the oldest forgotten)."""
        if self._seen is None:
            return False
        if isinstance(msg, m.EstopCmd):
            return False  # never a copy (PROTOCOL.md 4b): merged every time, as the C++ has no key for it
        if isinstance(msg, m.Poses):
            seq = (msg.frame_seq, msg.capture_time_s)
        elif isinstance(msg, (m.State, m.Obstacles)):
            seq = msg.stamp_s
        else:
            seq = getattr(msg, "seq", None)
        if seq is None:
            return False
        source = (topic, getattr(msg, "group", ""))
        window = self._seen.get(source)
        if window is None:
            if len(self._seen) >= 512:
                self._seen.popitem(last=False)
            window = self._seen[source] = collections.deque(maxlen=64)
        if seq in window:
            return True
        window.append(seq)
        return False

    def _drain_sub(self) -> None:
        for _ in range(1000):  # bounded, so commands still go out under a flood
            try:
                frames = self._sub.recv_multipart(zmq.NOBLOCK)
            except zmq.Again:
                return
            if len(frames) != 2:
                with self._lock:
                    self._rejected["bad_framing"] += 1
                continue
            try:
                msg = m.decode(frames[0], frames[1])
            except m.DecodeError as e:
                with self._lock:
                    self._rejected[e.reason] += 1
                continue
            if self._duplicate(frames[0], msg):
                continue
            now = time.monotonic()
            with self._changed:
                if isinstance(msg, m.State):
                    self._note_errors(msg, now)
                    self._states[msg.id] = (msg, now)
                    for p in self._pending:
                        if p.status == "pending":
                            p.on_state(msg)
                    self._state_feed.push(msg)
                elif isinstance(msg, m.Poses):
                    self._take_poses(msg, now)
                elif isinstance(msg, m.Obstacles):
                    circles = self._obstacle_fusion.take(msg)
                    self._obstacles = m.Obstacles(msg.stamp_s, tuple(circles), msg.camera_id)
                elif isinstance(msg, m.EstopCmd):
                    self._estop = msg
                    self._estop_latch.merge(msg)
                self._changed.notify_all()

    def _note_errors(self, s: m.State, now: float) -> None:
        """When each part of a robot's last_error was first heard (since it last appeared), for NotConfirmed: the
        parts of the first state heard from a robot count as older than any command. A part no longer reported
        keeps its time (a command pending since then may still quote it) until it reappears."""
        known = self._error_since.get(s.id)
        first = known is None
        if first:
            known = self._error_since[s.id] = {}
        parts = set(s.last_error.split("; ")) if s.last_error else set()
        for part in parts:
            if part not in known or not known[part][1]:
                known[part] = [-math.inf if first else now, True]
        for part, entry in known.items():
            entry[1] = part in parts
        if len(known) > 64:  # a robot whose errors keep changing: forget the ones it no longer reports
            for part in [p for p, (_, current) in known.items() if not current]:
                del known[part]

    def _take_poses(self, msg: m.Poses, now: float) -> None:
        """One camera frame, fused (under the lock). Its stamp is mapped to this clock for fusion only (a camera 1 h
        ahead would otherwise hold the other cameras' sightings out of the window); a frame the camera's clock
        refuses as an outlier is not fused, as the robots refuse it. The frame handed out keeps the camera's stamp."""
        for r in msg.robots:
            self._pose_ids[r.id] = now
        local = self._clocks.to_local(msg.camera_id, msg.capture_time_s, now)
        if local is None:
            self._log_rate_limited(self._clocks.clocks[msg.camera_id].outliers, "poses of camera %d stamped %.3f "
                                   "refused: far from the camera's recent clock offset", msg.camera_id,
                                   msg.capture_time_s)
            return
        refused_before = sum(self._frame_fusion.disagreements.values())
        fused = self._frame_fusion.take(dataclasses.replace(msg, capture_time_s=local))
        refused = sum(self._frame_fusion.disagreements.values())
        if refused != refused_before:
            self._log_rate_limited(refused, "camera %d's frame: sightings of one robot more than %.2f m (+ motion) "
                                   "apart, not blended (refused so far: %s)", msg.camera_id, fu.DISAGREE_M,
                                   self._frame_fusion.disagreements)
        frame = m.Poses(msg.frame_seq, msg.capture_time_s, tuple(f.pose for f in fused), msg.camera_id)
        self._camera_frames[msg.camera_id] = (frame, now)
        self._poses = self._union(frame, now)
        self._pose_feed.push(frame)

    @staticmethod
    def _log_rate_limited(count: int, fmt: str, *args) -> None:
        if count % 100 == 1:  # the 1st, 101st, ...: as the robots log them
            _log.warning(fmt + " (%d so far)", *args, count)

    def _union(self, newest: m.Poses, now: float) -> m.Poses:
        """``newest`` (a fused frame) with the robots only the other cameras' newest fused frames hold (those heard
        within DISCOVER_S); one camera: ``newest`` itself."""
        if len(self._camera_frames) == 1:
            return newest
        robots = {r.id: r for r in newest.robots}
        for cam, (frame, at) in sorted(self._camera_frames.items()):
            if cam == newest.camera_id or now - at > DISCOVER_S:
                continue
            for r in frame.robots:
                robots.setdefault(r.id, r)
        return m.Poses(newest.frame_seq, newest.capture_time_s, tuple(robots.values()), newest.camera_id)

    def _publish_due(self) -> None:
        now = time.monotonic()
        with self._changed:
            due = []
            for p in reversed(self._pending):  # oldest first: a newer command must not be overtaken
                was = p.status
                if p.tick(now) and self._ready:
                    due.append((p.topic != m.ESTOP_TOPIC, p.payload))
                elif p.publishing and not self._ready:
                    p.next_publish_s = now  # the first copy goes when the broker's subscription arrives
                if p.status != was:
                    self._changed.notify_all()
            self._pending = [p for p in self._pending if p.status == "pending" or p.publishing]
        due.sort(key=lambda d: d[0])  # the e-stop's copies first (a stable sort: the rest keep their order)
        due = [payload for _, payload in due]
        for topic, payload in due:
            try:
                self._pub.send_multipart([topic, payload], zmq.NOBLOCK)
            except zmq.Again:
                pass  # the next repeat goes out

    # -- what the robots report -----------------------------------------------------------------------------------

    def poses(self) -> Optional[m.Poses]:
        """The newest camera frame (every robot's pose), or None before the first. With several cameras one pose per
        robot, fused by the C++ rule (jetswarm.fusion), and the robots other cameras saw within the last second
        with their newest fused pose."""
        with self._lock:
            return self._poses

    def iter_poses(self, timeout_s: Optional[float] = None) -> Iterator[m.Poses]:
        """Camera frames from now on as they arrive, each robot's pose fused with the other cameras' (as ``poses()``:
        one pose per robot, never two); a slow reader gets the newest (latest-wins, no backlog); ends
        when no frame arrives for ``timeout_s`` (None: never) or the connection closes."""
        return self._pose_feed.iterate(self, ck.timeout("iter_poses", "timeout_s", timeout_s, none_means="never"))

    def states(self, max_age_s: Optional[float] = None) -> dict[int, m.State]:
        """Each robot's newest state, by id; with ``max_age_s``, only robots heard that recently."""
        max_age_s = ck.timeout("states", "max_age_s", max_age_s, none_means="any age")
        now = time.monotonic()
        with self._lock:
            return {i: s for i, (s, t) in self._states.items() if max_age_s is None or now - t <= max_age_s}

    def state(self, robot: int) -> Optional[m.State]:
        """Robot ``robot``'s newest state, or None."""
        robot = ck.robot_id("state", "robot", robot)
        with self._lock:
            entry = self._states.get(robot)
            return entry[0] if entry else None

    def iter_states(self, timeout_s: Optional[float] = None) -> Iterator[m.State]:
        """Every robot's states from now on in arrival order (a reader 4096 behind loses the oldest); ends when
        none arrives for ``timeout_s`` (None: never) or the connection closes."""
        return self._state_feed.iterate(self, ck.timeout("iter_states", "timeout_s", timeout_s, none_means="never"))

    def obstacles(self) -> Optional[m.Obstacles]:
        """The current obstacle list (latched by the broker: known soon after connecting), every camera's list merged
        (one circle per obstacle, jetswarm.fusion), or None."""
        with self._lock:
            return self._obstacles

    def estop_state(self) -> Optional[m.EstopCmd]:
        """The newest ``cmd/estop`` on the bus (latched by the broker, which serves it engaged after a start),
        or None before it arrives. Whether each robot applied it is in its State (mode, estop_seq)."""
        with self._lock:
            return self._estop

    def robots(self, max_age_s: float = DISCOVER_S) -> list[int]:
        """The ids of the robots heard (a state or a pose) within ``max_age_s``."""
        max_age_s = ck.timeout("robots", "max_age_s", max_age_s)
        now = time.monotonic()
        with self._lock:
            ids = {i for i, (_, t) in self._states.items() if now - t <= max_age_s}
            ids |= {i for i, t in self._pose_ids.items() if now - t <= max_age_s}
        return sorted(ids)

    def cameras(self) -> dict[int, CameraHealth]:
        """Each camera heard, by id: its clock offset on this PC's clock, the frames its clock refused, and the
        sightings fusion refused because another camera saw the robot elsewhere (docs/ARCHITECTURE.md)."""
        with self._lock:
            disagree = self._frame_fusion.disagreements
            return {cam: CameraHealth(c.offset_s(), c.outliers, disagree.get(cam, 0))
                    for cam, c in sorted(self._clocks.clocks.items())}

    def rejections(self) -> dict[str, int]:
        """Messages received and rejected, by reason (PROTOCOL.md section 5)."""
        with self._lock:
            return dict(self._rejected)

    def wait_for(self, mode: str, robot: Union[int, Sequence[int], None] = None, timeout_s: float = 60.0
                 ) -> dict[int, m.State]:
        """Waits until robot ``robot`` (an id, several ids, or None: every robot heard within 1 s when it is
        called) reports ``mode`` (a name of jetswarm.MODES, e.g. ``goal_reached``, ``formation``); returns their
        states. Only states that arrive after the call count. Raises WaitTimeout with each robot's last mode."""
        what = "wait_for"
        ck.mode(what, mode)
        timeout_s = ck.timeout(what, "timeout_s", timeout_s)
        if robot is not None:
            robot = ck.one_or_more_robots(what, "robot", robot)
        if robot is None:
            self._discovered()
            ids = sorted(self.states(max_age_s=DISCOVER_S))
            if not ids:
                raise WaitTimeout("wait_for: no robot heard", {})
        else:
            ids = list(dict.fromkeys(robot))
        deadline = time.monotonic() + timeout_s
        reached: dict[int, m.State] = {}
        last: dict[int, Optional[str]] = {i: None for i in ids}
        reader = self._state_feed.iterate(self, None, until_s=deadline)
        try:
            for s in reader:
                if s.id not in last:
                    continue
                last[s.id] = s.mode
                if s.mode == mode:
                    reached[s.id] = s
                else:
                    reached.pop(s.id, None)
                if len(reached) == len(ids):
                    return reached
        finally:
            reader.close()
        text = ", ".join(f"{i}: {last[i] or 'no state'}" for i in ids)
        raise WaitTimeout(f"robot(s) {ids} not all {mode} within {timeout_s:g} s (last mode: {text})", last)

    def _discovered(self) -> None:
        """Returns once the connection has listened DISCOVER_S (every robot publishes states at >= 10 Hz)."""
        until = self._connected_s + DISCOVER_S
        with self._changed:
            while time.monotonic() < until and not self._closed:
                self._changed.wait(until - time.monotonic())

    # -- commands -------------------------------------------------------------------------------------------------

    def _next_seq(self) -> int:
        ms = int(time.time() * 1000)  # wall clock in ms, like swarmctl: a restarted robot takes a new resume
        self._last_seq = max(ms, self._last_seq + 1)
        return self._last_seq

    def _submit(self, cmd: m.Command, robots: Optional[Sequence[int]]) -> Command:
        now = time.monotonic()
        expected: Optional[list[int]] = list(robots) if robots else None
        if expected is None and isinstance(cmd, m.FormationCmd) and cmd.group_members():
            expected = cmd.group_members()  # the robots it names: the group it defines
        if expected is None and isinstance(cmd, m.ExternalCmd):
            expected = list(cmd.members)  # likewise: every robot it names must echo it
        discover_until = None
        with self._changed:
            if self._closed:
                raise RuntimeError("the connection is closed")
            cmd.seq = self._next_seq()
            if expected is None:
                discover_until = max(now, self._connected_s + DISCOVER_S)
            p = _Pending(cmd, expected, now, discover_until)
            if expected is None:  # robots heard within the last DISCOVER_S take part at once
                for s, t in self._states.values():
                    if now - t <= DISCOVER_S and p.discovers(s):
                        p.expected.add(s.id)
                        p.heard.add(s.id)
                        if s.echoed_seq(p.topic) == p.seq:
                            p.confirmed.add(s.id)
            for old in self._pending:
                # Groups' commands are independent: only the same topic for the same group is superseded.
                if old.topic == p.topic and old.group() == p.group() and old.publishing:
                    old.status = "superseded"
                    old.publishing = False
            self._pending.insert(0, p)
            self._changed.notify_all()
        return Command(self, p)

    def formation(self, preset: str = "", leader: int = 1, spacing_m: float = 0.3, group: str = "",
                  members: Sequence[int] = (), followers: Sequence[m.FollowerSpec] = (),
                  robots: Optional[Sequence[int]] = None) -> Command:
        """Sets a formation: a ``preset`` (``triangle``, ``horizontal_line``, ``vertical_line``, ``abreast``,
        ``column``, ``wedge``, ``grid``, ``circle``) laid over the leader and ``members`` (in the default group
        without members: every robot in poses), ``spacing_m`` apart; or explicit ``followers``. It defines
        ``group``.

        Expected to confirm: the robots it names (or, for a default-group preset without members, every robot
        heard), unless ``robots`` is given. Refused here (Refused, naming the argument): any argument of the wrong
        type, a bad group name, an unknown preset, both or neither of preset and followers, members with
        followers, repeats, spacing outside (0, 5] m, a follower's fields (law, leaders, separations in (0, 5] m,
        a finite psi_rad, frame, side), a leader or member not heard on the bus. A preset shape that does not
        apply to the robots is refused by the robots themselves: their error is named when it is not confirmed."""
        what = "formation"
        preset = ck.preset(what, preset)
        leader = ck.robot_id(what, "leader", leader)
        group = ck.group(what, group)
        members = ck.robot_ids(what, "members", () if members is None else members)
        followers = () if followers is None else followers
        if not ck.is_sequence(followers):
            raise Refused(f"{what}: 'followers' must be a sequence of jetswarm.FollowerSpec, got {followers!r}")
        followers = [ck.follower(what, f"followers[{k}]", f, self.limits)
                     for k, f in enumerate(ck.bounded_list(what, "followers", followers, ck.MAX_ROBOTS,
                                                           "a sequence of jetswarm.FollowerSpec"))]
        robots = ck.robot_ids(what, "robots", robots, none_ok=True)
        if bool(preset) == bool(followers):
            raise Refused(f"{what}: give either a preset (with spacing_m) or followers")
        if members and not preset:
            raise Refused(f"{what}: members go with a preset (the followers are the members)")
        ids = [leader, *members] if preset else [leader, *(f.id for f in followers)]
        if len(set(ids)) != len(ids):
            raise Refused(f"{what}: a robot is named twice (or a member is the leader): {ids}")
        if preset:
            spacing_m = ck.number(what, "spacing_m", spacing_m, 0.0, self.limits.max_spacing_m, lo_open=True)
        self._discovered()
        known = set(self.robots())
        for i in ids:
            if i not in known:
                raise Refused(f"{what}: unknown robot {i} (no state or pose heard from it)")
        cmd = m.FormationCmd(leader_id=leader, preset=preset, spacing_m=spacing_m if preset else 0.0,
                             followers=followers, group=group, members=members)
        return self._submit(cmd, robots)

    def goal(self, x_m: float, y_m: float, speed_mps: float = 0.1, group: str = "",
             robots: Optional[Sequence[int]] = None) -> Command:
        """Sends the group's leader to (x_m, y_m), floor frame, at ``speed_mps`` (in (0, 1] m/s, swarmctl's
        bound). Expected to confirm: every robot whose state shows ``group`` (send its formation first)."""
        what = "goal"
        c = self.limits.max_coordinate_m
        x_m = ck.number(what, "x_m", x_m, -c, c)
        y_m = ck.number(what, "y_m", y_m, -c, c)
        speed_mps = ck.number(what, "speed_mps", speed_mps, 0.0, self.limits.max_speed_mps, lo_open=True)
        group = ck.group(what, group)
        robots = ck.robot_ids(what, "robots", robots, none_ok=True)
        return self._submit(m.GoalCmd(x_m, y_m, speed_mps, group), robots)

    def path(self, points: Iterable[tuple[float, float]], speed_mps: float = 0.1, group: str = "",
             robots: Optional[Sequence[int]] = None, corner_radius_m: Optional[float] = None) -> Command:
        """Sends the group's leader along ``points`` [(x_m, y_m), ...] (1 to 1000 waypoints) at ``speed_mps``.

        ``corner_radius_m`` rounds the corners to that radius (0: sharp); by default to the radius the
        leader's formation can follow."""
        what = "path"
        pts = ck.points(what, "points", points, self.limits)
        speed_mps = ck.number(what, "speed_mps", speed_mps, 0.0, self.limits.max_speed_mps, lo_open=True)
        group = ck.group(what, group)
        robots = ck.robot_ids(what, "robots", robots, none_ok=True)
        if corner_radius_m is not None:
            corner_radius_m = ck.number(what, "corner_radius_m", corner_radius_m, 0.0, self.limits.max_coordinate_m)
        return self._submit(m.PathCmd(pts, speed_mps, group, corner_radius_m=corner_radius_m), robots)

    def params(self, values: Optional[dict[str, float]] = None, group: str = "",
               robots: Optional[Sequence[int]] = None, **kwargs: float) -> Command:
        """Sets live control parameters, e.g. ``params({"k_l_per_s": 1.5})`` or ``params(k_l_per_s=1.5)``: the
        complete set of overrides. Keys and ranges are jetswarm.checks.LIVE_PARAMS (the robots' live keys):
        anything else is refused here, as swarmctl refuses it."""
        what = "params"
        if values is not None and not isinstance(values, Mapping):
            raise Refused(f"{what}: 'values' must be a dict of key: number, got {values!r}")
        values = ck.live_params(what, {**(values or {}), **kwargs})
        group = ck.group(what, group)
        robots = ck.robot_ids(what, "robots", robots, none_ok=True)
        return self._submit(m.ParamsCmd(values, group), robots)

    def estop(self, robots: Optional[Sequence[int]] = None) -> Command:
        """Stops every robot now: published at once, whatever is heard, and republished every 0.1 s until every
        robot echoes it. Latched until a resume() names it (PROTOCOL.md 4b)."""
        robots = ck.robot_ids("estop", "robots", robots, none_ok=True)
        return self._submit(m.EstopCmd([m.new_engage_id()]), robots)

    def resume(self, robots: Optional[Sequence[int]] = None) -> Command:
        """Releases the e-stop: names every engage seen in force (in the robots' states, each robot's own start
        engage among them, and in the brokers' e-stop words) once the connection has listened DISCOVER_S. An
        e-stop pressed after this call, or a robot that restarts, still holds: resume() again."""
        robots = ck.robot_ids("resume", "robots", robots, none_ok=True)
        self._discovered()
        with self._lock:
            ids = set(self._estop_latch.active)
            for s, _ in self._states.values():
                ids.update(s.estop_engages)
        return self._submit(m.EstopCmd([], sorted(ids)[:m.MAX_ESTOP_RELEASES]), robots)

    # -- your own controller (jetswarm.external; docs/PYTHON.md "Your own controller") ---------------------------

    def external(self, robots: Sequence[int], group: str = "ext", timeout_s: float = 0.3,
                 si_offset_m: float = 0.05) -> Command:
        """Puts ``robots`` (distinct ids, each heard on the bus) into ``group`` under your own controller: each then
        applies its entry of the steps ``set_velocities``/``step`` send, through its own safety filter (neighbours,
        obstacles, arena), wheel and acceleration limits. No step for ``timeout_s`` (in [0.05, 1]) stops a robot
        (mode ``external_waiting``); a single-integrator step moves the point ``si_offset_m`` (in [0.01, 0.5] m)
        ahead of its axle. Ended by the group's next formation, goal or path, and by an e-stop (after the resume,
        call external() again); never entered while e-stopped. Confirmed when every robot named echoes it."""
        return self._external.external(robots, group, timeout_s, si_offset_m)

    def get_poses(self, ids: Optional[Sequence[int]] = None):
        """The robots' poses as Robotarium's 3xN: rows x (m), y (m), heading (rad), one column per id in the order
        of ``ids`` (default: the robots of the last external(), else every robot of the newest frame by id). A numpy
        array where numpy is installed, else a list of three lists. A robot not in the newest frame (never seen, or
        by no camera for 1 s) gets a NaN column; a ``lost`` one (not detected in this frame) its last pose."""
        return self._external.get_poses(ids)

    def set_velocities(self, ids: Sequence[int], v=None, w=None, *, vx=None, vy=None) -> None:
        """Sets the next step: ``set_velocities(ids, v, w)`` (unicycle: v m/s, w rad/s), ``set_velocities(ids,
        dxu)`` (Robotarium's 2xN: a v row, a w row) or ``set_velocities(ids, vx=..., vy=...)`` (single integrator:
        world-frame m/s of the point si_offset_m ahead of each axle). One value per id, ids distinct; sequences or
        numpy arrays. Checked before anything is sent (Refused, a ValueError, naming the argument): finite numbers,
        |v|, |vx|, |vy| <= 10 m/s and |w| <= 100 rad/s (the protocol's bounds; the robots' wheel limits are lower).
        The whole step is replaced: a robot not named gets no entry (its timeout stops it). Kept until the next
        call: every step() resends it."""
        self._external.set_velocities(ids, v, w, vx, vy)

    def step(self, rate_hz: float = 30.0) -> "ex.StepReport":
        """Sends the step set (ONE cmd/velocity message for every robot in it: a new seq, stamped with this PC's
        monotonic clock), then sleeps to pace the caller's loop at ``rate_hz`` (in (0, 1000]). A call later than
        the period allows is an overrun: not slept for, counted (step_stats()) and returned (late_s)."""
        return self._external.step(rate_hz)

    def step_stats(self) -> "ex.StepStats":
        """The steps sent so far, the overruns and the worst lateness (s)."""
        return self._external.stats()


def connect(frontend: str = DEFAULT_FRONTEND, backend: str = DEFAULT_BACKEND, curve: Optional[CurveKeys] = None,
            limits: Limits = Limits()) -> Swarm:
    """Connects to swarm-broker: ``frontend`` (where commands are published, default port 5555) and
    ``backend`` (where poses, obstacles and states are read, 5556); ``curve`` when the broker runs CURVE.
    Use it as a context manager::

        with jetswarm.connect() as swarm:
            swarm.formation("wedge", leader=1, spacing_m=0.3).confirmed()
            swarm.goal(2.0, 1.5, speed_mps=0.1).confirmed()
            swarm.resume().confirmed()
            swarm.wait_for("goal_reached", robot=1, timeout_s=120)
    """
    return Swarm(frontend, backend, curve, limits)
