#!/usr/bin/python3
"""Two robots driven head-on at full speed by your own controller: each robot's safety filter keeps them apart.

    examples/external_head_on.py --frontend EP --backend EP [--robots 1,2] [--speed 0.5] [--seconds 3]
Releases the e-stop, puts the two robots under external control (swarm.external), turns each to face the other
(a proportional heading law, sent with set_velocities/step at 30 Hz), then commands both straight at --speed toward
each other for --seconds, as a buggy script would. Prints the closest distance between their centres the camera
saw and how many steps the robots applied less than commanded (the safety filter's interventions, from their
states). Exit 0 when they never came closer than two bodies (--bodies, 0.14 m), 1 otherwise. Against scripts/demo:
    scripts/demo --scenario scenarios/python_external.toml --keep-running
In the lock-step simulator, the same script: --simulate scenarios/python_external.toml
"""
import math

from _common import open_swarm, parser, run

import jetswarm

RATE_HZ = 30.0


def wrap(a: float) -> float:
    return math.remainder(a, 2 * math.pi)


def face_each_other(swarm, ids, timeout_s=8.0, tolerance_rad=0.05) -> None:
    """Turns both robots in place until each heads at the other (w = 2 * heading error, at most 2 rad/s)."""
    for _ in range(int(timeout_s * RATE_HZ)):
        x = swarm.get_poses(ids)
        errors = []
        for k in range(2):
            o = 1 - k
            want = math.atan2(x[1][o] - x[1][k], x[0][o] - x[0][k])
            errors.append(wrap(want - x[2][k]))
        if all(abs(e) < tolerance_rad for e in errors):
            return
        swarm.set_velocities(ids, [0.0, 0.0], [max(-2.0, min(2.0, 2.0 * e)) for e in errors])
        swarm.step(RATE_HZ)
    raise SystemExit(f"the robots did not turn to face each other within {timeout_s} s")


def charge(swarm, ids, speed, seconds):
    """Both straight ahead at `speed` for `seconds`: (closest centres seen, steps a robot applied less than asked)."""
    closest = math.inf
    interventions = 0
    swarm.set_velocities(ids, [speed, speed], [0.0, 0.0])
    for _ in range(int(seconds * RATE_HZ)):
        swarm.step(RATE_HZ)
        x = swarm.get_poses(ids)
        closest = min(closest, math.hypot(x[0][0] - x[0][1], x[1][0] - x[1][1]))
        states = [swarm.state(i) for i in ids]
        interventions += sum(1 for s in states if s is not None and s.mode == "external" and s.v_mps < speed - 0.05)
    swarm.set_velocities(ids, [0.0, 0.0], [0.0, 0.0])
    swarm.step(RATE_HZ)
    return closest, interventions


def main() -> int:
    p = parser(__doc__.split("\n\n")[0])
    p.add_argument("--robots", default="1,2", help="the two robot ids, comma-separated")
    p.add_argument("--speed", type=float, default=0.5, help="m/s each (0.5: the robots' top wheel speed)")
    p.add_argument("--seconds", type=float, default=3.0, help="how long they are driven at each other")
    p.add_argument("--bodies", type=float, default=0.14, help="two body radii, m: closer is a contact")
    a = p.parse_args()
    ids = [int(i) for i in a.robots.split(",")]
    if len(ids) != 2:
        raise SystemExit("--robots: give exactly two ids")
    with open_swarm(a) as swarm:
        swarm.resume().confirmed(a.confirm_timeout)
        swarm.external(ids, group="head_on").confirmed(a.confirm_timeout)
        face_each_other(swarm, ids)
        closest, interventions = charge(swarm, ids, a.speed, a.seconds)
        stats = swarm.step_stats()
        print(f"head-on at {a.speed} m/s: closest centres {closest:.3f} m (bodies {a.bodies} m); the robots applied "
              f"less than commanded in {interventions} robot-steps; {stats.steps} steps, {stats.overruns} overrun(s)")
        if closest < a.bodies:
            print("CONTACT: the centres came closer than two bodies")
            return 1
        print("no contact")
        return 0


if __name__ == "__main__":
    run(main)
