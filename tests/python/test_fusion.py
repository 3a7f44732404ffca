#!/usr/bin/python3
"""The Python API's fusion (python/jetswarm/fusion.py) and camera clocks (clock_sync.py) against the C++ rules
(bus/fusion.hpp, bus/clock_sync.hpp): both give the outputs tests/bus/fusion_vectors.json lists for its inputs (the
C++ side: tests/bus/test_fusion.cpp). What the API hands out from two cameras of a real C++ publisher: test_codec.py.
"""
import json
import math
import os
import unittest

from jetswarm import clock_sync as cs
from jetswarm import fusion as fu
from jetswarm import messages as m

TOP = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
VECTORS = os.path.join(TOP, "tests", "bus", "fusion_vectors.json")
TOL = 1e-9


def close(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=TOL, abs_tol=TOL)


class SharedVectors(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        with open(VECTORS) as f:
            cls.vectors = json.load(f)

    def test_poses_fuse_as_the_cpp_rule_does(self):
        self.assertGreaterEqual(len(self.vectors["pose_cases"]), 6)
        for case in self.vectors["pose_cases"]:
            fusion = fu.FrameFusion()
            self.assertEqual(len(case["frames"]), len(case["fused"]))
            for k, (frame, want) in enumerate(zip(case["frames"], case["fused"])):
                with self.subTest(case=case["name"], frame=k):
                    poses = m.Poses(k, frame["capture_time_s"], tuple(m.RobotPose(**r) for r in frame["robots"]),
                                    frame["camera_id"])
                    got = fusion.take(poses)
                    self.assertEqual([f.pose.id for f in got], [w["id"] for w in want])
                    for f, w in zip(got, want):
                        for key in ("x_m", "y_m", "heading_rad", "quality"):
                            self.assertTrue(close(getattr(f.pose, key), w[key]), (key, getattr(f.pose, key), w[key]))
                        self.assertTrue(close(f.capture_time_s, w["capture_time_s"]))
                        self.assertEqual(f.pose.lost, w["lost"])
                        self.assertEqual(f.cameras, w["cameras"])
                    if "disagreements" in case:
                        self.assertEqual(sorted([c, n] for c, n in fusion.disagreements.items()),
                                         case["disagreements"][k])

    def test_two_cameras_0_5_m_apart_on_one_robot_are_gated_counted_and_not_blended(self):
        # The vectors' case of that name, by the rule: camera 1's sightings 0.5 m from camera 0's are refused and
        # counted; every output is camera 0's pose, never the 1.24 m their mean would be.
        case = next(c for c in self.vectors["pose_cases"] if c["name"].startswith("two cameras 0.5 m apart"))
        fusion = fu.FrameFusion()
        for k, frame in enumerate(case["frames"]):
            got = fusion.take(m.Poses(k, frame["capture_time_s"], tuple(m.RobotPose(**r) for r in frame["robots"]),
                                      frame["camera_id"]))
            one = next(f for f in got if f.pose.id == 1)
            self.assertFalse(one.pose.lost)
            self.assertEqual(one.cameras, 1)
            self.assertLess(one.pose.x_m, 1.01, one)  # camera 0's x (1.000, 1.005)
        self.assertEqual(fusion.disagreements, {1: 2})

    def test_clocks_map_as_the_cpp_clock_sync_does(self):
        self.assertGreaterEqual(len(self.vectors["clock_cases"]), 2)
        for case in self.vectors["clock_cases"]:
            clock = cs.ClockSync(case["mode"])
            for k, ((capture, now), accepted, offset) in enumerate(
                    zip(case["samples"], case["accepted"], case["offset_s"])):
                with self.subTest(case=case["name"], sample=k):
                    self.assertEqual(clock.observe(capture, now), accepted)
                    got = clock.offset_s()
                    self.assertEqual(got is None, offset is None)
                    if offset is not None:
                        self.assertTrue(close(got, offset), (got, offset))

    def test_obstacles_merge_as_the_cpp_rule_does(self):
        self.assertGreaterEqual(len(self.vectors["obstacle_cases"]), 2)
        for case in self.vectors["obstacle_cases"]:
            fusion = fu.ObstacleFusion()
            for k, (lst, want) in enumerate(zip(case["lists"], case["merged"])):
                with self.subTest(case=case["name"], list=k):
                    got = fusion.take(m.Obstacles(0.0, tuple(m.Circle(*c) for c in lst["circles"]), lst["camera_id"]))
                    self.assertEqual(len(got), len(want))
                    for c, w in zip(got, want):
                        self.assertTrue(all(close(a, b) for a, b in zip((c.x_m, c.y_m, c.radius_m), w)), (c, w))

    def test_the_constants_are_the_cpp_ones(self):
        with open(os.path.join(TOP, "shared", "bus", "include", "jetswarm", "bus", "fusion.hpp")) as f:
            header = f.read()
        for name, value in (("kFuseWindow_s", fu.FUSE_WINDOW_S), ("kMinFuseWeight", fu.MIN_FUSE_WEIGHT),
                            ("kObstacleMerge_m", fu.OBSTACLE_MERGE_M), ("kDisagree_m", fu.DISAGREE_M),
                            ("kMaxSightingSpeed_mps", fu.MAX_SIGHTING_SPEED_MPS)):
            with self.subTest(name=name):
                self.assertIn(f"{name} = {value!r};", header.replace("1e-3", "0.001"))
        with open(os.path.join(TOP, "shared", "bus", "include", "jetswarm", "bus", "clock_sync.hpp")) as f:
            header = f.read()
        for name, value in (("kMedianSamples", cs.MEDIAN_SAMPLES), ("kOutlierBound_s", cs.OUTLIER_BOUND_S)):
            with self.subTest(name=name):
                self.assertIn(f"{name} = {value!r};", header)


if __name__ == "__main__":
    unittest.main(verbosity=2)
