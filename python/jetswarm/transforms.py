"""The standard maps between a unicycle's twist and a single integrator's velocity (Robotarium's
``si_to_uni_dyn`` / ``uni_to_si_dyn``): the near-identity diffeomorphism that moves the point ``offset_m`` ahead of
the axle. With heading th, a world velocity (vx, vy) of that point is the twist

    v = cos(th) vx + sin(th) vy,        w = (-sin(th) vx + cos(th) vy) / offset_m

and a twist (v, w) moves the point at vx = cos(th) v - offset_m sin(th) w, vy = sin(th) v + offset_m cos(th) w.
The robots apply the first map themselves to a ``single_integrator`` step (with the cmd/external's si_offset_m,
firmware control::single_integrator_to_unicycle), so a script need not; these are for a script that plans in one and
sends the other, or reads the robots' twists back.

``poses`` is 3xN (x, y, heading rows: what ``Swarm.poses_array`` gives), ``dxi`` and ``dxu`` 2xN; numpy arrays in
and out where numpy is installed and any input is an ndarray, else lists of lists (rows). Every value is checked:
a ValueError names what is wrong.
"""
from __future__ import annotations

import math
from typing import Any

from jetswarm import checks as ck

try:
    import numpy as _np
except ImportError:  # pragma: no cover - the plain-list path is tested by hiding numpy
    _np = None


def _rows(what: str, name: str, value: Any, n_rows: int) -> list[list[float]]:
    """``value`` as n_rows equally long rows of finite floats (ValueError naming ``name`` otherwise)."""
    if not ck.is_sequence(value):
        raise ck.Refused(f"{what}: '{name}' must be {n_rows}xN (rows of numbers), got {ck._got(value)}")
    rows = list(value)
    if len(rows) != n_rows:
        raise ck.Refused(f"{what}: '{name}' must have {n_rows} rows, got {len(rows)}")
    out = []
    for r, row in enumerate(rows):
        if not ck.is_sequence(row):
            raise ck.Refused(f"{what}: '{name}[{r}]' must be a row of numbers, got {ck._got(row)}")
        out.append([ck.number(what, f"{name}[{r}][{k}]", v, -math.inf, math.inf) for k, v in enumerate(row)])
    if len({len(row) for row in out}) > 1:
        raise ck.Refused(f"{what}: the rows of '{name}' differ in length: {[len(row) for row in out]}")
    return out


def _pair(what: str, poses: Any, d: Any, d_name: str) -> tuple[list[list[float]], list[list[float]]]:
    p = _rows(what, "poses", poses, 3)
    v = _rows(what, d_name, d, 2)
    if len(p[0]) != len(v[0]):
        raise ck.Refused(f"{what}: 'poses' has {len(p[0])} columns, '{d_name}' {len(v[0])}: one per robot")
    return p, v


def _offset(what: str, offset_m: Any) -> float:
    return ck.number(what, "offset_m", offset_m, 0.0, lo_open=True)


def _out(rows: list[list[float]], *inputs: Any):
    if _np is not None and any(isinstance(i, _np.ndarray) for i in inputs):
        return _np.array(rows, dtype=float).reshape(len(rows), -1)
    return rows


def si_to_uni(poses: Any, dxi: Any, offset_m: float = 0.05):
    """The twists (2xN: v row, w row) that move each robot's point ``offset_m`` ahead of its axle at the world
    velocities ``dxi`` (2xN: vx row, vy row). Not saturated: the robots' wheel limits do that."""
    what = "si_to_uni"
    p, d = _pair(what, poses, dxi, "dxi")
    l_m = _offset(what, offset_m)
    c = [math.cos(th) for th in p[2]]
    s = [math.sin(th) for th in p[2]]
    v = [c[k] * d[0][k] + s[k] * d[1][k] for k in range(len(c))]
    w = [(-s[k] * d[0][k] + c[k] * d[1][k]) / l_m for k in range(len(c))]
    return _out([v, w], poses, dxi)


def uni_to_si(poses: Any, dxu: Any, offset_m: float = 0.05):
    """The inverse of si_to_uni: the world velocities (2xN) of each robot's point ``offset_m`` ahead of its axle
    under the twists ``dxu`` (2xN: v row, w row)."""
    what = "uni_to_si"
    p, d = _pair(what, poses, dxu, "dxu")
    l_m = _offset(what, offset_m)
    c = [math.cos(th) for th in p[2]]
    s = [math.sin(th) for th in p[2]]
    vx = [c[k] * d[0][k] - l_m * s[k] * d[1][k] for k in range(len(c))]
    vy = [s[k] * d[0][k] + l_m * c[k] * d[1][k] for k in range(len(c))]
    return _out([vx, vy], poses, dxu)


def si_points(poses: Any, offset_m: float = 0.05):
    """Each robot's point ``offset_m`` ahead of its axle (2xN: x row, y row), the point a single-integrator
    controller steers."""
    what = "si_points"
    p = _rows(what, "poses", poses, 3)
    l_m = _offset(what, offset_m)
    xs = [p[0][k] + l_m * math.cos(p[2][k]) for k in range(len(p[0]))]
    ys = [p[1][k] + l_m * math.sin(p[2][k]) for k in range(len(p[0]))]
    return _out([xs, ys], poses)
