#!/usr/bin/python3
"""A formation switch while moving: the leader drives to a goal in one formation; part-way the formation
changes, and the followers re-form on the move.

    examples/formation_switch.py --frontend EP --backend EP [--goal x,y] [--from column] [--to wedge]
Sends --from (default group, every robot), the goal, the resume; after --switch-after-s, with the leader
still going, sends --to and waits for every robot to confirm it; then waits for goal_reached. Exit 0 then.
"""
import time

from _common import parser, xy, run

import jetswarm


def main() -> int:
    p = parser(__doc__.split("\n\n")[0])
    p.add_argument("--leader", type=int, default=1)
    p.add_argument("--goal", type=xy, default=(3.2, 1.0), help="x,y of the leader's goal, m")
    p.add_argument("--speed", type=float, default=0.1)
    p.add_argument("--from", dest="first", default="column")
    p.add_argument("--to", dest="second", default="wedge")
    p.add_argument("--spacing", type=float, default=0.3)
    p.add_argument("--switch-after-s", type=float, default=8.0)
    p.add_argument("--timeout", type=float, default=180.0, help="seconds to reach the goal")
    a = p.parse_args()
    with jetswarm.connect(a.frontend, a.backend) as swarm:
        swarm.formation(a.first, leader=a.leader, spacing_m=a.spacing).confirmed(a.confirm_timeout)
        swarm.goal(*a.goal, speed_mps=a.speed).confirmed(a.confirm_timeout)
        swarm.resume().confirmed(a.confirm_timeout)
        start = time.monotonic()
        swarm.wait_for("going_to_goal", robot=a.leader, timeout_s=a.confirm_timeout)
        print(f"{a.first}: the leader is going to {a.goal}", flush=True)
        time.sleep(max(0.0, a.switch_after_s - (time.monotonic() - start)))
        moving = swarm.state(a.leader)
        print(f"switching to {a.second} at ({moving.x_m:.2f}, {moving.y_m:.2f}), leader {moving.mode} at "
              f"{moving.v_mps:.3f} m/s", flush=True)
        f = swarm.formation(a.second, leader=a.leader, spacing_m=a.spacing).confirmed(a.confirm_timeout)
        print(f"{a.second} confirmed by {f.expected} {time.monotonic() - start:.1f} s after the resume", flush=True)
        swarm.wait_for("goal_reached", robot=a.leader, timeout_s=a.timeout)
        modes = {i: s.mode for i, s in swarm.states(max_age_s=1.0).items()}
        print(f"goal reached {time.monotonic() - start:.1f} s after the resume; modes {modes}")
        return 0 if moving.mode in ("going_to_goal", "avoiding") else 1


if __name__ == "__main__":
    run(main)
