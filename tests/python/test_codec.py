#!/usr/bin/python3
"""The Python API's encoding against the C++ side (ctest "python: ..."; pytest, /usr/bin/python3).

- round trips of every command through encode/decode, and the decoder's refusals;
- the mode names agree with the C++ (bus::to_string(Mode)); the operator bounds: test_checks.py;
- through a real swarm-broker: every command the Python encodes is latched and replayed by the broker, which
  caches only what the C++ decoder (bus::decode_message) accepts, and an invalid one is not; the C++
  bus_interop_peer's poses decode, and it receives a goal the Python API sends;
- 3.3: the C++ decodes the API's cmd/external and its steps (whole, and one robot's entry in place:
  bus::find_velocity), and the C++'s cmd/external, cmd/velocity and states with external_seq, velocity_seq and
  command_age_s decode in Python; both sides refuse the same malformed ones (the decoder cases here);
- several cameras: the C++ peer's two cameras give one pose per robot and one entry per obstacle (the fusion rule
  itself against the C++: test_fusion.py);
- CURVE: with the broker's and a listed client's keys the latched e-stop arrives; without them nothing does.

Environment: JETSWARM_BUILD = the build directory (swarm-broker, bus_interop_peer); PYTHONPATH = python/.
"""
import math
import os
import re
import subprocess
import sys
import tempfile
import time
import unittest

import flatbuffers
import zmq

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import procs  # noqa: E402

import jetswarm  # noqa: E402
from jetswarm import messages as m  # noqa: E402
from jetswarm.wire import GoalCmd as WGoal, ProtocolVersion as WVersion  # noqa: E402

TOP = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
BUILD = os.environ.get("JETSWARM_BUILD", os.path.join(TOP, "build"))
BROKER = os.path.join(BUILD, "broker", "swarm-broker")
PEER = os.path.join(BUILD, "tests", "bus", "bus_interop_peer")

COMMANDS = [
    m.FormationCmd(leader_id=1, preset="wedge", spacing_m=0.3, group="red", members=[2, 3], seq=5),
    m.FormationCmd(leader_id=4, preset="column", spacing_m=0.25, seq=6),
    m.FormationCmd(leader_id=1, followers=[m.FollowerSpec(2, "lpsi", [1], [0.3], 2.0, "world"),
                                           m.FollowerSpec(3, "ll", [1, 2], [0.3, 0.4], side=-1)], seq=3),
    m.GoalCmd(1.0, 2.0, 0.1, "red", 7),
    m.PathCmd([(1.0, 2.0), (3.0, -4.5)], 0.2, "", 8),
    m.ParamsCmd({"tracking.k1": 1.5, "k_l_per_s": 2.0}, "blue_1", 9),
    m.EstopCmd([], [5, 0xFFFFFFFFFFFFFFFF], 10),
    m.EstopCmd([0x1234567890ABCDEF], [], 11),
    m.ExternalCmd([3, 1, 2], "ext", 0.25, 0.125, 12),
    m.ExternalCmd([7], "", seq=13),  # the default group, the default timeout and offset
]
# Never latched (a step is worthless once the next exists): round trips here, to the C++ through the broker below.
# Values a float holds exactly (the entries are 32-bit floats on the wire).
VELOCITY_STEPS = [
    m.VelocityCmd(0xFFFFFFFFFFFFFFFF, 1, 123.5, m.UNICYCLE, [m.VelocityEntry(1, 0.5, -2.25),
                                                              m.VelocityEntry(65535, -10.0, 100.0)]),
    m.VelocityCmd(7, 2**64 - 1, 0.0, m.SINGLE_INTEGRATOR, [m.VelocityEntry(0, 0.125, -10.0)]),
    m.VelocityCmd(9, 3, 1.0, m.UNICYCLE, []),
]


def read(path):
    with open(os.path.join(TOP, path)) as f:
        return f.read()


def goal_with_version(major, speed_mps=0.1):
    b = flatbuffers.Builder(64)
    WGoal.Start(b)
    WGoal.AddProtocol(b, WVersion.CreateProtocolVersion(b, major, 0))
    WGoal.AddSeq(b, 1)
    WGoal.AddSpeedMps(b, speed_mps)
    b.Finish(WGoal.End(b))
    return bytes(b.Output())


class Codec(unittest.TestCase):
    def test_every_command_round_trips(self):
        for cmd in COMMANDS:
            topic, payload = m.encode(cmd)
            self.assertEqual(topic, cmd.topic.encode())
            self.assertEqual(m.decode(topic, payload), cmd)

    def test_every_velocity_step_round_trips(self):
        for cmd in VELOCITY_STEPS:
            topic, payload = m.encode(cmd)
            self.assertEqual(topic, b"cmd/velocity")
            self.assertEqual(m.decode(topic, payload), cmd)

    def test_external_and_velocity_are_refused_as_the_cpp_decoder_refuses_them(self):
        entry = m.VelocityEntry
        cases = [
            (m.ExternalCmd([], "ext"), "members: an external task needs at least one member"),
            (m.ExternalCmd([1, 2, 1], "ext"), "members[2]: duplicate id 1"),
            (m.ExternalCmd([1], "ext", command_timeout_s=0.04), "command_timeout_s"),
            (m.ExternalCmd([1], "ext", command_timeout_s=float("nan")), "not_finite"),
            (m.ExternalCmd([1], "ext", si_offset_m=0.51), "si_offset_m"),
            (m.ExternalCmd([1], "a b"), "group"),
            (m.VelocityCmd(0, 1, 1.0, m.UNICYCLE, [entry(1, 0.1, 0.0)]), "source: 0"),
            (m.VelocityCmd(1, 1, -1.0, m.UNICYCLE, []), "stamp_s"),
            (m.VelocityCmd(1, 1, 1.0, m.UNICYCLE, [entry(1, 0.1, 0.0), entry(1, 0.2, 0.0)]), "entries[1]: duplicate"),
            (m.VelocityCmd(1, 1, 1.0, m.UNICYCLE, [entry(1, 10.5, 0.0)]), "entries[0].a"),
            (m.VelocityCmd(1, 1, 1.0, m.UNICYCLE, [entry(1, 0.0, -101.0)]), "entries[0].b"),
            (m.VelocityCmd(1, 1, 1.0, m.SINGLE_INTEGRATOR, [entry(1, 0.0, 50.0)]), "entries[0].b"),  # a speed: 10
            (m.VelocityCmd(1, 1, 1.0, m.UNICYCLE, [entry(1, float("inf"), 0.0)]), "not_finite"),
        ]
        for cmd, why in cases:
            with self.subTest(why), self.assertRaises(m.DecodeError) as e:
                m.decode(*m.encode(cmd))
            self.assertIn(why, str(e.exception))
        from jetswarm.wire import VelocityCmd as WVelocity
        b = flatbuffers.Builder(64)
        WVelocity.Start(b)
        WVelocity.AddProtocol(b, WVersion.CreateProtocolVersion(b, 3, 3))
        WVelocity.AddSource(b, 1)
        WVelocity.AddKind(b, 2)  # no such kind
        b.Finish(WVelocity.End(b))
        with self.assertRaises(m.DecodeError) as e:
            m.decode("cmd/velocity", bytes(b.Output()))
        self.assertIn("kind: unknown enum value 2", str(e.exception))

    def test_external_writes_its_timeout_and_offset_even_at_their_defaults(self):
        from jetswarm.wire import ExternalCmd as WExternal
        t = WExternal.ExternalCmd.GetRootAs(m.encode(m.ExternalCmd([1]))[1], 0)
        self.assertNotEqual(t._tab.Offset(12), 0, "command_timeout_s not written")
        self.assertNotEqual(t._tab.Offset(14), 0, "si_offset_m not written")

    def test_protocol_is_3_3_as_the_cpp(self):
        hpp = read("shared/bus/include/jetswarm/bus/messages.hpp")
        self.assertEqual((m.PROTOCOL_MAJOR, m.PROTOCOL_MINOR),
                         tuple(int(re.search(rf"kProtocol{k} = (\d+);", hpp).group(1)) for k in ("Major", "Minor")))
        self.assertEqual((m.PROTOCOL_MAJOR, m.PROTOCOL_MINOR), (3, 3))

    def test_estop_writes_engaged_even_when_true(self):
        # A reader that sees no field takes the default (true), but the C++ encoder always writes it.
        from jetswarm.wire import EstopCmd as WEstop
        _, payload = m.encode(m.EstopCmd([7], [], 1))
        t = WEstop.EstopCmd.GetRootAs(payload, 0)
        self.assertNotEqual(t._tab.Offset(8), 0, "engaged not written")

    def test_decoder_refuses_what_receivers_must(self):
        cases = [
            ("cmd/goal", goal_with_version(4), "wrong_major_version"),
            ("cmd/goal", b"\x01\x02", "corrupt"),
            ("cmd/nothing", goal_with_version(2), "unknown_topic"),
            ("state/07/", b"", "unknown_topic"),
        ]
        for topic, payload, reason in cases:
            with self.assertRaises(m.DecodeError, msg=topic) as e:
                m.decode(topic, payload)
            self.assertEqual(e.exception.reason, reason)
        # a 1.x command still decodes, as the default group's
        self.assertEqual(m.decode("cmd/goal", goal_with_version(1)).group, "")

    def test_group_names_follow_the_protocol(self):
        self.assertIsNone(m.refuse_group_name(""))
        self.assertIsNone(m.refuse_group_name("red_1-a"))
        self.assertIsNotNone(m.refuse_group_name("red team"))
        self.assertIsNotNone(m.refuse_group_name("x" * 33))

    def test_mode_names_agree_with_the_cpp(self):
        codec = read("shared/bus/codec.cpp")
        cpp = dict(re.findall(r'case Mode::(\w+): return "(\w+)";', codec))
        self.assertEqual(sorted(cpp.values()), sorted(m.MODES.values()))
        self.assertTrue(all(k == v for k, v in cpp.items()))


class ThroughTheBroker(unittest.TestCase):
    def setUp(self):
        self.procs = []
        self.ctx = zmq.Context()
        broker, self.frontend, self.backend = procs.start_broker(BROKER)
        self.procs.append(broker)

    def tearDown(self):
        procs.stop_all(self.procs)
        self.ctx.destroy(linger=0)

    def latched_estop(self) -> m.EstopCmd:
        """The broker's latched e-stop word, as a new subscriber gets it."""
        sub = self.ctx.socket(zmq.SUB)
        sub.setsockopt(zmq.LINGER, 0)
        sub.connect(self.backend)
        sub.setsockopt(zmq.SUBSCRIBE, m.ESTOP_TOPIC.encode())
        try:
            if not sub.poll(2000):
                self.fail("no latched e-stop word within 2 s")
            topic, payload = sub.recv_multipart()
            return m.decode(topic.decode(), payload)
        finally:
            sub.close()

    def test_an_estop_with_no_robot_heard_is_published_at_once_and_latched_by_the_broker(self):
        # issue 30 item 3: estop() with no robot heard ended as no_robots and was never published, so the broker's
        # latched e-stop did not change (robots rebooting would come up to a word without this engage).
        with jetswarm.connect(self.frontend, self.backend) as swarm:
            swarm._discovered()  # its discovery is over: nothing heard
            sent = swarm.estop()
            engage = sent._p.cmd.engages[0]
            deadline = time.monotonic() + 5
            while engage not in self.latched_estop().engages:
                self.assertLess(time.monotonic(), deadline, "the e-stop never reached the broker")
                time.sleep(0.05)
            self.assertEqual(sent.status, "no_robots")  # reported: nobody answered
            with self.assertRaises(jetswarm.NotConfirmed):
                sent.confirmed(0.5)
            # A resume names what is in force (the broker's power-up engage and this one), and is latched too.
            swarm.resume()
            deadline = time.monotonic() + 5
            while self.latched_estop().engaged:
                self.assertLess(time.monotonic(), deadline, "the resume never released the broker's word")
                time.sleep(0.05)

    def publish_until_latched(self, topic, payload, want_seq, timeout_s=5.0):
        """Publishes [topic, payload]; then a new subscriber gets the broker's latched copies: want_seq when
        it is among them, else the newest one's seq."""
        pub = self.ctx.socket(zmq.PUB)
        pub.setsockopt(zmq.LINGER, 0)
        pub.connect(self.frontend)
        got = None
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and got != want_seq:
            pub.send_multipart([topic, payload])
            time.sleep(0.05)
            sub = self.ctx.socket(zmq.SUB)
            sub.setsockopt(zmq.LINGER, 0)
            sub.connect(self.backend)
            sub.setsockopt(zmq.SUBSCRIBE, topic)
            # The broker latches per (topic, group) and replays every group's, oldest first: the one
            # asked for may come after others of the topic.
            seqs = []
            wait_ms = 500
            while sub.poll(wait_ms):
                t, p = sub.recv_multipart()
                seqs.append(m.decode(t, p).seq)
                wait_ms = 100
            if seqs:
                got = want_seq if want_seq in seqs else seqs[-1]
            sub.close()
        pub.close()
        return got

    def test_broker_latches_every_command_the_python_encodes(self):
        # The broker caches only what the C++ bus::decode_message accepts: a replay is the C++'s acceptance.
        for cmd in COMMANDS:
            cmd = m.decode(*m.encode(cmd))  # a copy
            cmd.seq = int(time.time() * 1000)
            topic, payload = m.encode(cmd)
            self.assertEqual(self.publish_until_latched(topic, payload, cmd.seq), cmd.seq, f"{cmd} not latched")

    def test_broker_does_not_latch_a_goal_the_cpp_refuses(self):
        good = m.GoalCmd(1.0, 1.0, 0.1, "", 100)
        self.assertEqual(self.publish_until_latched(*m.encode(good), 100), 100)
        bad = m.GoalCmd(1.0, 1.0, 0.0, "", 200)  # speed_mps must be in (0, 10]: the Python API refuses it too
        self.assertEqual(self.publish_until_latched(*m.encode(bad), 200, timeout_s=1.5), 100)

    def test_cpp_poses_decode_and_cpp_takes_the_apis_goal(self):
        self.procs.append(subprocess.Popen([PEER, "publish-poses", self.frontend, "20"]))
        with jetswarm.connect(self.frontend, self.backend) as swarm:
            frame = next(swarm.iter_poses(timeout_s=10), None)
            self.assertIsNotNone(frame, "no poses from the C++ publisher within 10 s")
            r = frame.by_id()
            self.assertEqual((r[1].x_m, r[1].y_m, r[1].lost), (0.5, 1.25, False))
            self.assertTrue(math.isclose(r[1].heading_rad, 0.3) and math.isclose(r[1].quality, 0.9))
            self.assertEqual((r[2].x_m, r[2].lost), (-2.0, True))
            self.assertTrue(math.isclose(r[2].heading_rad, -3.0))
            self.assertEqual(frame.capture_time_s, 100.5)
            self.assertEqual(swarm.rejections(), {})
            # The API sends a goal (no robot confirms: robots=[] is not given, so it is discovered; the C++
            # subscriber is the check here).
            cmd = swarm.goal(2.4, 3.4, speed_mps=0.1)
            expect = subprocess.Popen([PEER, "expect-goal", self.backend, str(cmd.seq), "10"], stdout=subprocess.PIPE,
                                      text=True)
            self.procs.append(expect)
            out = expect.communicate(timeout=15)[0]
            self.assertEqual(expect.returncode, 0, out)
            self.assertTrue(out.startswith(f"goal {cmd.seq} 2.4 3.4 0.1"), out)
            with self.assertRaises(jetswarm.NotConfirmed) as e:  # no robot in the default group answers
                cmd.confirmed(timeout_s=5)
            self.assertIn(f"no robot state heard from {self.backend}", str(e.exception))  # no robot at all

    def test_cpp_decodes_the_apis_external_and_its_velocity_steps(self):
        # cmd/external as the Python encodes it, decoded by the C++ (bus::decode<ExternalCmd>).
        cmd = m.ExternalCmd([2, 5], "ext", 0.25, 0.125, int(time.time() * 1000))
        expect = subprocess.Popen([PEER, "expect-external", self.backend, str(cmd.seq), "10"], stdout=subprocess.PIPE,
                                  text=True)
        self.procs.append(expect)
        pub = self.ctx.socket(zmq.PUB)
        pub.setsockopt(zmq.LINGER, 0)
        pub.connect(self.frontend)
        deadline = time.monotonic() + 12
        while expect.poll() is None and time.monotonic() < deadline:
            pub.send_multipart(list(m.encode(cmd)))  # latched: reaches it however late it subscribes
            time.sleep(0.05)
        pub.close()
        out = expect.communicate(timeout=5)[0]
        self.assertEqual(expect.returncode, 0, out)
        self.assertEqual(out.strip(), f"external {cmd.seq} 'ext' members 2 5 timeout 0.25 offset 0.125")
        # The API's own steps (set_velocities + step), decoded whole by the C++ and robot 5's entry read in place.
        with jetswarm.connect(self.frontend, self.backend) as swarm:
            expect = subprocess.Popen([PEER, "expect-velocity", self.backend, "5", "10"], stdout=subprocess.PIPE,
                                      text=True)
            self.procs.append(expect)
            swarm.set_velocities([2, 5], vx=[0.5, -0.25], vy=[0.125, 4.0])
            deadline = time.monotonic() + 12
            while expect.poll() is None and time.monotonic() < deadline:
                swarm.step(50)  # never latched: steps until the C++ subscriber is up and has one
            out = expect.communicate(timeout=5)[0]
            self.assertEqual(expect.returncode, 0, out)
            source = swarm._external.source
            got = re.fullmatch(r"velocity source (\d+) seq (\d+) stamp (\S+) kind 1 entries 2:0.5:0.125 5:-0.25:4 "
                               r"\| find 5 -0.25:4\n", out)
            self.assertIsNotNone(got, out)
            self.assertEqual(int(got.group(1)), source)
            self.assertTrue(1 <= int(got.group(2)) <= swarm.step_stats().steps)

    def test_cpp_external_velocity_and_33_states_decode_in_python(self):
        self.procs.append(subprocess.Popen([PEER, "publish-external", self.frontend, "20"]))
        sub = self.ctx.socket(zmq.SUB)
        sub.setsockopt(zmq.LINGER, 0)
        sub.connect(self.backend)
        for t in (m.EXTERNAL_TOPIC, m.VELOCITY_TOPIC, "state/4/", "state/5/"):
            sub.setsockopt(zmq.SUBSCRIBE, t.encode())
        got = {}
        deadline = time.monotonic() + 10
        while len(got) < 4 and time.monotonic() < deadline:
            if sub.poll(200):
                topic, payload = sub.recv_multipart()
                got[topic.decode()] = m.decode(topic, payload)
        sub.close()
        self.assertEqual(sorted(got), sorted(["cmd/external", "cmd/velocity", "state/4/", "state/5/"]), got)
        self.assertEqual(got["cmd/external"], m.ExternalCmd([3, 1], "ext", 0.25, 0.125, 77))
        v = got["cmd/velocity"]
        self.assertEqual((v.source, v.stamp_s, v.kind), (0xABCDEF0123456789, 100.25, m.SINGLE_INTEGRATOR))
        self.assertGreaterEqual(v.seq, 1)
        self.assertEqual(v.entries, [m.VelocityEntry(1, 0.5, -0.25), m.VelocityEntry(3, 0.125, 2.0)])
        waiting, fresh = got["state/4/"], got["state/5/"]
        self.assertEqual((waiting.mode, waiting.external_seq, waiting.velocity_seq, waiting.command_age_s),
                         ("external_waiting", 77, 12, 0.375))
        self.assertEqual(waiting.echoed_seq(m.EXTERNAL_TOPIC), 77)
        self.assertEqual((fresh.mode, fresh.velocity_seq, fresh.command_age_s), ("external", 0, None))

    def test_two_cameras_give_one_pose_per_robot_and_one_entry_per_obstacle(self):
        # The C++ publishes two cameras (bus_interop_peer publish-cameras): robot 1 at x 1.00 (quality 1) and 1.06
        # (0.5), robot 3 in camera 1 only; obstacle (1, 1, 0.2) by camera 0 and (1.05, 1, 0.2) by camera 1.
        self.procs.append(subprocess.Popen([PEER, "publish-cameras", self.frontend, "20"]))
        with jetswarm.connect(self.frontend, self.backend) as swarm:
            frames = []
            for frame in swarm.iter_poses(timeout_s=10):
                frames.append(frame)
                if len({f.camera_id for f in frames}) == 2 and len(frames) >= 6:
                    break
            self.assertEqual({f.camera_id for f in frames}, {0, 1}, "both cameras' frames within 10 s")
            both_from = next(i for i in range(len(frames)) if {f.camera_id for f in frames[:i + 1]} == {0, 1})
            for f in frames[both_from:]:  # each frame once both cameras were heard: robot 1 fused, once
                ids = [r.id for r in f.robots]
                self.assertEqual(len(ids), len(set(ids)))
                one = f.by_id()[1]
                self.assertTrue(math.isclose(one.x_m, (1.00 + 0.5 * 1.06) / 1.5, abs_tol=1e-9), f)
                self.assertEqual(one.quality, 1.0)  # the best sighting's
            both = swarm.poses().by_id()  # every robot of the cameras' newest frames
            self.assertEqual(sorted(both), [1, 3])
            self.assertTrue(math.isclose(both[1].x_m, 1.02, abs_tol=1e-9))
            self.assertEqual(both[3].x_m, 2.0)
            deadline = time.monotonic() + 5
            while (swarm.obstacles() is None or len(swarm.obstacles().circles) != 2) and time.monotonic() < deadline:
                time.sleep(0.05)
            circles = sorted(swarm.obstacles().circles, key=lambda c: c.x_m)
            self.assertEqual(len(circles), 2, circles)  # the two cameras' circles of one obstacle are one
            self.assertTrue(math.isclose(circles[0].x_m, 1.025) and math.isclose(circles[0].radius_m, 0.225), circles)
            self.assertEqual((circles[1].x_m, circles[1].radius_m), (3.0, 0.1))
            self.assertEqual(swarm.rejections(), {})

    def test_a_camera_1_h_ahead_does_not_move_the_robots_pose_in_the_python_api(self):
        # bus_interop_peer publish-camera-ahead: cameras 0 and 1 (1 h ahead) see robot 1 at x 1.50, then camera 1
        # hangs and camera 0 sees it at 1.00 (frame_seq > 50). On raw stamps camera 1's last sighting stayed the
        # newest for an hour: the API showed 1.50, 0.5 m wrong, where the robots (per-camera clocks) had 1.00.
        with jetswarm.connect(self.frontend, self.backend) as swarm:
            self.procs.append(subprocess.Popen([PEER, "publish-camera-ahead", self.frontend, "20"]))
            cameras, after = set(), []
            for frame in swarm.iter_poses(timeout_s=10):
                cameras.add(frame.camera_id)
                if frame.frame_seq > 55:
                    after.append(frame)
                if len(after) >= 5:
                    break
            self.assertEqual(cameras, {0, 1}, "camera 1's frames before it hung")
            self.assertEqual(len(after), 5, "camera 0's frames after camera 1 hung, within 10 s")
            for f in after:
                self.assertTrue(math.isclose(f.by_id()[1].x_m, 1.00), f)
            self.assertTrue(math.isclose(swarm.poses().by_id()[1].x_m, 1.00), swarm.poses())
            health = swarm.cameras()
            self.assertLess(abs(health[1].clock_offset_s + 3600.0), 1.0, health)  # loopback latency: well under 1 s
            self.assertEqual(health[1].disagreements, 0, health)

    def test_api_refuses_what_swarmctl_refuses(self):
        with jetswarm.connect(self.frontend, self.backend) as swarm:
            for call in (lambda: swarm.goal(1, 1, speed_mps=0.0), lambda: swarm.goal(1, 1, speed_mps=2.0),
                         lambda: swarm.goal(1e4, 1), lambda: swarm.goal(float("nan"), 1),
                         lambda: swarm.path([]), lambda: swarm.goal(1, 1, group="a b"),
                         lambda: swarm.params({}), lambda: swarm.params(k=float("inf")),
                         lambda: swarm.formation("wedge", leader=1, spacing_m=0.0),
                         lambda: swarm.formation("wedge", leader=1, members=[1, 2]),
                         lambda: swarm.formation(leader=1),
                         lambda: swarm.formation("wedge", leader=1)):  # robot 1 never heard
                with self.assertRaises(jetswarm.Refused):
                    call()
            with self.assertRaises(ValueError):
                swarm.wait_for("flying", robot=1, timeout_s=0.1)


class Curve(unittest.TestCase):
    def test_curve_keys_let_the_api_in_and_only_them(self):
        ctx_procs = []
        with tempfile.TemporaryDirectory() as d:
            for who in ("broker", "client", "other"):
                subprocess.run([BROKER, "keygen", "--out", os.path.join(d, who)], check=True,
                               stdout=subprocess.DEVNULL, timeout=10)
            with open(os.path.join(d, "clients.txt"), "w") as f, open(os.path.join(d, "client.pub")) as pub:
                f.write(pub.read())
            try:
                broker, frontend, backend = procs.start_broker(
                    BROKER, "--curve-secret", os.path.join(d, "broker.key"), "--allowed-clients",
                    os.path.join(d, "clients.txt"))
                ctx_procs.append(broker)
                keys = jetswarm.CurveKeys.from_files(os.path.join(d, "client.pub"), os.path.join(d, "client.key"),
                                                     os.path.join(d, "broker.pub"))
                with jetswarm.connect(frontend, backend, curve=keys) as swarm:
                    deadline = time.monotonic() + 10
                    while swarm.estop_state() is None and time.monotonic() < deadline:
                        time.sleep(0.05)
                    self.assertIsNotNone(swarm.estop_state(), "no latched e-stop within 10 s with CURVE keys")
                    self.assertTrue(swarm.estop_state().engaged)  # a broker after a pause serves it engaged
                other = jetswarm.CurveKeys.from_files(os.path.join(d, "other.pub"), os.path.join(d, "other.key"),
                                                      os.path.join(d, "broker.pub"))
                for curve in (None, other):
                    with jetswarm.connect(frontend, backend, curve=curve) as swarm:
                        time.sleep(2.0)  # the allowed client had it within a few ms; these never get it
                        self.assertIsNone(swarm.estop_state(), f"a client with {curve} got through")
            finally:
                procs.stop_all(ctx_procs)
        with self.assertRaises(ValueError):
            with tempfile.NamedTemporaryFile("w", suffix=".pub") as f:
                f.write("# no key\nshort\n")
                f.flush()
                jetswarm.read_key_file(f.name)


class SeveralBrokers(unittest.TestCase):
    """The Python API on a standby pair (docs/PROTOCOL.md 1a): endpoint lists, each message handed over once."""

    def setUp(self):
        self.procs = []
        self.ctx = zmq.Context()
        a, self.fa, self.ba = procs.start_broker(BROKER)
        self.procs.append(a)
        b, self.fb, self.bb = procs.start_broker(BROKER)
        self.procs.append(b)

    def tearDown(self):
        procs.stop_all(self.procs)
        self.ctx.destroy(linger=0)

    def test_an_estop_word_through_two_brokers_is_taken_from_each_never_dropped_as_a_copy(self):
        # PROTOCOL.md 4b: e-stop words have no duplicate key (merging one twice is harmless; dropping a re-sent
        # engage let robots drive on). Both brokers' copies reach the API, and its view merges them.
        with jetswarm.connect(frontend=f"{self.fa},{self.fb}", backend=f"{self.ba},{self.bb}") as swarm:
            taken, dropped = {}, [0]
            real = swarm._duplicate

            def counting(topic, msg):
                dup = real(topic, msg)
                if dup:
                    dropped[0] += 1
                elif isinstance(msg, m.EstopCmd) and msg.seq >= 1000:  # not a broker's own word (seq 1)
                    taken[msg.seq] = taken.get(msg.seq, 0) + 1
                return dup

            swarm._duplicate = counting
            pub = self.ctx.socket(zmq.PUB)
            pub.setsockopt(zmq.LINGER, 0)
            pub.connect(self.fa)
            pub.connect(self.fb)
            seq = 1000
            deadline = time.monotonic() + 10
            while 2 not in taken.values():  # until both brokers deliver
                self.assertLess(time.monotonic(), deadline)
                seq += 1
                pub.send_multipart(m.encode(m.EstopCmd([seq], [], seq)))
                time.sleep(0.02)
            first = seq + 1
            for seq in range(first, first + 50):
                pub.send_multipart(m.encode(m.EstopCmd([seq], [], seq)))
                time.sleep(0.002)
            deadline = time.monotonic() + 5
            while sum(taken.get(s, 0) for s in range(first, first + 50)) < 100 and time.monotonic() < deadline:
                time.sleep(0.05)
            self.assertEqual([taken.get(s, 0) for s in range(first, first + 50)], [2] * 50)
            self.assertEqual(dropped[0], 0)
            self.assertTrue(swarm.estop_state().engaged)
            pub.close()


if __name__ == "__main__":
    unittest.main(verbosity=2)
