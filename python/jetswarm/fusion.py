"""Several cameras, one pose per robot and one entry per obstacle: the port of the C++ rule,
shared/bus/include/jetswarm/bus/fusion.hpp (docs/ARCHITECTURE.md, "Several cameras"). Keep the two equal:
tests/bus/fusion_vectors.json holds inputs and the fused outputs, and both test suites check them.

Poses: each camera's latest sighting of a robot is kept; the fused pose is the quality-weighted mean of the
sightings captured within FUSE_WINDOW_S of the newest, stamped with the same weighted mean of their capture
times. Sightings farther apart than DISAGREE_M + MAX_SIGHTING_SPEED_MPS * (their stamp difference) disagree: those
that agree with the robot's previous fused pose are fused, the others refused (counted per camera: disagreements);
when none or all agree, all are refused and the robot is lost for that take (at its previous fused pose). Stamps are
on one clock: jetswarm.clock_sync maps each camera's. Obstacles: circles of different cameras within OBSTACLE_MERGE_M
are one, the smallest circle holding both.
"""
import math
from dataclasses import dataclass, replace
from typing import Iterable, Optional, Sequence

from jetswarm.messages import Circle, Obstacles, Poses, RobotPose

FUSE_WINDOW_S = 0.1  # bus::kFuseWindow_s
MIN_FUSE_WEIGHT = 1e-3  # bus::kMinFuseWeight
OBSTACLE_MERGE_M = 0.15  # bus::kObstacleMerge_m
DISAGREE_M = 0.1  # bus::kDisagree_m
MAX_SIGHTING_SPEED_MPS = 1.0  # bus::kMaxSightingSpeed_mps


@dataclass(frozen=True)
class FusedPose:
    """One robot after fusion: ``pose`` (quality = the best sighting's), ``capture_time_s`` the weighted mean of
    the fused sightings' stamps, ``cameras`` the sightings fused (0: lost everywhere, the camera's last pose; or
    the sightings disagree, the previous fused pose, lost)."""

    pose: RobotPose
    capture_time_s: float
    cameras: int


@dataclass
class _Sighting:
    camera: int
    pose: RobotPose
    capture_s: float
    refused: bool = False  # counted once


def _agree(a: RobotPose, a_s: float, b: RobotPose, b_s: float) -> bool:
    return math.hypot(a.x_m - b.x_m, a.y_m - b.y_m) <= DISAGREE_M + MAX_SIGHTING_SPEED_MPS * abs(a_s - b_s)


def _consistent(live: Sequence[_Sighting]) -> bool:
    return all(_agree(a.pose, a.capture_s, b.pose, b.capture_s) for i, a in enumerate(live) for b in live[i + 1:])


def _blend(live: Sequence[_Sighting], r: RobotPose) -> FusedPose:
    newest = max(s.capture_s for s in live)
    w_sum = x = y = c = sn = t = best = 0.0
    for s in live:
        p = s.pose
        w = max(p.quality, MIN_FUSE_WEIGHT)
        w_sum += w
        x += w * p.x_m
        y += w * p.y_m
        c += w * math.cos(p.heading_rad)
        sn += w * math.sin(p.heading_rad)
        t += w * (s.capture_s - newest)
        best = max(best, p.quality)
    fused = replace(r, x_m=x / w_sum, y_m=y / w_sum, heading_rad=math.atan2(sn, c), quality=best)
    return FusedPose(fused, newest + t / w_sum, len(live))


class PoseFusion:
    """bus::PoseFusion: one robot's sightings by several cameras."""

    def __init__(self, window_s: float = FUSE_WINDOW_S):
        self._window_s = window_s
        self._robots: dict[int, list[_Sighting]] = {}
        self._last: dict[int, FusedPose] = {}  # each robot's previous fused pose
        self.disagreements: dict[int, int] = {}  # camera -> its sightings refused for disagreeing

    def take(self, camera: int, r: RobotPose, capture_s: float) -> Optional[FusedPose]:
        """Camera ``camera``'s sighting of ``r.id``; None for a lost one (that camera's entry dropped)."""
        seen = self._robots.setdefault(r.id, [])
        mine = next((i for i, s in enumerate(seen) if s.camera == camera), None)
        if r.lost:
            if mine is not None:
                del seen[mine]
            return None
        if mine is not None:
            seen[mine] = _Sighting(camera, r, capture_s)
        else:
            seen.append(_Sighting(camera, r, capture_s))
        if len(seen) == 1:
            self._last[r.id] = FusedPose(r, capture_s, 1)
            return self._last[r.id]
        newest = max(s.capture_s for s in seen)
        live = [s for s in seen if newest - s.capture_s <= self._window_s]
        if _consistent(live):
            self._last[r.id] = _blend(live, r)
            return self._last[r.id]
        return self._choose(live, r)

    def _choose(self, live: list[_Sighting], r: RobotPose) -> FusedPose:
        last = self._last.get(r.id)
        kept = [] if last is None else [s for s in live if _agree(s.pose, s.capture_s, last.pose, last.capture_time_s)]
        if not kept or len(kept) == len(live) or not _consistent(kept):
            for s in live:
                self._refuse(s)
            was = last if last is not None else FusedPose(r, live[0].capture_s, 0)
            return FusedPose(replace(was.pose, lost=True), was.capture_time_s, 0)
        for s in live:
            if all(s is not k for k in kept):
                self._refuse(s)
        self._last[r.id] = _blend(kept, r)
        return self._last[r.id]

    def _refuse(self, s: _Sighting) -> None:
        if not s.refused:
            s.refused = True
            self.disagreements[s.camera] = self.disagreements.get(s.camera, 0) + 1

    def forget(self, robot: int) -> None:
        self._robots.pop(robot, None)
        self._last.pop(robot, None)

    def cameras_of(self, robot: int) -> int:
        return len(self._robots.get(robot, ()))


class FrameFusion:
    """bus::FrameFusion: every robot of a ``poses`` frame, fused with the other cameras' sightings."""

    def __init__(self, window_s: float = FUSE_WINDOW_S):
        self._fusion = PoseFusion(window_s)

    @property
    def disagreements(self) -> dict[int, int]:
        """Each camera's sightings refused for disagreeing with another camera's (PoseFusion.disagreements)."""
        return self._fusion.disagreements

    def take(self, frame: Poses) -> list[FusedPose]:
        """The frame's robots after fusion, in the frame's order (``frame.capture_time_s`` on the caller's one
        clock); a robot this camera lost is left out while another camera sees it, else given as this camera reports
        it (lost, cameras 0); one whose sightings disagree with none chosen: its previous fused pose, lost."""
        out = []
        for r in frame.robots:
            f = self._fusion.take(frame.camera_id, r, frame.capture_time_s)
            if f is not None:
                out.append(f)
            elif self._fusion.cameras_of(r.id) == 0:
                out.append(FusedPose(r, frame.capture_time_s, 0))
        return out


def _enclose(a: Circle, b: Circle) -> Circle:
    dx, dy = b.x_m - a.x_m, b.y_m - a.y_m
    d = math.hypot(dx, dy)
    if d + b.radius_m <= a.radius_m:
        return a
    if d + a.radius_m <= b.radius_m:
        return b
    r = 0.5 * (d + a.radius_m + b.radius_m)
    k = (r - a.radius_m) / d
    return Circle(a.x_m + k * dx, a.y_m + k * dy, r)


def merge_obstacles(per_camera: Iterable[Sequence[Circle]], merge_m: float = OBSTACLE_MERGE_M) -> list[Circle]:
    """bus::merge_obstacles: each camera's complete list (in camera order), one circle per obstacle."""
    out: list[Circle] = []
    for circles in per_camera:
        before = len(out)  # circles of one camera are never merged with each other
        for c in circles:
            best, best_d = before, merge_m
            for i in range(before):
                d = math.hypot(out[i].x_m - c.x_m, out[i].y_m - c.y_m)
                if d <= best_d:
                    best, best_d = i, d
            if best < before:
                out[best] = _enclose(out[best], c)
            else:
                out.append(c)
    return out


class ObstacleFusion:
    """bus::ObstacleFusion: each camera's latest list and their merge."""

    def __init__(self, merge_m: float = OBSTACLE_MERGE_M):
        self._merge_m = merge_m
        self._lists: dict[int, tuple[Circle, ...]] = {}
        self.merged: list[Circle] = []

    def take(self, o: Obstacles) -> list[Circle]:
        self._lists[o.camera_id] = o.circles
        self.merged = merge_obstacles([self._lists[k] for k in sorted(self._lists)], self._merge_m)
        return self.merged
