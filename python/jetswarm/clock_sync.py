"""Each camera PC stamps its frames with its own clock; a reader fusing several cameras maps every stamp into its own
clock first (jetswarm.fusion compares stamps of different cameras). The port of the C++ rule the robots use,
shared/bus/include/jetswarm/bus/clock_sync.hpp; tests/bus/fusion_vectors.json ("clock_cases") keeps the two equal.

``shared``: one clock (one host). ``estimate``: offset = the smallest (arrival - capture) over a sliding window; a
sample more than OUTLIER_BOUND_S from the median of the last MEDIAN_SAMPLES offsets is refused (one frame stamped
1 h ahead changes nothing), and samples the median has left behind go (a real clock step is followed).
"""
import collections
from typing import Optional

MEDIAN_SAMPLES = 15  # bus::ClockSync::kMedianSamples
OUTLIER_BOUND_S = 0.25  # bus::ClockSync::kOutlierBound_s
SHARED = "shared"
ESTIMATE = "estimate"


class ClockSync:
    """bus::ClockSync: one camera's capture stamps on this reader's clock."""

    def __init__(self, mode: str = SHARED, window_s: float = 10.0):
        self.mode = mode
        self._window_s = window_s
        self._samples: collections.deque = collections.deque()  # (arrival, arrival - capture), offsets increasing
        self._recent: collections.deque = collections.deque(maxlen=MEDIAN_SAMPLES)
        self.outliers = 0

    def observe(self, capture_remote_s: float, now_s: float) -> bool:
        """Records one stamp that arrived at ``now_s``; False for an outlier (ignore that frame's poses)."""
        if self.mode == SHARED:
            ok = capture_remote_s <= now_s + OUTLIER_BOUND_S  # a stamp from the future would never go stale
            self.outliers += 0 if ok else 1
            return ok
        offset = now_s - capture_remote_s
        self._recent.append(offset)
        median = sorted(self._recent)[len(self._recent) // 2]  # std::nth_element's element at size / 2
        self._samples = collections.deque(s for s in self._samples if abs(s[1] - median) <= OUTLIER_BOUND_S)
        if abs(offset - median) > OUTLIER_BOUND_S:
            self.outliers += 1
            return False
        while self._samples and self._samples[-1][1] >= offset:
            self._samples.pop()
        self._samples.append((now_s, offset))
        while len(self._samples) > 1 and self._samples[0][0] < now_s - self._window_s:
            self._samples.popleft()
        return True

    def offset_s(self) -> Optional[float]:
        if self.mode == SHARED:
            return 0.0
        return self._samples[0][1] if self._samples else None

    def to_local(self, remote_s: float) -> float:
        return remote_s + (self.offset_s() or 0.0)


class CameraClocks:
    """bus::CameraClocks: one ClockSync per camera; ``estimate`` by default (a viewer's PC need not share the
    cameras' clock; on one host the estimate is that clock plus the smallest latency)."""

    def __init__(self, mode: str = ESTIMATE):
        self._mode = mode
        self.clocks: dict[int, ClockSync] = {}

    def to_local(self, camera: int, capture_s: float, now_s: float) -> Optional[float]:
        """The stamp on the local clock, or None for an outlier (that frame's poses are not fused)."""
        clock = self.clocks.setdefault(camera, ClockSync(self._mode))
        return clock.to_local(capture_s) if clock.observe(capture_s, now_s) else None
