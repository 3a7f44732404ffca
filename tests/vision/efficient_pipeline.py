#!/usr/bin/python3
"""An efficient Python OpenCV pipeline for the same job, for scripts/bench-vision (issue 18, item 5).

What a careful Python programmer would write (DESIGN.md section 8, "Honest vision baselines"): one
HSV conversion of the whole frame, one inRange per colour (no erode/dilate), external contours,
centroids from moments, tags paired into robots by their floor spacing, and undistortPoints on the
centroids only (never the frame). Obstacles: the obstacle colour's contours, their outline mapped
to the floor, a circle of the same area. Whole frame, every frame: no tracking windows.

  /usr/bin/python3 tests/vision/efficient_pipeline.py FRAMES_DIR   (scene.json and *.png; prints JSON)
"""
import math
import sys

import cv2
import numpy as np

import bench_frames


def main():
    scene, frames, to_floor = bench_frames.load(sys.argv[1], "efficient_pipeline.py")
    spacing = scene["tag_spacing_m"]
    tag_h = scene["tag_height_m"]
    obstacle_h = scene.get("obstacle_height_m", 0.0)
    robots = scene["robots"]
    # The bounds as numpy arrays once; a red hue that wraps is two ranges.
    ranges = {}
    for c in scene["colors"]:
        (h0, h1), (s0, s1), (v0, v1) = c["hue"], c["sat"], c["val"]
        if h0 <= h1:
            ranges[c["name"]] = [(np.array([h0, s0, v0], np.uint8), np.array([h1, s1, v1], np.uint8))]
        else:
            ranges[c["name"]] = [(np.array([h0, s0, v0], np.uint8), np.array([179, s1, v1], np.uint8)),
                                 (np.array([0, s0, v0], np.uint8), np.array([h1, s1, v1], np.uint8))]

    def detect(frame):
        hsv = cv2.cvtColor(frame, cv2.COLOR_BGR2HSV)
        centroids = {}
        outlines = []
        for name, rs in ranges.items():
            m = cv2.inRange(hsv, rs[0][0], rs[0][1])
            if len(rs) > 1:
                m |= cv2.inRange(hsv, rs[1][0], rs[1][1])
            contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
            if name == scene["obstacle_color"]:
                outlines = [c for c in contours if cv2.contourArea(c) > 50]
                continue
            cs = []
            for cnt in contours:
                mo = cv2.moments(cnt)
                if mo["m00"] > 4:
                    cs.append((mo["m10"] / mo["m00"], mo["m01"] / mo["m00"]))
            centroids[name] = cs
        # Every tag centroid to the floor in one undistortPoints call.
        names = [n for n in centroids if centroids[n]]
        counts = [len(centroids[n]) for n in names]
        floor = {}
        if names:
            all_pts = to_floor([p for n in names for p in centroids[n]], tag_h)
            at = 0
            for n, c in zip(names, counts):
                floor[n] = all_pts[at:at + c]
                at += c
        poses = {}
        for rb in robots:
            pf, pb = floor.get(rb["front"]), floor.get(rb["back"])
            if pf is None or pb is None:
                continue
            d = np.linalg.norm(pf[:, None, :] - pb[None, :, :], axis=2)
            a, b = np.unravel_index(np.argmin(np.abs(d - spacing)), d.shape)
            if abs(d[a, b] - spacing) > 0.012:
                continue
            f, bk = pf[a], pb[b]
            poses[rb["id"]] = ((f + bk) / 2.0, math.atan2(f[1] - bk[1], f[0] - bk[0]))
        obstacles = []
        for cnt in outlines:
            poly = to_floor(cnt.reshape(-1, 2), obstacle_h).astype(np.float32)
            mo = cv2.moments(poly)
            if mo["m00"] > 0:
                obstacles.append((mo["m10"] / mo["m00"], mo["m01"] / mo["m00"], math.sqrt(mo["m00"] / math.pi)))
        return len(poses)

    bench_frames.run(frames, detect)


if __name__ == "__main__":
    main()
