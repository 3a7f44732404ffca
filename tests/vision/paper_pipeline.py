#!/usr/bin/python3
"""The paper's vision method as its Python system would run it, for scripts/bench-vision.

Whole frame, every colour, every frame (paper Section 3): HSV conversion of the full image, a
threshold and an erode/dilate per colour, contours, centroids from image moments (eq 2), tags paired
into robots and the pose from the two centres (eqs 3-6). Pixels go to the floor through the same
calibration as swarm-vision (undistortPoints, ray to the tag plane) so both systems do the same job.

  /usr/bin/python3 tests/vision/paper_pipeline.py FRAMES_DIR   (scene.json and *.png; prints JSON)

Run under Debian's /usr/bin/python3 (python3-opencv, python3-numpy).
"""
import math
import sys

import cv2
import numpy as np

import bench_frames


def main():
    scene, frames, to_floor = bench_frames.load(sys.argv[1], "paper_pipeline.py")
    colours = {c["name"]: c for c in scene["colors"]}
    robots = scene["robots"]
    spacing = scene["tag_spacing_m"]
    tag_h = scene["tag_height_m"]
    kernel = np.ones((3, 3), np.uint8)

    def mask_of(hsv, c):
        (h0, h1), (s0, s1), (v0, v1) = c["hue"], c["sat"], c["val"]
        if h0 <= h1:
            return cv2.inRange(hsv, (h0, s0, v0), (h1, s1, v1))
        return cv2.bitwise_or(cv2.inRange(hsv, (h0, s0, v0), (179, s1, v1)), cv2.inRange(hsv, (0, s0, v0), (h1, s1, v1)))

    def detect(frame):
        hsv = cv2.cvtColor(frame, cv2.COLOR_BGR2HSV)
        blobs = {}
        for name, c in colours.items():
            m = mask_of(hsv, c)
            m = cv2.dilate(cv2.erode(m, kernel), kernel)
            contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
            found = []
            for cnt in contours:
                mo = cv2.moments(cnt)  # eq 2: centroid = (m10/m00, m01/m00)
                if mo["m00"] > 4:
                    found.append(((mo["m10"] / mo["m00"], mo["m01"] / mo["m00"]), cnt))
            blobs[name] = found
        poses = {}
        for rb in robots:
            fronts, backs = blobs.get(rb["front"], []), blobs.get(rb["back"], [])
            if not fronts or not backs:
                continue
            pf = to_floor([b[0] for b in fronts], tag_h)
            pb = to_floor([b[0] for b in backs], tag_h)
            best = None
            for a in range(len(pf)):
                for b in range(len(pb)):
                    err = abs(np.linalg.norm(pf[a] - pb[b]) - spacing)
                    if err < 0.012 and (best is None or err < best[0]):
                        best = (err, a, b)
            if best is None:
                continue
            f, b = pf[best[1]], pb[best[2]]
            heading = math.atan2(f[1] - b[1], f[0] - b[0])  # eqs 5-6
            poses[rb["id"]] = ((f + b) / 2.0, heading)  # eqs 3-4
        obstacles = []
        for _, cnt in blobs.get(scene["obstacle_color"], []):
            (u, v), radius_px = cv2.minEnclosingCircle(cnt)
            p = to_floor([(u, v), (u + radius_px, v)], 0.0)
            obstacles.append((p[0], np.linalg.norm(p[1] - p[0])))
        return len(poses)

    bench_frames.run(frames, detect)


if __name__ == "__main__":
    main()
