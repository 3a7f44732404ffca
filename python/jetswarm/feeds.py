"""Messages for iterators (Swarm.iter_poses, iter_states): each reader its own bounded queue."""
from __future__ import annotations

import collections
import threading
import time
from typing import TYPE_CHECKING, Optional

if TYPE_CHECKING:  # pragma: no cover
    from jetswarm.swarm import Swarm


# ---- the connection -------------------------------------------------------------------------------------------


class _Feed:
    """Messages for iterators: each reader has its own bounded queue (``latest_only``: keeps only the newest)."""

    def __init__(self, cond: threading.Condition, latest_only: bool):
        self._cond = cond
        self._maxlen = 1 if latest_only else 4096
        self._readers: list[collections.deque] = []

    def push(self, item) -> None:  # with the lock held
        for q in self._readers:
            q.append(item)

    def iterate(self, swarm: "Swarm", gap_s: Optional[float], until_s: Optional[float] = None) -> "_Reader":
        """Items pushed from now on (the reader is registered at once, before the first next())."""
        return _Reader(self, swarm, gap_s, until_s)


class _Reader:
    """An iterator over a feed: ends when nothing arrives for ``gap_s``, at monotonic time ``until_s``, or when
    the connection closes (None: no such bound); close() (or the end, or garbage collection) unregisters it."""

    def __init__(self, feed: _Feed, swarm: "Swarm", gap_s: Optional[float], until_s: Optional[float]):
        self._feed = feed
        self._swarm = swarm
        self._gap_s = gap_s
        self._until_s = until_s
        self._q: collections.deque = collections.deque(maxlen=feed._maxlen)
        self._open = True
        with feed._cond:
            feed._readers.append(self._q)

    def __iter__(self) -> "_Reader":
        return self

    def __next__(self):
        cond = self._feed._cond
        with cond:
            end = None if self._gap_s is None else time.monotonic() + self._gap_s
            if self._until_s is not None:
                end = self._until_s if end is None else min(end, self._until_s)
            while self._open and not self._q and not self._swarm._closed:
                left = None if end is None else end - time.monotonic()
                if left is not None and left <= 0:
                    break
                cond.wait(0.1 if left is None else min(0.1, left))
            if self._q:
                return self._q.popleft()
        self.close()
        raise StopIteration

    def close(self) -> None:
        with self._feed._cond:
            if self._open:
                self._open = False
                self._feed._readers.remove(self._q)

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass
