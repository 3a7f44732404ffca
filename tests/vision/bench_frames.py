"""What the Python vision baselines (paper_pipeline.py, efficient_pipeline.py) share for scripts/bench-vision:
the scene and frames of FRAMES_DIR (scene.json and *.png), the camera's floor mapping and the timing report.

Run under Debian's /usr/bin/python3 (python3-opencv, python3-numpy).
"""
import glob
import json
import os
import sys
import time

import cv2
import numpy as np


def load(folder, script):
    """The scene, the frames, and to_floor(px, height): pixels to floor points on the plane at `height`
    through the same calibration as swarm-vision (undistortPoints, ray to the plane)."""
    cv2.setNumThreads(1)  # one core, as the C++ side is measured
    with open(os.path.join(folder, "scene.json")) as f:
        scene = json.load(f)
    k = np.array(scene["camera_matrix"], dtype=np.float64)
    dist = np.array(scene["distortion"], dtype=np.float64)
    r, _ = cv2.Rodrigues(np.array(scene["rvec"], dtype=np.float64))
    t = np.array(scene["tvec"], dtype=np.float64)
    r_floor = r.T
    centre = -r_floor @ t
    frames = [cv2.imread(p) for p in sorted(glob.glob(os.path.join(folder, "*.png")))]
    if not frames:
        sys.exit("%s: %s: no frames" % (script, folder))

    def to_floor(px, height):
        n = cv2.undistortPoints(np.asarray(px, dtype=np.float64).reshape(-1, 1, 2), k, dist).reshape(-1, 2)
        d = r_floor @ np.vstack([n.T, np.ones(len(n))])
        s = (height - centre[2]) / d[2]
        return (centre[:2, None] + s * d[:2]).T

    return scene, frames, to_floor


def run(frames, detect):
    """Times detect(frame) (it returns the robots it found) on every frame; prints the JSON report."""
    times = []
    detected = 0
    for frame in frames:
        t0 = time.perf_counter()
        found = detect(frame)
        times.append(time.perf_counter() - t0)
        detected += found
    times.sort()
    print(json.dumps({
        "frames": len(frames),
        "detected_robot_frames": detected,
        "p50_ms": 1e3 * times[len(times) // 2],
        "p99_ms": 1e3 * times[int(0.99 * (len(times) - 1))],
    }))
