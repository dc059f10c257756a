"""Zenoh puts from a thread of their own, so that the control loop never waits on zenoh.

A ``put`` costs the caller a few µs on a quiet machine, but it takes locks that zenoh's own threads
hold while they batch and write; on a loaded machine the caller waits for them to be scheduled again
(measured: a fleet's loop spent a quarter of its time inside ``put``).  The loop hands each encoded
sample to an :class:`Outbox` instead, and the outbox's thread puts them in order, so the loop never
waits inside ``put`` for zenoh's threads (the two threads still take turns on the GIL: a thread putting
flat out beside one that only counts left the process at 0.97 s of CPU per second).  The samples of a
step are handed over together (:meth:`Outbox.flush`, once per step), so a fleet's step wakes the thread
once, not once per sample (100 vehicles: 0.48-0.55 -> 0.54-0.58 of real time).  The thread blocks on a
``queue.SimpleQueue`` (C, no polling): an idle plane wakes nobody.  The queue is bounded by count: when
zenoh cannot keep up, new samples are refused (the caller counts them as dropped) rather than growing
the process without limit.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable
from typing import Any

import zenoh

DRAIN_TIMEOUT_S = 2.0
DRAIN_POLL_S = 0.001  # only a caller that waits for the queue to empty polls
MAX_QUEUED = 100_000  # a fleet of 100 publishes ~50 000 samples/s: two seconds of zenoh stalling
_STOP = object()


class Outbox:
    """Puts samples on their publishers from one thread, in the order they were handed over."""

    def __init__(self, max_queued: int = MAX_QUEUED) -> None:
        self._queue: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self.max_queued = max_queued
        self._batch: list[tuple[Any, bytes | str, Callable[[BaseException], None]]] = []
        self._queued = 0  # handed to put(), the current batch included
        self._sent = 0  # put (or failed): counted by the thread, after the put returned
        self._thread = threading.Thread(target=self._run, name="zenoh-put", daemon=True)
        self._thread.start()

    def put(self, publisher: Any, payload: bytes | str, on_error: Callable[[BaseException], None]) -> bool:
        """Add ``payload`` for ``publisher`` to the batch the next :meth:`flush` hands over; ``on_error(err)``
        is called (from the thread) if zenoh refuses it.  False (nothing queued) when ``MAX_QUEUED``
        samples already wait."""
        if self._queued - self._sent >= self.max_queued:
            return False
        self._queued += 1
        self._batch.append((publisher, payload, on_error))
        return True

    def flush(self) -> None:
        """Hand the samples put since the last flush to the thread, in one piece."""
        if self._batch:
            self._queue.put(self._batch)
            self._batch = []

    def _run(self) -> None:
        get = self._queue.get
        while (batch := get()) is not _STOP:
            for publisher, payload, on_error in batch:
                try:
                    publisher.put(payload)
                except zenoh.ZError as err:
                    on_error(err)
                self._sent += 1

    def drain(self) -> None:
        """Hand over what is put, then wait (at most ``DRAIN_TIMEOUT_S``) until all of it has been put."""
        self.flush()
        until = time.monotonic() + DRAIN_TIMEOUT_S
        while self._sent < self._queued and self._thread.is_alive() and time.monotonic() < until:
            time.sleep(DRAIN_POLL_S)

    def close(self) -> None:
        """Put what is queued, then stop the thread.  Idempotent."""
        self.flush()
        if self._thread.is_alive():
            self._queue.put(_STOP)
            self._thread.join(DRAIN_TIMEOUT_S)
