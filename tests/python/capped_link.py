#!/usr/bin/python3
"""A downlink too slow for the bus (issue 33 item 5, docs/SAFETY.md): real processes in two network namespaces
of their own, joined by a veth pair, the camera PC's side of it shaped by a token-bucket qdisc as a Wi-Fi access
point's downlink would be.

  camera PC namespace: swarm-broker, swarm-sim world (ci_short_goal: three robots in a column), swarmctl and
                       this monitor (the world's true poses and the robots' states, read on the broker's backend)
  robots namespace:    three swarm-fw on the sim board, their bus and their wheels' link through the veth

The robots drive; the downlink is capped at --rate (8 kbit/s: a tenth of what the three robots' poses and states
need) for --capped seconds, then the cap is lifted. Checked: every robot stops within --stop-within seconds of
the cap (its poses arrive older than pose_timeout_s: the stale stop, never driving on old poses), no wheel turns
for the rest of the capped time, every robot says `stale` in its state (the uplink's TCP acknowledgements queue
behind the capped downlink: that state may come after the lift), and every robot drives again within
--recover-within seconds of the lift (the queued poses are old: refused, until fresh ones come).

Needs root (namespaces, tc); exits 77 (skipped) without. Nothing is left behind: the namespaces, and with them
the veth pair and every process started in them, are removed on the way out.
  tests/python/capped_link.py [--build DIR] [--rate 8kbit] [--capped 8] [--stop-within 2] [--recover-within 20]
Exit status: 0 if it held, 1 if not, 2 on bad usage, 77 when it cannot run here.
"""
import argparse
import math
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time

TOP = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
SCENARIO = os.path.join(TOP, "scenarios", "ci_short_goal.toml")  # three robots in a column
FAR_GOAL = (60.0, 1.0)  # never reached in a run: a robot released is a robot driving
MOVING_MPS = 0.02  # truth speed above which a robot's wheels turn


def run(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(list(args), capture_output=True, text=True, check=check)


# -- outside: the namespaces ----------------------------------------------------------------------------------

def outside(a: argparse.Namespace) -> int:
    if os.geteuid() != 0 or not shutil.which("ip") or not shutil.which("tc"):
        print("capped_link: needs root, ip and tc (network namespaces, a tbf qdisc): skipped")
        return 77
    tag = f"{os.getpid() % 100000}"
    cam, bots = f"jscam{tag}", f"jsbot{tag}"
    dev_cam, dev_bots = f"jsc{tag}", f"jsr{tag}"
    net = f"10.{200 + os.getpid() % 50}.{os.getpid() % 250}"
    try:
        for ns in (cam, bots):
            run("ip", "netns", "add", ns)
            run("ip", "-n", ns, "link", "set", "lo", "up")
        run("ip", "link", "add", dev_cam, "netns", cam, "type", "veth", "peer", "name", dev_bots, "netns", bots)
        run("ip", "-n", cam, "addr", "add", f"{net}.1/30", "dev", dev_cam)
        run("ip", "-n", bots, "addr", "add", f"{net}.2/30", "dev", dev_bots)
        run("ip", "-n", cam, "link", "set", dev_cam, "up")
        run("ip", "-n", bots, "link", "set", dev_bots, "up")
        inner = ["ip", "netns", "exec", cam, "/usr/bin/python3", os.path.abspath(__file__), "--inside",
                 "--bots-netns", bots, "--dev", dev_cam, "--ip", f"{net}.1"] + a.passthrough
        return subprocess.run(inner).returncode
    except subprocess.CalledProcessError as e:
        print(f"capped_link: setting up the namespaces failed: {' '.join(e.cmd)}: {e.stderr.strip()}")
        return 77 if "Operation not permitted" in e.stderr else 1
    finally:
        for ns in (cam, bots):
            pids = run("ip", "netns", "pids", ns, check=False).stdout.split()
            for pid in pids:
                try:
                    os.kill(int(pid), 9)
                except (ProcessLookupError, ValueError):
                    pass
            run("ip", "netns", "del", ns, check=False)


# -- inside the camera PC's namespace -------------------------------------------------------------------------

class Monitor(threading.Thread):
    """The world's true poses (when each robot moved) and the robots' modes, on the broker's backend."""

    def __init__(self, backend: str):
        super().__init__(daemon=True)
        sys.path.insert(0, os.path.join(TOP, "python"))
        import zmq
        from jetswarm import messages as m
        self.m, self.zmq = m, zmq
        self.ctx = zmq.Context()
        self.sub = self.ctx.socket(zmq.SUB)
        self.sub.connect(backend)
        for t in (b"sim/truth", b"state/"):
            self.sub.setsockopt(zmq.SUBSCRIBE, t)
        self.lock = threading.Lock()
        self.last: dict[int, tuple] = {}
        self.moving: dict[int, list[float]] = {}
        self.modes: dict[int, list[tuple[float, str]]] = {}
        self.stop_flag = False

    def run(self) -> None:
        while not self.stop_flag:
            if not self.sub.poll(50):
                continue
            frames = self.sub.recv_multipart()
            if len(frames) != 2:
                continue
            topic, now = frames[0].decode(errors="replace"), time.monotonic()
            try:
                msg = self.m.decode("poses" if topic == "sim/truth" else topic, frames[1])
            except self.m.DecodeError:
                continue
            with self.lock:
                if topic == "sim/truth":
                    for r in msg.robots:
                        self.take_truth(r, msg.capture_time_s)
                elif isinstance(msg, self.m.State):
                    self.modes.setdefault(msg.id, []).append((now, msg.mode))

    def take_truth(self, r, at: float) -> None:
        prev = self.last.get(r.id)
        self.last[r.id] = (at, r.x_m, r.y_m)
        if prev is not None and 0 < at - prev[0] < 0.5:
            if math.hypot(r.x_m - prev[1], r.y_m - prev[2]) / (at - prev[0]) > MOVING_MPS:
                self.moving.setdefault(r.id, []).append(at)

    def moved(self, robot: int, since: float, until: float = math.inf) -> list[float]:
        with self.lock:
            return [t for t in self.moving.get(robot, []) if since <= t <= until]

    def said(self, robot: int, mode: str, since: float) -> bool:
        with self.lock:
            return any(t >= since and m == mode for t, m in self.modes.get(robot, []))

    def close(self) -> None:
        self.stop_flag = True
        self.join(2)
        self.sub.close(0)
        self.ctx.term()


def free_port() -> int:
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(what, within_s: float) -> bool:
    deadline = time.monotonic() + within_s
    while time.monotonic() < deadline:
        if what():
            return True
        time.sleep(0.1)
    return what()


def inside(a: argparse.Namespace) -> int:
    run_dir = tempfile.mkdtemp(prefix="jetswarm-capped-link-")
    fe, be = f"tcp://{a.ip}:{free_port()}", f"tcp://{a.ip}:{free_port()}"
    procs: list[subprocess.Popen] = []

    def start(args: list[str], log: str) -> None:
        with open(os.path.join(run_dir, log), "a") as f:
            procs.append(subprocess.Popen(args, stdout=f, stderr=subprocess.STDOUT))

    def ctl(*args: str) -> None:
        p = run(os.path.join(a.build, "operator/swarmctl/swarmctl"), "--frontend", fe, "--backend", be,
                "--timeout", "15", *args, check=False)
        if p.returncode != 0:
            raise RuntimeError(f"swarmctl {args[0]}: {p.stdout}{p.stderr}")

    monitor = Monitor(be)
    failed: list[str] = []
    try:
        start([os.path.join(a.build, "broker/swarm-broker"), "--frontend", fe, "--backend", be], "broker.log")
        robots_dir = os.path.join(run_dir, "robots")
        start([os.path.join(a.build, "sim/swarm-sim"), "world", SCENARIO, "--frontend", fe, "--backend", be,
               "--wheels-bind", f"tcp://{a.ip}:*", "--robot-configs", robots_dir], "world.log")
        configs = lambda: sorted(f for f in os.listdir(robots_dir) if f.endswith(".toml")) \
            if os.path.isdir(robots_dir) else []
        if not wait_for(lambda: len(configs()) == 3, 20):
            raise RuntimeError("swarm-sim world wrote no robot configs")
        time.sleep(0.3)
        ids = []
        for cfg in configs():
            ids.append(int(cfg[6:-5]))
            start(["ip", "netns", "exec", a.bots_netns, os.path.join(a.build, "firmware/app/swarm-fw"), "--config",
                   os.path.join(robots_dir, cfg), "--log-level", "info", "run"], f"robot_{ids[-1]}.log")
        monitor.start()
        ctl("formation", "--scenario", SCENARIO)
        ctl("goal", str(FAR_GOAL[0]), str(FAR_GOAL[1]), "--speed", "0.15")
        t0 = time.monotonic()
        ctl("resume")
        if not wait_for(lambda: all(monitor.moved(r, t0) for r in ids), 20):
            raise RuntimeError("the robots did not drive on the uncapped link")
        time.sleep(2.0)

        run("tc", "qdisc", "add", "dev", a.dev, "root", "tbf", "rate", a.rate, "burst", "1600", "latency", "10s")
        t_cap = time.monotonic()
        time.sleep(a.capped)
        t_lift = time.monotonic()
        run("tc", "qdisc", "del", "dev", a.dev, "root")
        stopped = {r: max(monitor.moved(r, t_cap, t_lift), default=t_cap) - t_cap for r in ids}
        for r in ids:
            if stopped[r] > a.stop_within:
                failed.append(f"robot {r} moved {stopped[r]:.2f} s after the cap (bound {a.stop_within} s)")
        recovered = wait_for(lambda: all(monitor.moved(r, t_lift) for r in ids), a.recover_within)
        # Its states may wait for the lift: the uplink's TCP acknowledgements queue behind the capped downlink.
        for r in ids:
            if not monitor.said(r, "stale", t_cap):
                failed.append(f"robot {r} never said 'stale' in its state (while capped or after)")
        recover_s = max((min(monitor.moved(r, t_lift), default=math.inf) - t_lift for r in ids), default=math.inf)
        if not recovered:
            failed.append(f"not every robot drove again within {a.recover_within} s of the lift")
        print(f"capped at {a.rate} for {a.capped:.0f} s: last wheel turn after the cap "
              + ", ".join(f"robot {r} {stopped[r]:.2f} s" for r in ids) + f"; all driving again {recover_s:.2f} s "
              f"after the lift")
        if not failed:
            print(f"FAULT_ROW|downlink capped at {a.rate}, below what the bus needs (a tbf qdisc on a veth between "
                  f"network namespaces, 3 robots driving)|each robot's stale-pose stop: its poses come older than "
                  f"pose_timeout_s; longest from the cap to a robot's last wheel turn (all drive again "
                  f"{recover_s:.1f} s after the lift)|{max(stopped.values()):.3f} s")
    except RuntimeError as e:
        failed.append(str(e))
    finally:
        monitor.close()
        for p in procs:
            p.terminate()
        for p in procs:
            try:
                p.wait(5)
            except subprocess.TimeoutExpired:
                p.kill()
    for f in failed:
        print("FAILED:", f)
    print(f"capped_link: {'held' if not failed else 'FAILED'} (logs in {run_dir})")
    if not failed:
        shutil.rmtree(run_dir, ignore_errors=True)
    return 1 if failed else 0


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build", default=os.environ.get("JETSWARM_BUILD", os.path.join(TOP, "build")))
    ap.add_argument("--rate", default="8kbit", help="the capped downlink, as tc's tbf takes it")
    ap.add_argument("--capped", type=float, default=8.0, help="seconds the cap lasts")
    ap.add_argument("--stop-within", type=float, default=2.0, help="s after the cap by which every wheel is still")
    ap.add_argument("--recover-within", type=float, default=20.0, help="s after the lift by which all drive")
    ap.add_argument("--inside", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--bots-netns", help=argparse.SUPPRESS)
    ap.add_argument("--dev", help=argparse.SUPPRESS)
    ap.add_argument("--ip", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    for name in ("capped", "stop_within", "recover_within"):
        v = getattr(a, name)
        if not (math.isfinite(v) and 0 < v <= 600):
            ap.error(f"--{name.replace('_', '-')} must be in (0, 600] s, got {v}")
    if a.inside:
        return inside(a)
    a.passthrough = ["--build", a.build, "--rate", a.rate, "--capped", str(a.capped), "--stop-within",
                     str(a.stop_within), "--recover-within", str(a.recover_within)]
    return outside(a)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
