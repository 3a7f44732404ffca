#!/usr/bin/python3
"""Plot one swarm-sim run: reads DIR/trajectories.csv, scene.json and metrics.json, writes PNGs into DIR.

`swarm-sim run SCENARIO --out DIR` calls this as `/usr/bin/python3 sim/plot_run.py DIR` after writing its
report. Outputs:
  trajectories.png  arena view: paths, robot bodies and headings at snapshots, formation links, obstacles
                    (safety circles dashed), goal, reference, and a box with the key metrics
  tracking.png      e1, e2 (m) and e3 (rad) against time when the leader tracks a reference; otherwise the
                    leader's distance to the goal and its speed, with `avoiding` periods shaded
  formation.png     (only with followers) per follower: distances to its leaders against their set points,
                    psi against psi_set (l-psi law), error in mm; and every follower's error on a log scale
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
from matplotlib.patches import Circle  # noqa: E402

DPI = 110
METRIC_NUMBERS = ("time_to_goal_s", "tracking_rms_error_m", "formation_rms_error_m", "formation_max_error_m",
                  "min_obstacle_clearance_m", "min_robot_separation_m", "scoring_start_s")
SNAPSHOTS = 4  # evenly spaced snapshots before the final pose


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


def plot_trajectories(tr, scene, metrics, robots, out):
    ids = [r["id"] for r in robots]
    colour = {rid: f"C{k % 10}" for k, rid in enumerate(ids)}
    leader, radius = scene.get("leader_id"), float(scene.get("body_radius_m", 0.07))
    law = {f["id"]: f for f in scene.get("followers", [])}
    pos = {rid: (tr.num(f"r{rid}_x_m"), tr.num(f"r{rid}_y_m"), tr.num(f"r{rid}_heading_rad")) for rid in ids}
    fig, ax = plt.subplots(figsize=(10, 7.5))
    pts = []  # points the view must include
    for ob in scene.get("obstacles", []):
        (cx, cy), r, rs = ob["center_m"], ob["radius_m"], ob.get("safety_radius_m", ob["radius_m"])
        ax.add_patch(Circle((cx, cy), r, color="0.45", zorder=2))
        ax.add_patch(Circle((cx, cy), rs, fill=False, ls="--", ec="0.45", zorder=2))
        pts += [(cx - rs, cy - rs), (cx + rs, cy + rs)]
    if scene["obstacles"]:  # legend entries for the circles
        ax.plot([], [], "o", color="0.45", ms=9, label="obstacle")
        ax.plot([], [], "--", color="0.45", label="safety radius")
    rx, ry = (tr.num("ref_x_m"), tr.num("ref_y_m")) if "ref_x_m" in tr.cols else (np.full(1, np.nan),) * 2
    if np.isfinite(rx).any():
        ax.plot(rx, ry, ":", color="k", lw=1.2, label="reference (leader's)", zorder=3)
    if scene.get("waypoints_m"):
        w = np.asarray(scene["waypoints_m"], float).reshape(-1, 2)
        ax.plot(w[:, 0], w[:, 1], "k--", marker="D", ms=5, lw=0.8, label="waypoints", zorder=3)
        pts += list(w)
    if scene.get("goal_m") is not None:
        gx, gy = scene["goal_m"]
        ax.plot(gx, gy, "*", color="gold", mec="k", ms=18, label="goal", zorder=6)
        pts.append((gx, gy))
    n = len(tr.t)
    snaps = sorted({int(round(k * (n - 1) / (SNAPSHOTS + 1))) for k in range(1, SNAPSHOTS + 2)})
    for i in snaps:  # formation links, then bodies and headings
        for fid, f in law.items():
            for lid in f.get("leaders", []):
                if fid in pos and lid in pos:
                    ax.plot([pos[fid][0][i], pos[lid][0][i]], [pos[fid][1][i], pos[lid][1][i]],
                            "-", color="0.3", lw=0.7, zorder=4)
        for rid, (x, y, h) in pos.items():
            ax.add_patch(Circle((x[i], y[i]), radius, fc=colour[rid], ec="k", lw=0.6, alpha=0.45, zorder=5))
            ax.annotate("", (x[i] + 2.2 * radius * np.cos(h[i]), y[i] + 2.2 * radius * np.sin(h[i])), (x[i], y[i]),
                        arrowprops=dict(arrowstyle="-|>", color=colour[rid], lw=1.2), zorder=6)
        if leader in pos:  # time label beside the leader, on the side away from most followers
            lx, ly, lh = pos[leader][0][i], pos[leader][1][i], pos[leader][2][i]
            lateral = sum(-np.sin(lh) * (pos[f][0][i] - lx) + np.cos(lh) * (pos[f][1][i] - ly) for f in law if f in pos)
            side = lh - np.pi / 2 if lateral > 1e-3 else lh + np.pi / 2
            c, s = np.cos(side), np.sin(side)
            ax.annotate(f"{tr.t[i]:.0f} s", (lx + 1.3 * radius * c, ly + 1.3 * radius * s), fontsize=8,
                        ha="left" if c > 0.3 else "right" if c < -0.3 else "center",
                        va="bottom" if s > 0.3 else "top" if s < -0.3 else "center", color="0.2", zorder=7,
                        bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.75))
    for rid, (x, y, _) in pos.items():
        f = law.get(rid)
        role = ("leader" if rid == leader else
                f"{'l-ψ' if f.get('law') == 'lpsi' else 'l-l'} to {', '.join(map(str, f['leaders']))}" if f else "")
        ax.plot(x, y, "-", color=colour[rid], lw=1.6, label=f"robot {rid}" + (f" ({role})" if role else ""), zorder=4)
        ax.plot(x[0], y[0], "s", color=colour[rid], mec="k", ms=7, zorder=6)
        pts += list(zip(x, y))
    ax.plot([], [], "s", color="0.6", mec="k", label="start")
    pts = np.asarray(pts, float).reshape(-1, 2)
    pts = pts[np.isfinite(pts).all(axis=1)] if np.isfinite(pts).all(axis=1).any() else np.zeros((1, 2))
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = max(0.3, 0.08 * (hi - lo).max())
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    aspect = (hi[0] - lo[0] + 2 * pad) / (hi[1] - lo[1] + 2 * pad)  # width of the arena over its height
    fig.set_size_inches(min(max(7.0 * aspect, 4.5), 11.0) + 4.0, 7.5)
    ax.set_aspect("equal")
    ax.grid(True, alpha=0.4)
    ax.set(xlabel="x (m)", ylabel="y (m)", title=scene.get("name", "swarm-sim run"))
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=9, borderaxespad=0)
    ax.text(1.02, 0.0, metrics_text(metrics, scene) + f"\nsnapshots: bodies r = {radius:g} m", transform=ax.transAxes,
            va="bottom", ha="left", fontsize=9, family="monospace",
            bbox=dict(boxstyle="round", fc="white", ec="0.6"))
    return save(fig, out, "trajectories.png", tight=True)  # legend and box sit outside


def plot_tracking(tr, scene, metrics, out):
    t, leader, goal = tr.t, scene.get("leader_id"), scene.get("goal_m")
    e1 = tr.num("track_e1_m") if "track_e1_m" in tr.cols else np.full(len(t), np.nan)
    tracking = bool(np.isfinite(e1).any())
    if tracking:  # the paper's tracking-error figure
        rows = [(e1, "e1 along-track (m)"), (tr.num("track_e2_m"), "e2 lateral (m)"),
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
    return save(fig, out, "tracking.png")


def plot_formation(tr, scene, metrics, out):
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
    return save(fig, out, "formation.png")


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
