"""The zenoh monitoring plane: one peer session publishing the flight core's internals.

The daemon owns one :class:`ZenohPlane` and calls it from its loop's thread only: ``due`` and
``publish`` per key, ``event`` on occurrence, ``poll_queries`` once per loop turn, ``close`` on
the way out.  Keys, fields, units and frames are in :mod:`fcu.zenoh.schema`.

Why it is built this way (measured with eclipse-zenoh 1.10):
- ``put`` with ``CongestionControl.DROP`` never blocks the caller; zenoh drops silently when a
  link is congested, so ``seq`` lets a subscriber count what it lost and the plane counts what it
  could not hand to zenoh itself.
- ``due`` returns False while no subscriber matches a key, so nobody pays for building and
  encoding samples nobody reads (a put without subscriber costs ~0.4 µs, encoding ~6 µs).
- Queries are queued in small ring channels and answered by ``poll_queries`` in the caller's
  thread: zenoh forbids blocking or calling zenoh from inside its callbacks, and a ring never
  blocks zenoh's threads when a client floods queries (the oldest are dropped).
- ``open`` waits at most ``OPEN_WAIT_MS`` for ``connect`` endpoints (zenoh's default is 500 ms);
  unreachable ones are retried in the background, so the FCU starts at once.
"""

from __future__ import annotations

import functools
import json
import logging
import math
import re
from collections.abc import Callable, Iterable
from typing import Any

import orjson
import zenoh

from fcu.analysis.metrics import json_safe
from fcu.config import ZenohConfig
from fcu.zenoh.outbox import Outbox
from fcu.zenoh.schema import (
    ALIVE_KEY,
    CONFIG_QUERY_SCHEMA,
    EVENTS_KEY,
    KEYS,
    PARAMS_QUERY_SCHEMA,
    PERIODIC_KEYS,
    key_prefix,
)

log = logging.getLogger(__name__)

BASE_PORT = 7447  # instance i listens on tcp/127.0.0.1:(7447 + i) unless configured
OPEN_WAIT_MS = 100  # scouting/delay: how long open() waits for connect endpoints to answer
HANDSHAKE_TIMEOUT_MS = 2000  # transport/unicast/open_timeout: bounds a dial still pending at close
QUERY_QUEUE = 16  # per queryable; a flood beyond this drops the oldest queries
MAX_QUERIES_PER_POLL = 8  # bounds the work poll_queries adds to one loop turn
_DUE_TOLERANCE = 1e-6  # of a period: absorbs float drift of a sim clock built by summing steps


def _plain(obj: Any) -> Any:
    """numpy arrays and scalars (anything with tolist()) as plain JSON values."""
    tolist = getattr(obj, "tolist", None)
    if tolist is None:
        raise TypeError(f"{type(obj).__name__} is not JSON serializable")
    return tolist()


_ENCODER = json.JSONEncoder(allow_nan=False, separators=(",", ":"), default=_plain)
_ZENOH_SOURCE = re.compile(r"\s+at /\S+?\.rs:\d+\.?")


def default_listen(instance: int) -> str:
    return f"tcp/127.0.0.1:{BASE_PORT + instance}"


def peer_config(listen: Iterable[str], connect: Iterable[str], multicast_scouting: bool = False) -> zenoh.Config:
    """A peer-mode zenoh.Config listening and connecting exactly where told (no listen = none)."""
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps("peer"))
    conf.insert_json5("listen/endpoints", json.dumps(list(listen)))
    conf.insert_json5("connect/endpoints", json.dumps(list(connect)))
    conf.insert_json5("scouting/multicast/enabled", json.dumps(multicast_scouting))
    conf.insert_json5("scouting/delay", json.dumps(OPEN_WAIT_MS))
    conf.insert_json5("transport/unicast/open_timeout", json.dumps(HANDSHAKE_TIMEOUT_MS))
    return conf


def zenoh_session_config(cfg: ZenohConfig, instance: int) -> zenoh.Config:
    """The FCU's session: peer, listening on ``cfg.listen`` (default loopback 7447 + instance)."""
    return peer_config(cfg.listen or (default_listen(instance),), cfg.connect, cfg.multicast_scouting)


def zenoh_error_text(err: BaseException) -> str:
    """A zenoh error on one line, without the Rust source locations."""
    text = " ".join(_ZENOH_SOURCE.sub("", str(err)).split())
    return text if len(text) <= 240 else text[:237] + "..."


def open_session(cfg: ZenohConfig, instance: int) -> zenoh.Session | None:
    """The FCU's session (see :func:`zenoh_session_config`); None if it cannot start (one warning
    line says why)."""
    try:
        return zenoh.open(zenoh_session_config(cfg, instance))
    except zenoh.ZError as err:
        listen = ", ".join(cfg.listen or (default_listen(instance),))
        log.warning("zenoh off, flying without it: cannot start a session listening on %s: %s",
                    listen, zenoh_error_text(err))
        return None


def encode_json(doc: Any) -> bytes:
    """Compact JSON (UTF-8) with NaN and ±inf as null (standard JSON has no NaN); numpy values via tolist().
    orjson encodes it; what orjson refuses (an integer beyond 64 bits) takes the standard library's way."""
    try:
        return orjson.dumps(doc, default=_plain, option=orjson.OPT_SERIALIZE_NUMPY)
    except TypeError:
        pass
    try:
        return _ENCODER.encode(doc).encode()
    except ValueError:  # a non-finite float somewhere
        return _ENCODER.encode(json_safe(doc)).encode()


def rates_hz(cfg: ZenohConfig) -> dict[str, float]:
    """Publication rate of every periodic key: cfg.rates_hz, else the key's own default, else
    cfg.default_rate_hz."""
    rates = {}
    for key in PERIODIC_KEYS:
        fallback = KEYS[key].default_rate_hz or cfg.default_rate_hz
        rates[key] = float(cfg.rates_hz.get(key, fallback))
    return rates


class ZenohPlane:
    """The FCU's zenoh session and everything declared on it.  Not thread-safe: use it from the
    loop's thread only (its samples are put from its :class:`Outbox`'s thread)."""

    def __init__(self, session: zenoh.Session, *, sysid: int, rates: dict[str, float], config_reply: bytes,
                 phase_s: float = 0.0, owns_session: bool = True, outbox: Outbox | None = None) -> None:
        prefix = key_prefix(sysid)
        self._session: zenoh.Session | None = session
        self._owns_session = owns_session
        # A fleet's planes share the daemon's outbox (one thread); a plane alone has its own.
        self._owns_outbox = outbox is None
        self._outbox = Outbox() if outbox is None else outbox
        # Vehicles of one process sample on grids shifted by their phases, so that their samples do not
        # all fall into the same step.
        self._phase_s = phase_s
        self._publishers = {
            key: session.declare_publisher(
                f"{prefix}/{key}",
                encoding=zenoh.Encoding.APPLICATION_JSON.with_schema(spec.schema),
                congestion_control=zenoh.CongestionControl.DROP,
            )
            for key, spec in KEYS.items()
        }
        # Whether a subscriber matches each key, kept by zenoh's callbacks: asking the publisher costs a
        # lock shared with zenoh's threads, which a loaded machine made a seventh of a fleet's loop.
        self._matching = dict.fromkeys(KEYS, False)
        self._listeners = [publisher.declare_matching_listener(functools.partial(self._matched, key))
                           for key, publisher in self._publishers.items()]
        for key, publisher in self._publishers.items():
            self._matching[key] = self._matching[key] or publisher.matching_status.matching
        self._frames = {key: spec.frame for key, spec in KEYS.items()}
        self._rates = dict(rates)
        self._next_due = dict.fromkeys(rates, -math.inf)
        self._seq = dict.fromkeys(KEYS, 0)
        self._published = dict.fromkeys(KEYS, 0)
        self._dropped = dict.fromkeys(KEYS, 0)
        self._on_error = {key: functools.partial(self._lost, key) for key in KEYS}
        self._config_key = f"{prefix}/config"
        self._params_key = f"{prefix}/params"
        self._config_reply = config_reply
        self._config_queries = session.declare_queryable(self._config_key, zenoh.handlers.RingChannel(QUERY_QUEUE))
        self._params_queries = session.declare_queryable(self._params_key, zenoh.handlers.RingChannel(QUERY_QUEUE))
        self._config_encoding = zenoh.Encoding.APPLICATION_JSON.with_schema(CONFIG_QUERY_SCHEMA)
        self._params_encoding = zenoh.Encoding.APPLICATION_JSON.with_schema(PARAMS_QUERY_SCHEMA)
        self._token = session.liveliness().declare_token(f"{prefix}/{ALIVE_KEY}")

    @classmethod
    def open(
        cls, cfg: ZenohConfig, *, sysid: int, instance: int, config: dict, config_digest: str,
        session: zenoh.Session | None = None, phase_s: float = 0.0, outbox: Outbox | None = None,
    ) -> ZenohPlane | None:
        """Declare every key of vehicle ``sysid`` on ``session`` (the caller's, which it closes), or on a
        session of its own; None if zenoh is disabled or cannot start (one warning line says why), so
        the caller flies on without it."""
        if not cfg.enabled:
            return None
        config_reply = encode_json({"sysid": sysid, "digest": config_digest, "config": config})
        own = session is None
        if own:
            session = open_session(cfg, instance)
            if session is None:
                return None
        try:
            return cls(session, sysid=sysid, rates=rates_hz(cfg), config_reply=config_reply, phase_s=phase_s,
                       owns_session=own, outbox=outbox)
        except zenoh.ZError as err:
            if own:
                session.close()
            log.warning("zenoh off for sysid %d, flying without it: %s", sysid, zenoh_error_text(err))
            return None

    # ------------------------------------------------------------------ loop-side calls

    def due(self, key: str, sim_t: float) -> bool:
        """True once per period of ``key``'s rate on the simulated clock (samples on the grid
        t = phase + n / rate), and only while a subscriber matches the key."""
        if sim_t < self._next_due[key]:
            return False
        rate, phase = self._rates[key], self._phase_s
        self._next_due[key] = (math.floor((sim_t - phase) * rate + _DUE_TOLERANCE) + 1 - _DUE_TOLERANCE) / rate + phase
        return self._matching[key]

    def next_due(self) -> float:
        """The simulated time at which the next periodic key is due."""
        return min(self._next_due.values())

    def has_subscribers(self, key: str) -> bool:
        """Whether any subscriber matches ``key`` now (``due`` is False otherwise)."""
        return self._matching[key]

    def _matched(self, key: str, status: Any) -> None:
        """zenoh's callback (on its thread): a subscriber to ``key`` came or the last one left."""
        self._matching[key] = status.matching

    def publish(self, key: str, sim_t: float, fields: dict) -> None:
        """Send one sample of ``key``: ``fields`` plus t, seq (and frame).  Never blocks: the outbox's
        thread puts it (a shared outbox's once its owner flushes it).  A sample that cannot be encoded
        is counted as dropped (its seq goes to the next one), and so is one zenoh refuses, never raised."""
        doc = {"t": sim_t, "seq": self._seq[key]}
        frame = self._frames[key]
        if frame is not None:
            doc["frame"] = frame
        doc.update(fields)
        try:
            payload = encode_json(doc)
        except (TypeError, ValueError) as err:
            self._lost(key, err)
            return
        outbox = self._outbox
        if not outbox.put(self._publishers[key], payload, self._on_error[key]):
            self._lost(key, OverflowError(f"more than {outbox.max_queued} samples wait for zenoh"))
            return
        if self._owns_outbox:  # a shared outbox is flushed by its owner, once per step
            outbox.flush()
        self._seq[key] += 1
        self._published[key] += 1

    def _lost(self, key: str, err: BaseException) -> None:
        if self._dropped[key] == 0:
            log.warning("zenoh %s: sample dropped: %s", key, zenoh_error_text(err))
        self._dropped[key] += 1

    def event(self, sim_t: float, severity: int, text: str) -> None:
        """Publish on ``events`` now: a mode change, failsafe or rejection (the vehicle's event stream,
        rate limited there, as STATUSTEXT is)."""
        self.publish(EVENTS_KEY, sim_t, {"severity": severity, "text": text})

    def poll_queries(self, params: Callable[[], dict]) -> None:
        """Answer pending ``config`` and ``params`` queries (a few per call); ``params()`` is
        called only when a params query waits."""
        self._answer(self._config_queries, self._config_key, lambda: self._config_reply, self._config_encoding)
        self._answer(self._params_queries, self._params_key, lambda: encode_json(params()), self._params_encoding)

    def _answer(
        self, queryable: zenoh.Queryable, key: str, payload: Callable[[], bytes], encoding: zenoh.Encoding
    ) -> None:
        text = None
        for _ in range(MAX_QUERIES_PER_POLL):
            query = queryable.try_recv()
            if query is None:
                return
            with query:  # drops the query on exit, which tells the querier the reply is complete
                try:
                    if text is None:
                        text = payload()
                    query.reply(key, text, encoding=encoding)
                except (zenoh.ZError, TypeError, ValueError) as err:
                    log.debug("zenoh %s: query not answered: %s", key, zenoh_error_text(err))

    def counters(self) -> dict[str, dict[str, int]]:
        """{'published': {key: n}, 'dropped': {key: n}} since open (for the timing key)."""
        return {"published": dict(self._published), "dropped": dict(self._dropped)}

    def close(self) -> None:
        """Withdraw the liveliness token and every declaration, then close the session.  Idempotent."""
        session, self._session = self._session, None
        if session is None:
            return
        if self._owns_outbox:
            self._outbox.close()
        else:
            self._outbox.drain()
        entities = [self._token, self._config_queries, self._params_queries, *self._listeners,
                    *self._publishers.values()]
        for entity in entities:
            try:
                entity.undeclare()
            except zenoh.ZError as err:
                log.debug("zenoh undeclare: %s", zenoh_error_text(err))
        if self._owns_session:
            session.close()
