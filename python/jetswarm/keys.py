"""CURVE keys for a connection (PROTOCOL.md section 7): the Z85 key files ``swarm-broker keygen`` writes."""
from __future__ import annotations

from dataclasses import dataclass

import zmq.utils.z85


def read_key_file(path: str) -> str:
    """The one Z85 CURVE key in ``path`` (40 characters; ``#`` comments and blank lines allowed), as
    ``swarm-broker keygen`` writes it (jetswarm::bus::read_key_file)."""
    keys = []
    with open(path, encoding="ascii") as f:
        for number, line in enumerate(f, 1):
            t = line.strip()
            if not t or t.startswith("#"):
                continue
            if len(t) != 40:
                raise ValueError(f"{path}:{number}: not a CURVE key (expected 40 Z85 characters, got {len(t)})")
            try:
                zmq.utils.z85.decode(t.encode())
            except Exception:
                raise ValueError(f"{path}:{number}: not a CURVE key (not Z85)") from None
            keys.append(t)
    if len(keys) != 1:
        raise ValueError(f"{path}: expected exactly one key, found {len(keys)}")
    return keys[0]


@dataclass(frozen=True)
class CurveKeys:
    """A CURVE client's keys (Z85 text): its own pair and the broker's public key (PROTOCOL.md section 7)."""

    public: str
    secret: str
    server_public: str

    @classmethod
    def from_files(cls, public: str, secret: str, server_public: str) -> "CurveKeys":
        """Reads ``PREFIX.pub``, ``PREFIX.key`` (from ``swarm-broker keygen``) and the broker's ``.pub``."""
        return cls(read_key_file(public), read_key_file(secret), read_key_file(server_public))
