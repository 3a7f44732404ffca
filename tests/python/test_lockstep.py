"""The lock-step simulator from Python (issue 36 item 4): jetswarm.simulate over `swarm-sim lockstep`, the same calls
as a live Swarm, deterministic for a seed; the examples run in it unchanged but for the connect line (--simulate)."""
import math
import os
import subprocess
import sys
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
TOP = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, os.path.join(TOP, "python"))

import jetswarm  # noqa: E402

BUILD = os.environ.get("JETSWARM_BUILD", os.path.join(TOP, "build"))
SWARM_SIM = os.path.join(BUILD, "sim", "swarm-sim")
SCENARIO = os.path.join(TOP, "scenarios", "python_external.toml")
os.environ["JETSWARM_SWARM_SIM"] = SWARM_SIM


def column(x, k):
    return [x[r][k] for r in range(3)]


class LockstepTest(unittest.TestCase):
    def test_a_commanded_twist_is_followed_and_the_timeout_stops_it(self):
        with jetswarm.simulate(SCENARIO, seed=2) as swarm:
            self.assertEqual(swarm.robots(), [1, 2, 3])
            swarm.external([3]).confirmed()
            start = column(swarm.get_truth([3]), 0)
            t0 = swarm.time_s
            for _ in range(60):  # 2 s at 30 Hz
                swarm.set_velocities([3], [0.1], [0.0])
                swarm.step(30)
            self.assertAlmostEqual(swarm.time_s - t0, 2.0, places=6)  # simulated time: exactly 60 periods
            moved = column(swarm.get_truth([3]), 0)[0] - start[0]
            self.assertAlmostEqual(moved, 0.2, delta=0.03)  # 0.1 m/s for 2 s less the ramp, +-10 % wheels
            self.assertEqual(swarm.state(3).mode, "external")
            last_step = swarm.time_s
            stopped_at = None
            while swarm.time_s - last_step < 1.0:
                swarm._advance(0.02, [])
                s = swarm.state(3)
                if stopped_at is None and s.mode == "external_waiting" and s.v_mps == 0.0:
                    stopped_at = swarm.time_s
            self.assertIsNotNone(stopped_at)
            self.assertLessEqual(stopped_at - last_step, 0.35 + 0.02)  # the 0.3 s timeout, one 20 ms advance late

    def test_head_on_at_full_speed_never_touch(self):
        with jetswarm.simulate(SCENARIO, seed=1) as swarm:
            swarm.external([1, 2]).confirmed()
            closest = math.inf
            for _ in range(150):  # 5 s at 0.5 m/s each toward the other: 5 m, from 1 m apart
                swarm.set_velocities([1, 2], [0.5, 0.5], [0.0, 0.0])
                swarm.step(30)
                x = swarm.get_truth([1, 2])
                closest = min(closest, math.hypot(x[0][1] - x[0][0], x[1][1] - x[1][0]))
            self.assertGreaterEqual(closest, 0.14)  # two 0.07 m bodies
            self.assertLess(closest, 0.5)  # they did come close

    def test_the_same_seed_gives_the_same_run_and_another_seed_another(self):
        def run(seed):
            with jetswarm.simulate(robots=4, seed=seed) as swarm:
                ids = swarm.robots()
                swarm.external(ids).confirmed()
                for _ in range(30):
                    swarm.set_velocities(ids, vx=[0.1] * 4, vy=[0.05] * 4)
                    swarm.step(30)
                return [list(r) for r in swarm.get_truth(ids)]

        self.assertEqual(run(5), run(5))
        self.assertNotEqual(run(5), run(6))

    def test_the_e_stop_wins_and_ends_the_task(self):
        with jetswarm.simulate(SCENARIO) as swarm:
            swarm.external([3]).confirmed()
            for _ in range(15):
                swarm.set_velocities([3], [0.2], [0.0])
                swarm.step(30)
            swarm.estop().confirmed()
            for _ in range(15):  # the script floods on
                swarm.set_velocities([3], [0.2], [0.0])
                swarm.step(30)
            self.assertEqual(swarm.state(3).mode, "estop")
            self.assertEqual(swarm.state(3).v_mps, 0.0)
            swarm.resume().confirmed()
            x = column(swarm.get_truth([3]), 0)[0]
            for _ in range(30):
                swarm.set_velocities([3], [0.2], [0.0])
                swarm.step(30)
            self.assertEqual(swarm.state(3).mode, "idle")  # the task ended at the engage: it stands
            self.assertAlmostEqual(column(swarm.get_truth([3]), 0)[0], x, delta=1e-3)

    def test_bad_calls_are_refused_before_anything_is_sent(self):
        with jetswarm.simulate(robots=2) as swarm:
            for bad in (lambda: swarm.set_velocities([1, 2], [0.1], [0.0, 0.0]),
                        lambda: swarm.set_velocities([1], [math.nan], [0.0]),
                        lambda: swarm.external([7]),
                        lambda: swarm.step(0)):
                with self.assertRaises(jetswarm.Refused):
                    bad()
        with self.assertRaises(jetswarm.Refused):
            jetswarm.simulate()

    def test_the_examples_run_in_it_unchanged_but_for_the_connect_line(self):
        env = dict(os.environ, PYTHONPATH=os.path.join(TOP, "python"))
        pursuit = os.path.join(TOP, "scenarios", "python_pursuit.toml")
        for example, scenario in (("external_head_on.py", SCENARIO), ("rendezvous.py", SCENARIO),
                                  ("cyclic_pursuit.py", pursuit), ("coverage.py", pursuit)):
            r = subprocess.run([sys.executable, os.path.join(TOP, "python", "examples", example),
                                "--simulate", scenario], capture_output=True, text=True, timeout=120, env=env)
            self.assertEqual(r.returncode, 0, f"{example}: {r.stdout}\n{r.stderr}")
            print(f"{example}: {r.stdout.strip()}")


if __name__ == "__main__":
    unittest.main()
