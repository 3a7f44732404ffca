#!/usr/bin/python3
"""The Python API's argument checks (python/jetswarm/checks.py; ctest "python: argument checks ...").

- the checks table is the C++ one: checks_table (tests/python/checks_table.cpp) prints checks::Limits, the
  protocol's bounds, the live-parameter table and the preset names, and each must equal the Python's.

Environment: JETSWARM_BUILD = the build directory (tests/python/checks_table); PYTHONPATH = python/.
"""
import json
import os
import subprocess
import unittest
from dataclasses import fields

from jetswarm import checks  # noqa: E402

TOP = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
BUILD = os.environ.get("JETSWARM_BUILD", os.path.join(TOP, "build"))
CHECKS_TABLE = os.path.join(BUILD, "tests", "python", "checks_table")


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
        self.assertEqual((checks.MAX_ROBOTS, checks.MAX_STRING_LENGTH, checks.MAX_GROUP_NAME_LENGTH),
                         (p["max_robots"], p["max_string_length"], p["max_group_name_length"]))
        self.assertEqual(checks.MAX_PSI_RAD, p["max_psi_rad"])


if __name__ == "__main__":
    unittest.main(verbosity=2)
