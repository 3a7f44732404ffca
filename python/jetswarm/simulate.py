"""Your own controller in the lock-step simulator (issue 36, docs/PYTHON.md "The lock-step simulator").

    with jetswarm.simulate(robots=10, seed=1) as swarm:      # or simulate("scenarios/python_external.toml")
        swarm.external(swarm.robots()).confirmed()
        for _ in range(300):
            x = swarm.get_poses()
            swarm.set_velocities(ids, v, w)
            swarm.step(30)                                   # advances the simulation by 1/30 s

The calls of a user's controller are those of ``jetswarm.Swarm`` (``robots``, ``resume``, ``estop``, ``external``,
``get_poses``, ``set_velocities``, ``step``, ``step_stats``, ``states``, ``state``), so a script runs here and on
``scripts/demo``'s processes or real robots unchanged but for the connect line. Here ``step()`` does not sleep: it
advances ``swarm-sim lockstep`` (the project's simulator, each robot swarm-fw's own RobotApp with its safety filter,
the scenario's camera and wheel error models) by one period, deterministically for a seed. The messages are the bus's
own (the same encoder and decoder), carried over a ZeroMQ REQ socket instead of a broker.
"""
from __future__ import annotations

import math
import os
import shutil
import subprocess
import tempfile
from typing import Optional, Sequence

import zmq

from jetswarm import checks as ck
from jetswarm import messages as m
from jetswarm.external import StepReport, StepStats, checked_external, checked_step, new_source_id, pose_columns
from jetswarm.swarm import NotConfirmed

REPLY_TIMEOUT_S = 60.0  # one request: at most 60 s of simulated time, far faster than that in real time
FIRST_FRAMES_S = 0.5  # simulated before the first call returns: the camera's first frames and the robots' states


def find_program(program: Optional[str] = None) -> str:
    """swarm-sim: ``program``, else $JETSWARM_SWARM_SIM, else the one on PATH (the installed package's)."""
    found = program or os.environ.get("JETSWARM_SWARM_SIM") or shutil.which("swarm-sim")
    if not found:
        raise FileNotFoundError("swarm-sim not found: install jetswarm, put it on PATH or set JETSWARM_SWARM_SIM")
    return found


def grid_scenario(robots: int, spacing_m: float = 0.5, seed: int = 1, noise: bool = True) -> str:
    """A scenario's text: ``robots`` robots on a square grid ``spacing_m`` apart facing +x, JetBot bodies, and (with
    ``noise``) the project's noisy conditions: 5 mm / 0.5 deg camera noise, 60 ms latency, +-10 % wheel gains."""
    n = ck.number("simulate", "robots", robots, 1, ck.MAX_ROBOTS)
    if n != int(n):
        raise ck.Refused(f"simulate: robots must be a whole number, got {robots!r}")
    spacing = ck.number("simulate", "spacing_m", spacing_m, 0.2, 10.0, unit="m")
    side = math.ceil(math.sqrt(n))
    lines = [f'name = "lock-step grid of {int(n)}"', f"seed = {int(seed)}", "duration_s = 1e6", "body_radius_m = 0.07"]
    if noise:
        lines += ["[camera]", "rate_hz = 30.0", "latency_s = 0.06", "noise_xy_m = 0.005", "noise_heading_deg = 0.5"]
    for k in range(int(n)):
        x, y = 1.0 + spacing * (k % side), 1.0 + spacing * (k // side)
        lines += ["[[robots]]", f"id = {k + 1}", f"start = [{x:.3f}, {y:.3f}, 0.0]"]
        if noise:
            lines.append("wheel_gain = [1.1, 0.9]")
    # A scenario names a leader and its task; the lock-step simulator sends neither (the script commands).
    lines += ["[leader]", "id = 1", 'task = "goal"', "goal_m = [1.0, 1.0]", "speed_mps = 0.1"]
    return "\n".join(lines) + "\n"


def simulate(scenario: Optional[str] = None, robots: Optional[int] = None, seed: int = 1, spacing_m: float = 0.5,
             noise: bool = True, program: Optional[str] = None, idle_timeout_s: float = 600.0) -> "SimSwarm":
    """A SimSwarm over ``swarm-sim lockstep``: a scenario file (robots, camera, wheels, obstacles), or ``robots``
    robots on a grid (grid_scenario). Its formations and tasks are not sent: the script commands."""
    if (scenario is None) == (robots is None):
        raise ck.Refused("simulate: give a scenario file or a robot count (robots=N), one of them")
    tmp = None
    if scenario is None:
        tmp = tempfile.mkdtemp(prefix="jetswarm-sim-")
        scenario = os.path.join(tmp, "grid.toml")
        with open(scenario, "w") as f:
            f.write(grid_scenario(robots, spacing_m, seed, noise))
    try:
        return SimSwarm(scenario, seed, find_program(program), idle_timeout_s, tmp)
    except BaseException:
        if tmp:
            shutil.rmtree(tmp, ignore_errors=True)
        raise


class SimCommand:
    """A command sent into the simulation; ``confirmed()`` advances it until every robot expected echoes it."""

    def __init__(self, swarm: "SimSwarm", cmd, expected: list[int]):
        self._swarm, self._cmd, self.expected = swarm, cmd, expected

    @property
    def seq(self) -> int:
        return self._cmd.seq

    @property
    def topic(self) -> str:
        return self._cmd.topic

    def confirmed(self, timeout_s: float = 5.0) -> "SimCommand":
        """Advances the simulation (no velocity step: the robots in the task stand) until every expected robot's
        state echoes the command, or raises NotConfirmed after ``timeout_s`` of simulated time."""
        end = self._swarm.time_s + ck.number("confirmed", "timeout_s", timeout_s, 0.0, 3600.0, lo_open=True, unit="s")
        while True:
            missing = {i: self._why(i) for i in self.expected if not self._echoed(i)}
            if not missing:
                return self
            if self._swarm.time_s >= end:
                raise NotConfirmed(f"{self.topic} seq {self.seq} not confirmed by robot(s) {sorted(missing)}",
                                   self.topic, self.seq, missing)
            self._swarm._advance(1.0 / 30.0, [])

    def _echoed(self, robot: int) -> bool:
        s = self._swarm.state(robot)
        return s is not None and s.echoed_seq(self.topic) == self.seq

    def _why(self, robot: int) -> str:
        s = self._swarm.state(robot)
        if s is None:
            return "no state heard"
        return "e-stopped" if s.estop_engages else f"mode {s.mode}"


class SimSwarm:
    """The calls of a user's controller over the lock-step simulator (see the module's docstring)."""

    def __init__(self, scenario: str, seed: int, program: str, idle_timeout_s: float, cleanup_dir: Optional[str]):
        self._cleanup = cleanup_dir
        self._log = tempfile.TemporaryFile(mode="w+")  # its log: never a pipe nobody reads (it would fill and block)
        self._proc = subprocess.Popen(
            [program, "--log-level", "warn", "lockstep", scenario, "--seed", str(int(seed)),
             "--idle-timeout", str(float(idle_timeout_s))],
            stdout=subprocess.PIPE, stderr=self._log, text=True)
        line = self._proc.stdout.readline()
        if not line.startswith("endpoint "):
            self._proc.wait()
            self._log.seek(0)
            err = self._log.read()
            self._log.close()
            raise RuntimeError(f"swarm-sim lockstep did not start (exit {self._proc.returncode}): {err.strip()}")
        self._ctx = zmq.Context()
        self._req = self._ctx.socket(zmq.REQ)
        self._req.setsockopt(zmq.LINGER, 0)
        self._req.setsockopt(zmq.RCVTIMEO, int(REPLY_TIMEOUT_S * 1000))
        self._req.connect(line.split()[1])
        self.source = new_source_id()
        self.time_s = 0.0
        self._seq = 0
        self._velocity_seq = 0
        self._step: Optional[tuple[str, list]] = None
        self._members: list[int] = []
        self._raw_poses: Optional[bytes] = None
        self._poses: Optional[m.Poses] = None
        self._raw_truth: Optional[bytes] = None
        self._truth: Optional[m.Poses] = None
        self._raw_states: dict[bytes, bytes] = {}  # topic -> newest payload, not decoded yet
        self._states_decoded: dict[int, m.State] = {}
        self._steps = 0
        self._advance(FIRST_FRAMES_S, [])

    # -- the simulation ------------------------------------------------------------------------------------------

    def _advance(self, duration_s: float, messages: Sequence) -> None:
        frames = [b"step", repr(float(duration_s)).encode()]
        for cmd in messages:
            frames += list(m.encode(cmd))
        self._req.send_multipart(frames)
        try:
            reply = self._req.recv_multipart()
        except zmq.Again:
            raise RuntimeError(f"swarm-sim lockstep gave no reply within {REPLY_TIMEOUT_S:.0f} s") from None
        if reply[0] != b"ok":
            raise RuntimeError(f"swarm-sim lockstep: {reply[-1].decode(errors='replace')}")
        self.time_s = float(reply[1])
        # Kept as they came and decoded when asked for (a step of 100 robots brings ~50 states a script rarely reads:
        # decoding them all was 80 % of a step's time).
        for topic, payload in zip(reply[2::2], reply[3::2]):
            if topic == b"sim/truth":
                self._raw_truth, self._truth = payload, None
            elif topic == m.POSES_TOPIC.encode():
                self._raw_poses, self._poses = payload, None
            elif topic.startswith(m.STATE_PREFIX.encode()):
                self._raw_states[topic] = payload

    def _command(self, cmd, expected: list[int]) -> SimCommand:
        self._seq += 1
        cmd.seq = self._seq
        self._advance(1.0 / 30.0, [cmd])
        return SimCommand(self, cmd, expected)

    @property
    def _states(self) -> dict[int, m.State]:
        for topic, payload in self._raw_states.items():
            st = m.decode(topic, payload)
            self._states_decoded[st.id] = st
        self._raw_states.clear()
        return self._states_decoded

    def _frame(self, truth: bool) -> Optional[m.Poses]:
        if truth:
            if self._truth is None and self._raw_truth is not None:
                self._truth = m.decode(m.POSES_TOPIC, self._raw_truth)
            return self._truth
        if self._poses is None and self._raw_poses is not None:
            self._poses = m.decode(m.POSES_TOPIC, self._raw_poses)
        return self._poses

    # -- what Swarm has ------------------------------------------------------------------------------------------

    def robots(self, max_age_s: float = 1.0) -> list[int]:
        """The robots whose state came within ``max_age_s`` of simulated time, sorted."""
        return sorted(i for i, s in self._states.items() if self.time_s - s.stamp_s <= max_age_s)

    def states(self) -> dict[int, m.State]:
        return dict(self._states)

    def state(self, robot: int) -> Optional[m.State]:
        raw = self._raw_states.pop(m.STATE_PREFIX.encode() + str(robot).encode() + b"/", None)
        if raw is not None:
            st = m.decode(m.STATE_PREFIX + f"{robot}/", raw)
            self._states_decoded[st.id] = st
        return self._states_decoded.get(robot)

    def poses(self) -> Optional[m.Poses]:
        """The newest camera frame the robots were given (noise and latency as the scenario's camera)."""
        return self._frame(truth=False)

    def resume(self, robots: Optional[Sequence[int]] = None) -> SimCommand:
        """Releases the engages the robots' states show (the simulation starts released)."""
        robots = ck.robot_ids("resume", "robots", robots, none_ok=True)
        ids = sorted({e for s in self._states.values() for e in s.estop_engages})
        return self._command(m.EstopCmd([], ids[:m.MAX_ESTOP_RELEASES]), robots or self.robots())

    def estop(self, robots: Optional[Sequence[int]] = None) -> SimCommand:
        robots = ck.robot_ids("estop", "robots", robots, none_ok=True)
        return self._command(m.EstopCmd([m.new_engage_id()], []), robots or self.robots())

    def external(self, robots: Sequence[int], group: str = "ext", timeout_s: float = 0.3,
                 si_offset_m: float = 0.05) -> SimCommand:
        """As Swarm.external: ``robots`` join ``group`` under the script's steps (docs/PROTOCOL.md 4c)."""
        cmd = checked_external(robots, group, timeout_s, si_offset_m)
        unknown = [i for i in cmd.members if i not in self._states]
        if unknown:
            raise ck.Refused(f"external: unknown robot(s) {unknown} (not in the simulation)")
        self._members = list(cmd.members)
        return self._command(cmd, list(cmd.members))

    def get_poses(self, ids: Optional[Sequence[int]] = None):
        """3xN (x, y, heading) of the newest camera frame, as Swarm.get_poses (NaN columns for robots not in it)."""
        return pose_columns("get_poses", self._frame(truth=False), ids, self._members)

    def get_truth(self, ids: Optional[Sequence[int]] = None):
        """3xN of the world's true poses now (the simulator's alone: a real lab has only the camera's)."""
        return pose_columns("get_truth", self._frame(truth=True), ids, self._members)

    def set_velocities(self, ids: Sequence[int], v=None, w=None, *, vx=None, vy=None) -> None:
        """As Swarm.set_velocities: (ids, v, w), (ids, dxu) or (ids, vx=, vy=), checked before anything is sent."""
        self._step = checked_step(ids, v, w, vx, vy)

    def step(self, rate_hz: float = 30.0) -> StepReport:
        """Sends the step set and advances the simulation by one period (1 / rate_hz): never late, never sleeps."""
        rate_hz = ck.number("step", "rate_hz", rate_hz, 0.0, 1000.0, lo_open=True, unit="Hz")
        if self._step is None:
            raise ck.Refused("step: nothing to send: call set_velocities(ids, v, w) first")
        self._velocity_seq += 1
        kind, entries = self._step
        sent = self.time_s
        self._advance(1.0 / rate_hz, [m.VelocityCmd(self.source, self._velocity_seq, sent, kind, entries)])
        self._steps += 1
        return StepReport(self._velocity_seq, sent, 0.0)

    def step_stats(self) -> StepStats:
        return StepStats(self._steps, 0, 0.0)

    # -- lifetime ------------------------------------------------------------------------------------------------

    def close(self) -> None:
        if self._proc.poll() is None:
            try:
                self._req.setsockopt(zmq.RCVTIMEO, 2000)
                self._req.send_multipart([b"close"])
                self._req.recv_multipart()
            except zmq.ZMQError:
                pass
            try:
                self._proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()
        self._req.close()
        self._ctx.term()
        self._proc.stdout.close()
        self._log.close()
        if self._cleanup:
            shutil.rmtree(self._cleanup, ignore_errors=True)
            self._cleanup = None

    def __enter__(self) -> "SimSwarm":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
