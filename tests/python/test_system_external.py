#!/usr/bin/python3
"""Your own controller through the real processes (ctest label `system`): swarm-broker, `swarm-sim world` on
scenarios/python_external.toml (robots 1 and 2 face each other 1 m apart, robot 3 alone) and three swarm-fw on the
sim board, driven by the Python API's external(), set_velocities() and step() at 30 Hz.

One test, in four parts on the same processes (about 10 s):
(a) after external(), robot 3 commanded (v 0.1, w 0) reports mode external and that twist applied, and its true
    pose (sim/truth) advances at 0.1 m/s within 10 % (the world's nominal wheels, camera noise, the firmware's
    wheel-bias estimate);
(b) when the script stops stepping, robot 3's first state in external_waiting, at zero speed and zero wheel speeds,
    is stamped within 0.35 s of the last step sent (+0.1 s margin: bus delay and the robots' loops on two shared
    cores), and not before 0.25 s (the timeout is the cmd/external's 0.3 s, not less); both on the one host clock;
(c) robots 1 and 2 commanded head-on at full speed (0.5 m/s each) for 3 s: their true centres come within 0.5 m
    (they did drive at each other) and never closer than 0.14 m (two bodies of 0.07 m);
(d) a script floods cmd/velocity at 100 Hz; an e-stop stops every robot (mode estop, zero twist and wheels, by
    each robot's own stamps, within 1 s); an external() sent while e-stopped is not confirmed, each robot named
    "e-stopped"; after a resume every robot stays stopped while the flood goes on (the e-stop ended the external
    task, and the one sent while e-stopped is not entered: mode idle, zero speeds, true poses still); a new
    external() sets them driving.
And the two examples (python/examples/external_head_on.py, rendezvous.py) against a fresh system: no contact,
gathered.
Environment: JETSWARM_BUILD, PYTHONPATH = python/. FAULT_ROW lines (scripts/bench-faults) give the two stop times;
the speed and the closest distance are printed as MEASURED lines.
"""
import math
import os
import re
import subprocess
import sys
import tempfile
import threading
import time
import unittest

import zmq

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import procs  # noqa: E402

import jetswarm  # noqa: E402
from jetswarm import messages as m  # noqa: E402

TOP = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
BUILD = os.environ.get("JETSWARM_BUILD", os.path.join(TOP, "build"))
SCENARIO = os.path.join(TOP, "scenarios", "python_external.toml")
BODIES_M = 2 * 0.07
TIMEOUT_S = 0.3  # the cmd/external's command timeout (its default)
STOP_BOUND_S = 0.35  # issue 36: a command older than the timeout stops the robot within 0.35 s
MARGIN_S = 0.1  # bus delay, the robot's 50 Hz loop, two loaded cores


class Truth:
    """The world's true poses (topic sim/truth, a Poses payload), recorded in a thread: [(capture_s, {id: pose})]."""

    def __init__(self, backend: str):
        self.frames: list = []
        self._lock = threading.Lock()
        self._stop = False
        self._ctx = zmq.Context()
        self._sub = self._ctx.socket(zmq.SUB)
        self._sub.setsockopt(zmq.LINGER, 0)
        self._sub.connect(backend)
        self._sub.setsockopt(zmq.SUBSCRIBE, b"sim/truth")
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop:
            if self._sub.poll(50):
                _, payload = self._sub.recv_multipart()
                p = m.decode(m.POSES_TOPIC, payload)  # the same table as poses
                with self._lock:
                    self.frames.append((p.capture_time_s, p.by_id()))

    def between(self, t0: float, t1: float) -> list:
        with self._lock:
            return [(t, r) for t, r in self.frames if t0 <= t <= t1]

    def close(self):
        self._stop = True
        self._thread.join(timeout=2)
        self._ctx.destroy(linger=0)


class Flood:
    """A script stepping cmd/velocity at 100 Hz in a thread: every robot of ``ids`` at (v, w)."""

    def __init__(self, swarm, ids, v, w):
        self.swarm, self.ids, self.v, self.w = swarm, ids, v, w
        self.stop = False
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        self.swarm.set_velocities(self.ids, [self.v] * len(self.ids), [self.w] * len(self.ids))
        while not self.stop:
            self.swarm.step(100)

    def close(self):
        self.stop = True
        self.thread.join(timeout=2)


class ExternalSystem(unittest.TestCase):
    def setUp(self):
        self.run_dir = tempfile.mkdtemp(prefix="jetswarm-ext-")
        self.procs, self.frontend, self.backend = procs.start_system(BUILD, SCENARIO, self.run_dir)
        self.addCleanup(procs.stop_all, self.procs)
        self.truth = Truth(self.backend)
        self.addCleanup(self.truth.close)

    def wait_for_robots(self, swarm, n, timeout_s=20.0):
        deadline = time.monotonic() + timeout_s
        while len(swarm.states(max_age_s=1.0)) < n and time.monotonic() < deadline:
            time.sleep(0.1)
        self.assertEqual(sorted(swarm.states(max_age_s=1.0)), list(range(1, n + 1)),
                         f"not every robot's state within {timeout_s} s (logs in {self.run_dir})")

    def drive(self, swarm, ids, v, w, seconds, rate_hz=30.0):
        """Steps (ids, v, w) for `seconds`; returns (first step's sent_s, last step's sent_s)."""
        swarm.set_velocities(ids, v, w)
        first = last = None
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            r = swarm.step(rate_hz)
            first = first if first is not None else r.sent_s
            last = r.sent_s
        return first, last

    def test_follows_times_out_keeps_bodies_apart_and_the_estop_ends_it(self):
        with jetswarm.connect(self.frontend, self.backend) as swarm:
            self.wait_for_robots(swarm, 3)
            swarm.resume().confirmed(10)
            ext = swarm.external([1, 2, 3], group="ext").confirmed(10)
            self.assertEqual(ext.expected, [1, 2, 3])
            self.assertTrue(all(swarm.state(i).external_seq == ext.seq for i in (1, 2, 3)))
            self.part_a_and_b_follow_then_time_out(swarm)
            self.part_c_head_on(swarm)
            self.part_d_estop_over_a_flood(swarm)
            self.assertEqual(swarm.rejections(), {})

    def part_a_and_b_follow_then_time_out(self, swarm):
        states = swarm.iter_states(timeout_s=5)
        first, last = self.drive(swarm, [1, 2, 3], [0.0, 0.0, 0.1], [0.0, 0.0, 0.0], 2.5)
        waiting = None
        driving, coasting = [], []  # robot 3's states while stepped (after 1 s), and after the last step
        for s in states:
            if s.id != 3:
                continue
            if first + 1.0 <= s.stamp_s <= last:
                driving.append(s)
            if s.stamp_s > last and s.mode == "external_waiting":
                waiting = s
                break
            if s.stamp_s > last:
                coasting.append(s)
            if time.monotonic() > last + 3:
                break
        # (a) the twist applied, and the true motion
        self.assertGreater(len(driving), 10, "robot 3's states while driving")
        for s in driving:
            self.assertEqual(s.mode, "external", s)
            self.assertAlmostEqual(s.v_mps, 0.1, delta=1e-3)
            self.assertAlmostEqual(s.w_radps, 0.0, delta=1e-3)
            self.assertGreater(s.velocity_seq, 0)
            self.assertIsNotNone(s.command_age_s)
            self.assertLess(s.command_age_s, TIMEOUT_S)
        track = self.truth.between(first + 1.0, last)
        self.assertGreater(len(track), 10, "sim/truth frames while robot 3 drove")
        (t0, r0), (t1, r1) = track[0], track[-1]
        speed = math.hypot(r1[3].x_m - r0[3].x_m, r1[3].y_m - r0[3].y_m) / (t1 - t0)
        print(f"MEASURED external: robot 3 commanded 0.1 m/s: true speed {speed:.4f} m/s")
        self.assertAlmostEqual(speed, 0.1, delta=0.01)
        self.assertAlmostEqual(r1[3].y_m, 1.6, delta=0.02)  # straight on
        # (b) no step: stopped within the bound, not before the timeout
        self.assertIsNotNone(waiting, "robot 3 never reported external_waiting after the last step")
        after = waiting.stamp_s - last
        print(f"FAULT_ROW|a user's script stops stepping (real processes)|the robot's command timeout: external_waiting at "
              f"zero speed|{after:.3f} s")
        self.assertEqual((waiting.v_mps, waiting.w_radps, waiting.left_mps, waiting.right_mps), (0, 0, 0, 0))
        self.assertLessEqual(after, STOP_BOUND_S + MARGIN_S)
        self.assertGreaterEqual(after, TIMEOUT_S - 0.05)
        self.assertTrue(all(s.mode == "external" and s.v_mps > 0.09 for s in coasting), coasting)

    def part_c_head_on(self, swarm):
        first, last = self.drive(swarm, [1, 2], [0.5, 0.5], [0.0, 0.0], 3.0)
        frames = [(t, r) for t, r in self.truth.between(first, last + 0.5) if 1 in r and 2 in r]
        self.assertGreater(len(frames), 30, "sim/truth frames of the head-on run")
        gaps = [math.hypot(r[1].x_m - r[2].x_m, r[1].y_m - r[2].y_m) for _, r in frames]
        closest = min(gaps)
        print(f"MEASURED external: robots 1 and 2 head-on at 0.5 m/s: closest centres {closest:.3f} m (bodies 0.14 m)")
        self.assertLess(closest, 0.5, "they never drove at each other")
        self.assertGreaterEqual(closest, BODIES_M)
        time.sleep(TIMEOUT_S + 0.2)  # both external_waiting again

    def part_d_estop_over_a_flood(self, swarm):
        ids = [1, 2, 3]
        flood = Flood(swarm, ids, 0.15, 0.8)  # circles of about 0.19 m
        self.addCleanup(flood.close)
        swarm.wait_for("external", robot=ids, timeout_s=5)
        time.sleep(0.5)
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
        self.assertEqual(sorted(stopped), ids, f"not every robot stopped under the flood: {stopped}")
        worst = max(stopped.values())
        print(f"FAULT_ROW|e-stop over a 100 Hz cmd/velocity flood (real processes)|the latch: every robot estop at zero, "
              f"the external task ended|{worst:.3f} s")
        self.assertLess(worst, 1.0)
        # Never entered while e-stopped: not echoed, and NotConfirmed says why.
        refused = swarm.external(ids, group="ext")
        with self.assertRaises(jetswarm.NotConfirmed) as nope:
            refused.confirmed(1.5)
        self.assertEqual(sorted(nope.exception.missing), ids)
        self.assertTrue(all(why.startswith("e-stopped") for why in nope.exception.missing.values()), nope.exception)
        swarm.resume().confirmed(10)
        # Stopped still, the flood going on and that cmd/external republished and latched: it is not entered now.
        self.assert_stay_stopped(swarm, ids, 1.5)
        again = swarm.external(ids, group="ext").confirmed(10)  # the flood never stopped: they drive at once
        moving = swarm.wait_for("external", robot=ids, timeout_s=5)
        self.assertTrue(all(s.external_seq == again.seq for s in moving.values()))
        deadline = time.monotonic() + 3
        while min(swarm.state(i).v_mps for i in ids) < 0.1 and time.monotonic() < deadline:
            time.sleep(0.02)
        self.assertGreaterEqual(min(swarm.state(i).v_mps for i in ids), 0.1, "not driving after external() again")
        flood.close()

    def assert_stay_stopped(self, swarm, ids, seconds):
        """Every state of `ids` for `seconds` (the flood going on): not external, zero twist and wheels; true poses
        still."""
        start = time.monotonic()
        seen = set()
        for s in swarm.iter_states(timeout_s=2):
            if s.id in ids and s.stamp_s >= start:
                seen.add(s.id)
                self.assertNotIn(s.mode, ("external", "external_waiting", "estop"), s)
                self.assertEqual((s.v_mps, s.w_radps, s.left_mps, s.right_mps), (0, 0, 0, 0), s)
            if time.monotonic() - start > seconds:
                break
        self.assertEqual(sorted(seen), ids)
        track = self.truth.between(start + 0.2, time.monotonic())
        self.assertGreater(len(track), 10)
        for i in ids:
            moved = math.hypot(track[-1][1][i].x_m - track[0][1][i].x_m, track[-1][1][i].y_m - track[0][1][i].y_m)
            self.assertLess(moved, 0.005, f"robot {i} moved {moved:.3f} m after the resume without external()")


class Examples(unittest.TestCase):
    """python/examples/external_head_on.py and rendezvous.py against a fresh system, one after the other."""

    def run_example(self, name, *args):
        p = subprocess.run([sys.executable, os.path.join(TOP, "python", "examples", name), "--frontend", self.frontend,
                            "--backend", self.backend, *args], capture_output=True, text=True, timeout=90,
                           env={**os.environ, "PYTHONPATH": os.path.join(TOP, "python")})
        print(f"--- {name}\n{p.stdout}{p.stderr}")
        self.assertEqual(p.returncode, 0, f"{name} failed (logs in {self.run_dir})")
        return p.stdout

    def test_head_on_then_rendezvous(self):
        self.run_dir = tempfile.mkdtemp(prefix="jetswarm-ext-examples-")
        self.procs, self.frontend, self.backend = procs.start_system(BUILD, SCENARIO, self.run_dir)
        self.addCleanup(procs.stop_all, self.procs)
        out = self.run_example("external_head_on.py", "--robots", "1,2")
        closest = float(re.search(r"closest centres ([0-9.]+) m", out).group(1))
        self.assertGreaterEqual(closest, BODIES_M)
        self.assertLess(closest, 0.5)  # they were driven at each other
        self.assertIn("no contact", out)
        out = self.run_example("rendezvous.py", "--radius", "0.25", "--seconds", "30")
        self.assertIn("gathered", out)


if __name__ == "__main__":
    unittest.main(verbosity=2)
