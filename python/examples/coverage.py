#!/usr/bin/python3
"""Lloyd coverage of the arena, your own controller on the swarm: the robots spread to the centroids of their
Voronoi cells.

    examples/coverage.py --frontend EP --backend EP [--robots 1,2,...] [--arena X0,Y0,X1,Y1] [--seconds 40]
Each step, the arena (default 0,0 to 3,2 m) is sampled on a grid (--cell, 0.05 m); each sample belongs to the
nearest robot (its Voronoi cell), and robot k moves toward its cell's centroid c_k: u_k = gain (c_k - p_k)
(Cortes, Martinez, Karatas and Bullo 2004), saturated to --max-speed, as single-integrator velocities. The
coverage cost (the mean squared distance of a sample to its robot) falls to a local minimum. Prints the cost at
the start and the end. Exit 0 when it fell by --improve (default 50 %) or more, 1 otherwise. In the lock-step
simulator:
    examples/coverage.py --simulate scenarios/python_pursuit.toml
"""
import math

from _common import open_swarm, parser, run, xy

from jetswarm import transforms

RATE_HZ = 30.0


def grid(arena, cell):
    x0, y0, x1, y1 = arena
    nx, ny = max(1, int((x1 - x0) / cell)), max(1, int((y1 - y0) / cell))
    return [(x0 + (i + 0.5) * (x1 - x0) / nx, y0 + (j + 0.5) * (y1 - y0) / ny) for i in range(nx) for j in range(ny)]


def lloyd(points, samples):
    """Each robot's cell centroid (its own point when its cell is empty) and the coverage cost."""
    xs, ys = list(points[0]), list(points[1])
    n = len(xs)
    sx, sy, count = [0.0] * n, [0.0] * n, [0] * n
    cost = 0.0
    for qx, qy in samples:
        k = min(range(n), key=lambda i: (qx - xs[i]) ** 2 + (qy - ys[i]) ** 2)
        cost += (qx - xs[k]) ** 2 + (qy - ys[k]) ** 2
        sx[k] += qx
        sy[k] += qy
        count[k] += 1
    centroids = [(sx[k] / count[k], sy[k] / count[k]) if count[k] else (xs[k], ys[k]) for k in range(n)]
    return centroids, cost / len(samples)


def main() -> int:
    p = parser(__doc__.split("\n\n")[0])
    p.add_argument("--robots", default="", help="ids, comma-separated (default: every robot heard)")
    p.add_argument("--arena", default="0,0,3,2", help="x0,y0,x1,y1 in metres")
    p.add_argument("--cell", type=float, default=0.05, help="m, the sampling grid")
    p.add_argument("--gain", type=float, default=0.8, help="1/s")
    p.add_argument("--max-speed", type=float, default=0.15, help="m/s")
    p.add_argument("--offset", type=float, default=0.05, help="m, the point ahead of the axle that is steered")
    p.add_argument("--seconds", type=float, default=40.0)
    p.add_argument("--improve", type=float, default=0.5, help="the share the cost must fall by")
    a = p.parse_args()
    x0y0, x1y1 = xy(",".join(a.arena.split(",")[:2])), xy(",".join(a.arena.split(",")[2:]))
    samples = grid((*x0y0, *x1y1), a.cell)
    with open_swarm(a) as swarm:
        swarm.resume().confirmed(a.confirm_timeout)
        ids = [int(i) for i in a.robots.split(",")] if a.robots else swarm.robots()
        swarm.external(ids, group="coverage", si_offset_m=a.offset).confirmed(a.confirm_timeout)
        _, start = lloyd(transforms.si_points(swarm.get_poses(ids), a.offset), samples)
        for _ in range(int(a.seconds * RATE_HZ)):
            pts = transforms.si_points(swarm.get_poses(ids), a.offset)
            centroids, _ = lloyd(pts, samples)
            vx, vy = [], []
            for k, (cx, cy) in enumerate(centroids):
                ux, uy = a.gain * (cx - pts[0][k]), a.gain * (cy - pts[1][k])
                scale = min(1.0, a.max_speed / max(math.hypot(ux, uy), 1e-9))
                vx.append(ux * scale)
                vy.append(uy * scale)
            swarm.set_velocities(ids, vx=vx, vy=vy)
            swarm.step(RATE_HZ)
        _, end = lloyd(transforms.si_points(swarm.get_poses(ids), a.offset), samples)
        swarm.set_velocities(ids, vx=[0.0] * len(ids), vy=[0.0] * len(ids))
        swarm.step(RATE_HZ)
        print(f"coverage by {ids}: cost {start:.3f} m^2 -> {end:.3f} m^2 ({100 * (1 - end / start):.0f} % lower)")
        return 0 if end <= (1 - a.improve) * start else 1


if __name__ == "__main__":
    run(main)
