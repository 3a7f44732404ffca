#!/usr/bin/python3
"""The Python API's argument checks (python/jetswarm/checks.py; ctest "python: argument checks ...").

- the checks table is the C++ one: checks_table (tests/python/checks_table.cpp) prints checks::Limits, the
  protocol's bounds, the live-parameter table and the preset names, and each must equal the Python's;
- every public method refuses a wrong type, a non-finite number, an over-long string or a timeout that would never
  end with jetswarm.Refused naming the argument, at once, and nothing refused reaches the broker;
- NotConfirmed quotes only errors a robot reported after the command was issued (fake robots publish states
  through a real swarm-broker).

Environment: JETSWARM_BUILD = the build directory (swarm-broker, tests/python/checks_table); PYTHONPATH = python/.
"""
import json
import os
import subprocess
import sys
import threading
import time
import unittest
from dataclasses import fields

import flatbuffers
import zmq

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import procs  # noqa: E402

import jetswarm  # noqa: E402
from jetswarm import checks  # noqa: E402
from jetswarm.wire import Pose2 as WPose2, ProtocolVersion as WVersion, State as WState  # noqa: E402

TOP = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
BUILD = os.environ.get("JETSWARM_BUILD", os.path.join(TOP, "build"))
BROKER = os.path.join(BUILD, "broker", "swarm-broker")
CHECKS_TABLE = os.path.join(BUILD, "tests", "python", "checks_table")
NAN = float("nan")
INF = float("inf")
QUICK_S = 0.5  # "at once": a refusal comes before any wait (the shortest wait in the API is 1 s of discovery)


class Table(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        out = subprocess.run([CHECKS_TABLE], capture_output=True, text=True, timeout=10, check=True).stdout
        cls.cpp = json.loads(out)

    def test_limits_are_checks_limits(self):
        cpp = dict(self.cpp["limits"])
        del cpp["offset_d_m"]  # checks a preset's shape over the robots heard: the robots check that here
        self.assertEqual({f.name: getattr(checks.Limits(), f.name) for f in fields(checks.Limits)}, cpp)

    def test_live_params_are_the_models_live_keys(self):
        python = {k: {"unit": r.unit, "min": r.min, "min_open": r.min_open, "max": r.max}
                  for k, r in checks.LIVE_PARAMS.items()}
        self.assertEqual(python, self.cpp["live_params"])

    def test_presets_are_the_robots_presets(self):
        self.assertEqual(list(checks.PRESETS), self.cpp["presets"])

    def test_protocol_bounds_are_the_decoders(self):
        p = self.cpp["protocol"]
        self.assertEqual((checks.MAX_ROBOT_ID, checks.MAX_ROBOTS, checks.MAX_STRING_LENGTH,
                          checks.MAX_GROUP_NAME_LENGTH),
                         (p["max_robot_id"], p["max_robots"], p["max_string_length"], p["max_group_name_length"]))
        self.assertEqual(checks.MAX_PSI_RAD, p["max_psi_rad"])

    def test_external_bounds_are_the_decoders(self):
        # cmd/external's timeout and offset, and a cmd/velocity entry's values (Swarm.external, set_velocities)
        self.assertEqual({"min_command_timeout_s": checks.MIN_COMMAND_TIMEOUT_S,
                          "max_command_timeout_s": checks.MAX_COMMAND_TIMEOUT_S,
                          "min_si_offset_m": checks.MIN_SI_OFFSET_M, "max_si_offset_m": checks.MAX_SI_OFFSET_M,
                          "max_velocity_mps": checks.MAX_VELOCITY_MPS,
                          "max_turn_rate_radps": checks.MAX_TURN_RATE_RADPS}, self.cpp["external"])


class WithBroker(unittest.TestCase):
    """One swarm-broker for the class (nothing a test here sends is confirmed or latched on purpose)."""

    @classmethod
    def setUpClass(cls):
        cls.broker, cls.frontend, cls.backend = procs.start_broker(BROKER)

    @classmethod
    def tearDownClass(cls):
        procs.stop_all([cls.broker])

    def setUp(self):
        self.swarm = jetswarm.connect(self.frontend, self.backend)
        self.addCleanup(self.swarm.close)

    def assertRefusedNaming(self, call, what, argument):
        """call() raises Refused within QUICK_S, its message starting with `what:` and naming `argument`."""
        start = time.monotonic()
        with self.assertRaises(jetswarm.Refused) as e:
            call()
        elapsed = time.monotonic() - start
        message = str(e.exception)
        self.assertTrue(message.startswith(f"{what}: "), message)
        self.assertIn(f"'{argument}'", message)
        self.assertLess(elapsed, QUICK_S, message)
        return message


class WrongTypes(WithBroker):
    def test_goal_refuses_each_argument_of_the_wrong_type(self):
        s = self.swarm
        cases = [
            ("x_m", lambda: s.goal("1", 1.0)), ("x_m", lambda: s.goal(True, 1.0)), ("y_m", lambda: s.goal(1.0, None)),
            ("y_m", lambda: s.goal(1.0, 10**400)),  # float() of it overflows
            ("group", lambda: s.goal(1.0, 1.0, group="\ud800")),  # not encodable as UTF-8
            ("speed_mps", lambda: s.goal(1.0, 1.0, speed_mps="fast")), ("group", lambda: s.goal(1.0, 1.0, group=3)),
            ("robots", lambda: s.goal(1.0, 1.0, robots=5)), ("robots", lambda: s.goal(1.0, 1.0, robots="12")),
            ("robots[1]", lambda: s.goal(1.0, 1.0, robots=[1, 2.0])),
        ]
        for argument, call in cases:
            with self.subTest(argument):
                self.assertRefusedNaming(call, "goal", argument)
        message = self.assertRefusedNaming(lambda: s.goal(1.0, 1.0, speed_mps="fast"), "goal", "speed_mps")
        self.assertEqual(message, "goal: 'speed_mps' must be a finite number in (0, 1], got 'fast'")

    def test_path_refuses_each_argument_of_the_wrong_type(self):
        s = self.swarm
        cases = [
            ("points", lambda: s.path(5)), ("points", lambda: s.path("1,2")), ("points", lambda: s.path({1: 2})),
            ("points[0]", lambda: s.path([(1.0,)])), ("points[1]", lambda: s.path([(1.0, 2.0), (1.0, 2.0, 3.0)])),
            ("points[0]", lambda: s.path([1.0, 2.0])), ("points[0].x_m", lambda: s.path([("a", 1.0)])),
            ("points[0].y_m", lambda: s.path([(1.0, None)])),
            ("speed_mps", lambda: s.path([(1.0, 1.0)], speed_mps=[0.1])),
            ("group", lambda: s.path([(1.0, 1.0)], group=b"red")),
            ("robots", lambda: s.path([(1.0, 1.0)], robots={"a": 1})),
        ]
        for argument, call in cases:
            with self.subTest(argument):
                self.assertRefusedNaming(call, "path", argument)

    def test_params_refuses_each_argument_of_the_wrong_type(self):
        s = self.swarm
        cases = [
            ("values", lambda: s.params([("k_l_per_s", 1.0)])), ("key", lambda: s.params({3: 1.0})),
            ("k_l_per_s", lambda: s.params({"k_l_per_s": "1.5"})), ("k_l_per_s", lambda: s.params(k_l_per_s=None)),
            ("group", lambda: s.params(k_l_per_s=1.5, group=1.0)),
            ("robots", lambda: s.params(k_l_per_s=1.5, robots=3)),
        ]
        for argument, call in cases:
            with self.subTest(argument):
                self.assertRefusedNaming(call, "params", argument)

    def test_formation_refuses_each_argument_of_the_wrong_type(self):
        s = self.swarm
        spec = jetswarm.FollowerSpec(2, "lpsi", [1], [0.3])
        cases = [
            ("preset", lambda: s.formation(3)), ("leader", lambda: s.formation("wedge", leader="1")),
            ("leader", lambda: s.formation("wedge", leader=70000)),
            ("spacing_m", lambda: s.formation("wedge", spacing_m="0.3")),
            ("group", lambda: s.formation("wedge", group=None)),
            ("members", lambda: s.formation("wedge", members=2)),
            ("members[1]", lambda: s.formation("wedge", members=[2, "3"])),
            ("followers", lambda: s.formation(followers=spec)),
            ("followers[0]", lambda: s.formation(followers=[(2, "lpsi", [1], [0.3])])),
            ("followers[0].id", lambda: s.formation(followers=[jetswarm.FollowerSpec("2", "lpsi", [1], [0.3])])),
            ("robots", lambda: s.formation("wedge", robots=1)),
        ]
        for argument, call in cases:
            with self.subTest(argument):
                self.assertRefusedNaming(call, "formation", argument)

    def test_reads_and_waits_refuse_each_argument_of_the_wrong_type(self):
        s = self.swarm
        cases = [
            ("wait_for", "mode", lambda: s.wait_for(3)), ("wait_for", "mode", lambda: s.wait_for("flying")),
            ("wait_for", "robot", lambda: s.wait_for("goal_reached", robot="1")),
            ("wait_for", "robot", lambda: s.wait_for("goal_reached", robot=[])),
            ("wait_for", "timeout_s", lambda: s.wait_for("goal_reached", robot=1, timeout_s="5")),
            ("state", "robot", lambda: s.state("1")), ("states", "max_age_s", lambda: s.states(max_age_s="1")),
            ("robots", "max_age_s", lambda: s.robots(max_age_s=None)),
            ("iter_poses", "timeout_s", lambda: s.iter_poses(timeout_s="1")),
            ("iter_states", "timeout_s", lambda: s.iter_states(timeout_s=[1])),
            ("connect", "frontend", lambda: jetswarm.connect(5555, self.backend)),
            ("connect", "limits", lambda: jetswarm.connect(self.frontend, self.backend, limits={"max_speed_mps": 1})),
            ("connect", "limits.max_speed_mps",
             lambda: jetswarm.connect(self.frontend, self.backend, limits=jetswarm.Limits(max_speed_mps=NAN))),
        ]
        for what, argument, call in cases:
            with self.subTest(f"{what} {argument}"):
                self.assertRefusedNaming(call, what, argument)


class BadValues(WithBroker):
    def test_nan_in_a_follower_spec_is_refused(self):
        s = self.swarm
        ok = jetswarm.FollowerSpec(2, "lpsi", [1], [0.3])
        cases = [
            ("followers[0].l_m[0]", [jetswarm.FollowerSpec(2, "lpsi", [1], [NAN])]),
            ("followers[0].psi_rad", [jetswarm.FollowerSpec(2, "lpsi", [1], [0.3], psi_rad=NAN)]),
            ("followers[0].psi_rad", [jetswarm.FollowerSpec(2, "ll", [1, 3], [0.3, 0.3], psi_rad=NAN)]),
            ("followers[1].l_m[1]", [ok, jetswarm.FollowerSpec(3, "ll", [1, 2], [0.3, INF])]),
        ]
        for argument, followers in cases:
            with self.subTest(argument):
                self.assertRefusedNaming(lambda: s.formation(leader=1, followers=followers), "formation", argument)

    def test_a_follower_spec_of_the_wrong_shape_is_refused(self):
        s = self.swarm
        cases = [
            ("followers[0].law", jetswarm.FollowerSpec(2, "lp", [1], [0.3])),
            ("followers[0].leaders", jetswarm.FollowerSpec(2, "ll", [1], [0.3, 0.3])),
            ("followers[0].l_m", jetswarm.FollowerSpec(2, "lpsi", [1], [0.3, 0.3])),
            ("followers[0].l_m[0]", jetswarm.FollowerSpec(2, "lpsi", [1], [6.0])),  # beyond max_spacing_m
            ("followers[0].frame", jetswarm.FollowerSpec(2, "lpsi", [1], [0.3], frame="robot")),
            ("followers[0].side", jetswarm.FollowerSpec(2, "ll", [1, 3], [0.3, 0.3], side=0)),
        ]
        for argument, spec in cases:
            with self.subTest(argument):
                self.assertRefusedNaming(lambda: s.formation(leader=1, followers=[spec]), "formation", argument)

    def test_an_over_long_group_name_is_refused(self):
        s = self.swarm
        long_group = "g" * (checks.MAX_GROUP_NAME_LENGTH + 1)
        cases = [
            ("goal", lambda: s.goal(1.0, 1.0, group=long_group)),
            ("path", lambda: s.path([(1.0, 1.0)], group=long_group)),
            ("params", lambda: s.params(k_l_per_s=1.5, group=long_group)),
            ("formation", lambda: s.formation("wedge", group=long_group, members=[2])),
            ("goal", lambda: s.goal(1.0, 1.0, group="é" * 17)),  # 34 bytes in 17 characters
        ]
        for what, call in cases:
            with self.subTest(what):
                self.assertRefusedNaming(call, what, "group")

    def test_an_over_long_parameter_key_is_refused(self):
        key = "k" * (checks.MAX_STRING_LENGTH + 1)
        message = self.assertRefusedNaming(lambda: self.swarm.params({key: 1.0}), "params", "key")
        self.assertIn(f"{checks.MAX_STRING_LENGTH + 1} bytes long, at most {checks.MAX_STRING_LENGTH}", message)

    def test_an_over_long_preset_name_is_refused(self):
        preset = "w" * (checks.MAX_STRING_LENGTH + 1)
        self.assertRefusedNaming(lambda: self.swarm.formation(preset), "formation", "preset")

    def test_an_unknown_preset_is_refused(self):
        message = self.assertRefusedNaming(lambda: self.swarm.formation("vee"), "formation", "preset")
        self.assertIn("wedge", message)  # the known ones are listed

    def test_an_unknown_parameter_or_one_out_of_range_is_refused(self):
        s = self.swarm
        message = self.assertRefusedNaming(lambda: s.params({"no_such_gain": 1.0}), "params", "no_such_gain")
        self.assertIn("k_l_per_s", message)
        message = self.assertRefusedNaming(lambda: s.params(k_l_per_s=20.0), "params", "k_l_per_s")
        self.assertEqual(message, "params: 'k_l_per_s' must be a finite number in (0, 10] 1/s, got 20.0")
        self.assertRefusedNaming(lambda: s.params(ki_l_per_s2=NAN), "params", "ki_l_per_s2")

    def test_an_endless_points_iterator_is_refused_without_reading_it(self):
        def endless():
            while True:
                yield (1.0, 1.0)
        self.assertRefusedNaming(lambda: self.swarm.path(endless()), "path", "points")

    def test_a_refused_command_is_never_published(self):
        s = self.swarm
        for call in (lambda: s.goal(NAN, 1.0), lambda: s.path([(1.0, "x")]), lambda: s.params({"k" * 2000: 1.0}),
                     lambda: s.formation(leader=1, followers=[jetswarm.FollowerSpec(2, "lpsi", [1], [NAN])])):
            with self.assertRaises(jetswarm.Refused):
                call()
        time.sleep(0.2)  # the bus thread's next rounds: anything queued would go out now
        ctx = zmq.Context()
        try:
            sub = ctx.socket(zmq.SUB)
            sub.setsockopt(zmq.LINGER, 0)
            sub.connect(self.backend)
            for topic in ("cmd/goal", "cmd/path", "cmd/params", "cmd/formation"):  # a started broker serves an e-stop
                sub.setsockopt(zmq.SUBSCRIBE, topic.encode())
            # A latched command is replayed to a new subscriber at once; 0.5 s is ample on loopback.
            self.assertEqual(sub.poll(500), 0, "a refused command reached the broker")
        finally:
            ctx.destroy(linger=0)


class Timeouts(WithBroker):
    def test_wait_for_with_a_nan_timeout_is_refused_at_once(self):
        for robot in (1, None):  # None would first listen for 1 s to discover the robots
            with self.subTest(robot=robot):
                self.assertRefusedNaming(lambda: self.swarm.wait_for("goal_reached", robot=robot, timeout_s=NAN),
                                         "wait_for", "timeout_s")

    def test_wait_for_with_a_negative_or_infinite_timeout_is_refused_at_once(self):
        for t in (-1.0, INF):
            with self.subTest(timeout_s=t):
                self.assertRefusedNaming(lambda: self.swarm.wait_for("goal_reached", robot=1, timeout_s=t),
                                         "wait_for", "timeout_s")

    def test_iter_states_with_a_nan_timeout_is_refused_at_once(self):
        for t in (NAN, -1.0, INF):
            with self.subTest(timeout_s=t):
                self.assertRefusedNaming(lambda: self.swarm.iter_states(timeout_s=t), "iter_states", "timeout_s")

    def test_iter_poses_with_a_nan_timeout_is_refused_at_once(self):
        self.assertRefusedNaming(lambda: self.swarm.iter_poses(timeout_s=NAN), "iter_poses", "timeout_s")

    def test_a_nan_max_age_is_refused(self):
        self.assertRefusedNaming(lambda: self.swarm.states(max_age_s=NAN), "states", "max_age_s")
        self.assertRefusedNaming(lambda: self.swarm.robots(max_age_s=NAN), "robots", "max_age_s")


def state_payload(id_, last_error):
    """A robot's state/<id>/ as swarm-fw writes it: idle, echoing no command, with `last_error`."""
    b = flatbuffers.Builder(128)
    err = b.CreateString(last_error)
    WState.Start(b)
    WState.AddProtocol(b, WVersion.CreateProtocolVersion(b, jetswarm.PROTOCOL_MAJOR, jetswarm.PROTOCOL_MINOR))
    WState.AddId(b, id_)
    WState.AddStampS(b, time.monotonic())
    WState.AddPose(b, WPose2.CreatePose2(b, 1.0, 1.0, 0.0))
    WState.AddLastError(b, err)
    WState.AddInGroup(b, True)
    b.Finish(WState.End(b))
    return bytes(b.Output())


class FakeRobots:
    """Robots that publish a state every 20 ms through the broker and never echo a command; errors[id] is each
    one's last_error, changed by the test while they run."""

    def __init__(self, frontend, errors):
        self.errors = dict(errors)
        self._ctx = zmq.Context()
        self._pub = self._ctx.socket(zmq.PUB)
        self._pub.setsockopt(zmq.LINGER, 0)
        self._pub.connect(frontend)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop.is_set():
            for id_, error in list(self.errors.items()):
                self._pub.send_multipart([f"state/{id_}/".encode(), state_payload(id_, error)])
            self._stop.wait(0.02)

    def close(self):
        self._stop.set()
        self._thread.join(timeout=5)
        self._ctx.destroy(linger=0)


class NotConfirmedErrors(WithBroker):
    OLD_REFUSAL = "cmd/params 5 refused: unknown parameter 'x' (known: k_l_per_s)"

    def start_robots(self, errors):
        robots = FakeRobots(self.frontend, errors)
        self.addCleanup(robots.close)
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline and len(self.swarm.states()) < len(errors):
            time.sleep(0.02)
        self.assertEqual(sorted(self.swarm.states()), sorted(errors), "the fake robots' states within 5 s")
        return robots

    def test_not_confirmed_does_not_quote_an_error_from_before_the_command(self):
        # Robot 1's error was in the first state heard from it; robot 2's came later, before the command.
        robots = self.start_robots({1: self.OLD_REFUSAL, 2: ""})
        robots.errors[2] = "i2c: write to 0x60 failed"
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline and not self.swarm.state(2).last_error:
            time.sleep(0.02)
        cmd = self.swarm.goal(1.0, 1.0, robots=[1, 2])
        with self.assertRaises(jetswarm.NotConfirmed) as e:
            cmd.confirmed(0.3)
        self.assertEqual(e.exception.missing, {
            1: "did not echo (its last error is another command's refusal)",  # issue 34: never quoted
            2: "did not echo (its last error is older than this command: i2c: write to 0x60 failed)",
        })

    def test_not_confirmed_quotes_an_error_reported_after_the_command(self):
        robots = self.start_robots({3: "", 4: self.OLD_REFUSAL})
        cmd = self.swarm.goal(1.0, 1.0, robots=[3, 4])
        robots.errors[3] = "i2c: write to 0x60 failed"
        robots.errors[4] = f"cmd/goal {cmd.seq} refused: test; {self.OLD_REFUSAL}"  # a new part beside the old one
        with self.assertRaises(jetswarm.NotConfirmed) as e:
            cmd.confirmed(1.0)
        self.assertEqual(e.exception.missing, {3: "i2c: write to 0x60 failed", 4: f"cmd/goal {cmd.seq} refused: test"})
        self.assertIn("3 (i2c: write to 0x60 failed)", str(e.exception))

    def test_not_confirmed_does_not_quote_a_refusal_of_an_earlier_command_heard_after_it(self):
        robots = self.start_robots({5: ""})
        cmd = self.swarm.params(k_l_per_s=1.5, robots=[5])
        robots.errors[5] = f"cmd/params {cmd.seq - 1} refused: k_l_per_s = 20 not in (0, 10] 1/s"
        time.sleep(0.2)  # heard after the command, but it names the one before
        with self.assertRaises(jetswarm.NotConfirmed) as e:
            cmd.confirmed(0.3)
        self.assertEqual(e.exception.missing[5], "did not echo (its last error is another command's refusal)")

    def test_confirmed_with_a_nan_timeout_is_refused_at_once(self):
        cmd = self.swarm.goal(1.0, 1.0, robots=[9])
        for t in (NAN, -1.0, INF):
            with self.subTest(timeout_s=t):
                self.assertRefusedNaming(lambda: cmd.confirmed(t), "confirmed", "timeout_s")



class Issue34Mistakes(WithBroker):
    """A mistyped endpoint, preset, parameter or mode is refused at once; a wrong broker address says so."""

    def test_a_malformed_endpoint_is_refused_at_once_naming_the_form(self):
        for frontend, backend in (("localhost:5555", "tcp://127.0.0.1:5556"), ("tcp://127.0.0.1:5555", "tcp://127.0.0.1"),
                                  ("tcp://127.0.0.1:5555,pc2:5555", "tcp://127.0.0.1:5556")):
            with self.subTest(frontend=frontend, backend=backend):
                start = time.monotonic()
                with self.assertRaises(jetswarm.Refused) as e:
                    jetswarm.connect(frontend, backend)
                self.assertLess(time.monotonic() - start, QUICK_S)
                self.assertIn("expected tcp://HOST:PORT", str(e.exception))

    def test_a_mistyped_preset_parameter_or_mode_is_refused_at_once(self):
        s = self.swarm
        self.assertIn("triangle", self.assertRefusedNaming(lambda: s.formation("triangel"), "formation", "preset"))
        self.assertIn("k_l_per_s", self.assertRefusedNaming(lambda: s.params(k_l=1.5), "params", "k_l"))
        self.assertIn("goal_reached", self.assertRefusedNaming(lambda: s.wait_for("goal-reached"), "wait_for", "mode"))

    def test_a_wrong_broker_address_says_no_robot_state_was_heard_from_it(self):
        nowhere = "tcp://127.0.0.1:9"  # nothing listens there: a typo in the backend's address
        with jetswarm.connect("tcp://127.0.0.1:8", nowhere) as swarm:
            with self.assertRaises(jetswarm.NotConfirmed) as e:
                swarm.goal(1.0, 1.0).confirmed(timeout_s=3)
        self.assertIn(f"no robot state heard from {nowhere}", str(e.exception))
        self.assertIn("is the broker address right", str(e.exception))
        self.assertNotIn("group ''", str(e.exception))

if __name__ == "__main__":
    unittest.main(verbosity=2)
