#!/usr/bin/python3
"""Your own controller, without the C++ (ctest "python: external control's checks, transforms and steps"):

- the transforms: si_to_uni / uni_to_si are each other's inverse, match the formula on known values, numpy in numpy
  out and lists in lists out (numpy hidden), and refuse NaN, wrong shapes and a bad offset by name;
- set_velocities / step / external / get_poses refuse every wrong argument (type, NaN, infinity, lengths, repeated or
  out-of-range ids, the protocol's bounds) with Refused naming it, and nothing refused is sent;
- the delivery tracker: every robot a cmd/external names must echo it (no other), an e-stopped one is named so;
- what step() sends, read by an XSUB socket bound where the broker's frontend would be: one cmd/velocity per step with
  every entry, one non-zero source per Swarm (another Swarm: another), seq +1 per step, the monotonic stamp; and its
  pacing: a loop at 50 Hz takes 50 periods' time, a slow loop body counts overruns with its lateness.
The codec of the two messages against the C++ is test_codec.py's; the robots' behaviour test_system_external.py's.
Environment: PYTHONPATH = python/.
"""
import math
import os
import sys
import time
import unittest

import numpy as np
import zmq

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import jetswarm  # noqa: E402
from jetswarm import external as ex  # noqa: E402
from jetswarm import messages as m  # noqa: E402
from jetswarm import transforms as tr  # noqa: E402

NAN = float("nan")
INF = float("inf")


class HiddenNumpy:
    """Within it, jetswarm runs as where numpy is not installed."""

    def __enter__(self):
        self.saved = (tr._np, ex._np)
        tr._np = ex._np = None

    def __exit__(self, *exc):
        tr._np, ex._np = self.saved


class Transforms(unittest.TestCase):
    poses = np.array([[0.0, 1.0, -2.0], [0.0, 2.0, 0.5], [0.0, math.pi / 2, -2.5]])

    def test_si_to_uni_is_the_near_identity_map(self):
        dxi = np.array([[0.1, 0.0, 0.3], [0.0, 0.2, -0.1]])
        dxu = tr.si_to_uni(self.poses, dxi, offset_m=0.05)
        self.assertIsInstance(dxu, np.ndarray)
        self.assertEqual(dxu.shape, (2, 3))
        # heading 0, moving +x: straight ahead, no turn; heading pi/2, moving +y: the same
        np.testing.assert_allclose(dxu[:, 0], [0.1, 0.0], atol=1e-12)
        np.testing.assert_allclose(dxu[:, 1], [0.2, 0.0], atol=1e-12)
        th = -2.5
        np.testing.assert_allclose(dxu[:, 2], [math.cos(th) * 0.3 + math.sin(th) * -0.1,
                                               (-math.sin(th) * 0.3 + math.cos(th) * -0.1) / 0.05], atol=1e-12)
        # sideways at heading 0: a pure turn at vy / l
        np.testing.assert_allclose(tr.si_to_uni([[0.0], [0.0], [0.0]], [[0.0], [0.1]], 0.05), [[0.0], [2.0]])

    def test_uni_to_si_inverts_si_to_uni(self):
        rng = np.random.default_rng(3)
        poses = np.vstack([rng.uniform(-2, 2, (2, 20)), rng.uniform(-math.pi, math.pi, (1, 20))])
        dxi = rng.uniform(-0.5, 0.5, (2, 20))
        for offset in (0.01, 0.05, 0.3):
            back = tr.uni_to_si(poses, tr.si_to_uni(poses, dxi, offset), offset)
            np.testing.assert_allclose(back, dxi, atol=1e-12)

    def test_lists_in_lists_out_and_the_same_values_without_numpy(self):
        poses = self.poses.tolist()
        dxi = [[0.1, 0.0, 0.3], [0.0, 0.2, -0.1]]
        with_np = tr.si_to_uni(self.poses, np.array(dxi))
        self.assertIsInstance(tr.si_to_uni(poses, dxi), list)  # lists in: lists out, numpy or not
        with HiddenNumpy():
            plain = tr.si_to_uni(poses, dxi)
            self.assertIsInstance(plain, list)
            self.assertEqual(len(plain), 2)
            np.testing.assert_allclose(plain, with_np, atol=1e-15)
            np.testing.assert_allclose(tr.uni_to_si(poses, plain), dxi, atol=1e-12)

    def test_si_points_are_offset_ahead_of_the_axle(self):
        np.testing.assert_allclose(tr.si_points([[1.0], [2.0], [math.pi / 2]], 0.1), [[1.0], [2.1]], atol=1e-12)

    def test_bad_input_is_refused_by_name(self):
        good = [[0.0], [0.0], [0.0]]
        cases = [
            ("poses[2][0]", lambda: tr.si_to_uni([[0.0], [0.0], [NAN]], [[0.1], [0.0]])),
            ("dxi[1][0]", lambda: tr.si_to_uni(good, [[0.1], [INF]])),
            ("dxi[0][0]", lambda: tr.si_to_uni(good, [["fast"], [0.0]])),
            ("poses", lambda: tr.si_to_uni([[0.0], [0.0]], [[0.1], [0.0]])),
            ("dxu", lambda: tr.uni_to_si(good, [[0.1, 0.2], [0.0, 0.0]])),  # 2 columns, 1 pose
            ("dxi", lambda: tr.si_to_uni(good, 0.1)),
            ("offset_m", lambda: tr.si_to_uni(good, [[0.1], [0.0]], offset_m=0.0)),
            ("offset_m", lambda: tr.uni_to_si(good, [[0.1], [0.0]], offset_m=NAN)),
        ]
        for name, call in cases:
            with self.subTest(name), self.assertRaises(ValueError) as e:
                call()
            self.assertIn(f"'{name}'", str(e.exception))


class Bench:
    """An XSUB bound where the broker's frontend would be (the broker's is one too): what a Swarm publishes on
    cmd/velocity arrives here."""

    def __init__(self):
        self.ctx = zmq.Context()
        self.sub = self.ctx.socket(zmq.XSUB)
        self.sub.setsockopt(zmq.LINGER, 0)
        port = self.sub.bind_to_random_port("tcp://127.0.0.1")
        self.frontend = f"tcp://127.0.0.1:{port}"

    def swarm(self):
        return jetswarm.connect(self.frontend, "tcp://127.0.0.1:1")  # no backend: nothing heard

    def subscribe(self):
        """Subscribes to cmd/velocity, once the publisher is connected (an XSUB here does not send a subscription
        made earlier to a publisher that connects later)."""
        time.sleep(0.2)
        self.sub.send(b"\x01" + m.VELOCITY_TOPIC.encode())
        time.sleep(0.2)

    def steps(self, timeout_s=1.0):
        out = []
        while self.sub.poll(int(timeout_s * 1000)):
            topic, payload = self.sub.recv_multipart()
            out.append(m.decode(topic, payload))
            timeout_s = 0.2
        return out

    def close(self):
        self.ctx.destroy(linger=0)


class Checks(unittest.TestCase):
    def setUp(self):
        self.bench = Bench()
        self.addCleanup(self.bench.close)
        self.swarm = self.bench.swarm()
        self.addCleanup(self.swarm.close)

    def refused(self, call, what, name):
        with self.assertRaises(jetswarm.Refused) as e:
            call()
        message = str(e.exception)
        self.assertTrue(message.startswith(f"{what}: "), message)
        self.assertIn(f"'{name}'", message)
        return message

    def test_set_velocities_refuses_each_wrong_argument_by_name(self):
        s = self.swarm
        sv = s.set_velocities
        cases = [
            ("ids", lambda: sv(5, [0.1], [0.0])), ("ids", lambda: sv([], [], [])),
            ("ids[1]", lambda: sv([1, 1.5], [0.1, 0.1], [0.0, 0.0])),
            ("ids[1]", lambda: sv([1, 65536], [0.1, 0.1], [0.0, 0.0])),
            ("ids[0]", lambda: sv([-1], [0.1], [0.0])),
            ("ids[2]", lambda: sv([1, 2, 1], [0.1] * 3, [0.0] * 3)),  # repeated
            ("v", lambda: sv([1, 2], [0.1], [0.0, 0.0])),  # lengths
            ("w", lambda: sv([1, 2], [0.1, 0.1], [0.0, 0.0, 0.0])),
            ("v[0]", lambda: sv([1], [NAN], [0.0])), ("w[0]", lambda: sv([1], [0.1], [INF])),
            ("v[0]", lambda: sv([1], ["0.1"], [0.0])), ("v[0]", lambda: sv([1], [True], [0.0])),
            ("v[0]", lambda: sv([1], [10.5], [0.0])),  # the protocol's |v| <= 10 m/s
            ("w[0]", lambda: sv([1], [0.1], [-101.0])),  # |w| <= 100 rad/s
            ("vy[0]", lambda: sv([1], vx=[0.1], vy=[20.0])),  # a single integrator's vy is a speed: 10 m/s
            ("v", lambda: sv([1], 0.1, 0.0)),  # numbers, not one-per-robot sequences
            ("dxu", lambda: sv([1], [[0.1], [0.0], [0.0]])),  # 3 rows
            ("dxu[1][1]", lambda: sv([1, 2], np.array([[0.1, 0.1], [0.0, NAN]]))),
        ]
        for name, call in cases:
            with self.subTest(name):
                self.refused(call, "set_velocities", name)
        for call in (lambda: sv([1], [0.1], [0.0], vx=[0.1], vy=[0.0]), lambda: sv([1], vx=[0.1]),
                     lambda: sv([1])):
            with self.assertRaises(jetswarm.Refused):
                call()
        # numpy values and arrays are numbers like any other; w = 100 and |v| = 10 are in bounds
        sv(np.array([1, 2]), np.array([0.1, 10.0]), np.array([np.float32(0.5), 100.0]))

    def test_step_external_and_get_poses_refuse_bad_arguments_by_name(self):
        s = self.swarm
        s._external._socket()
        self.bench.subscribe()  # anything sent from here on arrives
        for rate in (0, -1, NAN, INF, 1001, "30"):
            with self.subTest(rate=rate):
                self.refused(lambda: s.step(rate), "step", "rate_hz")
        with self.assertRaises(jetswarm.Refused) as e:
            s.step()  # nothing set
        self.assertIn("set_velocities", str(e.exception))
        ext = s.external
        for name, call in [("robots", lambda: ext([])), ("robots[1]", lambda: ext([1, 1])),
                           ("robots", lambda: ext(3)), ("group", lambda: ext([1], group="a b")),
                           ("timeout_s", lambda: ext([1], timeout_s=0.01)),
                           ("timeout_s", lambda: ext([1], timeout_s=2.0)),
                           ("timeout_s", lambda: ext([1], timeout_s=NAN)),
                           ("si_offset_m", lambda: ext([1], si_offset_m=0.6)),
                           ("si_offset_m", lambda: ext([1], si_offset_m=0.005))]:
            with self.subTest(name):
                start = time.monotonic()
                self.refused(call, "external", name)
                self.assertLess(time.monotonic() - start, 0.5, "a refusal comes before any wait")
        with self.assertRaises(jetswarm.Refused) as e:  # well formed, but robot 1 was never heard
            ext([1])
        self.assertIn("unknown robot 1", str(e.exception))
        self.refused(lambda: s.get_poses([1, "2"]), "get_poses", "ids[1]")
        self.assertEqual(self.bench.steps(0.3), [], "something refused was sent")

    def test_get_poses_is_3xN_in_the_order_asked_with_nan_for_a_robot_not_seen(self):
        s = self.swarm
        frame = m.Poses(1, 10.0, (m.RobotPose(2, 1.0, 2.0, 0.5, 1.0, False),
                                  m.RobotPose(1, -1.0, 0.5, -3.0, 1.0, True)))
        with s._lock:
            s._poses = frame  # as the background thread stores a frame heard
        x = s.get_poses([1, 9, 2])
        self.assertIsInstance(x, np.ndarray)
        self.assertEqual(x.shape, (3, 3))
        np.testing.assert_allclose(x[:, 0], [-1.0, 0.5, -3.0])  # lost in this frame: its last pose
        self.assertTrue(np.isnan(x[:, 1]).all())  # 9: never seen
        np.testing.assert_allclose(x[:, 2], [1.0, 2.0, 0.5])
        np.testing.assert_allclose(s.get_poses(), [[-1.0, 1.0], [0.5, 2.0], [-3.0, 0.5]])  # by id, no external()
        with HiddenNumpy():
            plain = s.get_poses([2, 9])
            self.assertEqual(type(plain), list)
            self.assertEqual(plain[0][0], 1.0)
            self.assertTrue(math.isnan(plain[1][1]))
        self.assertEqual(s.get_poses([]).shape, (3, 0))

    def test_each_step_is_one_message_with_every_entry_seq_plus_one_and_one_source(self):
        s = self.swarm
        s._external._socket()  # connected before the steps (the slow joiner: external() does it too)
        self.bench.subscribe()
        s.set_velocities([3, 1, 2], [0.1, 0.2, -0.3], [0.0, 1.5, -2.0])
        before = time.monotonic()
        reports = [s.step(100) for _ in range(3)]
        s.set_velocities([1, 2], vx=np.array([0.05, 0.0]), vy=[0.0, -0.05])
        with self.assertRaises(jetswarm.Refused):  # refused: the step set before stays
            s.set_velocities([1, 2], [0.1, 0.1], [NAN, 0.0])
        reports.append(s.step(100))
        got = self.bench.steps()
        self.assertEqual(len(got), 4, got)
        source = got[0].source
        self.assertNotEqual(source, 0)
        self.assertEqual([g.source for g in got], [source] * 4)
        self.assertEqual([g.seq for g in got], [1, 2, 3, 4])
        self.assertEqual([r.seq for r in reports], [1, 2, 3, 4])
        self.assertEqual([g.stamp_s for g in got], [r.sent_s for r in reports])
        self.assertTrue(before <= got[0].stamp_s < got[1].stamp_s < got[3].stamp_s <= time.monotonic())
        self.assertEqual(got[0].kind, m.UNICYCLE)
        self.assertEqual([(e.id, e.a, e.b) for e in got[0].entries],
                         [(3, np.float32(0.1), 0.0), (1, np.float32(0.2), 1.5), (2, np.float32(-0.3), -2.0)])
        self.assertEqual(got[2].entries, got[0].entries)  # kept: each step resends the last set
        self.assertEqual(got[3].kind, m.SINGLE_INTEGRATOR)
        self.assertEqual([(e.id, e.a, e.b) for e in got[3].entries], [(1, np.float32(0.05), 0.0),
                                                                      (2, 0.0, np.float32(-0.05))])
        with self.bench.swarm() as other:  # another Swarm (another script): another source
            self.assertNotEqual(other._external.source, source)
            self.assertNotEqual(other._external.source, 0)

    def test_step_paces_the_loop_and_counts_overruns(self):
        s = self.swarm
        s.set_velocities([1], [0.0], [0.0])
        s.step(50)
        start = time.monotonic()
        for _ in range(25):
            s.step(50)
        elapsed = time.monotonic() - start
        # 25 periods of 20 ms: 0.5 s; a loaded machine sleeps late, never early
        self.assertGreaterEqual(elapsed, 0.5 - 1e-3)
        self.assertLess(elapsed, 0.5 + 0.25, "step() paced far slower than its rate")
        quiet = s.step_stats()
        self.assertEqual(quiet.steps, 26)
        late = []
        for _ in range(3):
            time.sleep(0.05)  # a loop body of 50 ms at 50 Hz: 30 ms late each time
            late.append(s.step(50))
        self.assertTrue(all(r.overrun and r.late_s >= 0.03 - 2e-3 for r in late), late)
        after = s.step_stats()
        self.assertEqual(after.steps, 29)
        self.assertGreaterEqual(after.overruns - quiet.overruns, 3)
        self.assertGreaterEqual(after.worst_late_s, max(r.late_s for r in late))
        t = time.monotonic()
        s.step(50)  # after an overrun the schedule restarts from it: the next on-time step returns a period later
        self.assertGreaterEqual(time.monotonic() - t, 0.015)
        self.assertEqual(s.step_stats().overruns, after.overruns)


def state(id_, mode="idle", external_seq=0, group="ext"):
    """A robot's State with what the delivery tracker reads; the rest at rest."""
    return m.State(id=id_, stamp_s=1.0, mode=mode, x_m=0.0, y_m=0.0, heading_rad=0.0, v_mps=0.0, w_radps=0.0,
                   left_mps=0.0, right_mps=0.0, pose_age_s=0.0, battery_v=NAN, last_error="", firmware_version="",
                   loop_period_mean_s=0.0, loop_period_max_s=0.0, loop_overruns=0, formation_seq=0, goal_seq=0,
                   path_seq=0, params_seq=0, estop_seq=0, deadlock_recoveries=0, group=group, in_group=True,
                   external_seq=external_seq)


class Delivery(unittest.TestCase):
    """cmd/external in the Python delivery tracker (swarm._Pending), as the C++ tracker counts a formation."""

    def test_every_robot_named_must_echo_and_an_estopped_one_is_named_so(self):
        from jetswarm.swarm import _Pending
        cmd = m.ExternalCmd([1, 2], "ext", seq=500)
        p = _Pending(cmd, list(cmd.members), 0.0, None)
        p.on_state(state(1, "external_waiting", 500))
        self.assertEqual(p.status, "pending")  # robot 2 has not echoed
        p.on_state(state(2, "estop", 0))
        self.assertEqual(p.missing({}), {2: "e-stopped: an external task is not entered while e-stopped (resume, "
                                            "then external())"})
        p.on_state(state(2, "external_waiting", 500))
        self.assertEqual(p.status, "confirmed")

    def test_discovery_expects_only_the_robots_it_names(self):
        from jetswarm.swarm import _Pending
        p = _Pending(m.ExternalCmd([1], "ext", seq=7), None, 0.0, discover_until_s=1.0)
        for s in (state(1), state(2, group="ext"), state(3, group="")):
            p.on_state(s)
        self.assertEqual(p.expected, {1})


if __name__ == "__main__":
    unittest.main(verbosity=2)
