#!/usr/bin/python3
"""The Python API's fusion (python/jetswarm/fusion.py) against the C++ rule (bus/fusion.hpp): both give the outputs
tests/bus/fusion_vectors.json lists for its inputs (the C++ side: tests/bus/test_fusion.cpp). What the API hands
out from two cameras of a real C++ publisher: test_codec.py.
"""
import json
import math
import os
import unittest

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
        self.assertGreaterEqual(len(self.vectors["pose_cases"]), 4)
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
                            ("kObstacleMerge_m", fu.OBSTACLE_MERGE_M)):
            with self.subTest(name=name):
                self.assertIn(f"{name} = {value!r};", header.replace("1e-3", "0.001"))


if __name__ == "__main__":
    unittest.main(verbosity=2)
