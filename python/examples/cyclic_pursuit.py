#!/usr/bin/python3
"""Cyclic pursuit, your own controller on the swarm: each robot chases the next, and together they circle.

    examples/cyclic_pursuit.py --frontend EP --backend EP [--robots 1,2,3,...] [--seconds 40] [--gain 0.6]
Robot k's single-integrator velocity is u_k = gain * R(pi/N) (p_{k+1} - p_k) (the points --offset ahead of the
axles; the last chases the first): the rotation by pi/N makes the pursuit settle on a regular polygon that turns
about its centre (Marshall, Broucke and Francis 2004); a radial term k_r (--radius - |p_k - c|) toward or away from
the centroid c holds the polygon's size (pure pursuit keeps whatever size it starts at), saturated to --max-speed. Every robot's safety filter keeps
them apart. Ends after --seconds; prints the circle's radius and how round it is (the spread of the distances from
the centroid over their mean). Exit 0 when round within --roundness, 1 otherwise. In the lock-step simulator:
    examples/cyclic_pursuit.py --simulate scenarios/python_pursuit.toml
"""
import math

from _common import open_swarm, parser, run

from jetswarm import transforms

RATE_HZ = 30.0


def pursuit(points, gain: float, radius: float, radial_gain: float, max_speed: float):
    """u_k = gain * R(pi/N) (p_{k+1} - p_k) + radial_gain (radius - |p_k - c|) e_k, each saturated to max_speed
    (e_k: the unit vector from the centroid c to p_k): (vx list, vy list)."""
    xs, ys = list(points[0]), list(points[1])
    n = len(xs)
    cx, cy = sum(xs) / n, sum(ys) / n
    c, s = math.cos(math.pi / n), math.sin(math.pi / n)
    vx, vy = [], []
    for k in range(n):
        dx, dy = xs[(k + 1) % n] - xs[k], ys[(k + 1) % n] - ys[k]
        ux, uy = gain * (c * dx - s * dy), gain * (s * dx + c * dy)
        rx, ry = xs[k] - cx, ys[k] - cy
        r = math.hypot(rx, ry)
        if r > 1e-6:
            ux += radial_gain * (radius - r) * rx / r
            uy += radial_gain * (radius - r) * ry / r
        norm = math.hypot(ux, uy)
        scale = max_speed / norm if norm > max_speed else 1.0
        vx.append(ux * scale)
        vy.append(uy * scale)
    return vx, vy


def by_angle(swarm, ids):
    """The robots in the order of their bearing from the centroid (counter-clockwise): each chases its neighbour,
    so the pursuit settles on a convex polygon rather than a star."""
    x = swarm.get_poses(ids)
    cx, cy = sum(x[0]) / len(ids), sum(x[1]) / len(ids)
    return [i for _, i in sorted((math.atan2(x[1][k] - cy, x[0][k] - cx), i) for k, i in enumerate(ids))]


def roundness(points) -> tuple[float, float]:
    """The mean distance from the centroid and the spread (max - min) of those distances over that mean."""
    xs, ys = list(points[0]), list(points[1])
    cx, cy = sum(xs) / len(xs), sum(ys) / len(ys)
    d = [math.hypot(x - cx, y - cy) for x, y in zip(xs, ys)]
    mean = sum(d) / len(d)
    return mean, (max(d) - min(d)) / mean if mean > 0 else math.inf


def main() -> int:
    p = parser(__doc__.split("\n\n")[0])
    p.add_argument("--robots", default="", help="ids in pursuit order, comma-separated (default: every robot heard, "
                   "by bearing from their centroid)")
    p.add_argument("--gain", type=float, default=0.6, help="1/s")
    p.add_argument("--radius", type=float, default=0.6, help="m, the circle's radius the radial term holds")
    p.add_argument("--radial-gain", type=float, default=1.0, help="1/s")
    p.add_argument("--max-speed", type=float, default=0.15, help="m/s")
    p.add_argument("--offset", type=float, default=0.05, help="m, the point ahead of the axle that is steered")
    p.add_argument("--seconds", type=float, default=40.0)
    p.add_argument("--roundness", type=float, default=0.25, help="the largest spread that counts as a circle")
    a = p.parse_args()
    with open_swarm(a) as swarm:
        swarm.resume().confirmed(a.confirm_timeout)
        ids = [int(i) for i in a.robots.split(",")] if a.robots else by_angle(swarm, swarm.robots())
        swarm.external(ids, group="pursuit", si_offset_m=a.offset).confirmed(a.confirm_timeout)
        for _ in range(int(a.seconds * RATE_HZ)):
            points = transforms.si_points(swarm.get_poses(ids), a.offset)
            vx, vy = pursuit(points, a.gain, a.radius, a.radial_gain, a.max_speed)
            swarm.set_velocities(ids, vx=vx, vy=vy)
            swarm.step(RATE_HZ)
        radius, spread = roundness(swarm.get_poses(ids))
        swarm.set_velocities(ids, vx=[0.0] * len(ids), vy=[0.0] * len(ids))
        swarm.step(RATE_HZ)
        print(f"cyclic pursuit of {ids}: a circle of radius {radius:.2f} m, spread {spread:.2f} of it")
        return 0 if spread <= a.roundness else 1


if __name__ == "__main__":
    run(main)
