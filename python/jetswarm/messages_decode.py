"""Decoding the protocol's payloads into jetswarm.messages' values, with the checks a C++ receiver applies (the
other half of messages.py, which defines the values and encodes them; ``jetswarm.messages.decode`` is this
module's ``decode``)."""
from __future__ import annotations

import math
import re
import struct
from typing import Optional, Union

import flatbuffers

from jetswarm.messages import (  # noqa: F401 (the values decoded into, and the wire tables read)
    Circle,
    DecodeError,
    ESTOP_TOPIC,
    EXTERNAL_TOPIC,
    EstopCmd,
    FORMATION_TOPIC,
    FollowerSpec,
    FormationCmd,
    GOAL_TOPIC,
    GoalCmd,
    MAX_COORDINATE_M,
    MAX_ESTOP_ENGAGES,
    MAX_ESTOP_RELEASES,
    MAX_LIST,
    MAX_PROTOCOL_SPEED_MPS,
    MAX_ROBOTS,
    MAX_STRING,
    MODES,
    Message,
    OBSTACLES_TOPIC,
    OLDEST_READABLE_MAJOR,
    Obstacles,
    PARAMS_TOPIC,
    PATH_TOPIC,
    POSES_TOPIC,
    PROTOCOL_MAJOR,
    ParamsCmd,
    PathCmd,
    Poses,
    RobotPose,
    State,
    VELOCITY_TOPIC,
    _EstopCmd,
    _FRAMES,
    _FormationCmd,
    _GoalCmd,
    _LAWS,
    _Obstacles,
    _ParamsCmd,
    _PathCmd,
    _Poses,
    _SinglePose,
    _State,
    _x,
    refuse_group_name,
)


def _finite(name: str, v: float) -> float:
    if not math.isfinite(v):
        raise DecodeError("not_finite", f"{name}: {v}")
    return v


def _in(name: str, v: float, lo: float, hi: float) -> float:
    _finite(name, v)
    if not lo <= v <= hi:
        raise DecodeError("out_of_range", f"{name}: {v} not in [{lo}, {hi}]")
    return v


def _heading(name: str, v: float) -> float:
    _in(name, v, -2 * math.pi, 2 * math.pi)
    w = math.remainder(v, 2 * math.pi)  # into [-pi, pi]
    return math.pi if w == -math.pi else w


def _text(name: str, raw: Optional[bytes]) -> str:
    if raw is None:
        return ""
    if len(raw) > MAX_STRING:
        raise DecodeError("out_of_range", f"{name}: {len(raw)} bytes, at most {MAX_STRING}")
    return raw.decode("utf-8", errors="replace")


def _group(name: str, raw: Optional[bytes]) -> str:
    g = _text(name, raw)
    if why := refuse_group_name(g):
        raise DecodeError("out_of_range", f"{name}: {why}")
    return g


def _version(table) -> int:
    p = table.Protocol()
    if p is None:
        raise DecodeError("corrupt", "protocol: required field missing")
    major = p.MajorVersion()
    if not OLDEST_READABLE_MAJOR <= major <= PROTOCOL_MAJOR:
        raise DecodeError(
            "wrong_major_version",
            f"protocol.major_version: {major}, this reader speaks {OLDEST_READABLE_MAJOR}.x to {PROTOCOL_MAJOR}.x",
        )
    return major


def _robot_pose(where: str, r) -> RobotPose:
    return RobotPose(
        id=r.Id(),
        x_m=_in(f"{where}.x_m", r.XM(), -MAX_COORDINATE_M, MAX_COORDINATE_M),
        y_m=_in(f"{where}.y_m", r.YM(), -MAX_COORDINATE_M, MAX_COORDINATE_M),
        heading_rad=_heading(f"{where}.heading_rad", r.HeadingRad()),
        quality=_in(f"{where}.quality", r.Quality(), 0.0, 1.0),
        lost=bool(r.Lost()),
    )


_POSE_ENTRY = struct.Struct("<ddddH?5x")  # wire RobotPose: 4 doubles, id, lost, padding: 40 bytes (the schema's)
_POSES_ROBOTS_SLOT = 10  # Poses.robots' vtable slot (the generated Poses.Robots reads it)


def _robot_poses(p, n: int) -> tuple:
    """The entries of a Poses table, unpacked in one pass over the vector's bytes (a struct per 40 bytes; 100
    robots a frame at 30 Hz: the accessor per field took most of a Python reader's time), checked as
    _robot_pose checks one; a vector cut short fails as the accessors would."""
    if n == 0:
        return ()
    start = p._tab.Vector(flatbuffers.number_types.UOffsetTFlags.py_type(p._tab.Offset(_POSES_ROBOTS_SLOT)))
    raw = bytes(p._tab.Bytes[start:start + _POSE_ENTRY.size * n])
    if len(raw) != _POSE_ENTRY.size * n:
        raise DecodeError("corrupt", f"robots: {n} entries do not fit the payload")
    out = []
    for i, (x, y, heading, quality, id_, lost) in enumerate(_POSE_ENTRY.iter_unpack(raw)):
        if not (-MAX_COORDINATE_M <= x <= MAX_COORDINATE_M and -MAX_COORDINATE_M <= y <= MAX_COORDINATE_M
                and -2 * math.pi <= heading <= 2 * math.pi and 0.0 <= quality <= 1.0):
            out.append(_robot_pose(f"robots[{i}]", p.Robots(i)))  # raises, naming the field
            continue
        w = math.remainder(heading, 2 * math.pi)
        out.append(RobotPose(id_, x, y, math.pi if w == -math.pi else w, quality, lost))
    return tuple(out)


MAX_CAMERAS = 64  # bus::kMaxCameras


def _camera(cid: int) -> int:
    if cid >= MAX_CAMERAS:
        raise DecodeError("out_of_range", f"camera_id: {cid} not in [0, {MAX_CAMERAS - 1}]")
    return cid


def _decode_poses(p) -> Poses:
    _version(p)
    n = p.RobotsLength()
    if n > MAX_ROBOTS:
        raise DecodeError("out_of_range", f"robots: {n}, at most {MAX_ROBOTS}")
    robots = _robot_poses(p, n)
    if len({r.id for r in robots}) != n:
        raise DecodeError("out_of_range", "robots: duplicate ids")
    return Poses(p.FrameSeq(), _in("capture_time_s", p.CaptureTimeS(), 0.0, 1e12), robots, _camera(p.CameraId()))


def _decode_state(s, topic_id: int) -> State:
    major = _version(s)
    if s.Id() != topic_id:
        raise DecodeError("topic_mismatch", f"id: {s.Id()} in state/{topic_id}/")
    pose = s.Pose()
    if pose is None:
        raise DecodeError("corrupt", "pose: required field missing")
    mode = s.Mode()
    if mode not in MODES:
        raise DecodeError("out_of_range", f"mode: {mode}")
    battery = s.BatteryV()
    if not math.isnan(battery):
        _in("battery_v", battery, 0.0, 100.0)
    speed = MAX_PROTOCOL_SPEED_MPS
    return State(
        id=s.Id(),
        stamp_s=_in("stamp_s", s.StampS(), 0.0, 1e12),
        mode=MODES[mode],
        x_m=_in("pose.x_m", pose.XM(), -MAX_COORDINATE_M, MAX_COORDINATE_M),
        y_m=_in("pose.y_m", pose.YM(), -MAX_COORDINATE_M, MAX_COORDINATE_M),
        heading_rad=_heading("pose.heading_rad", pose.HeadingRad()),
        v_mps=_in("v_mps", s.VMps(), -speed, speed),
        w_radps=_in("w_radps", s.WRadps(), -100.0, 100.0),
        left_mps=_in("left_mps", s.LeftMps(), -speed, speed),
        right_mps=_in("right_mps", s.RightMps(), -speed, speed),
        pose_age_s=_in("pose_age_s", s.PoseAgeS(), 0.0, math.inf),
        battery_v=battery,
        last_error=_text("last_error", s.LastError()),
        firmware_version=_text("firmware_version", s.FirmwareVersion()),
        loop_period_mean_s=_in("loop_period_mean_s", s.LoopPeriodMeanS(), 0.0, math.inf),
        loop_period_max_s=_in("loop_period_max_s", s.LoopPeriodMaxS(), 0.0, math.inf),
        loop_overruns=s.LoopOverruns(),
        formation_seq=s.FormationSeq(),
        goal_seq=s.GoalSeq(),
        path_seq=s.PathSeq(),
        params_seq=s.ParamsSeq(),
        estop_seq=s.EstopSeq(),
        deadlock_recoveries=s.DeadlockRecoveries(),
        group=_group("group", s.Group()) if major >= 2 else "",
        in_group=bool(s.InGroup()) if major >= 2 else True,
        estop_engages=_engage_ids("estop_engages", s.EstopEngagesLength(), s.EstopEngages, MAX_ESTOP_ENGAGES)
        if major >= 3 else [],
        stalled=bool(s.Stalled()),
        leader_stalls=s.LeaderStalls(),
        external_seq=s.ExternalSeq(),
        velocity_seq=s.VelocitySeq(),
        command_age_s=_x.command_age(s.CommandAgeS(), _in),
    )


def _engage_ids(name: str, n: int, get, most: int) -> list[int]:
    if n > most:
        raise DecodeError("out_of_range", f"{name}: {n} elements, at most {most}")
    ids = [get(i) for i in range(n)]
    for i, v in enumerate(ids):
        if v == 0:
            raise DecodeError("out_of_range", f"{name}[{i}]: engage id 0 (ids are non-zero)")
    return ids


def _legacy_engage_id(seq: int) -> int:
    """The engage a 2.x engage (no id) reads as: bus::legacy_engage_id, splitmix64's finaliser | 1."""
    m = (1 << 64) - 1
    z = (seq + 0x9E3779B97F4A7C15) & m
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & m
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & m
    return (z ^ (z >> 31)) | 1


def _decode_estop(e) -> EstopCmd:
    if _version(e) < 3:  # a 2.x word names no engage (PROTOCOL.md 4b)
        if not e.Engaged():
            raise DecodeError("out_of_range", "engaged: a 2.x release names no engage and releases nothing: "
                              "resume with a 3.0 tool")
        return EstopCmd([_legacy_engage_id(e.Seq())], [], e.Seq())
    cmd = EstopCmd(_engage_ids("engages", e.EngagesLength(), e.Engages, MAX_ESTOP_ENGAGES),
                   _engage_ids("releases", e.ReleasesLength(), e.Releases, MAX_ESTOP_RELEASES), e.Seq())
    if bool(e.Engaged()) != cmd.engaged:
        raise DecodeError("out_of_range", "engaged: " + ("true with no engage id" if e.Engaged()
                                                          else "false with engage ids"))
    return cmd


def _decode_obstacles(o) -> Obstacles:
    _version(o)
    n = o.CirclesLength()
    if n > MAX_LIST:
        raise DecodeError("out_of_range", f"circles: {n}, at most {MAX_LIST}")
    circles = []
    for i in range(n):
        c = o.Circles(i)
        r = _finite(f"circles[{i}].radius_m", c.RadiusM())
        if r <= 0:
            raise DecodeError("out_of_range", f"circles[{i}].radius_m: {r} not > 0")
        circles.append(Circle(_in(f"circles[{i}].x_m", c.XM(), -MAX_COORDINATE_M, MAX_COORDINATE_M),
                              _in(f"circles[{i}].y_m", c.YM(), -MAX_COORDINATE_M, MAX_COORDINATE_M), r))
    return Obstacles(_in("stamp_s", o.StampS(), 0.0, 1e12), tuple(circles), _camera(o.CameraId()))


_LAW_NAMES = {v: k for k, v in _LAWS.items()}
_FRAME_NAMES = {v: k for k, v in _FRAMES.items()}


def _decode_formation(f) -> FormationCmd:
    major = _version(f)
    followers = []
    for i in range(f.FollowersLength()):
        s = f.Followers(i)
        followers.append(FollowerSpec(
            id=s.Id(), law=_LAW_NAMES.get(s.Law(), str(s.Law())),
            leaders=[s.Leaders(k) for k in range(s.LeadersLength())],
            l_m=[s.LM(k) for k in range(s.LMLength())], psi_rad=s.PsiRad(),
            frame=_FRAME_NAMES.get(s.Frame(), str(s.Frame())), side=s.Side()))
    preset = _text("preset", f.Preset())
    if bool(preset) == bool(followers):
        raise DecodeError("out_of_range", "preset, followers: give exactly one")
    return FormationCmd(
        leader_id=f.LeaderId(), preset=preset, spacing_m=f.SpacingM(), followers=followers,
        group=_group("group", f.Group()) if major >= 2 else "",
        members=[f.Members(k) for k in range(f.MembersLength())] if major >= 2 else [], seq=f.Seq())


def decode(topic: Union[str, bytes], payload: bytes) -> Message:
    """Decodes one message of the protocol's topics; raises DecodeError for what a receiver rejects."""
    t = topic.decode() if isinstance(topic, bytes) else topic
    try:
        if t == POSES_TOPIC:
            return _decode_poses(_Poses.Poses.GetRootAs(payload, 0))
        if t == OBSTACLES_TOPIC:
            return _decode_obstacles(_Obstacles.Obstacles.GetRootAs(payload, 0))
        if m := re.fullmatch(r"(state|pose)/(0|[1-9][0-9]{0,4})/", t):
            id_ = int(m.group(2))
            if id_ > 65535:
                raise DecodeError("unknown_topic", t)
            if m.group(1) == "state":
                return _decode_state(_State.State.GetRootAs(payload, 0), id_)
            sp = _SinglePose.SinglePose.GetRootAs(payload, 0)
            _version(sp)
            if sp.Pose() is None:
                raise DecodeError("corrupt", "pose: required field missing")
            pose = _robot_pose("pose", sp.Pose())
            if pose.id != id_:
                raise DecodeError("topic_mismatch", f"pose.id: {pose.id} in {t}")
            return pose
        if t == FORMATION_TOPIC:
            return _decode_formation(_FormationCmd.FormationCmd.GetRootAs(payload, 0))
        if t == GOAL_TOPIC:
            g = _GoalCmd.GoalCmd.GetRootAs(payload, 0)
            major = _version(g)
            return GoalCmd(g.XM(), g.YM(), g.SpeedMps(), _group("group", g.Group()) if major >= 2 else "", g.Seq())
        if t == PATH_TOPIC:
            p = _PathCmd.PathCmd.GetRootAs(payload, 0)
            major = _version(p)
            points = [(p.Waypoints(i).XM(), p.Waypoints(i).YM()) for i in range(p.WaypointsLength())]
            radius = p.CornerRadiusM()
            return PathCmd(points, p.SpeedMps(), _group("group", p.Group()) if major >= 2 else "", p.Seq(),
                           radius if radius >= 0.0 else None)
        if t == PARAMS_TOPIC:
            p = _ParamsCmd.ParamsCmd.GetRootAs(payload, 0)
            major = _version(p)
            params = {_text("key", p.Params(i).Key()): p.Params(i).Value() for i in range(p.ParamsLength())}
            return ParamsCmd(params, _group("group", p.Group()) if major >= 2 else "", p.Seq())
        if t == ESTOP_TOPIC:
            return _decode_estop(_EstopCmd.EstopCmd.GetRootAs(payload, 0))
        if t == EXTERNAL_TOPIC:
            return _x.decode_external(payload, _version, _in, _group, DecodeError)
        if t == VELOCITY_TOPIC:
            return _x.decode_velocity(payload, _version, _in, DecodeError)
    except DecodeError:
        raise
    except Exception as e:  # no verifier in Python's FlatBuffers: a corrupt buffer fails while it is read
        raise DecodeError("corrupt", f"{type(e).__name__}: {e}") from None
    raise DecodeError("unknown_topic", t)
