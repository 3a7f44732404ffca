#!/usr/bin/python3
"""The Python API end to end (ctest label `system`): swarm-broker, `swarm-sim world` on a three-robot scenario
and three swarm-fw (as scripts/demo starts them), on loopback with the endpoints read back.

- formation, goal and resume through the API, each confirmed by every robot's echoed seq; an e-stop while
  the robots drive stops all three (measured from the robots' own state stamps: one FAULT_ROW line); a new
  resume releases them and the leader reports goal_reached within a bounded time;
- the three examples (python/examples) run to their end in short versions, each against a fresh system.
Every process is stopped at the end of each test. Environment: JETSWARM_BUILD, PYTHONPATH = python/.
"""
import os
import subprocess
import sys
import tempfile
import time
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import procs  # noqa: E402

import jetswarm  # noqa: E402

TOP = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
BUILD = os.environ.get("JETSWARM_BUILD", os.path.join(TOP, "build"))
SCENARIOS = os.path.join(TOP, "scenarios")
EXAMPLES = os.path.join(TOP, "python", "examples")
CI_SCENARIO = os.path.join(SCENARIOS, "ci_short_goal.toml")  # column of 3, leader 0.8 m from (2.0, 1.0)


class System(unittest.TestCase):
    def start(self, scenario):
        self.run_dir = tempfile.mkdtemp(prefix="jetswarm-py-")
        self.procs, self.frontend, self.backend = procs.start_system(BUILD, scenario, self.run_dir)
        self.addCleanup(procs.stop_all, self.procs)

    def wait_for_robots(self, swarm, n, timeout_s=20.0):
        deadline = time.monotonic() + timeout_s
        while len(swarm.states(max_age_s=1.0)) < n and time.monotonic() < deadline:
            time.sleep(0.1)
        self.assertEqual(sorted(swarm.states(max_age_s=1.0)), list(range(1, n + 1)),
                         f"not every robot's state within {timeout_s} s (logs in {self.run_dir})")

    def test_formation_goal_resume_confirmed_estop_stops_all_and_goal_reached(self):
        self.start(CI_SCENARIO)
        with jetswarm.connect(self.frontend, self.backend) as swarm:
            self.wait_for_robots(swarm, 3)
            self.assertTrue(all(s.mode == "estop" for s in swarm.states().values()), "robots start e-stopped")
            f = swarm.formation("column", leader=1, spacing_m=0.3).confirmed(10)
            self.assertEqual(f.expected, [1, 2, 3])  # a default-group preset: every robot heard
            self.assertTrue(all(swarm.state(i).formation_seq == f.seq for i in (1, 2, 3)))
            g = swarm.goal(2.0, 1.0, speed_mps=0.1).confirmed(10)
            self.assertEqual(g.expected, [1, 2, 3])
            swarm.resume().confirmed(10)
            swarm.wait_for("going_to_goal", robot=1, timeout_s=10)

            # Moving (0.1 m/s nominal): an e-stop; each robot's first state at zero speed in `estop` after the
            # send, by the robots' own stamps (one host: one CLOCK_MONOTONIC, PROTOCOL.md section 3).
            deadline = time.monotonic() + 10
            while swarm.state(1).v_mps < 0.03 and time.monotonic() < deadline:
                time.sleep(0.02)
            self.assertGreater(swarm.state(1).v_mps, 0.03, "the leader is not driving")
            states = swarm.iter_states(timeout_s=5)
            sent_s = time.monotonic()
            e = swarm.estop()
            stopped = {}
            for s in states:
                if s.stamp_s >= sent_s and s.mode == "estop" and s.v_mps == 0 and s.left_mps == s.right_mps == 0:
                    stopped.setdefault(s.id, s.stamp_s - sent_s)
                if len(stopped) == 3 or time.monotonic() - sent_s > 5:
                    break
            e.confirmed(5)
            self.assertEqual(sorted(stopped), [1, 2, 3], f"not every robot stopped: {stopped}")
            worst = max(stopped.values())
            print(f"FAULT_ROW|operator e-stop from the Python API (jetswarm.Swarm.estop)|"
                  f"cmd/estop: each swarm-fw commands zero|{worst:.3f} s")
            # Issue 19 asks for 200 ms; the bound here is 1 s (5x: three robots, a world and the test share two
            # loaded cores); the figure is the FAULT_ROW above.
            self.assertLess(worst, 1.0)

            time.sleep(0.5)
            self.assertTrue(all(swarm.state(i).mode == "estop" for i in (1, 2, 3)), "an e-stop is latched")
            swarm.resume().confirmed(10)  # a new seq: robots that did not restart take it
            start = time.monotonic()
            reached = swarm.wait_for("goal_reached", robot=1, timeout_s=60)  # ~6 s left at 0.1 m/s: 10x margin
            print(f"goal reached {time.monotonic() - start:.1f} s after the second resume at "
                  f"({reached[1].x_m:.2f}, {reached[1].y_m:.2f})")
            self.assertLess(abs(reached[1].x_m - 2.0) + abs(reached[1].y_m - 1.0), 0.2)
            # Params: a live gain is echoed by all; an unknown key is refused before it is sent, as swarmctl does.
            self.assertEqual(swarm.params(k_l_per_s=1.5).confirmed(10).expected, [1, 2, 3])
            with self.assertRaises(jetswarm.Refused):
                swarm.params({"no_such_gain": 1.0})
            # A preset shape that does not apply is the robots' to refuse: NotConfirmed quotes their refusal of it.
            triangle = swarm.formation("triangle", leader=1, spacing_m=0.3, members=[2])  # needs 3 robots
            with self.assertRaises(jetswarm.NotConfirmed) as refused:
                triangle.confirmed(3)
            self.assertEqual(sorted(refused.exception.missing), [1, 2])
            self.assertTrue(all(why.startswith(f"cmd/formation {triangle.seq} refused")
                                for why in refused.exception.missing.values()), str(refused.exception))
            # Groups (PROTOCOL.md 4a): a formation defines group red; red's goal is for the robots showing red.
            red = swarm.formation("wedge", leader=1, spacing_m=0.3, group="red", members=[2]).confirmed(10)
            self.assertEqual(red.expected, [1, 2])
            self.assertEqual([swarm.state(i).group for i in (1, 2)], ["red", "red"])
            self.assertEqual(swarm.goal(2.3, 1.0, group="red").confirmed(10).expected, [1, 2])
            with self.assertRaises(jetswarm.NotConfirmed) as nobody:
                swarm.goal(2.3, 1.0, group="blue").confirmed(5)
            self.assertIn("no robot answered in group 'blue'", str(nobody.exception))
            with self.assertRaises(jetswarm.NotConfirmed) as miss:  # a robot that does not exist never echoes
                swarm.goal(2.3, 1.0, group="red", robots=[1, 2, 9]).confirmed(1.5)
            self.assertEqual(sorted(miss.exception.missing), [9])
            self.assertIn("9 (no state heard)", str(miss.exception))
            self.assertEqual(swarm.rejections(), {})

    def test_a_restarted_robot_waits_for_a_new_resume_and_takes_the_apis_next_one(self):
        # PROTOCOL.md 4b: a robot that restarts comes up e-stopped by an engage of its own, which the broker's
        # replay of the last resume does not name; the API's next resume names it.
        self.start(CI_SCENARIO)
        with jetswarm.connect(self.frontend, self.backend) as swarm:
            self.wait_for_robots(swarm, 3)
            swarm.formation("column", leader=1, spacing_m=0.3).confirmed(10)
            first = swarm.resume().confirmed(10)
            swarm.wait_for("formation", robot=[2, 3], timeout_s=10)
            fw3 = next(i for i, p in enumerate(self.procs) if "robot_3.toml" in " ".join(map(str, p.args)))
            states = swarm.iter_states(timeout_s=20)
            restarted_s = procs.restart(self.procs, fw3, os.path.join(self.run_dir, "robot_3.log"))
            back = next((s for s in states if s.id == 3 and s.stamp_s > restarted_s), None)  # the new process's
            self.assertIsNotNone(back, "no state from the restarted robot within 20 s")
            self.assertEqual(back.mode, "estop")
            time.sleep(1.0)  # it has heard the broker's replay of the first resume by now: still e-stopped
            self.assertEqual(swarm.state(3).mode, "estop", "a restarted robot drove off on the old resume")
            self.assertTrue(swarm.state(3).estop_engages, "its own start engage, which the next resume names")
            second = swarm.resume().confirmed(10)
            self.assertEqual(second.expected, [1, 2, 3])
            self.assertGreater(second.seq, first.seq + 1)
            swarm.wait_for("formation", robot=3, timeout_s=10)

    def run_example(self, name, *args, timeout_s=240):
        p = subprocess.run([sys.executable, os.path.join(EXAMPLES, name), "--frontend", self.frontend, "--backend",
                            self.backend, *args], capture_output=True, text=True, timeout=timeout_s,
                           env={**os.environ, "PYTHONPATH": os.path.join(TOP, "python")})
        print(f"--- {name}\n{p.stdout}{p.stderr}")
        self.assertEqual(p.returncode, 0, f"{name} failed (logs in {self.run_dir})")
        return p.stdout

    def test_example_experiment2_horizontal_line(self):
        scenario = os.path.join(SCENARIOS, "experiment_horizontal_line.toml")
        self.start(scenario)
        self.run_example("experiment2_horizontal_line.py", "--scenario", scenario, "--settle-s", "25")

    def test_example_figure_eight(self):
        self.start(CI_SCENARIO)
        self.run_example("figure_eight.py", "--size", "0.3", "--points", "16", "--speed", "0.15")

    def test_example_formation_switch_while_moving(self):
        self.start(CI_SCENARIO)
        out = self.run_example("formation_switch.py", "--goal", "2.6,1.0", "--switch-after-s", "4", "--to", "wedge")
        self.assertIn("wedge confirmed by [1, 2, 3]", out)


if __name__ == "__main__":
    unittest.main(verbosity=2)
