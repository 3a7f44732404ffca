#!/usr/bin/python3
"""The paper's experiment 2 (Vu et al., Section 5.2; scenarios/experiment_horizontal_line.toml): three robots
form a horizontal line, 0.4 m apart, from arbitrary start positions; the leader holds still.

Run against a system on that scenario (e.g. `swarm-sim world scenarios/experiment_horizontal_line.toml` and one
swarm-fw per robot, as scripts/demo starts them):
    examples/experiment2_horizontal_line.py --frontend tcp://127.0.0.1:5555 --backend tcp://127.0.0.1:5556
It sends the scenario's formation, releases the e-stop, lets the formation settle (--settle-s, the scenario's
scoring start by default), and prints the line's gaps and straightness from the camera's poses. Exit 0 when
every follower reports `formation` at the end.
"""
import math
import os
import sys
import time
import tomllib

from _common import SCENARIOS, parser, run

import jetswarm


def main() -> int:
    p = parser(__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default=os.path.join(SCENARIOS, "experiment_horizontal_line.toml"))
    p.add_argument("--offset-d", type=float, default=0.05, help="the robots' offset point d, m (firmware's)")
    p.add_argument("--settle-s", type=float, help="how long the formation may take (default: the scoring start)")
    a = p.parse_args()
    with open(a.scenario, "rb") as f:
        sc = tomllib.load(f)
    leader = sc["leader"]["id"]
    preset, spacing_m = sc["formation"]["preset"], sc["formation"]["spacing_m"]
    settle_s = a.settle_s if a.settle_s is not None else sc.get("scoring", {}).get("start_s", 50.0)
    with jetswarm.connect(a.frontend, a.backend) as swarm:
        f = swarm.formation(preset, leader=leader, spacing_m=spacing_m).confirmed(a.confirm_timeout)
        print(f"formation {preset} ({spacing_m} m, leader {leader}) confirmed by {f.expected}")
        swarm.resume().confirmed(a.confirm_timeout)
        print(f"resumed; settling for {settle_s:g} s")
        start = time.monotonic()
        next_print = start
        for frame in swarm.iter_poses(timeout_s=5.0):
            now = time.monotonic()
            if now >= next_print:
                text = "  ".join(f"{r.id}: ({r.x_m:.2f}, {r.y_m:.2f})" for r in frame.robots)
                print(f"{now - start:5.1f} s  {text}", flush=True)
                next_print = now + 5.0
            if now - start >= settle_s:
                break
        frame = swarm.poses()
        if frame is None:
            print("no poses", file=sys.stderr)
            return 1
        # The formation places each robot's offset point, d ahead of its axle centre (the pose), on the line.
        points = sorted((r.x_m + a.offset_d * math.cos(r.heading_rad), r.y_m + a.offset_d * math.sin(r.heading_rad))
                        for r in frame.robots)
        gaps = [math.dist(u, v) for u, v in zip(points, points[1:])]
        spread_y = max(y for _, y in points) - min(y for _, y in points)
        print(f"offset points' gaps along the line {', '.join(f'{g:.3f}' for g in gaps)} m (set {spacing_m} m); "
              f"across it {spread_y:.3f} m")
        modes = {i: s.mode for i, s in swarm.states(max_age_s=1.0).items() if i != leader}
        print(f"followers' modes: {modes}")
        return 0 if modes and all(m in ("formation", "formation_fallback") for m in modes.values()) else 1


if __name__ == "__main__":
    run(main)
