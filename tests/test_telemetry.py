"""The zenoh plane against real zenoh sessions on loopback (peer mode, multicast off, free ports)."""

from __future__ import annotations

import json
import logging
import math
import queue
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest
import zenoh

from fcu.config import Config, ZenohConfig
from fcu.zenoh.schema import KEYS, PERIODIC_KEYS
from fcu.zenoh.session import HANDSHAKE_TIMEOUT_MS, QUERY_QUEUE, ZenohPlane
from tests.support.ports import free_tcp_port
from tests.support.zenoh_peer import peer_config

SYSID = 7
WAIT_S = 5.0


class Inbox:
    """What a zenoh callback receives on zenoh's thread, for the test's thread to wait on: a queue whose
    get blocks (bounded), not a poll.  ``finished`` is set when zenoh drops the handler: a get is over."""

    def __init__(self) -> None:
        self._items: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self.finished = threading.Event()

    def handler(self) -> zenoh.handlers.Callback:
        return zenoh.handlers.Callback(self._items.put, self.finished.set)

    def take(self, timeout_s: float) -> Any | None:
        """The next item, waiting at most ``timeout_s``; None if none came."""
        try:
            return self._items.get(timeout=max(timeout_s, 0.0))
        except queue.Empty:
            return None

    def next(self, timeout_s: float = WAIT_S) -> Any:
        item = self.take(timeout_s)
        if item is None:
            pytest.fail(f"nothing within {timeout_s} s")
        return item


def collect(inbox: Inbox, done: Callable[[dict[str, list]], bool],
            got: dict[str, list] | None = None) -> dict[str, list]:
    """Samples by key (the part after fcu/<sysid>/) as (encoding, payload text, doc), added to ``got``,
    until ``done``."""
    got = {} if got is None else got
    deadline = time.monotonic() + WAIT_S
    while not done(got):
        sample = inbox.next(deadline - time.monotonic())
        key = str(sample.key_expr).removeprefix(f"fcu/{SYSID}/")
        text = sample.payload.to_string()
        got.setdefault(key, []).append((str(sample.encoding), text, json.loads(text)))
    return got


@pytest.fixture
def endpoint() -> str:
    return f"tcp/127.0.0.1:{free_tcp_port()}"


def open_plane(endpoint: str, **zenoh_fields: object) -> ZenohPlane:
    config = Config()
    cfg = ZenohConfig(listen=(endpoint,), **zenoh_fields)
    plane = ZenohPlane.open(cfg, sysid=SYSID, instance=0, config=config.to_dict(), config_digest=config.digest())
    assert plane is not None
    return plane


@pytest.fixture
def plane(endpoint: str) -> Iterator[ZenohPlane]:
    plane = open_plane(endpoint, rates_hz={"control/position": 1000.0})
    yield plane
    plane.close()


@pytest.fixture
def peer(endpoint: str) -> Iterator[zenoh.Session]:
    """A second peer connected to the plane's endpoint: the monitoring side."""
    with zenoh.open(peer_config(connect=(endpoint,))) as session:
        yield session


@pytest.fixture
def subscriber(peer: zenoh.Session) -> Inbox:
    inbox = Inbox()
    peer.declare_subscriber(f"fcu/{SYSID}/**", inbox.handler())
    return inbox


def wait_matched(plane: ZenohPlane, keys: tuple[str, ...] = tuple(KEYS)) -> None:
    """Until the plane knows of a subscriber to each of ``keys``.  It learns that in zenoh's matching
    callback and has no event to wait on, so this looks every millisecond, for at most ``WAIT_S``."""
    deadline = time.monotonic() + WAIT_S
    while not all(plane.has_subscribers(key) for key in keys):
        if time.monotonic() > deadline:
            pytest.fail(f"the plane saw no subscriber to {keys} within {WAIT_S} s")
        time.sleep(0.001)


@pytest.mark.e2e
def test_every_key_arrives_with_its_declared_encoding_t_seq_and_frame(plane, subscriber):
    wait_matched(plane)
    for key in PERIODIC_KEYS:
        assert plane.due(key, 0.0)
        plane.publish(key, 0.0, {"value": 1.5})
    plane.event(0.0, 4, "OFFBOARD rejected: no setpoint")
    got = collect(subscriber, lambda got: len(got) == len(KEYS))
    for key, spec in KEYS.items():
        ((encoding, _, doc),) = got[key]
        assert encoding == f"application/json;{spec.schema}"
        assert (doc["t"], doc["seq"], doc.get("frame")) == (0.0, 0, spec.frame)
    assert got["state"][0][2]["value"] == 1.5
    assert {k: got["events"][0][2][k] for k in ("severity", "text")} == {
        "severity": 4, "text": "OFFBOARD rejected: no setpoint"}


@pytest.mark.e2e
def test_decimation_gives_the_configured_rate_on_simulated_time_with_no_seq_gaps(plane, subscriber):
    wait_matched(plane)
    rates = {"state": 100.0, "control/position": 1000.0, "timing": 10.0}  # default, rates_hz, key default
    sim_t, dt = 0.0, 0.001
    published = dict.fromkeys(rates, 0)
    got: dict[str, list] = {}
    for step in range(1, 2001):  # 2 simulated seconds of a 1 kHz loop, clock built by summing steps
        for key in rates:
            if plane.due(key, sim_t):
                plane.publish(key, sim_t, {})
                published[key] += 1
        sim_t += dt
        if step % 100 == 0:
            # A paced loop publishes 0.1 s of samples in 0.1 s; all 2 s at once would measure zenoh's queue
            # (which drops when full, by design), not the decimation.  So the subscriber catches up first.
            collect(subscriber, lambda got: all(len(got.get(k, ())) >= n for k, n in published.items()), got)
    for key, rate in rates.items():
        docs = [doc for _, _, doc in got[key]]
        assert abs(len(docs) - 2.0 * rate) <= 1, key
        assert [d["seq"] for d in docs] == list(range(len(docs))), key
        periods = [b["t"] - a["t"] for a, b in zip(docs, docs[1:])]
        assert all(p == pytest.approx(1.0 / rate, abs=1e-9) for p in periods), key
    assert plane.counters()["published"]["control/position"] == 2000
    assert set(plane.counters()["dropped"].values()) == {0}


@pytest.mark.e2e
def test_nothing_is_due_while_nobody_subscribes(endpoint):
    plane = open_plane(endpoint)
    try:
        assert not any(plane.due("state", k * 0.01) for k in range(100))
        assert plane.counters()["published"]["state"] == 0
    finally:
        plane.close()


@pytest.mark.e2e
def test_non_finite_numbers_arrive_as_null_in_standard_json(plane, subscriber):
    wait_matched(plane, ("state",))
    plane.publish("state", 0.5, {"position": [math.nan, math.inf, 1.0], "velocity": [0.0, 0.0, -math.inf],
                                 "landed": True})
    ((_, text, _),) = collect(subscriber, lambda got: "state" in got)["state"]

    def refuse(constant: str) -> None:
        raise AssertionError(f"{constant} is not standard JSON")

    doc = json.loads(text, parse_constant=refuse)
    assert doc["position"] == [None, None, 1.0] and doc["velocity"] == [0.0, 0.0, None] and doc["landed"] is True


@pytest.mark.e2e
def test_an_unencodable_sample_is_counted_as_dropped_and_seq_stays_gapless(plane, subscriber, caplog):
    wait_matched(plane, ("actuators",))
    with caplog.at_level(logging.WARNING, logger="fcu.zenoh.session"):
        plane.publish("actuators", 0.0, {"u_cmd": object()})
        plane.publish("actuators", 0.01, {"u_cmd": object()})
    plane.publish("actuators", 0.02, {"u_cmd": [16.7, 0.0, 0.0, 0.0]})
    ((_, _, doc),) = collect(subscriber, lambda got: "actuators" in got)["actuators"]
    assert (doc["seq"], doc["u_cmd"][0]) == (0, 16.7)
    assert plane.counters()["dropped"]["actuators"] == 2
    assert len(caplog.records) == 1  # one warning per key, not one per sample


@pytest.mark.e2e
def test_liveliness_token_is_visible_then_gone_after_close(endpoint):
    plane = open_plane(endpoint)
    with zenoh.open(peer_config(connect=(endpoint,))) as peer:
        tokens = Inbox()
        peer.liveliness().declare_subscriber(f"fcu/{SYSID}/alive", tokens.handler(), history=True)
        put = tokens.next()
        assert (str(put.key_expr), put.kind) == (f"fcu/{SYSID}/alive", zenoh.SampleKind.PUT)
        plane.close()
        plane.close()  # idempotent
        gone = tokens.next(2.0)
        assert gone.kind == zenoh.SampleKind.DELETE


def get_reply(plane: ZenohPlane, peer: zenoh.Session, selector: str, params: Callable[[], dict]) -> tuple[str, dict]:
    """Query from the peer while the plane's owner polls in its own thread, as the daemon loop does
    (between polls the test waits on the reply, a millisecond at a time)."""
    replies = Inbox()
    peer.get(selector, replies.handler(), timeout=WAIT_S)
    deadline = time.monotonic() + WAIT_S
    reply = None
    while reply is None:
        if time.monotonic() > deadline:
            pytest.fail(f"no reply to {selector} within {WAIT_S} s")
        plane.poll_queries(params)
        reply = replies.take(0.001)
    assert reply.ok is not None, reply.err
    return str(reply.ok.encoding), json.loads(reply.ok.payload.to_string())


@pytest.mark.e2e
def test_config_queryable_returns_the_resolved_config_and_its_digest(plane, peer):
    config = Config()
    encoding, doc = get_reply(plane, peer, f"fcu/{SYSID}/config", dict)
    assert encoding == "application/json;fcu.config.v1"
    assert doc["digest"] == config.digest() and doc["sysid"] == SYSID
    assert doc["config"] == json.loads(json.dumps(config.to_dict()))
    assert doc["config"]["delay"]["input_delay_s"] == 0.020


@pytest.mark.e2e
def test_params_queryable_answers_from_the_callers_thread_with_current_values(plane, peer):
    values = {"IFT_POS_K1": 4.0, "COM_OF_LOSS_T": 1.0}
    encoding, doc = get_reply(plane, peer, "fcu/*/params", lambda: dict(values))
    assert (encoding, doc) == ("application/json;fcu.params.v1", values)


@pytest.mark.e2e
def test_a_query_flood_leaves_no_querier_waiting_and_reads_params_once_per_poll(plane, peer):
    flood = 10 * QUERY_QUEUE
    gets = [Inbox() for _ in range(flood)]
    for inbox in gets:
        peer.get(f"fcu/{SYSID}/params", inbox.handler(), timeout=WAIT_S)
    calls = []
    started = time.monotonic()
    # the owner polls as the daemon loop does; between polls the test waits on the next unfinished get
    while (waiting := next((inbox for inbox in gets if not inbox.finished.is_set()), None)) is not None:
        if time.monotonic() - started > WAIT_S:
            pytest.fail(f"{sum(not inbox.finished.is_set() for inbox in gets)} gets unfinished after {WAIT_S} s")
        plane.poll_queries(lambda: calls.append(1) or {"MPC_LAND_SPEED": 0.7})
        waiting.finished.wait(0.001)
    assert time.monotonic() - started < WAIT_S / 2  # answered or dropped, none left to time out
    answered = []
    for inbox in gets:
        while (reply := inbox.take(0.0)) is not None:
            answered.append(reply.ok is not None)
    assert 1 <= sum(answered) <= flood and all(answered)
    assert len(calls) <= sum(answered)  # one params() per poll that found queries, not one per query


@pytest.mark.e2e
def test_open_on_a_taken_endpoint_returns_none_with_one_warning(plane, endpoint, caplog):
    with caplog.at_level(logging.WARNING):
        second = ZenohPlane.open(ZenohConfig(listen=(endpoint,)), sysid=SYSID + 1, instance=0, config={},
                                 config_digest="0")
    assert second is None
    (record,) = caplog.records
    assert record.levelno == logging.WARNING and endpoint in record.getMessage()
    assert "\n" not in record.getMessage()


def test_disabled_zenoh_opens_nothing_and_says_nothing(caplog):
    with caplog.at_level(logging.DEBUG):
        assert ZenohPlane.open(ZenohConfig(enabled=False), sysid=1, instance=0, config={}, config_digest="") is None
    assert caplog.records == []


@pytest.mark.e2e
def test_connect_to_a_dead_endpoint_still_opens_quickly_and_publishes(endpoint):
    dead = f"tcp/127.0.0.1:{free_tcp_port()}"  # nothing listens there
    started = time.monotonic()
    plane = open_plane(endpoint, connect=(dead,))
    try:
        assert time.monotonic() - started < HANDSHAKE_TIMEOUT_MS * 1e-3, "open did not wait for the dead endpoint"
        with zenoh.open(peer_config(connect=(endpoint,))) as session:
            samples = Inbox()
            session.declare_subscriber(f"fcu/{SYSID}/state", samples.handler())
            wait_matched(plane, ("state",))
            assert plane.due("state", 0.0)
            plane.publish("state", 0.0, {"landed": True})
            sample = samples.next()
            assert json.loads(sample.payload.to_string())["landed"] is True
    finally:
        plane.close()
