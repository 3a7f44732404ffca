#!/usr/bin/python3
"""A figure-eight path for the leader, its formation behind it.

    examples/figure_eight.py --frontend EP --backend EP [--size 0.5] [--speed 0.1] [--center x,y]
Sets the formation (--formation, --spacing; default group, every robot), sends the leader a figure-eight
(a lemniscate of Gerono, --size metres from the crossing to each end, crossing at --center: by default where
the leader is), releases the e-stop and waits until the path's time has run out and the leader is within
--tolerance of its end. Exit 0 then.
"""
import math
import sys
import time

from _common import parser, xy, run

import jetswarm


def figure_eight(cx: float, cy: float, size_m: float, points: int) -> list[tuple[float, float]]:
    """Waypoints of x = size sin t, y = size sin t cos t, t in (0, 2 pi]: right lobe, then left, back at centre."""
    return [(cx + size_m * math.sin(t), cy + size_m * math.sin(t) * math.cos(t))
            for t in (2 * math.pi * k / points for k in range(1, points + 1))]


def main() -> int:
    p = parser(__doc__.split("\n\n")[0])
    p.add_argument("--formation", default="column")
    p.add_argument("--spacing", type=float, default=0.3)
    p.add_argument("--leader", type=int, default=1)
    p.add_argument("--size", type=float, default=0.5, help="metres from the crossing to each lobe's end")
    p.add_argument("--points", type=int, default=32, help="waypoints along the eight")
    p.add_argument("--speed", type=float, default=0.1, help="m/s along the path")
    p.add_argument("--center", type=xy, help="x,y of the crossing (default: the leader's position)")
    p.add_argument("--tolerance", type=float, default=0.15, help="metres from the end that count as there")
    a = p.parse_args()
    with jetswarm.connect(a.frontend, a.backend) as swarm:
        swarm.formation(a.formation, leader=a.leader, spacing_m=a.spacing).confirmed(a.confirm_timeout)
        center = a.center
        if center is None:  # where the camera sees the leader
            frame = swarm.poses() or next(swarm.iter_poses(timeout_s=5.0), None)
            leader = frame.by_id().get(a.leader) if frame else None
            if leader is None:
                print(f"the camera does not see robot {a.leader}", file=sys.stderr)
                return 1
            center = (leader.x_m, leader.y_m)
        points = figure_eight(*center, a.size, a.points)
        length_m = sum(math.dist(u, v) for u, v in zip([center, *points], points))
        swarm.resume().confirmed(a.confirm_timeout)
        swarm.path(points, speed_mps=a.speed).confirmed(a.confirm_timeout)
        duration_s = length_m / a.speed
        print(f"figure-eight of {length_m:.2f} m around ({center[0]:.2f}, {center[1]:.2f}): {duration_s:.0f} s",
              flush=True)
        start = time.monotonic()
        far = 0.0
        left_m = math.inf
        end = points[-1]
        for frame in swarm.iter_poses(timeout_s=5.0):
            r = frame.by_id().get(a.leader)
            if r is None:
                continue
            far = max(far, math.dist((r.x_m, r.y_m), center))
            left_m = math.dist((r.x_m, r.y_m), end)
            if time.monotonic() - start >= duration_s and left_m <= a.tolerance:
                print(f"leader back at the crossing ({left_m:.3f} m) after {time.monotonic() - start:.1f} s; "
                      f"{far:.2f} m out at most")
                return 0
            if time.monotonic() - start > 2 * duration_s + 30:
                break
        print(f"the leader did not finish the eight (last {left_m:.2f} m from its end)", file=sys.stderr)
        return 1


if __name__ == "__main__":
    run(main)
