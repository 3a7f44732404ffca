"""The Python API's argument checks: one table of bounds and the functions every public method of ``Swarm`` checks
its arguments with, so that a wrong type, a non-finite number or an over-long string is refused here, naming the
argument, and never sent to the robots.

The table is the C++ one (what swarmctl and the dashboard check with): ``checks::Limits``
(operator/dashboard/checks), the protocol's bounds (shared/bus messages.hpp), the robots' live-parameter table
(jetswarm::model, shared/model/control_config.cpp) and the preset names. tests/python/test_checks.py compares it
with what the C++ prints (tests/python/checks_table.cpp): a bound changed on one side only fails that test.

Every refusal is a :class:`Refused` (a ValueError) of the form
``goal: 'speed_mps' must be a finite number in (0, 1], got 'fast'``.
"""
from __future__ import annotations

import itertools
import math
import numbers
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, fields
from typing import Any, Optional

from jetswarm import messages as m
from jetswarm import messages_external as mx


class Refused(ValueError):
    """A command or an argument refused before anything was sent (what swarmctl refuses with exit code 2)."""


@dataclass(frozen=True)
class Limits:
    """Bounds on what an operator may send: the C++ ``checks::Limits`` (operator/dashboard/checks), which swarmctl
    and the dashboard apply (its ``offset_d_m`` checks a preset's shape, which the robots check here)."""

    max_coordinate_m: float = 1000.0  # |x|, |y| of goals and waypoints
    max_speed_mps: float = 1.0  # cruise speed of goal and path
    max_spacing_m: float = 5.0  # preset spacing and explicit separations
    max_waypoints: int = 1000


@dataclass(frozen=True)
class LiveParam:
    """One row of the robots' live-parameter table (jetswarm::model): accepted when finite, above ``min`` (or at
    it, unless ``min_open``) and at most ``max``."""

    unit: str
    min: float
    min_open: bool
    max: float


#: The keys ``params()`` may set on running robots, with their bounds (jetswarm::model's live keys).
LIVE_PARAMS: dict[str, LiveParam] = {
    "k_l_per_s": LiveParam("1/s", 0.0, True, 10.0),
    "k_psi_per_s": LiveParam("1/s", 0.0, True, 10.0),
    "ki_l_per_s2": LiveParam("1/s^2", 0.0, False, 5.0),
    "ki_psi_per_s2": LiveParam("1/s^2", 0.0, False, 5.0),
}
#: The formation presets the robots know (control::preset_names()).
PRESETS: tuple[str, ...] = ("triangle", "horizontal_line", "vertical_line", "abreast", "column", "wedge", "grid",
                            "circle")
MAX_ROBOTS = 4096  # bus::kMaxRobots: followers, members, robots=
MAX_STRING_LENGTH = 1024  # bus::kMaxStringLength, bytes: parameter keys, preset names
MAX_GROUP_NAME_LENGTH = m.MAX_GROUP_NAME_LENGTH  # bus::kMaxGroupNameLength, bytes
MAX_PSI_RAD = 2 * math.pi  # |psi_rad| of an explicit follower, as the decoder takes it
MAX_ROBOT_ID = 65535  # ids are uint16 on the wire
#: A user's own controller (3.3, docs/PROTOCOL.md 4c): the C++ decoder's bounds on cmd/external and cmd/velocity.
MIN_COMMAND_TIMEOUT_S = mx.MIN_COMMAND_TIMEOUT_S
MAX_COMMAND_TIMEOUT_S = mx.MAX_COMMAND_TIMEOUT_S
MIN_SI_OFFSET_M = mx.MIN_SI_OFFSET_M
MAX_SI_OFFSET_M = mx.MAX_SI_OFFSET_M
MAX_VELOCITY_MPS = mx.MAX_SPEED_MPS  # |v|, |vx|, |vy| of a cmd/velocity entry
MAX_TURN_RATE_RADPS = mx.MAX_TURN_RATE_RADPS  # |w| of a unicycle entry
LAWS = tuple(m._LAWS)  # a FollowerSpec's law and frame by the names the encoder writes
BEARING_FRAMES = tuple(m._FRAMES)


def _got(v: Any) -> str:
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


def _is_number(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def _as_float(v: Any) -> float:
    """``v`` as a float, NaN when it is not a real number or beyond a float (an int of 400 digits)."""
    if not _is_number(v):
        return math.nan
    try:
        return float(v)
    except (OverflowError, ValueError, TypeError):
        return math.nan


def _is_int(v: Any) -> bool:
    return isinstance(v, numbers.Integral) and not isinstance(v, bool)


def is_sequence(v: Any) -> bool:
    return isinstance(v, Iterable) and not isinstance(v, (str, bytes, bytearray, Mapping))


def _range_text(lo: float, hi: float, lo_open: bool) -> str:
    if hi == math.inf:
        return f"{'>' if lo_open else '>='} {lo:g}"
    return f"in {'(' if lo_open else '['}{lo:g}, {hi:g}]"


def number(what: str, name: str, v: Any, lo: float, hi: float = math.inf, lo_open: bool = False,
           unit: str = "") -> float:
    """``v`` as a float when it is a real number (not a bool), finite and within [lo, hi] (open at lo when
    ``lo_open``); otherwise Refused naming ``name``."""
    f = _as_float(v)
    if math.isfinite(f) and (f > lo if lo_open else f >= lo) and f <= hi:
        return f
    suffix = f" {unit}" if unit else ""
    raise Refused(f"{what}: '{name}' must be a finite number {_range_text(lo, hi, lo_open)}{suffix}, got {_got(v)}")


def timeout(what: str, name: str, v: Any, none_means: Optional[str] = None) -> Optional[float]:
    """A timeout in seconds: finite and >= 0 (NaN or infinity would never end a wait); None too when
    ``none_means`` says what None does."""
    if v is None and none_means is not None:
        return None
    f = _as_float(v)
    if math.isfinite(f) and f >= 0:
        return f
    alternative = f" or None ({none_means})" if none_means is not None else ""
    raise Refused(f"{what}: '{name}' must be a finite number of seconds >= 0{alternative}, got {_got(v)}")


def robot_id(what: str, name: str, v: Any) -> int:
    if _is_int(v) and 0 <= v <= MAX_ROBOT_ID:
        return int(v)
    raise Refused(f"{what}: '{name}' must be a robot id (an integer in [0, {MAX_ROBOT_ID}]), got {_got(v)}")


def bounded_list(what: str, name: str, v: Any, most: int, shape: str) -> list:
    """The items of the sequence ``v`` (at most ``most``; a longer or endless iterator is refused, not read)."""
    if not is_sequence(v):
        raise Refused(f"{what}: '{name}' must be {shape}, got {_got(v)}")
    items = list(itertools.islice(v, most + 1))
    if len(items) > most:
        raise Refused(f"{what}: '{name}' has more than {most} entries")
    return items


def robot_ids(what: str, name: str, v: Any, none_ok: bool = False) -> Optional[list[int]]:
    """A sequence of robot ids (at most MAX_ROBOTS); None too when ``none_ok``."""
    if v is None and none_ok:
        return None
    shape = "a sequence of robot ids" + (" or None" if none_ok else "")
    items = bounded_list(what, name, v, MAX_ROBOTS, shape)
    return [robot_id(what, f"{name}[{k}]", i) for k, i in enumerate(items)]


def unique_robot_ids(what: str, name: str, v: Any) -> list[int]:
    """A non-empty sequence of distinct robot ids (at most MAX_ROBOTS)."""
    ids = robot_ids(what, name, v)
    if not ids:
        raise Refused(f"{what}: '{name}' must name at least one robot")
    seen: set[int] = set()
    for k, i in enumerate(ids):
        if i in seen:
            raise Refused(f"{what}: '{name}[{k}]' repeats robot {i} (each robot once)")
        seen.add(i)
    return ids


def numbers_of(what: str, name: str, v: Any, n: int, bound: float, unit: str = "") -> list[float]:
    """Exactly ``n`` finite numbers (a sequence or a 1-D array), each within [-bound, bound]."""
    items = bounded_list(what, name, v, MAX_ROBOTS, f"a sequence of {n} numbers")
    if len(items) != n:
        raise Refused(f"{what}: '{name}' has {len(items)} values, 'ids' {n}: one per robot")
    return [number(what, f"{name}[{k}]", x, -bound, bound, unit=unit) for k, x in enumerate(items)]


def one_or_more_robots(what: str, name: str, v: Any) -> list[int]:
    """A robot id, or a non-empty sequence of them."""
    if _is_int(v):
        return [robot_id(what, name, v)]
    if not is_sequence(v):
        raise Refused(f"{what}: '{name}' must be a robot id or a sequence of them, got {_got(v)}")
    ids = robot_ids(what, name, v)
    if not ids:
        raise Refused(f"{what}: '{name}' must name at least one robot")
    return ids


def text(what: str, name: str, v: Any, max_bytes: int = MAX_STRING_LENGTH) -> str:
    if not isinstance(v, str):
        raise Refused(f"{what}: '{name}' must be a string, got {_got(v)}")
    try:
        n = len(v.encode())
    except UnicodeEncodeError:
        raise Refused(f"{what}: '{name}' is not UTF-8 text (a lone surrogate), got {_got(v)}") from None
    if n > max_bytes:
        raise Refused(f"{what}: '{name}' is {n} bytes long, at most {max_bytes}")
    return v


def group(what: str, v: Any) -> str:
    """A group name (PROTOCOL.md 4a: at most 32 bytes of letters, digits, _ and -; "" the default group)."""
    name = text(what, "group", v, MAX_GROUP_NAME_LENGTH)
    if why := m.refuse_group_name(name):
        raise Refused(f"{what}: 'group': {why}")
    return name


def one_of(what: str, name: str, v: Any, allowed: Iterable[str]) -> str:
    allowed = tuple(allowed)
    if isinstance(v, str) and v in allowed:
        return v
    raise Refused(f"{what}: '{name}' must be one of {', '.join(allowed)}, got {_got(v)}")


def preset(what: str, v: Any) -> str:
    """"" (no preset) or a preset name the robots know."""
    name = text(what, "preset", v)
    if name and name not in PRESETS:
        raise Refused(f"{what}: 'preset' must be one of {', '.join(PRESETS)} (or \"\" with followers), "
                      f"got {_got(v)}")
    return name


def point(what: str, name: str, v: Any, limits: Limits) -> tuple[float, float]:
    """An (x_m, y_m) pair on the floor, each within ±max_coordinate_m."""
    if not is_sequence(v):
        raise Refused(f"{what}: '{name}' must be an (x_m, y_m) pair, got {_got(v)}")
    xy = list(itertools.islice(v, 3))
    if len(xy) != 2:
        raise Refused(f"{what}: '{name}' must be an (x_m, y_m) pair, got {_got(v)}")
    c = limits.max_coordinate_m
    return number(what, f"{name}.x_m", xy[0], -c, c), number(what, f"{name}.y_m", xy[1], -c, c)


def points(what: str, name: str, v: Any, limits: Limits) -> list[tuple[float, float]]:
    """1 to max_waypoints (x_m, y_m) pairs."""
    items = bounded_list(what, name, v, limits.max_waypoints, "a sequence of (x_m, y_m) pairs")
    if not items:
        raise Refused(f"{what}: '{name}' must hold 1 to {limits.max_waypoints} waypoints, got none")
    return [point(what, f"{name}[{k}]", p, limits) for k, p in enumerate(items)]


def follower(what: str, name: str, f: Any, limits: Limits) -> m.FollowerSpec:
    """An explicit follower as checks::check_follower takes it, and every field the wire needs (a finite psi_rad
    and a side of ±1 for either law): a copy with plain ints and floats."""
    if not isinstance(f, m.FollowerSpec):
        raise Refused(f"{what}: '{name}' must be a jetswarm.FollowerSpec, got {_got(f)}")
    id_ = robot_id(what, f"{name}.id", f.id)
    law = one_of(what, f"{name}.law", f.law, LAWS)
    n = 1 if law == "lpsi" else 2
    leaders = robot_ids(what, f"{name}.leaders", f.leaders)
    if len(leaders) != n:
        raise Refused(f"{what}: '{name}.leaders' must list exactly {n} robot id(s) for {law}, got {_got(f.leaders)}")
    l_m = bounded_list(what, f"{name}.l_m", f.l_m, n, "a sequence of separations in metres")
    if len(l_m) != n:
        raise Refused(f"{what}: '{name}.l_m' must give {n} separation(s), one per leader, got {_got(f.l_m)}")
    l_m = [number(what, f"{name}.l_m[{k}]", v, 0.0, limits.max_spacing_m, lo_open=True) for k, v in enumerate(l_m)]
    psi_rad = number(what, f"{name}.psi_rad", f.psi_rad, -MAX_PSI_RAD, MAX_PSI_RAD)
    frame = one_of(what, f"{name}.frame", f.frame, BEARING_FRAMES)
    if not (_is_int(f.side) and f.side in (1, -1)):
        raise Refused(f"{what}: '{name}.side' must be 1 or -1, got {_got(f.side)}")
    return m.FollowerSpec(id_, law, leaders, l_m, psi_rad, frame, int(f.side))


def live_params(what: str, values: Any) -> dict[str, float]:
    """Keys of LIVE_PARAMS with values within their bounds (checks::check_params), at least one."""
    if values is None:
        values = {}
    if not isinstance(values, Mapping):
        raise Refused(f"{what}: 'values' must be a dict of key: number, got {_got(values)}")
    if not values:
        raise Refused(f"{what}: give at least one key=value (known: {', '.join(LIVE_PARAMS)})")
    out = {}
    for key, v in values.items():
        text(what, "key", key)
        row = LIVE_PARAMS.get(key)
        if row is None:
            raise Refused(f"{what}: unknown parameter {_got(key)} (known: {', '.join(LIVE_PARAMS)})")
        out[key] = number(what, key, v, row.min, row.max, row.min_open, row.unit)
    return out


def mode(what: str, v: Any) -> str:
    return one_of(what, "mode", v, m.MODE_VALUES)


def limits(what: str, v: Any) -> Limits:
    """A Limits whose bounds are positive and finite (max_waypoints a positive integer)."""
    if not isinstance(v, Limits):
        raise Refused(f"{what}: 'limits' must be a jetswarm.Limits, got {_got(v)}")
    for f in fields(Limits):
        x = getattr(v, f.name)
        if f.name == "max_waypoints":
            if not (_is_int(x) and x >= 1):
                raise Refused(f"{what}: 'limits.max_waypoints' must be an integer >= 1, got {_got(x)}")
        else:
            number(what, f"limits.{f.name}", x, 0.0, lo_open=True)
    return v


_ENDPOINT = re.compile(r"tcp://.+:([0-9]{1,5})|ipc://.+|inproc://.+")


def endpoints(what: str, name: str, v: Any) -> str:
    """A ZeroMQ endpoint, or several comma-separated: each tcp://HOST:PORT (or ipc://PATH, inproc://NAME), the rule
    swarmctl's --frontend and --backend are checked with (bus::refuse_endpoints, shared/bus/endpoint.cpp)."""
    if not isinstance(v, str) or not v.strip(", "):
        raise Refused(f"{what}: '{name}' must be an endpoint string like 'tcp://127.0.0.1:5555', got {_got(v)}")
    for e in (e.strip() for e in v.split(",")):
        match = _ENDPOINT.fullmatch(e) if e else True
        if not match or (match is not True and match.group(1) and not 1 <= int(match.group(1)) <= 65535):
            raise Refused(f"{what}: '{name}': '{e}' is not an endpoint: expected tcp://HOST:PORT, e.g. "
                          f"tcp://192.168.1.10:5555 (several brokers: a comma-separated list)")
    return v
