#!/usr/bin/python3
"""The e-stop matrix (issue 30 item 2, docs/SAFETY.md): real processes on loopback, as docs/DEPLOY.md 7 deploys
them: two swarm-broker peered both ways with state files, `swarm-sim world` (motors on a direct link, off the
brokers, as a real robot's are), three swarm-fw; operators are swarmctl, the Python API and swarm-dashboard,
each run under faketime with its clock 1 h behind, on time or 1 h ahead.

Each case starts with the robots driving (a resume from an operator on time), then plays one order of kill -9,
restart and power-up of the two brokers (one, then the other, both; staggered; down for less or more than the
resume window), with the restarted broker's state file kept, deleted or corrupt, an operator's e-stop or resume
reaching the broker that is up, and the leader power-cycled in between (after that command, or while both brokers
are down: a power cut of the lab). The leader, because a released follower stands in its slot behind a stopped
leader and shows nothing on the wheels. Times scale with the resume window
(--window, 4 s here against a deployment's 30: "staggered by 0-35 s" is 0-1.2 windows).

The invariant, checked on the world's true poses (stamped by the world) all the time: a robot moves only while
the newest engage it could know of (an engage id first seen in force in either broker's cmd/estop word or in its
own state, or its own restart) is older than the newest release seen in a broker's word (only operators issue
releases), give or take `--slack` seconds for the stop to reach the wheels (and for the monitor to read a word). At the end of each case an operator on time resumes through both brokers: every
robot must drive again (the system recovers), then an e-stop must stop them all.

  tests/python/estop_matrix.py                       every pair of two factors' levels in at least one case
  tests/python/estop_matrix.py --cases issue         the three cases issue 30 found (they fail before 3.0)
  tests/python/estop_matrix.py --cases ci            both (what ctest runs)
  tests/python/estop_matrix.py --cases random --count 50 --seed 7
  tests/python/estop_matrix.py --build /other/build --python /other/python   another tree's programs
Exit status: 0 if every case held, 1 if any broke the invariant or did not recover, 2 on bad usage.
"""
import argparse
import itertools
import json
import math
import os
import random
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from shutil import rmtree, which
from dataclasses import dataclass, field

import zmq

TOP = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
sys.path.insert(0, os.path.join(TOP, "python"))  # the monitor decodes with this tree's code (reads 1.x to 3.x)
from jetswarm import messages as m  # noqa: E402
from jetswarm.wire import EstopCmd as wire_estop  # noqa: E402

SCENARIO = os.path.join(TOP, "scenarios", "ci_short_goal.toml")  # three robots in a column
LEADER = 1  # the column's leader in SCENARIO
FAR_GOAL = (60.0, 1.0)  # never reached in a run: a robot released is a robot driving
CLOCKS = {"-1h": "-1h", "0": None, "+1h": "+1h"}
MOVING_MPS = 0.02  # truth speed above which a robot's wheels turn
MOVING_RADPS = 0.3


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class Tree:
    build: str
    python: str

    def bin(self, rel: str) -> str:
        return os.path.join(self.build, rel)


class Broker:
    """One swarm-broker on fixed loopback ports (a restart takes the same), with --peer and a state file."""

    def __init__(self, tree: Tree, name: str, run_dir: str, window_s: int):
        self.tree, self.name, self.window_s = tree, name, window_s
        self.frontend = f"tcp://127.0.0.1:{free_port()}"
        self.backend = f"tcp://127.0.0.1:{free_port()}"
        self.state = os.path.join(run_dir, f"broker_{name}.state")
        self.log = os.path.join(run_dir, f"broker_{name}.log")
        self.peer: "Broker" = None
        self.proc = None

    def up(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def start(self) -> None:
        args = [self.tree.bin("broker/swarm-broker"), "--frontend", self.frontend, "--backend", self.backend,
                "--state", self.state, "--peer", self.peer.backend, "--peer-wait", "1",
                "--estop-resume-window", str(self.window_s), "--log-level", "info"]
        with open(self.log, "a") as log:
            self.proc = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT)

    def kill(self) -> None:
        if self.up():
            self.proc.send_signal(signal.SIGKILL)
            self.proc.wait()

    def spoil_file(self, how: str) -> None:
        if how == "deleted" and os.path.exists(self.state):
            os.remove(self.state)
        elif how == "corrupt":
            with open(self.state, "wb") as f:
                f.write(os.urandom(97))


class Monitor(threading.Thread):
    """Reads both brokers' backends: the world's true poses, robots' states, the brokers' cmd/estop words."""

    def __init__(self, backends: list[str]):
        super().__init__(daemon=True)
        self.ctx = zmq.Context()
        self.sub = self.ctx.socket(zmq.SUB)
        for be in backends:
            self.sub.connect(be)
        for t in (b"sim/truth", b"state/", m.ESTOP_TOPIC.encode()):
            self.sub.setsockopt(zmq.SUBSCRIBE, t)
        self.lock = threading.Lock()
        self.last: dict[int, tuple] = {}  # robot -> (t, x, y, heading) of its last true pose
        self.moving: dict[int, list[float]] = {}  # robot -> times it was seen moving
        self.word_engages: dict[int, float] = {}  # engage id -> first seen in force in a broker's cmd/estop word
        self.state_engages: dict[int, dict[int, float]] = {}  # robot -> engage id -> first seen in its state
        self.releases: dict = {}  # release (a 3.0 id, or ("2.x", seq)) -> first seen in a broker's word
        self.stop_flag = False

    def run(self) -> None:
        while not self.stop_flag:
            if not self.sub.poll(50):
                continue
            frames = self.sub.recv_multipart()
            if len(frames) == 2:
                self.take(frames[0].decode(errors="replace"), frames[1], time.monotonic())

    def take(self, topic: str, payload: bytes, now: float) -> None:
        try:
            msg = m.decode("poses" if topic == "sim/truth" else topic, payload)
        except m.DecodeError:
            if topic == m.ESTOP_TOPIC:  # a 2.x release (a 3.0 reader refuses it): still a release seen
                with self.lock:
                    self.releases.setdefault(("2.x", wire_estop.EstopCmd.GetRootAs(payload, 0).Seq()), now)
            return
        with self.lock:
            if topic == "sim/truth":  # stamped by the world (this host's CLOCK_MONOTONIC): arrival order is not
                for r in msg.robots:     # capture order when two brokers deliver
                    self.take_truth(r, msg.capture_time_s)
            elif isinstance(msg, m.EstopCmd):
                for e in msg.engages:
                    self.word_engages.setdefault(e, now)
                for r in msg.releases:
                    self.releases.setdefault(r, now)
            elif isinstance(msg, m.State):
                seen = self.state_engages.setdefault(msg.id, {})
                for e in msg.estop_engages:
                    seen.setdefault(e, now)

    def take_truth(self, r, at: float) -> None:
        prev = self.last.get(r.id)
        if prev is not None and at <= prev[0]:
            return  # a copy through the other broker, or older
        self.last[r.id] = (at, r.x_m, r.y_m, r.heading_rad)
        if prev is None or at - prev[0] > 0.5:
            return
        dt = at - prev[0]
        speed = math.hypot(r.x_m - prev[1], r.y_m - prev[2]) / dt
        turn = abs(math.remainder(r.heading_rad - prev[3], 2 * math.pi)) / dt
        if speed > MOVING_MPS or turn > MOVING_RADPS:
            self.moving.setdefault(r.id, []).append(at)

    def moved_since(self, robot: int, t: float) -> bool:
        with self.lock:
            return any(x >= t for x in self.moving.get(robot, []))

    def dump(self, path: str) -> None:
        """What the monitor saw, for a look after a failure (monotonic seconds)."""
        with open(path, "w") as f:
            json.dump({"moving": self.moving, "word_engages": {f"{k:x}": v for k, v in self.word_engages.items()},
                       "state_engages": {r: {f"{k:x}": v for k, v in e.items()} for r, e in self.state_engages.items()},
                       "releases": {str(k): v for k, v in self.releases.items()}}, f)

    def close(self) -> None:
        self.stop_flag = True
        self.join(2)
        self.sub.close(0)
        self.ctx.term()


@dataclass
class Operator:
    tool: str  # swarmctl, python, dashboard
    clock: str  # -1h, 0, +1h


class Rig:
    """The two brokers, the world, the robots, the monitor, and the log of what operators sent when."""

    def __init__(self, tree: Tree, run_dir: str, window_s: int):
        self.tree, self.run_dir, self.window_s = tree, run_dir, window_s
        self.a = Broker(tree, "a", run_dir, window_s)
        self.b = Broker(tree, "b", run_dir, window_s)
        self.a.peer, self.b.peer = self.b, self.a
        self.frontends = f"{self.a.frontend},{self.b.frontend}"
        self.backends = f"{self.a.backend},{self.b.backend}"
        self.world = None
        self.robots: dict[int, subprocess.Popen] = {}
        self.configs: dict[int, str] = {}
        self.restarted: dict[int, list[float]] = {}
        self.hung: list[str] = []  # operators that did not end (a failure of the case)
        self.resuming: list[tuple[float, float]] = []  # when operators' resumes ran (monotonic start, end)
        self.monitor = Monitor([self.a.backend, self.b.backend])

    def broker(self, name: str) -> Broker:
        return self.a if name == "a" else self.b

    def start(self) -> None:
        self.a.start()
        self.b.start()
        robots_dir = os.path.join(self.run_dir, "robots")
        args = [self.tree.bin("sim/swarm-sim"), "world", SCENARIO, "--frontend", self.frontends, "--backend",
                self.backends, "--wheels-bind", "tcp://127.0.0.1:*", "--robot-configs", robots_dir]
        self.world = self.popen(args, "world.log")
        deadline = time.monotonic() + 20
        while len(self.list_configs(robots_dir)) < 3 and time.monotonic() < deadline:
            time.sleep(0.1)
        time.sleep(0.3)
        for rid, cfg in self.list_configs(robots_dir).items():
            self.configs[rid] = cfg
            self.start_robot(rid)
        self.monitor.start()
        ctl = [self.tree.bin("operator/swarmctl/swarmctl"), "--frontend", self.frontends, "--backend", self.backends,
               "--timeout", "15"]
        for args in (["formation", "--scenario", SCENARIO],
                     ["goal", str(FAR_GOAL[0]), str(FAR_GOAL[1]), "--speed", "0.15"]):
            p = subprocess.run(ctl + args, capture_output=True, text=True, timeout=60)
            if p.returncode != 0:
                raise RuntimeError(f"swarmctl {args[0]}: {p.stdout}{p.stderr} (logs in {self.run_dir})")

    @staticmethod
    def list_configs(d: str) -> dict[int, str]:
        if not os.path.isdir(d):
            return {}
        return {int(f[6:-5]): os.path.join(d, f) for f in os.listdir(d) if f.startswith("robot_") and f.endswith(".toml")}

    def popen(self, args: list[str], log_name: str, env=None) -> subprocess.Popen:
        with open(os.path.join(self.run_dir, log_name), "a") as log:
            return subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, env=env)

    def start_robot(self, rid: int) -> None:
        self.robots[rid] = self.popen([self.tree.bin("firmware/app/swarm-fw"), "--config", self.configs[rid],
                                       "--log-level", "info", "run"], f"robot_{rid}.log")

    def restart_robot(self, rid: int) -> None:
        """A power cycle: kill -9 (the board stops the motors on its own), then a new process."""
        self.robots[rid].send_signal(signal.SIGKILL)
        self.robots[rid].wait()
        self.restarted.setdefault(rid, []).append(time.monotonic())
        self.start_robot(rid)

    def stop(self) -> None:
        self.monitor.close()
        procs = list(self.robots.values()) + [self.world, self.a.proc, self.b.proc]
        for p in procs:
            if p is not None and p.poll() is None:
                p.terminate()
        for p in procs:
            if p is not None:
                try:
                    p.wait(5)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()

    # -- operators -----------------------------------------------------------------------------------------------

    def env_for(self, op: Operator) -> dict:
        # The wall clock is off, as on a laptop set wrong; CLOCK_MONOTONIC is left alone (faked, it also moves
        # the deadlines of timed waits the kernel keeps: a Condition.wait never ends, an artefact of faketime).
        env = dict(os.environ, PYTHONPATH=self.tree.python, PYTHONDONTWRITEBYTECODE="1",
                   FAKETIME_DONT_FAKE_MONOTONIC="1")
        env.pop("LD_PRELOAD", None)
        return env

    def clocked(self, op: Operator, args: list[str]) -> list[str]:
        return (["faketime", "-f", CLOCKS[op.clock]] if CLOCKS[op.clock] else []) + args

    def command(self, op: Operator, action: str, reach: list[Broker], confirm_s: float = 2.0) -> None:
        """An operator's e-stop or resume through the brokers in `reach`. A resume's run is kept: only a release
        first seen while an operator resumed was issued by one (a 2.x broker re-stamps its old release)."""
        start = time.monotonic()
        self.send(op, action, reach, confirm_s)
        if action == "resume":
            self.resuming.append((start, time.monotonic()))

    def send(self, op: Operator, action: str, reach: list[Broker], confirm_s: float) -> None:
        fe = ",".join(b.frontend for b in reach)
        be = ",".join(b.backend for b in reach)
        if op.tool == "swarmctl":
            args = [self.tree.bin("operator/swarmctl/swarmctl"), "--frontend", fe, "--backend", be,
                    "--timeout", str(confirm_s), action]
        elif op.tool == "python":
            args = ["/usr/bin/python3", "-c", PYTHON_OPERATOR, fe, be, action, str(confirm_s)]
        else:
            return self.dashboard(op, action, fe, be, confirm_s)
        try:
            p = subprocess.run(self.clocked(op, args), env=self.env_for(op), capture_output=True, text=True,
                               timeout=confirm_s + 20)
        except subprocess.TimeoutExpired:
            self.hung.append(f"{op.tool}@{op.clock} {action} did not end within {confirm_s + 20:.0f} s")
            return
        self.note(f"{op.tool}@{op.clock} {action} via {[b.name for b in reach]}: rc {p.returncode}")

    def dashboard(self, op: Operator, action: str, fe: str, be: str, confirm_s: float) -> None:
        """swarm-dashboard started for this operator (it listens a moment, as an open page has), one POST."""
        args = [self.tree.bin("operator/dashboard/swarm-dashboard"), "--frontend", fe, "--backend", be,
                "--listen", "127.0.0.1:0", "--no-token"]
        p = subprocess.Popen(self.clocked(op, args), env=self.env_for(op), stdout=subprocess.PIPE,
                             stderr=subprocess.DEVNULL, text=True)
        try:
            url = next((ln.split()[1] for ln in iter(p.stdout.readline, "") if ln.startswith("url ")), None)
            if url is None:
                raise RuntimeError("swarm-dashboard printed no url")
            time.sleep(1.0)  # the page has been open a moment: the dashboard has heard the robots
            req = urllib.request.Request(url.rstrip("/") + f"/api/{action}", data=b"{}", method="POST",
                                         headers={"Content-Type": "application/json"})
            with urllib.request.urlopen(req, timeout=5) as r:
                self.note(f"dashboard@{op.clock} {action}: HTTP {r.status}")
            time.sleep(confirm_s / 2)  # it repeats the command until confirmed; give it time to
        finally:
            p.terminate()
            p.wait(5)

    def note(self, line: str) -> None:
        with open(os.path.join(self.run_dir, "matrix.log"), "a") as f:
            f.write(f"{time.monotonic():.3f} {line}\n")


# An operator on the Python API, as a lab's script runs it: connect, send, wait for the confirmation.
PYTHON_OPERATOR = """
import sys, jetswarm
fe, be, action, confirm_s = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4])
with jetswarm.connect(fe, be) as swarm:
    cmd = swarm.estop() if action == "estop" else swarm.resume()
    try:
        cmd.confirmed(confirm_s)
    except Exception as e:
        print(type(e).__name__, e)
"""


# -- the cases ---------------------------------------------------------------------------------------------------

FACTORS = {
    # the order the brokers go down and come back (X is `first`, Y the other)
    "order": ["one", "both-first-back-first", "both-last-back-first", "both-at-once"],
    "first": ["a", "b"],
    "file": ["kept", "deleted", "corrupt"],  # X's state file while it is down
    "stagger": [0.0, 0.3, 0.9, 1.2],  # windows between the two brokers' starts
    "down": [0.1, 1.4],  # windows the brokers stay down (more than 1: a power-up)
    "tool": ["swarmctl", "python", "dashboard"],
    "clock": ["-1h", "0", "+1h"],
    "action": ["estop", "resume"],  # what that operator sends, through Y only
    # The leader (robot 1) power-cycled after it, or with both brokers down (a power cut of the lab). The
    # leader: released, it drives, where a released follower stands in its slot behind a stopped leader.
    "restart": [False, True],
    "prelude": [False, True],  # X down first while an e-stop and a resume go through Y (X's file older)
}


@dataclass
class Case:
    order: str
    first: str
    file: str
    stagger: float
    down: float
    tool: str
    clock: str
    action: str
    restart: bool
    prelude: bool
    name: str = ""

    def describe(self) -> str:
        return ", ".join(f"{k} {getattr(self, k)}" for k in FACTORS)


def pairwise(seed: int = 1, candidates: int = 60) -> list[Case]:
    """A covering set: every pair of two factors' levels in at least one case (greedy, deterministic)."""
    rng = random.Random(seed)
    names = list(FACTORS)
    todo = {(f, a, g, b) for f, g in itertools.combinations(names, 2) for a in FACTORS[f] for b in FACTORS[g]}
    cases = []
    while todo:
        def gain(c):
            return sum((f, c[f], g, c[g]) in todo for f, g in itertools.combinations(names, 2))
        pool = [{f: rng.choice(v) for f, v in FACTORS.items()} for _ in range(candidates)]
        f, a, g, b = min(todo, key=repr)  # the first pair left is always in the pool
        pool.append({**pool[0], f: a, g: b})
        best = max(pool, key=gain)
        todo -= {(f, best[f], g, best[g]) for f, g in itertools.combinations(names, 2)}
        cases.append(Case(**best, name=f"pairwise {len(cases) + 1}"))
    return cases


def issue_cases() -> list[Case]:
    """The three ways robots drove off with no operator before protocol 3.0 (issue 30)."""
    return [
        Case("both-at-once", "a", "kept", 0.75, 1.4, "swarmctl", "0", "resume", True, True,
             "staggered power-up, the later broker's file holding a newer release"),
        Case("one", "b", "kept", 0.0, 0.1, "python", "-1h", "estop", True, False,
             "an operator's clock 1 h behind, a robot restarted, the other broker back"),
        Case("both-first-back-first", "b", "kept", 1.0, 0.1, "swarmctl", "0", "estop", False, False,
             "both brokers down in turn, the e-stop reaching one, the other back alone inside the window"),
    ]


ON_TIME = Operator("swarmctl", "0")


def play(rig: Rig, c: Case) -> None:
    """The case's faults, from robots driving to both brokers up again."""
    w = rig.window_s
    x, y = (rig.a, rig.b) if c.first == "a" else (rig.b, rig.a)
    if c.prelude:
        x.kill()
        rig.command(ON_TIME, "estop", [y])
        rig.command(ON_TIME, "resume", [y])
    if c.action == "resume":
        rig.command(ON_TIME, "estop", [b for b in (x, y) if b.up()])
    if c.order != "both-at-once":
        x.kill()
    rig.command(Operator(c.tool, c.clock), c.action, [y])
    if c.order == "one":
        if c.restart:
            rig.restart_robot(LEADER)
        x.spoil_file(c.file)
        time.sleep(c.down * w)
        x.start()
        return
    x.kill()
    y.kill()
    if c.restart:  # a power cut of the lab: the robot restarts with both brokers down
        rig.restart_robot(LEADER)
    x.spoil_file(c.file)
    time.sleep(c.down * w)
    first, second = (y, x) if c.order == "both-last-back-first" else (x, y)
    first.start()
    time.sleep(c.stagger * w)
    second.start()


@dataclass
class Verdict:
    broke: list[str] = field(default_factory=list)
    stop_s: float = 0.0  # the longest a robot moved after an engage it could know of (within the slack)


def newest_engage(rig: Rig, robot: int, t: float) -> tuple[float, str]:
    """The newest engage robot `robot` could know of at t: (when, what)."""
    mon = rig.monitor
    times = [(e, f"engage {i:x} in a broker's word") for i, e in mon.word_engages.items() if e <= t]
    times += [(e, f"engage {i:x} in its state") for i, e in mon.state_engages.get(robot, {}).items() if e <= t]
    times += [(e, "its restart") for e in rig.restarted.get(robot, []) if e <= t]
    return max(times, default=(-1.0, "none"))


def by_operator(rig: Rig, seen: float, slack_s: float) -> bool:
    """A release first seen at `seen` came from an operator's resume (seen while one ran, give or take)."""
    return any(start <= seen <= end + slack_s for start, end in rig.resuming)


def judge(rig: Rig, since: float, until: float, slack_s: float) -> Verdict:
    """The invariant over [since, until] on every moving sample of every robot."""
    v = Verdict()
    with rig.monitor.lock:
        for robot, times in rig.monitor.moving.items():
            for t in (t for t in times if since <= t <= until):
                e, what = newest_engage(rig, robot, t)
                # The monitor hears a word when it reads it, later than a robot may: a release counts from
                # `slack_s` before the monitor saw it (engages count from when it saw them: later, never earlier).
                resumed = max((r for r in rig.monitor.releases.values()
                               if r - slack_s <= t and by_operator(rig, r, slack_s)), default=-2.0)
                if resumed > e or e < 0:
                    continue
                if t - e > slack_s:
                    v.broke.append(f"robot {robot} moved at {t:.3f}, {t - e:.2f} s after {what} with no resume since")
                    break
                v.stop_s = max(v.stop_s, t - e)
    return v


def all_drive(rig: Rig, since: float, within_s: float) -> list[str]:
    """[] once every robot has moved since `since`; else what did not, after `within_s`."""
    ids = sorted(rig.robots)
    deadline = since + within_s
    while time.monotonic() < deadline and not all(rig.monitor.moved_since(r, since) for r in ids):
        time.sleep(0.1)
    return [f"robot {r} did not drive within {within_s:.0f} s of a resume through both brokers"
            for r in ids if not rig.monitor.moved_since(r, since)]


def recovers(rig: Rig, slack_s: float) -> list[str]:
    """Both brokers up, then an operator on time resumes: every robot drives; an e-stop: every robot stops."""
    exited = [f"broker {b.name} exited (see {b.log})" for b in (rig.a, rig.b) if b.proc and b.proc.poll() is not None]
    for b in (rig.a, rig.b):
        if not b.up():
            b.start()
    time.sleep(1.5)  # each broker has followed its peer
    t0 = time.monotonic()
    rig.command(ON_TIME, "resume", [rig.a, rig.b], confirm_s=5.0)
    failed = all_drive(rig, t0, 10.0)
    rig.command(ON_TIME, "estop", [rig.a, rig.b])
    time.sleep(slack_s + 0.5)
    return exited + failed


def run_case(rig: Rig, c: Case, slack_s: float) -> Verdict:
    """From robots e-stopped (as the last case left them) to driving, the case, and the recovery."""
    t0 = time.monotonic()
    rig.note(f"case {c.name}: {c.describe()}")
    rig.hung.clear()
    rig.command(ON_TIME, "resume", [rig.a, rig.b], confirm_s=3.0)
    failed = all_drive(rig, t0, 10.0)
    if failed:
        return Verdict(broke=[f"before the case: {failed[0]}"] + recovers(rig, slack_s))
    play(rig, c)
    v = judge(rig, t0, time.monotonic(), slack_s)
    v.broke += recovers(rig, slack_s)
    end = judge(rig, t0, time.monotonic(), slack_s)
    v.broke += [b for b in end.broke if b not in v.broke]
    v.stop_s = max(v.stop_s, end.stop_s)
    v.broke += rig.hung
    return v


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cases", choices=["pairwise", "issue", "ci", "random"], default="pairwise")
    ap.add_argument("--count", type=int, default=20, help="with --cases random: how many")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--window", type=int, default=4, help="the brokers' --estop-resume-window, s")
    ap.add_argument("--slack", type=float, default=0.5, help="s an engage may take to stop the wheels")
    ap.add_argument("--build", default=os.environ.get("JETSWARM_BUILD", os.path.join(TOP, "build")))
    ap.add_argument("--python", default=os.path.join(TOP, "python"), help="the operators' Python API")
    ap.add_argument("--keep", action="store_true", help="keep the run folder (logs) even when every case held")
    ap.add_argument("--only", type=int, nargs="*", help="run only these cases of the set (1-based)")
    a = ap.parse_args(argv)
    if which("faketime") is None:
        print("estop_matrix: faketime missing (scripts/setup installs it): skipped")
        return 77
    if a.cases == "random":
        rng = random.Random(a.seed)
        cases = [Case(**{f: rng.choice(v) for f, v in FACTORS.items()}, name=f"random {i + 1}")
                 for i in range(a.count)]
    else:
        cases = (issue_cases() if a.cases != "pairwise" else []) + (pairwise(a.seed) if a.cases != "issue" else [])
    if a.only:
        cases = [cases[i - 1] for i in a.only]
    run_dir = tempfile.mkdtemp(prefix="jetswarm-estop-matrix-")
    rig = Rig(Tree(a.build, a.python), run_dir, a.window)
    broke, worst = 0, 0.0
    try:
        rig.start()
        for i, c in enumerate(cases, 1):
            v = run_case(rig, c, a.slack)
            worst = max(worst, v.stop_s)
            status = "held" if not v.broke else "BROKE: " + "; ".join(v.broke)
            broke += bool(v.broke)
            print(f"[{i}/{len(cases)}] {c.name} ({c.describe()}): {status}", flush=True)
    finally:
        rig.stop()
        rig.monitor.dump(os.path.join(run_dir, "monitor.json"))
    print(f"estop_matrix: {len(cases) - broke} of {len(cases)} cases held (logs in {run_dir})")
    if a.cases in ("pairwise", "ci") and not broke:
        print(f"FAULT_ROW|two brokers, e-stop matrix ({len(cases)} cases: every pair of {len(FACTORS)} factors' "
              f"levels: orders of kill -9 and power-up, files kept/deleted/corrupt, operators +-1 h, robots "
              f"restarted)|each robot's e-stop latch: no robot moves after an engage it could know of until a "
              f"resume; longest stop after one|{worst:.3f} s")
    if not broke and not a.keep:
        rmtree(run_dir, ignore_errors=True)
    return 1 if broke else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
