"""The zenoh outbox: samples go out in order from its thread, a stalled zenoh bounds the queue instead of
growing the process, and closing puts what is queued."""

from __future__ import annotations

import threading

from fcu.zenoh.outbox import Outbox


class Recorder:
    """A publisher that keeps what it is given; ``gate`` holds every put until it is set."""

    def __init__(self, gate: threading.Event | None = None) -> None:
        self.payloads: list[str] = []
        self.gate = gate

    def put(self, payload: str) -> None:
        if self.gate is not None:
            assert self.gate.wait(10.0), "the test never opened the gate"
        self.payloads.append(payload)


def test_samples_go_out_in_the_order_they_were_handed_over_and_drain_waits_for_them():
    outbox, a, b = Outbox(), Recorder(), Recorder()
    try:
        for i in range(2000):
            assert outbox.put(a if i % 2 else b, str(i), lambda err: None)
        outbox.drain()
        assert a.payloads == [str(i) for i in range(1, 2000, 2)]
        assert b.payloads == [str(i) for i in range(0, 2000, 2)]
    finally:
        outbox.close()


def test_a_stalled_zenoh_bounds_the_queue_and_close_puts_what_waits():
    gate = threading.Event()
    stalled, outbox = Recorder(gate), Outbox(max_queued=10)
    accepted = [outbox.put(stalled, str(i), lambda err: None) for i in range(25)]
    assert accepted == [True] * 10 + [False] * 15, "the eleventh waiting sample is refused, not queued"
    gate.set()
    outbox.close()
    assert stalled.payloads == [str(i) for i in range(10)]
    outbox.close()  # idempotent


def test_a_step_s_samples_go_to_the_thread_together_when_flushed():
    outbox, a = Outbox(), Recorder()
    try:
        for i in range(5):
            assert outbox.put(a, str(i), lambda err: None)
        done = threading.Event()
        outbox.put(type("Marker", (), {"put": lambda self, payload: done.set()})(), "", lambda err: None)
        assert not done.wait(0.1), "put only batches: nothing reaches zenoh before a flush"
        assert a.payloads == []
        outbox.flush()
        assert done.wait(10.0)
        assert a.payloads == ["0", "1", "2", "3", "4"]
    finally:
        outbox.close()
