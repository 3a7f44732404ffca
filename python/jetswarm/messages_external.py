"""The 3.3 messages of a user's own controller (docs/PROTOCOL.md 4c): ``cmd/external``, which puts a group under
it, and ``cmd/velocity``, its steps. Encoded and decoded as the C++ does (shared/bus/codec_external.cpp), with the
C++ decoder's bounds; ``jetswarm.messages`` re-exports everything here and dispatches to it.
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from typing import Sequence

import flatbuffers

from jetswarm.wire import (
    ExternalCmd as _ExternalCmd,
    VelocityCmd as _VelocityCmd,
    VelocityEntry as _VelocityEntry,
    VelocityKind as _VelocityKind,
)

EXTERNAL_TOPIC = "cmd/external"
VELOCITY_TOPIC = "cmd/velocity"

# The C++ decoder's bounds (shared/bus messages.hpp; tests/python/checks_table.cpp prints them for test_checks.py).
MIN_COMMAND_TIMEOUT_S = 0.05  # bus::kMinCommandTimeout_s
MAX_COMMAND_TIMEOUT_S = 1.0  # bus::kMaxCommandTimeout_s
MIN_SI_OFFSET_M = 0.01  # bus::kMinSiOffset_m
MAX_SI_OFFSET_M = 0.5  # bus::kMaxSiOffset_m
MAX_SPEED_MPS = 10.0  # bus::kMaxSpeed_mps: |v|, |vx|, |vy| of an entry
MAX_TURN_RATE_RADPS = 100.0  # bus::kMaxTurnRate_radps: |w| of a unicycle entry
MAX_ENTRIES = 4096  # bus::kMaxRobots

UNICYCLE = "unicycle"
SINGLE_INTEGRATOR = "single_integrator"
_KINDS = {UNICYCLE: _VelocityKind.VelocityKind.Unicycle,
          SINGLE_INTEGRATOR: _VelocityKind.VelocityKind.SingleIntegrator}
_KIND_NAMES = {v: k for k, v in _KINDS.items()}


@dataclass
class ExternalCmd:
    """Topic ``cmd/external`` (3.3, latched per group): the robots in ``members`` join ``group`` and apply their
    entries of ``cmd/velocity`` (through their safety filter) until another task of the group or an e-stop ends it.
    No entry for ``command_timeout_s`` stops a robot (mode ``external_waiting``); a single-integrator entry moves the
    point ``si_offset_m`` ahead of the axle."""

    members: Sequence[int]
    group: str = ""
    command_timeout_s: float = 0.3
    si_offset_m: float = 0.05
    seq: int = 0
    topic = EXTERNAL_TOPIC


@dataclass(frozen=True)
class VelocityEntry:
    """One robot's entry of a velocity step: unicycle (a = v m/s, b = w rad/s) or single integrator (a = vx,
    b = vy, m/s in the world frame). Floats on the wire (32 bits)."""

    id: int
    a: float
    b: float


@dataclass
class VelocityCmd:
    """Topic ``cmd/velocity`` (3.3, never latched): one step of a user's controller for many robots. ``source``:
    the sender's random non-zero id; ``seq``: +1 per step; ``stamp_s``: the sender's monotonic clock; ``kind``:
    ``unicycle`` or ``single_integrator``."""

    source: int
    seq: int
    stamp_s: float
    kind: str = UNICYCLE
    entries: list[VelocityEntry] = field(default_factory=list)
    topic = VELOCITY_TOPIC


def encode_external(b: flatbuffers.Builder, cmd: ExternalCmd, protocol, group: int) -> None:
    """Finishes ``b`` with ``cmd`` (``protocol(b)`` makes the version struct; ``group`` is the string's offset)."""
    _ExternalCmd.StartMembersVector(b, len(cmd.members))
    for id_ in reversed(list(cmd.members)):
        b.PrependUint16(id_)
    members = b.EndVector()
    _ExternalCmd.Start(b)
    _ExternalCmd.AddProtocol(b, protocol(b))
    _ExternalCmd.AddSeq(b, cmd.seq)
    _ExternalCmd.AddGroup(b, group)
    _ExternalCmd.AddMembers(b, members)
    b.ForceDefaults(True)  # the timeout and offset written even at their defaults, as the C++ encoder does
    _ExternalCmd.AddCommandTimeoutS(b, cmd.command_timeout_s)
    _ExternalCmd.AddSiOffsetM(b, cmd.si_offset_m)
    b.ForceDefaults(False)
    b.Finish(_ExternalCmd.End(b))


_ENTRY = struct.Struct("<H2xff")  # wire VelocityEntry: 12 bytes


def encode_velocity(b: flatbuffers.Builder, cmd: VelocityCmd, protocol) -> None:
    if cmd.kind not in _KINDS:
        raise ValueError(f"cmd/velocity: kind must be one of {sorted(_KINDS)}, got {cmd.kind!r}")
    # The entries' bytes packed at once (12 a robot: id, 2 padding bytes, two floats; the generated struct's layout)
    # and placed as the vector's body: the builder's per-field prepends took 1.5 ms a step at 100 robots.
    n = len(cmd.entries)
    packed = b"".join(_ENTRY.pack(e.id, e.a, e.b) for e in cmd.entries)
    _VelocityCmd.StartEntriesVector(b, n)
    b.head = b.head - len(packed)
    b.Bytes[b.head:b.head + len(packed)] = packed
    entries = b.EndVector()
    _VelocityCmd.Start(b)
    _VelocityCmd.AddProtocol(b, protocol(b))
    _VelocityCmd.AddSource(b, cmd.source)
    _VelocityCmd.AddSeq(b, cmd.seq)
    _VelocityCmd.AddStampS(b, cmd.stamp_s)
    b.ForceDefaults(True)  # the kind written even for unicycle: no reader guesses
    _VelocityCmd.AddKind(b, _KINDS[cmd.kind])
    b.ForceDefaults(False)
    _VelocityCmd.AddEntries(b, entries)
    b.Finish(_VelocityCmd.End(b))


def _unique_ids(name: str, ids: list[int], error) -> None:
    seen = set()
    for i, id_ in enumerate(ids):
        if id_ in seen:
            raise error("out_of_range", f"{name}[{i}]: duplicate id {id_}")
        seen.add(id_)


def decode_external(payload: bytes, version, in_range, group, error) -> ExternalCmd:
    """The C++ Decoder<ExternalCmd>'s checks: at least one member, ids unique, the timeout and offset in bounds."""
    t = _ExternalCmd.ExternalCmd.GetRootAs(payload, 0)
    version(t)
    n = t.MembersLength()
    if n == 0:
        raise error("out_of_range", "members: an external task needs at least one member")
    if n > MAX_ENTRIES:
        raise error("out_of_range", f"members: {n}, at most {MAX_ENTRIES}")
    members = [t.Members(i) for i in range(n)]
    _unique_ids("members", members, error)
    return ExternalCmd(
        members=members, group=group("group", t.Group()),
        command_timeout_s=in_range("command_timeout_s", t.CommandTimeoutS(), MIN_COMMAND_TIMEOUT_S,
                                   MAX_COMMAND_TIMEOUT_S),
        si_offset_m=in_range("si_offset_m", t.SiOffsetM(), MIN_SI_OFFSET_M, MAX_SI_OFFSET_M), seq=t.Seq())


def decode_velocity(payload: bytes, version, in_range, error) -> VelocityCmd:
    """The C++ Decoder<VelocityCmd>'s checks: a non-zero source, a stamp in [0, 1e12], a known kind, ids unique,
    each entry's values within the protocol's speed (and, for a unicycle's b, turn-rate) bounds."""
    t = _VelocityCmd.VelocityCmd.GetRootAs(payload, 0)
    version(t)
    if t.Source() == 0:
        raise error("out_of_range", "source: 0 (a sender's id is non-zero)")
    kind = _KIND_NAMES.get(t.Kind())
    if kind is None:
        raise error("out_of_range", f"kind: unknown enum value {t.Kind()}")
    n = t.EntriesLength()
    if n > MAX_ENTRIES:
        raise error("out_of_range", f"entries: {n}, at most {MAX_ENTRIES}")
    b_max = MAX_TURN_RATE_RADPS if kind == UNICYCLE else MAX_SPEED_MPS
    entries = []
    for i in range(n):
        e = t.Entries(i)
        entries.append(VelocityEntry(e.Id(), in_range(f"entries[{i}].a", e.A(), -MAX_SPEED_MPS, MAX_SPEED_MPS),
                                     in_range(f"entries[{i}].b", e.B(), -b_max, b_max)))
    _unique_ids("entries", [e.id for e in entries], error)
    return VelocityCmd(t.Source(), t.Seq(), in_range("stamp_s", t.StampS(), 0.0, 1e12), kind, entries)


def command_age(raw: float, in_range) -> "float | None":
    """A State's command_age_s: None for the wire's NaN (no step since the external task began)."""
    return None if math.isnan(raw) else in_range("command_age_s", raw, 0.0, 1e12)
