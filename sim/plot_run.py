#!/usr/bin/python3
"""Plot one swarm-sim run: reads DIR/trajectories.csv, scene.json and metrics.json, writes PNGs into DIR.

`swarm-sim run SCENARIO --out DIR` calls this as `/usr/bin/python3 sim/plot_run.py DIR` after writing its
report. Every figure has a fixed size, whatever the number of robots. Outputs:
  trajectories.png  arena view: paths, robot bodies and headings at snapshots, formation links, obstacles
                    (safety circles dashed), every group's goal and leader, the reference, and a box with
                    the key metrics; up to HANDFUL robots a colour and legend entry per robot, above that
                    per group
  tracking.png      e1, e2 (m) and e3 (rad) against time when the leader tracks a reference; otherwise the
                    leader's distance to the goal and its speed, with `avoiding` periods shaded (several
                    groups: every group's leader in its group's colour)
  formation.png     (only with followers) up to HANDFUL_FOLLOWERS: per follower, distances to its leaders
                    against their set points, psi against psi_set (l-psi law), error in mm, and every
                    follower's error on a log scale; above that, per group the error's median, p95 and max
                    over time, and each follower's RMS and max error by its depth in the formation graph
Uses only Debian's python3 packages (matplotlib with the Agg backend, numpy). Exit status 1 and a one-line
message naming the file when an input is missing or malformed.
"""
import argparse
import csv
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import patheffects  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

DPI = 110
METRIC_NUMBERS = ("time_to_goal_s", "tracking_rms_error_m", "formation_rms_error_m", "formation_max_error_m",
                  "min_obstacle_clearance_m", "min_robot_separation_m", "scoring_start_s")
SNAPSHOTS = 4  # evenly spaced snapshots before the final pose
HANDFUL = 5  # up to this many robots trajectories.png colours and lists each robot; above, each group
HANDFUL_FOLLOWERS = 3  # up to this many followers formation.png has a column of panels per follower
NO_GROUP = "0.5"  # the colour of a robot in no group's formation
# Fixed figure sizes (inches at DPI), so 3 or 100 robots give the same picture size.
TRAJECTORIES_IN = (14.0, 8.0)
TRAJECTORIES_AXES = (0.06, 0.07, 0.60, 0.87)  # left, bottom, width, height; legend and metrics box to its right
FORMATION_SUMMARY_IN = (16.0, 10.0)
ERROR_FLOOR_MM = 1e-3  # formation errors below this are drawn at it (log scales)


class InputError(Exception):
    """A missing or malformed input file; the message names the file."""


def load_json(path):
    try:
        with open(path, encoding="utf-8") as f:
            data = json.load(f)
    except OSError as e:
        raise InputError(f"{path}: cannot read: {e.strerror}") from None
    except ValueError as e:
        raise InputError(f"{path}: malformed JSON: {e}") from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: expected a JSON object")
    return data


class Trajectories:
    """The CSV as columns of strings; num() converts one to floats (empty string -> NaN)."""

    def __init__(self, path):
        self.path = path
        try:
            with open(path, newline="", encoding="utf-8") as f:
                rows = list(csv.reader(f))
        except OSError as e:
            raise InputError(f"{path}: cannot read: {e.strerror}") from None
        if len(rows) < 2 or not rows[0] or rows[0][0] != "t_s":
            raise InputError(f"{path}: expected a header starting with t_s and at least one data row")
        header, data = rows[0], rows[1:]
        if any(len(r) != len(header) for r in data):
            raise InputError(f"{path}: rows do not all have {len(header)} columns")
        self.cols = dict(zip(header, zip(*data)))
        self.t = self.num("t_s")

    def num(self, name):
        if name not in self.cols:
            raise InputError(f"{self.path}: missing column {name}")
        try:
            return np.array([float(v) if v else np.nan for v in self.cols[name]])
        except ValueError:
            raise InputError(f"{self.path}: non-numeric value in column {name}") from None

    def text(self, name):
        return np.array(self.cols.get(name, ()), dtype=object)


def mark_spans(ax, t, mask, colour, label):
    """Shades the time spans where mask is true (mask may be empty: column missing)."""
    m = np.concatenate(([False], np.asarray(mask, bool), [False])) if len(mask) == len(t) else np.zeros(2, bool)
    edges = np.flatnonzero(np.diff(m.astype(int)))
    for k, (a, b) in enumerate(zip(edges[::2], edges[1::2])):
        ax.axvspan(t[a], t[min(b, len(t) - 1)], color=colour, alpha=0.18, lw=0, label=None if k else label)


def wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def metrics_text(m, scene):
    """The metrics box: goal, errors, clearances, collisions (lines that do not apply are left out)."""
    reached = m.get("goal_reached") and m.get("time_to_goal_s") is not None
    lines = ["goal: none" if scene.get("goal_m") is None else
             f"goal: reached at {m['time_to_goal_s']:.1f} s" if reached else "goal: NOT reached"]
    rows = [("tracking RMS", "tracking_rms_error_m", 1e3, "mm"), ("formation RMS", "formation_rms_error_m", 1e3, "mm"),
            ("formation max", "formation_max_error_m", 1e3, "mm"),
            ("min obstacle clearance", "min_obstacle_clearance_m", 1, "m"),
            ("min robot separation", "min_robot_separation_m", 1, "m")]
    lines += [f"{label}: {m[key] * scale:.3g} {unit}" for label, key, scale, unit in rows if m.get(key) is not None]
    lines.append(f"collisions: {m.get('collisions', 'n/a')} (robot-robot {m.get('robot_robot_collisions', 'n/a')},"
                 f" robot-obstacle {m.get('robot_obstacle_collisions', 'n/a')})")
    return "\n".join(lines)


def formation_groups(scene):
    """The formation graph at the start: per group {leader, goal, formation, followers: {id: depth}}.

    A follower belongs to the group whose leader its law's leaders lead back to. Its depth is the number of
    hops to that leader along the longest chain of law leaders (an l-l follower of robots 1 and 2, where 2
    follows 1, has depth 2): its target moves with every robot on those chains, so errors add up along the
    longest one. Events can change a group's formation later; scene.json describes only the starting one.
    """
    groups = [dict(g, followers={}) for g in scene["groups"]]
    group_of = {g["leader_id"]: k for k, g in enumerate(groups)}
    leaders_of = {f["id"]: f.get("leaders", []) for f in scene.get("followers", [])}
    depth = {g["leader_id"]: 0 for g in groups}

    def resolve(rid, seen):
        if rid in depth or rid in seen or rid not in leaders_of:
            return depth.get(rid)
        hops = [resolve(lid, seen | {rid}) for lid in leaders_of[rid]]
        if not hops or any(h is None for h in hops):
            return None  # a leader outside every group, or a cycle: the follower is not drawn as a member
        depth[rid] = 1 + max(hops)
        group_of[rid] = next(group_of[lid] for lid in leaders_of[rid])
        return depth[rid]

    for fid in leaders_of:
        if resolve(fid, frozenset()) is not None:
            groups[group_of[fid]]["followers"][fid] = depth[fid]
    return groups, group_of


def group_label(k, g):
    return f"group {k}: leader {g['leader_id']}, {g.get('formation') or 'no formation'}, {1 + len(g['followers'])} robots"


def draw_obstacles(ax, scene, pts):
    for ob in scene.get("obstacles", []):
        (cx, cy), r, rs = ob["center_m"], ob["radius_m"], ob.get("safety_radius_m", ob["radius_m"])
        ax.add_patch(Circle((cx, cy), r, color="0.45", zorder=2))
        ax.add_patch(Circle((cx, cy), rs, fill=False, ls="--", ec="0.45", zorder=2))
        pts += [(cx - rs, cy - rs), (cx + rs, cy + rs)]
    if scene["obstacles"]:  # legend entries for the circles
        ax.plot([], [], "o", color="0.45", ms=9, label="obstacle")
        ax.plot([], [], "--", color="0.45", label="safety radius")


def draw_tasks(ax, tr, scene, groups, colour_of_group, pts):
    """Group 0's reference and waypoints (the only ones scene.json has), every group's goals (events' too)."""
    rx, ry = (tr.num("ref_x_m"), tr.num("ref_y_m")) if "ref_x_m" in tr.cols else (np.full(1, np.nan),) * 2
    if np.isfinite(rx).any():
        ax.plot(rx, ry, ":", color="k", lw=1.2, label="reference (leader's)", zorder=3)
    if scene.get("waypoints_m"):
        w = np.asarray(scene["waypoints_m"], float).reshape(-1, 2)
        ax.plot(w[:, 0], w[:, 1], "k--", marker="D", ms=5, lw=0.8, label="waypoints", zorder=3)
        pts += list(w)
    goals = [(k, g["goal_m"]) for k, g in enumerate(groups) if g.get("goal_m") is not None]
    goals += [(e.get("group", 0), e["goal_m"]) for e in scene.get("events", []) if e.get("goal_m") is not None]
    one = len(groups) == 1  # one group: the familiar gold star; several: each goal in its group's colour
    for j, (k, (gx, gy)) in enumerate(goals):
        ax.plot(gx, gy, "*", color="gold" if one else colour_of_group(k), mec="k", ms=18,
                label="goal" if one and j == 0 else None, zorder=6)
    if goals and not one:
        ax.plot([], [], "*", color="white", mec="k", ms=18, label="goals (in the group's colour)")
    pts += [goal for _, goal in goals]


def snapshot_rows(n):
    return sorted({int(round(k * (n - 1) / (SNAPSHOTS + 1))) for k in range(1, SNAPSHOTS + 2)})


def draw_snapshots(ax, tr, pos, colour, law, groups, radius):
    """Bodies, headings and formation links at the snapshots; the time beside every group's leader."""
    for i in snapshot_rows(len(tr.t)):
        for fid, f in law.items():
            for lid in f.get("leaders", []):
                if fid in pos and lid in pos:
                    ax.plot([pos[fid][0][i], pos[lid][0][i]], [pos[fid][1][i], pos[lid][1][i]],
                            "-", color="0.3", lw=0.7, zorder=4)
        for rid, (x, y, h) in pos.items():
            ax.add_patch(Circle((x[i], y[i]), radius, fc=colour[rid], ec="k", lw=0.6, alpha=0.45, zorder=5))
            ax.annotate("", (x[i] + 2.2 * radius * np.cos(h[i]), y[i] + 2.2 * radius * np.sin(h[i])), (x[i], y[i]),
                        arrowprops=dict(arrowstyle="-|>", color=colour[rid], lw=1.2), zorder=6)
        for g in groups:
            if g["leader_id"] in pos:
                time_label(ax, tr.t[i], i, pos, g["leader_id"], g["followers"], radius)


def time_label(ax, t, i, pos, leader, followers, radius):
    """The snapshot's time beside the leader, on the side away from most of its followers."""
    lx, ly, lh = pos[leader][0][i], pos[leader][1][i], pos[leader][2][i]
    lateral = sum(-np.sin(lh) * (pos[f][0][i] - lx) + np.cos(lh) * (pos[f][1][i] - ly) for f in followers if f in pos)
    side = lh - np.pi / 2 if lateral > 1e-3 else lh + np.pi / 2
    c, s = np.cos(side), np.sin(side)
    ax.annotate(f"{t:.0f} s", (lx + 1.3 * radius * c, ly + 1.3 * radius * s), fontsize=8,
                ha="left" if c > 0.3 else "right" if c < -0.3 else "center",
                va="bottom" if s > 0.3 else "top" if s < -0.3 else "center", color="0.2", zorder=7,
                bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.75))


def draw_paths(ax, pos, colour, law, groups, group_of, per_robot, pts):
    """Every robot's path and start; the legend has one entry per robot (per_robot) or per group."""
    leaders = {g["leader_id"] for g in groups}
    for rid, (x, y, _) in pos.items():
        label = None
        if per_robot:
            f = law.get(rid)
            role = ("leader" if rid in leaders else
                    f"{'l-ψ' if f.get('law') == 'lpsi' else 'l-l'} to {', '.join(map(str, f['leaders']))}" if f else "")
            label = f"robot {rid}" + (f" ({role})" if role else "")
        # Leaders: a thicker path with a black outline, so each group's leader stands out among its followers.
        style = dict(lw=2.4, path_effects=[patheffects.withStroke(linewidth=4.0, foreground="k")], zorder=4.5) \
            if rid in leaders and not per_robot else dict(lw=1.6 if per_robot else 1.0, zorder=4)
        ax.plot(x, y, "-", color=colour[rid], label=label, **style)
        ax.plot(x[0], y[0], "s", color=colour[rid], mec="k", ms=7 if per_robot else 4, zorder=6)
        pts += list(zip(x, y))
    if not per_robot:
        for k, g in enumerate(groups):
            ax.plot([], [], "-", color=group_colour(k), lw=2.4, label=group_label(k, g))
        if any(group_of.get(rid) is None for rid in pos):
            ax.plot([], [], "-", color=NO_GROUP, lw=2.4, label="in no group")
        ax.plot([], [], "-", color="0.85", lw=2.4, path_effects=[patheffects.withStroke(linewidth=4.0, foreground="k")],
                label="group leader")
    ax.plot([], [], "s", color="0.6", mec="k", label="start")


def set_view(ax, pts):
    pts = np.asarray(pts, float).reshape(-1, 2)
    pts = pts[np.isfinite(pts).all(axis=1)] if np.isfinite(pts).all(axis=1).any() else np.zeros((1, 2))
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = max(0.3, 0.05 * (hi - lo).max())
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    # Equal scales by widening the shorter side's limits: the axes keep their place in the fixed figure.
    ax.set_aspect("equal", adjustable="datalim")


def group_colour(k):
    return f"C{k % 10}"


def trajectories_figure(tr, scene, metrics, robots):
    """The arena view as a figure of TRAJECTORIES_IN inches, whatever the number of robots."""
    ids = [r["id"] for r in robots]
    groups, group_of = formation_groups(scene)
    per_robot = len(ids) <= HANDFUL
    colour = {rid: f"C{k % 10}" if per_robot else group_colour(group_of[rid]) if rid in group_of else NO_GROUP
              for k, rid in enumerate(ids)}
    radius = float(scene.get("body_radius_m", 0.07))
    law = {f["id"]: f for f in scene.get("followers", [])}
    pos = {rid: (tr.num(f"r{rid}_x_m"), tr.num(f"r{rid}_y_m"), tr.num(f"r{rid}_heading_rad")) for rid in ids}
    fig = plt.figure(figsize=TRAJECTORIES_IN)
    ax = fig.add_axes(TRAJECTORIES_AXES)
    pts = []  # points the view must include
    draw_obstacles(ax, scene, pts)
    draw_tasks(ax, tr, scene, groups, group_colour, pts)
    draw_snapshots(ax, tr, pos, colour, law, groups, radius)
    draw_paths(ax, pos, colour, law, groups, group_of, per_robot, pts)
    set_view(ax, pts)
    ax.grid(True, alpha=0.4)
    ax.set(xlabel="x (m)", ylabel="y (m)", title=scene.get("name", "swarm-sim run"))
    # Legend and metrics box share the column right of the axes: the legend hangs from its top, the box
    # stands on its bottom; a long legend (many groups) goes to two columns before it could reach the box.
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=9, borderaxespad=0,
              ncol=2 if len(groups) > 12 else 1)
    ax.text(1.02, 0.0, metrics_text(metrics, scene) + f"\nsnapshots: bodies r = {radius:g} m", transform=ax.transAxes,
            va="bottom", ha="left", fontsize=9, family="monospace",
            bbox=dict(boxstyle="round", fc="white", ec="0.6"))
    return fig


def plot_trajectories(tr, scene, metrics, robots, out):
    return save(trajectories_figure(tr, scene, metrics, robots), out, "trajectories.png")


def plot_tracking(tr, scene, metrics, out):
    e1 = tr.num("track_e1_m") if "track_e1_m" in tr.cols else np.full(len(tr.t), np.nan)
    if np.isfinite(e1).any() or len(scene["groups"]) == 1:
        fig = leader_figure(tr, scene, bool(np.isfinite(e1).any()))
    else:
        fig = leaders_figure(tr, scene)
    return save(fig, out, "tracking.png")


def leader_figure(tr, scene, tracking):
    """One group, or a reference to track: group 0's leader as the paper shows it."""
    t, leader, goal = tr.t, scene.get("leader_id"), scene.get("goal_m")
    if tracking:  # the paper's tracking-error figure
        rows = [(tr.num("track_e1_m"), "e1 along-track (m)"), (tr.num("track_e2_m"), "e2 lateral (m)"),
                (tr.num("track_e3_rad"), "e3 heading (rad)")]
    else:
        rows = [] if goal is None else [(np.hypot(tr.num(f"r{leader}_x_m") - goal[0],
                                                  tr.num(f"r{leader}_y_m") - goal[1]), "distance to goal (m)")]
        speed = tr.num("leader_speed_mps") if "leader_speed_mps" in tr.cols else tr.num(f"r{leader}_v_mps")
        rows.append((speed, "leader speed (m/s)"))
    mode = tr.text(f"r{leader}_mode")
    fig, axes = plt.subplots(len(rows), 1, figsize=(9, 2.6 + 2.4 * len(rows)), sharex=True, squeeze=False)
    for k, (ax, (v, label)) in enumerate(zip(axes[:, 0], rows)):
        ax.plot(t, v, color=f"C{k if tracking else 0}", lw=1.4, label=label.split(" (")[0])
        if tracking:
            ax.axhline(0, color="k", lw=0.6)
        mark_spans(ax, t, mode == "avoiding", "C3", "leader avoiding")
        mark_spans(ax, t, mode == "goal_reached", "C2", "goal reached")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.4)
        ax.legend(loc="best", fontsize=9)
    axes[-1, 0].set_xlabel("time (s)")
    fig.suptitle(f"{scene.get('name', '')}: {'tracking errors of ' if tracking else ''}leader robot {leader}")
    fig.tight_layout()
    return fig


def leaders_figure(tr, scene):
    """Several groups: every group's leader, in its group's colour, on the same two panels (same size as
    leader_figure's: the number of groups changes the lines, not the figure)."""
    t, groups = tr.t, scene["groups"]
    fig, (ax_d, ax_v) = plt.subplots(2, 1, figsize=(9, 7.4), sharex=True)
    for k, g in enumerate(groups):
        lid, colour = g["leader_id"], group_colour(k)
        x, y, mode = tr.num(f"r{lid}_x_m"), tr.num(f"r{lid}_y_m"), tr.text(f"r{lid}_mode")
        if g.get("goal_m") is not None:  # the goal at the start: an event's new goal shows as a jump
            ax_d.plot(t, np.hypot(x - g["goal_m"][0], y - g["goal_m"][1]), color=colour, lw=1.4,
                      label=f"group {k} (leader {lid})")
        ax_v.plot(t, tr.num(f"r{lid}_v_mps"), color=colour, lw=1.2, label=f"group {k} (leader {lid})")
        reached = np.flatnonzero(mode == "goal_reached")
        for ax in (ax_d, ax_v):  # avoiding spans and the goal-reached instant in the group's colour
            mark_spans(ax, t, mode == "avoiding", colour, None)
            if len(reached):
                ax.axvline(t[reached[0]], color=colour, ls="--", lw=0.9)
    ax_v.plot([], [], "--", color="0.3", lw=0.9, label="goal reached")
    ax_v.axvspan(np.nan, np.nan, color="0.3", alpha=0.18, lw=0, label="leader avoiding")
    ax_d.set_ylabel("distance to goal (m)")
    ax_v.set(ylabel="leader speed (m/s)", xlabel="time (s)")
    for ax in (ax_d, ax_v):
        ax.grid(True, alpha=0.4)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0,
                  ncol=2 if len(groups) > 12 else 1)
    fig.suptitle(f"{scene.get('name', '')}: the leaders of {len(groups)} groups")
    fig.tight_layout()
    return fig


def plot_formation(tr, scene, metrics, out):
    if len(scene["followers"]) <= HANDFUL_FOLLOWERS:
        fig = formation_detail_figure(tr, scene, metrics)
    else:
        fig = formation_summary_figure(tr, scene, metrics)
    return save(fig, out, "formation.png")


def follower_errors(tr, fids):
    """Formation errors in mm, one column per follower (NaN while a follower is in no formation)."""
    return np.column_stack([tr.num(f"f{fid}_error_m") * 1e3 for fid in fids])


def percentile_rows(err):
    """Median, p95 and max over the followers at each instant (NaN where none is in a formation)."""
    rows = np.full((3, err.shape[0]), np.nan)
    some = np.isfinite(err).any(axis=1)
    if some.any():
        rows[:2, some] = np.nanpercentile(err[some], [50, 95], axis=1)
        rows[2, some] = np.nanmax(err[some], axis=1)
    return rows


def draw_group_percentiles(ax, tr, metrics, k, g, legend):
    t, colour = tr.t, group_colour(k)
    # Errors below a micrometre are numerical noise of a settled formation: clipped, so the log scale
    # spends its decades on errors a robot could show.
    med, p95, top = np.maximum(percentile_rows(follower_errors(tr, list(g["followers"]))), ERROR_FLOOR_MM)
    ax.fill_between(t, med, p95, color=colour, alpha=0.35, lw=0, label="median to p95")
    ax.fill_between(t, p95, top, color=colour, alpha=0.12, lw=0, label="p95 to max")
    ax.plot(t, med, color=colour, lw=1.4, label="median")
    ax.plot(t, p95, "--", color=colour, lw=1.0, label="p95")
    ax.plot(t, top, color="k", lw=0.6, label="max")
    ax.set_yscale("log")
    mode = tr.text(f"r{g['leader_id']}_mode")
    mark_spans(ax, t, mode == "avoiding", "C3", "leader avoiding")
    mark_spans(ax, t, mode == "goal_reached", "C2", "goal reached")
    if metrics.get("scoring_start_s") is not None:
        ax.axvline(metrics["scoring_start_s"], color="0.4", ls=":", lw=1.0, label="scoring start")
    ax.set(ylabel="error (mm, log)", title=f"{group_label(k, g)}: error over its {len(g['followers'])} followers")
    ax.grid(True, which="both", alpha=0.3)
    if legend:  # the same entries in every group's panel, only the colour differs: one legend
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0)


def draw_depth(ax, tr, metrics, groups, stat):
    """Each follower's RMS or max error after the scoring start against its depth; a bar per group's median."""
    start = metrics.get("scoring_start_s") or 0.0
    scored = tr.t >= start
    width = 0.8 / len(groups)  # groups side by side within one depth
    for k, g in enumerate(groups):
        if not g["followers"]:
            continue
        err = follower_errors(tr, list(g["followers"]))[scored]
        with np.errstate(invalid="ignore"):
            value = np.sqrt(np.nanmean(err ** 2, axis=0)) if stat == "rms" else np.nanmax(err, axis=0)
        depth = np.array(list(g["followers"].values()))
        x = depth + (k - (len(groups) - 1) / 2) * width
        ax.plot(x, np.maximum(value, ERROR_FLOOR_MM), "o", ms=3.5, color=group_colour(k), alpha=0.7,
                label=f"group {k}")
        for d in np.unique(depth):
            v = value[(depth == d) & np.isfinite(value)]
            if len(v):
                ax.plot([x[depth == d][0] - width / 2, x[depth == d][0] + width / 2], [max(np.median(v), ERROR_FLOOR_MM)] * 2,
                        "-", color="k", lw=1.2)
    ax.plot([], [], "-", color="k", lw=1.2, label="median at a depth")
    ax.set_yscale("log")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set(xlabel="depth (hops to the group leader, longest chain)", ylabel=f"{'RMS' if stat == 'rms' else 'max'} error (mm, log)",
           title=f"{'RMS' if stat == 'rms' else 'max'} error from t = {start:g} s by depth in the formation")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="best", fontsize=8)


def formation_summary_figure(tr, scene, metrics):
    """Many followers: per group, the error's median, p95 and max over time; every follower's error by depth."""
    groups, _ = formation_groups(scene)
    shown = [(k, g) for k, g in enumerate(groups) if g["followers"]]
    fig = plt.figure(figsize=FORMATION_SUMMARY_IN)
    outer = fig.add_gridspec(1, 2, width_ratios=(1.45, 1.0), wspace=0.42)
    left = outer[0].subgridspec(max(len(shown), 1), 1, hspace=0.45)
    right = outer[1].subgridspec(2, 1, hspace=0.35)
    first = None
    for row, (k, g) in enumerate(shown):
        ax = fig.add_subplot(left[row], sharex=first)
        first = first or ax
        draw_group_percentiles(ax, tr, metrics, k, g, legend=row == 0)
    if first is not None:
        ax.set_xlabel("time (s)")
    draw_depth(fig.add_subplot(right[0]), tr, metrics, groups, "rms")
    draw_depth(fig.add_subplot(right[1]), tr, metrics, groups, "max")
    n = sum(len(g["followers"]) for g in groups)
    fig.suptitle(f"{scene.get('name', '')}: formation of {n} followers in {len(shown)} group(s)"
                 " (depths from the starting formation)")
    fig.subplots_adjust(left=0.06, right=0.97, top=0.91, bottom=0.07)
    return fig


def formation_detail_figure(tr, scene, metrics):
    """A handful of followers: a column of panels per follower (the paper's figures), and all on a log scale."""
    followers = scene["followers"]
    t, n = tr.t, len(followers)
    any_psi = any(f.get("law") == "lpsi" for f in followers)
    nrows = 4 if any_psi else 3
    fig = plt.figure(figsize=(max(9.0, 5.2 * n), 2.6 * nrows + 0.8))
    gs = fig.add_gridspec(nrows, n)
    start = metrics.get("scoring_start_s")
    log_ax = fig.add_subplot(gs[-1, :])
    for k, f in enumerate(followers):
        fid, p = f["id"], f"f{f['id']}_"
        mode = tr.text(f"r{fid}_mode")
        lpsi = f.get("law") == "lpsi"
        ax_l = fig.add_subplot(gs[0 if lpsi else slice(0, nrows - 2), k])
        axes = [ax_l]
        for j, lid in enumerate(f.get("leaders", [])):
            ax_l.plot(t, tr.num(f"{p}l{lid}_m"), color=f"C{j}", lw=1.4, label=f"l to robot {lid}")
            ax_l.plot(t, tr.num(f"{p}l{lid}_set_m"), "--", color=f"C{j}", lw=1.0, label="set point")
        ax_l.set_ylabel("distance (m)")
        ax_l.set_title(f"robot {fid}: {'l-ψ' if lpsi else 'l-l'} to {', '.join(map(str, f.get('leaders', [])))}")
        if lpsi:
            ax_p = fig.add_subplot(gs[1, k], sharex=ax_l)
            psi_set = wrap(tr.num(f"{p}psi_set_rad"))
            ax_p.plot(t, psi_set + wrap(tr.num(f"{p}psi_rad") - psi_set), color="C2", lw=1.4, label="ψ")
            ax_p.plot(t, psi_set, "--", color="C2", lw=1.0, label="ψ set")
            ax_p.set_ylabel("ψ (rad)")
            axes.append(ax_p)
        ax_e = fig.add_subplot(gs[nrows - 2, k], sharex=ax_l)
        err = tr.num(f"{p}error_m")
        ax_e.plot(t, err * 1e3, color="C3", lw=1.4, label="error")
        ax_e.set_ylabel("error (mm)")
        axes.append(ax_e)
        for ax in axes:
            mark_spans(ax, t, mode == "formation_fallback", "C1", "fallback mode")
            if start is not None:
                ax.axvline(start, color="0.4", ls=":", lw=1.0, label="scoring start")
            ax.grid(True, alpha=0.4)
            ax.legend(loc="upper right" if ax is ax_e else "best", fontsize=8)
        ax_e.set_xlabel("time (s)")
        log_ax.semilogy(t, np.where(err > 0, err * 1e3, np.nan), color=f"C{k}", lw=1.2, label=f"robot {fid}")
    if start is not None:
        log_ax.axvline(start, color="0.4", ls=":", lw=1.0, label="scoring start")
    mark_spans(log_ax, t, tr.text(f"r{scene.get('leader_id')}_mode") == "avoiding", "C3", "leader avoiding")
    if metrics.get("goal_reached") and metrics.get("time_to_goal_s") is not None:
        log_ax.axvline(metrics["time_to_goal_s"], color="C2", ls="--", lw=1.0, label="goal reached")
    log_ax.set(xlabel="time (s)", ylabel="error (mm, log)", title="formation error of every follower")
    log_ax.grid(True, which="both", alpha=0.3)
    log_ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    fig.suptitle(f"{scene.get('name', '')}: formation")
    fig.tight_layout()
    return fig


def save(fig, out, name, tight=False):
    path = os.path.join(out, name)
    fig.savefig(path, dpi=DPI, bbox_inches="tight" if tight else None)
    plt.close(fig)
    return path


def check_scene(scene, path):
    """Checks the scene fields the plots use; returns scene["robots"]."""
    try:
        ids = [r["id"] for r in scene["robots"]]
        if not ids or scene.get("leader_id") not in ids:
            raise ValueError(f"leader_id {scene.get('leader_id')} is not one of the robots")
        float(scene.get("body_radius_m", 0.07))
        for ob in scene.setdefault("obstacles", []):
            float(ob["center_m"][0]) + float(ob["center_m"][1]) + float(ob["radius_m"])
        if scene.get("goal_m") is not None:
            float(scene["goal_m"][0]) + float(scene["goal_m"][1])
        scene["followers"] = scene.get("followers") or []
        # A scene without "groups" (older reports) has one group: leader_id's.
        scene["groups"] = scene.get("groups") or [{"leader_id": scene["leader_id"], "goal_m": scene.get("goal_m"),
                                                   "formation": scene.get("formation")}]
        for g in scene["groups"]:
            if g["leader_id"] not in ids:
                raise ValueError(f"group leader {g['leader_id']} is not a robot")
            if g.get("goal_m") is not None:
                float(g["goal_m"][0]) + float(g["goal_m"][1])
        for f in scene["followers"]:
            if f["id"] not in ids or not all(lid in ids for lid in f["leaders"]):
                raise ValueError(f"follower {f['id']} or one of its leaders is not a robot")
    except KeyError as e:
        raise InputError(f"{path}: missing key {e}") from None
    except (TypeError, ValueError, IndexError) as e:
        raise InputError(f"{path}: malformed scene: {e}") from None
    return scene["robots"]


def main(argv):
    ap = argparse.ArgumentParser(
        description="Plot a swarm-sim run. Reads DIR/trajectories.csv, DIR/scene.json and DIR/metrics.json "
                    "(written by `swarm-sim run SCENARIO --out DIR`) and writes DIR/trajectories.png, "
                    "DIR/tracking.png and, when the formation has followers, DIR/formation.png.",
        epilog="Run with Debian's interpreter: /usr/bin/python3 sim/plot_run.py DIR")
    ap.add_argument("dir", metavar="DIR", help="report directory of one run")
    args = ap.parse_args(argv)
    name = os.path.basename(sys.argv[0]) or "plot_run.py"
    try:
        if not os.path.isdir(args.dir):
            raise InputError(f"{args.dir}: not a directory")
        scene_path, metrics_path = os.path.join(args.dir, "scene.json"), os.path.join(args.dir, "metrics.json")
        scene, metrics = load_json(scene_path), load_json(metrics_path)
        robots = check_scene(scene, scene_path)
        if not all(isinstance(metrics.get(k), (int, float, type(None))) for k in METRIC_NUMBERS):
            raise InputError(f"{metrics_path}: malformed metrics (expected numbers or null)")
        tr = Trajectories(os.path.join(args.dir, "trajectories.csv"))
        written = [plot_trajectories(tr, scene, metrics, robots, args.dir), plot_tracking(tr, scene, metrics, args.dir)]
        if scene["followers"]:
            written.append(plot_formation(tr, scene, metrics, args.dir))
    except InputError as e:
        print(f"{name}: {e}", file=sys.stderr)
        return 1
    except OSError as e:
        print(f"{name}: cannot write plots in {args.dir}: {e.strerror}", file=sys.stderr)
        return 1
    for path in written:
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
