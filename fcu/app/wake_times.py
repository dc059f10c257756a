"""When each vehicle's edges next have something to do, and which are due by a time, without a scan.

The loop asks every step whether some vehicle is due; a step with traffic asks which.  A scan of the
fleet's array for each (two numpy calls, about 12 µs of a step with traffic in the loop for one vehicle,
measured) costs about what the visit it finds does, so the times sit in a heap: asking is a look at its
top, finding the due ones pops them.
An entry superseded by a later :meth:`WakeTimes.set` stays in the heap until its time and is dropped
then, so the earliest time is never later than the true one: at worst a step looks once for nothing.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence


class WakeTimes:
    """Vehicle i's next simulated time (s) to be visited, for ``len(times)`` vehicles; inf: none."""

    def __init__(self, times: Sequence[float]) -> None:
        self._at = [math.inf] * len(times)
        self._heap: list[tuple[float, int]] = []
        for i, t in enumerate(times):
            self.set(i, t)

    @property
    def earliest(self) -> float:
        """No later than the earliest time set (inf: none is set)."""
        return self._heap[0][0] if self._heap else math.inf

    def set(self, i: int, t: float) -> None:
        self._at[i] = t
        if t < math.inf:
            heapq.heappush(self._heap, (t, i))

    def lower(self, i: int, t: float) -> None:
        """Vehicle i is due at ``t`` if not before."""
        if t < self._at[i]:
            self.set(i, t)

    def pop_due(self, t: float) -> list[int]:
        """The vehicles due at ``t`` (their times then unset, inf), in vehicle order."""
        heap, at = self._heap, self._at
        due = []
        while heap and heap[0][0] <= t:
            w, i = heapq.heappop(heap)
            if at[i] == w:
                due.append(i)
                at[i] = math.inf
        due.sort()
        return due
