"""Command delivery (docs/PROTOCOL.md 4): a command in flight until every expected robot's state echoes its seq,
and what the caller gets back (Command, NotConfirmed), as operator/delivery's CommandTracker does it in C++."""
from __future__ import annotations

import math
import re
import time
from typing import TYPE_CHECKING, Optional

from jetswarm import checks as ck
from jetswarm import messages as m

if TYPE_CHECKING:  # pragma: no cover
    from jetswarm.swarm import Swarm

DISCOVER_S = 1.0  # without robots=: every robot heard this long is expected (swarmctl's kDiscoverS)
REPEAT_EVERY_S = 0.5  # swarmctl's repeat interval
ESTOP_REPEAT_EVERY_S = 0.1  # a robot that missed an e-stop copy stops soon
COMMAND_REPEAT_FOR_S = 60.0  # how long an unconfirmed command keeps being republished


class NotConfirmed(TimeoutError):
    """A command that not every addressed robot echoed in time. ``missing`` maps each robot that did not echo to
    why: the errors it reported after this command was issued (or that name it), ``did not echo`` (with its last
    error, said to be older than the command, when it had only such), or ``no state heard``; ``seq`` and ``topic``
    name the command."""

    def __init__(self, message: str, topic: str, seq: int, missing: dict[int, str]):
        super().__init__(message)
        self.topic = topic
        self.seq = seq
        self.missing = missing


class WaitTimeout(TimeoutError):
    """wait_for() ran out of time; ``last_modes`` holds each robot's last mode heard (None: no state)."""

    def __init__(self, message: str, last_modes: dict[int, Optional[str]]):
        super().__init__(message)
        self.last_modes = last_modes


# ---- command delivery -----------------------------------------------------------------------------------------


class EstopLatch:
    """The e-stop's state without a clock (bus::EstopLatch, PROTOCOL.md 4b): engages in force and releases known;
    a word's releases clear only the engages they name, and an engage named by no release holds."""

    def __init__(self) -> None:
        self.active: set[int] = set()
        self.released: set[int] = set()

    def merge(self, word: m.EstopCmd) -> None:
        self.released.update(word.releases)
        self.active.difference_update(word.releases)
        self.active.update(e for e in word.engages if e not in self.released)
        if len(self.released) > m.MAX_ESTOP_RELEASES:  # the largest ids, as the C++ latch keeps them
            self.released = set(sorted(self.released)[-m.MAX_ESTOP_RELEASES:])

    @property
    def engaged(self) -> bool:
        return bool(self.active)


# "cmd/params 7 refused: ..." names the command a robot refused (firmware/app/robot_app.cpp).
_NAMES_A_COMMAND = re.compile(r"(cmd/\w+) (\d+) refused")


class _Pending:
    """One command in flight (operator/delivery's CommandTracker entry)."""

    def __init__(self, cmd: m.Command, expected: Optional[list[int]], now_s: float, discover_until_s: Optional[float]):
        self.cmd = cmd
        self.topic = cmd.topic
        self.seq = cmd.seq
        self.expected: set[int] = set(expected or [])
        self.confirmed: set[int] = set()
        self.heard: set[int] = set()
        self.last_error: dict[int, str] = {}
        self.notes: dict[int, str] = {}  # why a robot cannot echo it, known here (missing() says it first)
        self.created_s = now_s
        self.next_publish_s = now_s
        self.discover_until_s = discover_until_s
        self.status = "pending"  # confirmed, superseded, no_robots, expired
        # Copies go out while pending, and also when no robot answered (no_robots): the broker latches the command
        # for the robots that come later (robots rebooting; their states not reaching this laptop), the e-stop
        # above all (issue 30). Until superseded, confirmed or COMMAND_REPEAT_FOR_S.
        self.publishing = True
        self.payload = m.encode(cmd)

    def group(self) -> Optional[str]:
        return getattr(self.cmd, "group", None)

    def discovers(self, state: m.State) -> bool:
        # A goal, path or params command is for the robots its group has; a formation defines its group
        # (a preset without members is laid over all); the e-stop is everyone's (delivery::discovers).
        if isinstance(self.cmd, (m.FormationCmd, m.EstopCmd)):
            return True
        if isinstance(self.cmd, m.ExternalCmd):  # the robots it names, never one left out (it does not echo)
            return state.id in self.cmd.members
        return state.group == self.group()

    def on_state(self, s: m.State) -> None:
        if s.id not in self.expected:
            if self.discover_until_s is None or not self.discovers(s):
                return
            self.expected.add(s.id)
        self.heard.add(s.id)
        if self._still_stopped(s):
            self.last_error[s.id] = (f"still e-stopped by {len(s.estop_engages)} engage(s) this resume does not name "
                                     "(an e-stop pressed since, or the robot restarted): resume again")
        elif s.echoed_seq(self.topic) == self.seq:
            self.confirmed.add(s.id)
            self.last_error.pop(s.id, None)
            self.notes.pop(s.id, None)
        elif isinstance(self.cmd, m.ExternalCmd) and s.mode == "estop":
            # The robot refuses it for good (it is never entered while e-stopped, nor on its replay after the resume).
            self.notes[s.id] = "e-stopped: an external task is not entered while e-stopped (resume, then external())"
        elif s.last_error:
            self.last_error[s.id] = s.last_error
        self._settle()

    def _still_stopped(self, s: m.State) -> bool:
        """A resume the robot heard (it echoes the seq) that left it e-stopped (delivery's still_stopped)."""
        return isinstance(self.cmd, m.EstopCmd) and not self.cmd.engaged and bool(s.estop_engages) and \
            s.estop_seq == self.seq

    def _settle(self) -> None:
        if self.status == "pending" and self.discover_until_s is None and self.expected and \
                self.confirmed >= self.expected:
            self.status = "confirmed"

    def tick(self, now_s: float) -> bool:
        """Ends discovery and expiry; True when a copy is due now."""
        if self.status not in ("pending", "no_robots"):
            self.publishing = False
            return False
        if self.discover_until_s is not None and now_s >= self.discover_until_s:
            self.discover_until_s = None
            if not self.expected:
                self.status = "no_robots"  # reported at once; copies still go out (see publishing)
            else:
                self._settle()
                if self.status != "pending":
                    self.publishing = False
                    return False
        if now_s - self.created_s > COMMAND_REPEAT_FOR_S:
            if self.status == "pending":
                self.status = "expired"
            self.publishing = False
            return False
        if now_s < self.next_publish_s:
            return False
        self.next_publish_s = now_s + (ESTOP_REPEAT_EVERY_S if self.topic == m.ESTOP_TOPIC else REPEAT_EVERY_S)
        return True

    def missing(self, error_since: dict[int, dict[str, list]]) -> dict[int, str]:
        """Why each expected robot did not echo. Of its last error (parts joined by "; ", one per source) only the
        parts first heard after this command was issued, or naming it ("cmd/params SEQ refused: ..."), are quoted:
        an older one is said to be older (``error_since``: Swarm._note_errors)."""
        out = {}
        for id_ in sorted(self.expected - self.confirmed):
            if id_ in self.notes:
                out[id_] = self.notes[id_]
                continue
            error = self.last_error.get(id_)
            if not error:
                out[id_] = "no state heard" if id_ not in self.heard else "did not echo"
                continue
            since = error_since.get(id_, {})
            parts = error.split("; ")
            new = [e for e in parts if self._about_this(e, since.get(e, (-math.inf,))[0])]
            older = [e for e in parts if e not in new and not _NAMES_A_COMMAND.match(e)]  # a fault, not a refusal
            if new:
                out[id_] = "; ".join(new)
            elif older:
                out[id_] = f"did not echo (its last error is older than this command: {'; '.join(older)})"
            else:  # another command's refusal is never quoted as this one's
                out[id_] = "did not echo (its last error is another command's refusal)"
        return out

    def _about_this(self, error: str, first_heard_s: float) -> bool:
        named = _NAMES_A_COMMAND.match(error)  # a robot names the command it refuses
        if named:  # this command's refusal, never another's (however recent: the C++ tracker's rule too)
            return named.group(1) == self.topic and int(named.group(2)) == self.seq
        return first_heard_s >= self.created_s


class Command:
    """The handle of a command sent: republished until every addressed robot echoes its ``seq``."""

    def __init__(self, swarm: "Swarm", pending: _Pending):
        self._swarm = swarm
        self._p = pending

    @property
    def seq(self) -> int:
        """The seq the robots echo (milliseconds of wall-clock time, increasing)."""
        return self._p.seq

    @property
    def topic(self) -> str:
        return self._p.topic

    @property
    def status(self) -> str:
        """``pending``, ``confirmed``, ``superseded`` (a newer command on the topic and group), ``no_robots`` or
        ``expired`` (republished for COMMAND_REPEAT_FOR_S without confirmation)."""
        with self._swarm._lock:
            return self._p.status

    @property
    def expected(self) -> list[int]:
        """The robots that must echo it (after discovery: every robot heard that it addresses)."""
        with self._swarm._lock:
            return sorted(self._p.expected)

    def confirmed(self, timeout_s: float = 10.0) -> "Command":
        """Waits until every addressed robot's state echoes this command's seq; returns self.

        Raises NotConfirmed after ``timeout_s`` naming the robots that did not echo (with their last error),
        or at once when the command was superseded or no robot it addresses was heard. The command keeps
        being republished after a timeout (until COMMAND_REPEAT_FOR_S)."""
        p = self._p
        deadline = time.monotonic() + ck.timeout("confirmed", "timeout_s", timeout_s)
        with self._swarm._changed:
            while p.status == "pending" and time.monotonic() < deadline:
                self._swarm._changed.wait(min(0.05, max(0.0, deadline - time.monotonic())))
            status = p.status
            missing = p.missing(self._swarm._error_since)
        if status == "confirmed":
            return self
        what = f"{p.topic} seq {p.seq}"
        if status == "no_robots":
            group = p.group()
            with self._swarm._lock:
                any_state = bool(self._swarm._states)
            if not any_state:  # nothing at all on the backend: most likely the wrong address
                raise NotConfirmed(f"{what}: no robot state heard from {self._swarm.backend} within {DISCOVER_S} s: is "
                                   f"the broker address right? is swarm-broker running there, and are the robots on "
                                   f"it?", p.topic, p.seq, {})
            if group is not None and not isinstance(p.cmd, m.FormationCmd):
                which = "the default group" if group == "" else f"group '{group}'"
                raise NotConfirmed(f"{what}: no robot answered in {which} within {DISCOVER_S} s: robots are heard, "
                                   f"none of them in it (a robot joins a group when a formation names it)", p.topic,
                                   p.seq, {})
            raise NotConfirmed(f"{what}: no robot answered (is the broker running? robots?)", p.topic, p.seq, {})
        if status == "superseded":
            raise NotConfirmed(f"{what} superseded by a newer {p.topic} before every robot echoed it", p.topic,
                               p.seq, missing)
        text = " ".join(f"{i} ({why})" for i, why in missing.items())
        raise NotConfirmed(f"{what} not confirmed by robot(s): {text}", p.topic, p.seq, missing)

    def __repr__(self) -> str:
        return f"<jetswarm.Command {self.topic} seq {self.seq} {self.status}>"
