"""The bus's messages as Python values, and their encoding on the wire (docs/PROTOCOL.md).

Everything here is built on the code flatc generates from shared/bus/schema/jetswarm.fbs (the package
``jetswarm.wire``, checked in by ``python/generate-wire``): field names, enum values and the protocol version
come from the schema, not from copies.

``encode(command)`` gives the two frames ``(topic, payload)`` of a command; ``decode(topic, payload)`` reads any
message of the protocol's topics and raises :class:`DecodeError` (with the protocol's reason names:
``unknown_topic``, ``corrupt``, ``wrong_major_version``, ``not_finite``, ``out_of_range``, ``topic_mismatch``)
for what a receiver must reject. Python's FlatBuffers has no verifier: a corrupt buffer surfaces as an
exception while reading, which is reported as ``corrupt``.
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from typing import Optional, Sequence, Union

import flatbuffers

from jetswarm.wire import (
    BearingFrame as _BearingFrame,
    EstopCmd as _EstopCmd,
    FollowerSpec as _FollowerSpec,
    FormationCmd as _FormationCmd,
    FormationLaw as _FormationLaw,
    GoalCmd as _GoalCmd,
    Mode as _Mode,
    Obstacles as _Obstacles,
    Param as _Param,
    ParamsCmd as _ParamsCmd,
    PathCmd as _PathCmd,
    Point2 as _Point2,
    Poses as _Poses,
    ProtocolMajor as _ProtocolMajor,
    ProtocolMinor as _ProtocolMinor,
    ProtocolVersion as _ProtocolVersion,
    SinglePose as _SinglePose,
    State as _State,
)
from jetswarm import messages_external as _x
from jetswarm.messages_external import (  # noqa: F401 (re-exported: the 3.3 messages of a user's own controller)
    EXTERNAL_TOPIC,
    SINGLE_INTEGRATOR,
    UNICYCLE,
    VELOCITY_TOPIC,
    ExternalCmd,
    VelocityCmd,
    VelocityEntry,
)

PROTOCOL_MAJOR: int = _ProtocolMajor.ProtocolMajor.Current
PROTOCOL_MINOR: int = _ProtocolMinor.ProtocolMinor.Current
OLDEST_READABLE_MAJOR = 1  # a 3.0 reader still decodes 1.x and 2.x (PROTOCOL.md section 5)

FORMATION_TOPIC = "cmd/formation"
GOAL_TOPIC = "cmd/goal"
PATH_TOPIC = "cmd/path"
PARAMS_TOPIC = "cmd/params"
ESTOP_TOPIC = "cmd/estop"
POSES_TOPIC = "poses"
OBSTACLES_TOPIC = "obstacles"
STATE_PREFIX = "state/"
COMMAND_TOPICS = (FORMATION_TOPIC, GOAL_TOPIC, PATH_TOPIC, PARAMS_TOPIC, ESTOP_TOPIC, EXTERNAL_TOPIC, VELOCITY_TOPIC)

MAX_GROUP_NAME_LENGTH = 32  # PROTOCOL.md 4a
MAX_ROBOTS = 4096
MAX_LIST = 65536
MAX_STRING = 1024
MAX_COORDINATE_M = 1000.0
MAX_PROTOCOL_SPEED_MPS = 10.0


def _snake(name: str) -> str:
    return re.sub(r"(?<!^)(?=[A-Z])", "_", name).lower()


def _enum_names(cls: type) -> dict[int, str]:
    return {v: _snake(k) for k, v in vars(cls).items() if not k.startswith("_") and isinstance(v, int)}


#: The robots' modes by wire value, named as swarmctl and the C++ library name them (``goal_reached``, ...).
MODES: dict[int, str] = _enum_names(_Mode.Mode)
MODE_VALUES: dict[str, int] = {v: k for k, v in MODES.items()}


class DecodeError(ValueError):
    """A message a receiver rejects; ``reason`` is the protocol's reason (PROTOCOL.md section 5)."""

    def __init__(self, reason: str, detail: str = ""):
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.reason = reason
        self.detail = detail


def refuse_group_name(name: str) -> Optional[str]:
    """Why ``name`` is not a group name (PROTOCOL.md 4a), or None when it is one."""
    if len(name.encode()) > MAX_GROUP_NAME_LENGTH:
        return f"group name of {len(name.encode())} bytes, at most {MAX_GROUP_NAME_LENGTH}"
    if not re.fullmatch(r"[A-Za-z0-9_-]*", name):
        return f"group name '{name}': only letters, digits, _ and - (\"\" is the default group)"
    return None


# ---- decoded values -------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RobotPose:
    """One robot in a camera frame (world frame, metres, radians)."""

    id: int
    x_m: float
    y_m: float
    heading_rad: float
    quality: float
    lost: bool


@dataclass(frozen=True)
class Poses:
    """Topic ``poses``: every known robot in one camera frame."""

    frame_seq: int
    capture_time_s: float
    robots: tuple[RobotPose, ...]
    camera_id: int = 0  # protocol 2.1: the camera that took the frame (0: the only one)

    def by_id(self) -> dict[int, RobotPose]:
        """The robots keyed by id."""
        return {r.id: r for r in self.robots}


@dataclass(frozen=True)
class Circle:
    x_m: float
    y_m: float
    radius_m: float


@dataclass(frozen=True)
class Obstacles:
    """Topic ``obstacles`` (latched): the complete current list."""

    stamp_s: float
    circles: tuple[Circle, ...]
    camera_id: int = 0  # protocol 2.1: the camera whose complete list this is


@dataclass(frozen=True)
class State:
    """Topic ``state/<id>/``: what a robot is doing, with the seqs of the commands it applied."""

    id: int
    stamp_s: float
    mode: str  # a name of MODES
    x_m: float
    y_m: float
    heading_rad: float
    v_mps: float
    w_radps: float
    left_mps: float
    right_mps: float
    pose_age_s: float
    battery_v: float  # NaN: no monitor
    last_error: str
    firmware_version: str
    loop_period_mean_s: float
    loop_period_max_s: float
    loop_overruns: int
    formation_seq: int
    goal_seq: int
    path_seq: int
    params_seq: int
    estop_seq: int
    deadlock_recoveries: int
    group: str
    in_group: bool
    estop_engages: list[int] = field(default_factory=list)  # 3.0: engages holding it stopped (empty: released)
    stalled: bool = False  # 3.1: a leader whose law drives it and whose camera shows no progress
    leader_stalls: int = 0  # 3.1: its stalls since start
    external_seq: int = 0  # 3.3: the cmd/external applied (its echo)
    velocity_seq: int = 0  # 3.3: the cmd/velocity step applied last (0: none, or not in the external task)
    command_age_s: Optional[float] = None  # 3.3: how long ago that step arrived (robot's clock); None: none yet

    def echoed_seq(self, topic: str) -> int:
        """The seq this state echoes for command topic ``topic``."""
        return {
            FORMATION_TOPIC: self.formation_seq,
            GOAL_TOPIC: self.goal_seq,
            PATH_TOPIC: self.path_seq,
            PARAMS_TOPIC: self.params_seq,
            ESTOP_TOPIC: self.estop_seq,
            EXTERNAL_TOPIC: self.external_seq,
        }[topic]


# ---- commands ---------------------------------------------------------------------------------------------------


@dataclass
class FollowerSpec:
    """An explicit follower of a formation (DESIGN.md 3.3): ``law`` is ``"lpsi"`` (one leader, ``psi_rad``)
    or ``"ll"`` (two leaders, ``side``)."""

    id: int
    law: str
    leaders: Sequence[int]
    l_m: Sequence[float]
    psi_rad: float = 0.0
    frame: str = "leader"  # or "world"
    side: int = 1


@dataclass
class FormationCmd:
    """Topic ``cmd/formation``: a preset with ``spacing_m`` or explicit ``followers``; ``group`` and, for a
    preset, ``members`` since 2.0."""

    leader_id: int
    preset: str = ""
    spacing_m: float = 0.0
    followers: Sequence[FollowerSpec] = field(default_factory=list)
    group: str = ""
    members: Sequence[int] = field(default_factory=list)
    seq: int = 0
    topic = FORMATION_TOPIC

    def group_members(self) -> list[int]:
        """The robots this formation names (the group it defines); empty for a default-group preset without
        members, which is laid over every robot in ``poses``."""
        if self.preset and not self.members and not self.group:
            return []
        return [self.leader_id, *(f.id for f in self.followers), *self.members]


@dataclass
class GoalCmd:
    """Topic ``cmd/goal``: drive the group's leader to (x_m, y_m)."""

    x_m: float
    y_m: float
    speed_mps: float
    group: str = ""
    seq: int = 0
    topic = GOAL_TOPIC


@dataclass
class PathCmd:
    """Topic ``cmd/path``: drive the group's leader along ``waypoints`` [(x_m, y_m), ...]."""

    waypoints: Sequence[tuple[float, float]]
    speed_mps: float
    group: str = ""
    seq: int = 0
    #: Since 3.2: the corners' radius in m (0: sharp); None: the radius the leader's formation can follow.
    corner_radius_m: Optional[float] = None
    topic = PATH_TOPIC


@dataclass
class ParamsCmd:
    """Topic ``cmd/params``: the complete set of live parameter overrides, key -> value. Robots accept only the
    keys of jetswarm.checks.LIVE_PARAMS (their live keys, e.g. ``k_l_per_s``): ``tracking.k1`` is refused."""

    params: dict[str, float]
    group: str = ""
    seq: int = 0
    topic = PARAMS_TOPIC


MAX_ESTOP_ENGAGES = 16  # engages one word holds in force (bus::kMaxEstopEngages)
MAX_ESTOP_RELEASES = 128  # engages one word releases (bus::kMaxEstopReleases)


def random_id() -> int:
    """64 random bits, never 0: an engage id, a cmd/velocity step's source (bus::random_id)."""
    return int.from_bytes(os.urandom(8), "little") or 1


def new_engage_id() -> int:
    """A fresh engage id (what an operator's e-stop names)."""
    return random_id()


@dataclass
class EstopCmd:
    """Topic ``cmd/estop`` (3.0, PROTOCOL.md 4b): ``engages`` are the engage ids this word holds in force (an
    operator's e-stop: one new id), ``releases`` the ids it releases (a resume names those it saw in force). A
    robot is stopped while any engage it has heard is not named by a release it has heard."""

    engages: list[int] = field(default_factory=list)
    releases: list[int] = field(default_factory=list)
    seq: int = 0
    topic = ESTOP_TOPIC

    @property
    def engaged(self) -> bool:
        return bool(self.engages)


Command = Union[FormationCmd, GoalCmd, PathCmd, ParamsCmd, EstopCmd, ExternalCmd, VelocityCmd]
Message = Union[Poses, Obstacles, State, RobotPose, Command]

# ---- encoding ---------------------------------------------------------------------------------------------------


def _protocol(b: flatbuffers.Builder) -> int:
    return _ProtocolVersion.CreateProtocolVersion(b, PROTOCOL_MAJOR, PROTOCOL_MINOR)


def _string(b: flatbuffers.Builder, s: str) -> int:
    return b.CreateString(s)


_LAWS = {"lpsi": _FormationLaw.FormationLaw.LPsi, "ll": _FormationLaw.FormationLaw.LL}
_FRAMES = {"leader": _BearingFrame.BearingFrame.Leader, "world": _BearingFrame.BearingFrame.World}


def _u64_vector(b: flatbuffers.Builder, start, values: Sequence[int]) -> int:
    start(b, len(values))
    for v in reversed(values):
        b.PrependUint64(v)
    return b.EndVector()


def _follower(b: flatbuffers.Builder, f: FollowerSpec) -> int:
    if f.law not in _LAWS or f.frame not in _FRAMES:
        raise ValueError(f"follower {f.id}: law must be one of {sorted(_LAWS)}, frame one of {sorted(_FRAMES)}")
    _FollowerSpec.StartLeadersVector(b, len(f.leaders))
    for id_ in reversed(list(f.leaders)):
        b.PrependUint16(id_)
    leaders = b.EndVector()
    _FollowerSpec.StartLMVector(b, len(f.l_m))
    for l_m in reversed(list(f.l_m)):
        b.PrependFloat64(l_m)
    l_m_vec = b.EndVector()
    _FollowerSpec.Start(b)
    _FollowerSpec.AddId(b, f.id)
    _FollowerSpec.AddLaw(b, _LAWS[f.law])
    _FollowerSpec.AddLeaders(b, leaders)
    _FollowerSpec.AddLM(b, l_m_vec)
    _FollowerSpec.AddPsiRad(b, f.psi_rad)
    _FollowerSpec.AddFrame(b, _FRAMES[f.frame])
    _FollowerSpec.AddSide(b, f.side)
    return _FollowerSpec.End(b)


def encode(cmd: Command) -> tuple[bytes, bytes]:
    """The two frames (topic, payload) of an operator command."""
    b = flatbuffers.Builder(256)
    if isinstance(cmd, FormationCmd):
        preset = _string(b, cmd.preset) if cmd.preset else None
        group = _string(b, cmd.group)
        followers = None
        if cmd.followers:
            offsets = [_follower(b, f) for f in cmd.followers]
            _FormationCmd.StartFollowersVector(b, len(offsets))
            for o in reversed(offsets):
                b.PrependUOffsetTRelative(o)
            followers = b.EndVector()
        members = None
        if cmd.members:
            _FormationCmd.StartMembersVector(b, len(cmd.members))
            for id_ in reversed(list(cmd.members)):
                b.PrependUint16(id_)
            members = b.EndVector()
        _FormationCmd.Start(b)
        _FormationCmd.AddProtocol(b, _protocol(b))
        _FormationCmd.AddSeq(b, cmd.seq)
        _FormationCmd.AddLeaderId(b, cmd.leader_id)
        if preset is not None:
            _FormationCmd.AddPreset(b, preset)
            _FormationCmd.AddSpacingM(b, cmd.spacing_m)
        if followers is not None:
            _FormationCmd.AddFollowers(b, followers)
        _FormationCmd.AddGroup(b, group)
        if members is not None:
            _FormationCmd.AddMembers(b, members)
        b.Finish(_FormationCmd.End(b))
    elif isinstance(cmd, GoalCmd):
        group = _string(b, cmd.group)
        _GoalCmd.Start(b)
        _GoalCmd.AddProtocol(b, _protocol(b))
        _GoalCmd.AddSeq(b, cmd.seq)
        _GoalCmd.AddXM(b, cmd.x_m)
        _GoalCmd.AddYM(b, cmd.y_m)
        _GoalCmd.AddSpeedMps(b, cmd.speed_mps)
        _GoalCmd.AddGroup(b, group)
        b.Finish(_GoalCmd.End(b))
    elif isinstance(cmd, PathCmd):
        group = _string(b, cmd.group)
        _PathCmd.StartWaypointsVector(b, len(cmd.waypoints))
        for x_m, y_m in reversed(list(cmd.waypoints)):
            _Point2.CreatePoint2(b, x_m, y_m)
        waypoints = b.EndVector()
        _PathCmd.Start(b)
        _PathCmd.AddProtocol(b, _protocol(b))
        _PathCmd.AddSeq(b, cmd.seq)
        _PathCmd.AddWaypoints(b, waypoints)
        _PathCmd.AddSpeedMps(b, cmd.speed_mps)
        _PathCmd.AddGroup(b, group)
        if cmd.corner_radius_m is not None:
            _PathCmd.AddCornerRadiusM(b, cmd.corner_radius_m)
        b.Finish(_PathCmd.End(b))
    elif isinstance(cmd, ParamsCmd):
        group = _string(b, cmd.group)
        offsets = []
        for key, value in cmd.params.items():
            k = _string(b, key)
            _Param.Start(b)
            _Param.AddKey(b, k)
            _Param.AddValue(b, value)
            offsets.append(_Param.End(b))
        _ParamsCmd.StartParamsVector(b, len(offsets))
        for o in reversed(offsets):
            b.PrependUOffsetTRelative(o)
        params = b.EndVector()
        _ParamsCmd.Start(b)
        _ParamsCmd.AddProtocol(b, _protocol(b))
        _ParamsCmd.AddSeq(b, cmd.seq)
        _ParamsCmd.AddParams(b, params)
        _ParamsCmd.AddGroup(b, group)
        b.Finish(_ParamsCmd.End(b))
    elif isinstance(cmd, EstopCmd):
        engages = _u64_vector(b, _EstopCmd.StartEngagesVector, cmd.engages)
        releases = _u64_vector(b, _EstopCmd.StartReleasesVector, cmd.releases)
        _EstopCmd.Start(b)
        _EstopCmd.AddProtocol(b, _protocol(b))
        _EstopCmd.AddSeq(b, cmd.seq)
        # Written even when true (the schema's default): what the C++ encoder does too.
        b.ForceDefaults(True)
        _EstopCmd.AddEngaged(b, cmd.engaged)
        b.ForceDefaults(False)
        _EstopCmd.AddEngages(b, engages)
        _EstopCmd.AddReleases(b, releases)
        b.Finish(_EstopCmd.End(b))
    elif isinstance(cmd, ExternalCmd):
        _x.encode_external(b, cmd, _protocol, _string(b, cmd.group))
    elif isinstance(cmd, VelocityCmd):
        _x.encode_velocity(b, cmd, _protocol)
    else:
        raise TypeError(f"not a command: {cmd!r}")
    return cmd.topic.encode(), bytes(b.Output())


# ---- decoding: jetswarm.messages_decode (imported last: it reads this module's values) --------------------------


__all__ = [
    "PROTOCOL_MAJOR", "PROTOCOL_MINOR", "MODES", "DecodeError", "RobotPose", "Poses", "Circle", "Obstacles", "State",
    "FollowerSpec", "FormationCmd", "GoalCmd", "PathCmd", "ParamsCmd", "EstopCmd", "ExternalCmd", "VelocityCmd",
    "VelocityEntry", "new_engage_id", "Command", "Message", "encode",
    "decode", "refuse_group_name",
]

from jetswarm.messages_decode import decode  # noqa: E402 (after the values it decodes into)
