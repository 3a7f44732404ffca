#!/usr/bin/python3
"""Rendezvous by consensus, your own controller on the swarm: every robot drives toward the others.

    examples/rendezvous.py --frontend EP --backend EP [--robots 1,2,3] [--gain 1.0] [--max-speed 0.15]
Releases the e-stop and puts the robots under external control. At 30 Hz, each robot's single-integrator velocity
is the consensus law u_i = gain * sum over j of (x_j - x_i) (the points --offset ahead of the axles), saturated to
--max-speed, sent as vx, vy (the robots map it to their wheels; jetswarm.transforms.si_to_uni is the same map).
Their safety filters keep them apart, so they gather in a cluster rather than one point. Ends when every robot is
within --radius of the robots' centroid, or after --seconds. Exit 0 when gathered, 1 otherwise. Against scripts/demo:
    scripts/demo --scenario scenarios/python_external.toml --keep-running
In the lock-step simulator, the same script: --simulate scenarios/python_external.toml
"""
import math

from _common import open_swarm, parser, run

import jetswarm
from jetswarm import transforms

RATE_HZ = 30.0


def consensus(points, gain: float, max_speed: float):
    """u_i = gain * sum_j (p_j - p_i) for the 2xN points, each saturated to max_speed: (vx list, vy list)."""
    xs, ys = list(points[0]), list(points[1])
    n = len(xs)
    vx, vy = [], []
    for i in range(n):
        ux = gain * sum(xs[j] - xs[i] for j in range(n))
        uy = gain * sum(ys[j] - ys[i] for j in range(n))
        norm = math.hypot(ux, uy)
        scale = max_speed / norm if norm > max_speed else 1.0
        vx.append(ux * scale)
        vy.append(uy * scale)
    return vx, vy


def spread(points) -> float:
    """The largest distance of a point from their centroid."""
    xs, ys = list(points[0]), list(points[1])
    cx, cy = sum(xs) / len(xs), sum(ys) / len(ys)
    return max(math.hypot(x - cx, y - cy) for x, y in zip(xs, ys))


def main() -> int:
    p = parser(__doc__.split("\n\n")[0])
    p.add_argument("--robots", default="", help="ids, comma-separated (default: every robot heard)")
    p.add_argument("--gain", type=float, default=1.0, help="1/s, the consensus gain")
    p.add_argument("--max-speed", type=float, default=0.15, help="m/s, each robot's command saturated to it")
    p.add_argument("--offset", type=float, default=0.05, help="m, the point ahead of the axle that is steered")
    p.add_argument("--radius", type=float, default=0.25, help="m from the centroid that counts as gathered")
    p.add_argument("--seconds", type=float, default=60.0, help="give up after this long")
    a = p.parse_args()
    with open_swarm(a) as swarm:
        ids = [int(i) for i in a.robots.split(",")] if a.robots else None
        swarm.resume().confirmed(a.confirm_timeout)
        ids = ids or swarm.robots()
        swarm.external(ids, group="rendezvous", si_offset_m=a.offset).confirmed(a.confirm_timeout)
        start = spread(transforms.si_points(swarm.get_poses(ids), a.offset))
        for k in range(int(a.seconds * RATE_HZ)):
            points = transforms.si_points(swarm.get_poses(ids), a.offset)
            if spread(points) <= a.radius:
                break
            vx, vy = consensus(points, a.gain, a.max_speed)
            swarm.set_velocities(ids, vx=vx, vy=vy)
            swarm.step(RATE_HZ)
        swarm.set_velocities(ids, vx=[0.0] * len(ids), vy=[0.0] * len(ids))
        swarm.step(RATE_HZ)
        end = spread(transforms.si_points(swarm.get_poses(ids), a.offset))
        stats = swarm.step_stats()
        print(f"rendezvous of {ids}: spread {start:.2f} m -> {end:.2f} m in {k / RATE_HZ:.1f} s; {stats.steps} steps, "
              f"{stats.overruns} overrun(s), worst {stats.worst_late_s * 1e3:.0f} ms late")
        if end > a.radius:
            print(f"not gathered within {a.seconds} s")
            return 1
        print("gathered")
        return 0


if __name__ == "__main__":
    run(main)
