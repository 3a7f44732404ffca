#!/usr/bin/python3
"""sim/plot_run.py at 3, 30 and 100 robots: fixed figure sizes, a legend entry per group (not per robot)
above a handful of robots, the legend clear of the metrics box, depths in the formation graph.

Usage: /usr/bin/python3 tests/sim/plot_test.py SIM_DIR (the directory holding plot_run.py). Writes
synthetic reports (scene.json, metrics.json, trajectories.csv) into a temporary directory.
"""
import json
import os
import struct
import sys
import tempfile

sys.path.insert(0, sys.argv[1])
import plot_run  # noqa: E402

failures = []


def check(what, ok):
    print(f"{'ok' if ok else 'FAIL'}: {what}")
    if not ok:
        failures.append(what)


def report(folder, groups):
    """A report of len(groups) groups, each a list of robot ids, leader first; a column formation (each
    follower l-psi to the one ahead) except in group 1, where followers are l-l to the leader and the
    first follower, so their depth is 2 by the longest chain. Robots drive along x for 10 s."""
    os.makedirs(folder)
    ids = [i for g in groups for i in g]
    followers = []
    for k, g in enumerate(groups):
        for j, fid in enumerate(g[1:], 1):
            if k == 1 and j > 1:
                followers.append({"id": fid, "law": "ll", "leaders": [g[0], g[1]]})
            else:
                followers.append({"id": fid, "law": "lpsi", "leaders": [g[j - 1]]})
    scene = {"name": f"{len(ids)} robots", "leader_id": groups[0][0], "body_radius_m": 0.07,
             "robots": [{"id": i, "start": [0, 0, 0]} for i in ids], "obstacles": [],
             "goal_m": [5.0, 0.0], "followers": followers, "events": [],
             "groups": [{"leader_id": g[0], "goal_m": [5.0, 3.0 * k], "formation": "column"}
                        for k, g in enumerate(groups)]}
    metrics = {"goal_reached": True, "time_to_goal_s": 9.0, "formation_rms_error_m": 0.01,
               "formation_max_error_m": 0.05, "min_robot_separation_m": 0.2, "collisions": 0,
               "robot_robot_collisions": 0, "robot_obstacle_collisions": 0, "scoring_start_s": 2.0}
    where = {i: (3.0 * k, -0.3 * j) for k, g in enumerate(groups) for j, i in enumerate(g)}
    header = ["t_s"] + [f"r{i}_{c}" for i in ids for c in ("x_m", "y_m", "heading_rad", "v_mps", "mode")]
    for f in followers:  # what formation.png's per-follower panels read
        p = f"f{f['id']}_"
        header += [f"{p}error_m"] + [f"{p}l{lid}_{c}" for lid in f["leaders"] for c in ("m", "set_m")]
        header += [f"{p}psi_rad", f"{p}psi_set_rad"] if f["law"] == "lpsi" else []
    with open(os.path.join(folder, "trajectories.csv"), "w") as out:
        out.write(",".join(header) + "\n")
        for step in range(51):
            t = 0.2 * step
            row = [t]
            for i in ids:
                y, x = where[i]
                row += [x + 0.4 * t, y, 0.0, 0.4, "goal_reached" if t >= 9.0 else "moving"]
            for f in followers:
                row += [0.05 * (1 + f["id"] % 7) / (1 + t)] + [0.3, 0.3] * len(f["leaders"])
                row += [3.1, 3.14] if f["law"] == "lpsi" else []
            out.write(",".join(map(str, row)) + "\n")
    for name, data in (("scene.json", scene), ("metrics.json", metrics)):
        with open(os.path.join(folder, name), "w") as out:
            json.dump(data, out)
    return folder


def png_size(path):
    with open(path, "rb") as f:
        head = f.read(24)
    return struct.unpack(">II", head[16:24])


def split(n, g):
    """n robot ids 1..n in g groups of nearly equal size."""
    sizes = [n // g + (k < n % g) for k in range(g)]
    starts = [1 + sum(sizes[:k]) for k in range(g)]
    return [list(range(s, s + size)) for s, size in zip(starts, sizes)]


def load(folder):
    scene = plot_run.load_json(os.path.join(folder, "scene.json"))
    metrics = plot_run.load_json(os.path.join(folder, "metrics.json"))
    robots = plot_run.check_scene(scene, folder)
    return plot_run.Trajectories(os.path.join(folder, "trajectories.csv")), scene, metrics, robots


def legend_and_box(fig):
    ax = fig.axes[0]
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    legend = ax.get_legend()
    box = [t for t in ax.texts if t.get_text().startswith("goal:")][0]
    return legend, legend.get_window_extent(renderer), box.get_bbox_patch().get_window_extent(renderer)


with tempfile.TemporaryDirectory() as tmp:
    runs = {n: report(os.path.join(tmp, str(n)), split(n, g)) for n, g in ((3, 1), (30, 3), (100, 3))}
    sizes = {}
    for n, folder in runs.items():
        check(f"{n} robots: plot_run.py exits 0", plot_run.main([folder]) == 0)
        sizes[n] = {name: png_size(os.path.join(folder, name))
                    for name in ("trajectories.png", "tracking.png", "formation.png")}
        print(f"  {n} robots: {sizes[n]}")
    check("trajectories.png has one size at 3, 30 and 100 robots",
          sizes[3]["trajectories.png"] == sizes[30]["trajectories.png"] == sizes[100]["trajectories.png"])
    check("formation.png has one size at 30 and 100 robots",
          sizes[30]["formation.png"] == sizes[100]["formation.png"])
    check("tracking.png has one size at 30 and 100 robots", sizes[30]["tracking.png"] == sizes[100]["tracking.png"])
    check("no figure is wider than 2000 px or taller than 1400 px at 100 robots",
          all(w <= 2000 and h <= 1400 for w, h in sizes[100].values()))

    for n, per_group in ((3, False), (30, True), (100, True)):
        fig = plot_run.trajectories_figure(*load(runs[n]))
        legend, leg, box = legend_and_box(fig)
        labels = [t.get_text() for t in legend.get_texts()]
        robot_entries = [s for s in labels if s.startswith("robot ")]
        group_entries = [s for s in labels if s.startswith("group ") and ":" in s]
        if per_group:
            check(f"{n} robots: the legend has one entry per group ({group_entries})", len(group_entries) == 3)
            check(f"{n} robots: the legend has no entry per robot", not robot_entries)
        else:
            check(f"3 robots: the legend has one entry per robot ({robot_entries})", len(robot_entries) == 3)
        check(f"{n} robots: the legend does not overlap the metrics box", not leg.overlaps(box))
        ax_box = fig.axes[0].get_window_extent()
        check(f"{n} robots: the legend is outside the axes", leg.x0 >= ax_box.x1)
        plot_run.plt.close(fig)

    groups, group_of = plot_run.formation_groups(load(runs[30])[1])
    check("30 robots: a column's depths count the hops to the leader",
          groups[0]["followers"] == {i: i - 1 for i in range(2, 11)})
    check("30 robots: an l-l follower of the leader and its first follower has depth 2 (longest chain)",
          groups[1]["followers"][13] == 2 and groups[1]["followers"][12] == 1)
    check("30 robots: every follower is in its leader's group", group_of[30] == 2 and group_of[15] == 1)

print(f"plot_test: {len(failures)} failure(s)")
sys.exit(1 if failures else 0)
