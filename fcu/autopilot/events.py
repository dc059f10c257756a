"""What the vehicle says: one stream of events (MAV_SEVERITY, text) that STATUSTEXT and zenoh both carry.

Mode changes, failsafes and every refusal of a setpoint, a command or a parameter (whether the
autopilot refused it or the edge could not read it into an autopilot call) go through one
:class:`EventStream`, so every output says the same thing, with the same severity, once.  A flood of
refusals must stay small on all of them: a text said again within ``REPEAT_S`` wall seconds, and more
than ``BURST`` texts in one wall second, are dropped (and counted).  Pure: the wall time is passed in.
"""

from __future__ import annotations

from collections import deque

from fcu.autopilot.mode_types import Event

REPEAT_S = 1.0  # the same text at most once a second (wall clock)
BURST = 20  # and at most this many texts a second in all
CAPACITY = 256  # events waiting for the next snapshot; the oldest go first


class EventStream:
    """The events said since the last :meth:`drain`, rate limited on the wall clock."""

    def __init__(self) -> None:
        self._queue: deque[Event] = deque(maxlen=CAPACITY)
        self._said: dict[str, float] = {}  # text -> wall time it was last said
        self._window = (0.0, 0)  # (start of the current wall second, texts said in it)
        self.suppressed = 0

    def say(self, severity: int, text: str, wall_t: float) -> None:
        last = self._said.get(text)
        start, count = self._window
        if wall_t - start >= 1.0:
            start, count = wall_t, 0
        if (last is not None and wall_t - last < REPEAT_S) or count >= BURST:
            self.suppressed += 1
            return
        self._window = (start, count + 1)
        if len(self._said) > CAPACITY:
            self._said.clear()
        self._said[text] = wall_t
        self._queue.append(Event(severity, text))

    def __len__(self) -> int:
        return len(self._queue)

    def drain(self) -> tuple[Event, ...]:
        """Everything said since the last call, oldest first."""
        if not self._queue:
            return ()
        events = tuple(self._queue)
        self._queue.clear()
        return events
