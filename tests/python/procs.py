"""Processes for the Python API's tests: a swarm-broker on loopback with its endpoints read back, the whole
system (broker, swarm-sim world, one swarm-fw per robot, as scripts/demo starts them), and stopping them all.
Every wait has a timeout; stop_all() ends every process a test started (TERM, then KILL)."""
import glob
import os
import subprocess
import time


def start_broker(path, *extra, log=None):
    """swarm-broker on tcp://127.0.0.1:* with --print-endpoints: (process, frontend, backend)."""
    p = subprocess.Popen([path, "--frontend", "tcp://127.0.0.1:*", "--backend", "tcp://127.0.0.1:*",
                          "--print-endpoints", "--log-level", "warn", *extra],
                         stdout=subprocess.PIPE, stderr=log or subprocess.DEVNULL, text=True)
    eps = {}
    deadline = time.monotonic() + 10
    while len(eps) < 2 and time.monotonic() < deadline:
        line = p.stdout.readline()
        if not line:
            break
        name, ep = line.split()
        eps[name] = ep
    if len(eps) < 2:
        stop_all([p])
        raise RuntimeError("swarm-broker did not print its endpoints within 10 s")
    return p, eps["frontend"], eps["backend"]


def _popen_logged(args, log_path):
    """A process with stdout and stderr in log_path (the parent's copy of the file is closed at once)."""
    with open(log_path, "w") as log:
        return subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT)


def start_system(bin_dir, scenario, run_dir):
    """broker + `swarm-sim world SCENARIO` + one swarm-fw per robot config the world writes (scripts/demo).
    Returns (processes, frontend, backend); logs in run_dir."""
    procs = []
    try:
        with open(os.path.join(run_dir, "broker.log"), "w") as log:
            broker, frontend, backend = start_broker(os.path.join(bin_dir, "broker/swarm-broker"), "--state",
                                                     os.path.join(run_dir, "broker.state"), log=log)
        procs.append(broker)
        robots = os.path.join(run_dir, "robots")
        procs.append(_popen_logged(
            [os.path.join(bin_dir, "sim/swarm-sim"), "world", scenario, "--frontend", frontend, "--backend", backend,
             "--robot-configs", robots], os.path.join(run_dir, "world.log")))
        deadline = time.monotonic() + 20
        while not glob.glob(os.path.join(robots, "robot_*.toml")) and time.monotonic() < deadline:
            time.sleep(0.1)
        time.sleep(0.2)  # the world writes every robot's config before it starts; give the last one its write
        configs = sorted(glob.glob(os.path.join(robots, "robot_*.toml")))
        if not configs:
            raise RuntimeError(f"swarm-sim world wrote no robot configs within 20 s (see {run_dir}/world.log)")
        for cfg in configs:
            name = os.path.basename(cfg)[:-5]
            procs.append(_popen_logged(
                [os.path.join(bin_dir, "firmware/app/swarm-fw"), "--config", cfg, "--log-level", "info", "run"],
                os.path.join(run_dir, f"{name}.log")))
        return procs, frontend, backend
    except BaseException:
        stop_all(procs)
        raise


def restart(procs, index, log_path):
    """Stops procs[index] (TERM, 5 s, KILL) and starts it again with the same arguments, output appended.
    Returns the monotonic time between the two: the new process's stamps are later, the old one's earlier."""
    old = procs[index]
    stop_all([old])
    between_s = time.monotonic()
    with open(log_path, "a") as log:
        procs[index] = subprocess.Popen(old.args, stdout=log, stderr=subprocess.STDOUT)
    return between_s


def stop_all(procs):
    """Robots first (they stop their wheels), then the world and the broker: TERM, 5 s, KILL."""
    for p in reversed(procs):
        if p.poll() is None:
            p.terminate()
    for p in reversed(procs):
        try:
            p.wait(timeout=5)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
    for p in procs:
        if p.stdout:
            p.stdout.close()
