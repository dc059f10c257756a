"""Per-link telemetry stream scheduling on simulated time, with MAV_CMD_SET_MESSAGE_INTERVAL semantics.

Intervals count **simulated** seconds, like every time in our MAVLink messages: at speed factor 10 a
50 Hz stream is 50 messages per simulated second, 500 per wall second.  Each stream keeps its phase
(the k-th message is due at t0 + k·interval, so no drift accumulates); after a pause (a stall of the
loop, a gap between calls) it sends once and restarts its phase instead of catching up in a burst.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np
from numba.extending import register_jitable
from pymavlink.dialects.v20 import common as mavlink2

from fcu.mavlink.codec import message_id, message_name

_EPS_S = 1e-9  # k·interval computed in floats must not miss a tick that is due "exactly now"
_ALWAYS_ON = frozenset({"HEARTBEAT"})  # disabling it would make every client drop the link


class StreamTable:
    """The schedules of many links as arrays, so that one compiled call finds what is due on all of them
    (:mod:`fcu.mavlink.fleet_telemetry`): row = link, column = message (``columns``).  A stream is
    off where its ``interval`` is inf; its k-th message is due at ``t0 + k·interval`` (``t0`` NaN:
    the phase starts at the next call); ``next_s`` is each row's earliest due time, ``seq`` the
    MAVLink sequence number of each link's encoder, ``signed`` whether it signs; ``earliest[0]`` is no
    later than the least ``next_s``, so that a step before it need not look at any row."""

    def __init__(self, rows: int, columns: Sequence[str]) -> None:
        self.columns = tuple(columns)
        self.column = {name: j for j, name in enumerate(self.columns)}
        m = len(self.columns)
        self.interval = np.full((rows, m), math.inf)
        self.t0 = np.full((rows, m), math.nan)
        self.k = np.zeros((rows, m), dtype=np.int64)
        self.next_s = np.full(rows, -math.inf)
        self.earliest = np.full(1, -math.inf)
        self.seq = np.zeros(rows, dtype=np.int64)
        self.signed = np.zeros(rows, dtype=np.int64)  # 1: the link signs, its frames are pymavlink's
        self.scratch = np.zeros(m, dtype=np.int64)


@register_jitable
def row_due(interval, t0, k, next_s, row, sim_now, out):  # noqa: ANN001, ANN201 - kernel
    """The columns of ``row`` due at simulated time ``sim_now`` into ``out``, each at most once; their
    count.  A stream that fell behind by a whole interval sends once and restarts its phase."""
    now = sim_now + _EPS_S
    if now < next_s[row]:
        return 0
    n = 0
    earliest = math.inf
    for m in range(interval.shape[1]):
        step = interval[row, m]
        if step == math.inf:
            continue
        if t0[row, m] != t0[row, m]:
            t0[row, m], k[row, m] = sim_now, 1
            out[n] = m
            n += 1
        else:
            next_t = t0[row, m] + k[row, m] * step
            if now >= next_t:
                out[n] = m
                n += 1
                if now >= next_t + step:  # we fell behind: no burst, new phase
                    t0[row, m], k[row, m] = sim_now, 1
                else:
                    k[row, m] += 1
        earliest = min(earliest, t0[row, m] + k[row, m] * step)
    next_s[row] = earliest
    return n


class StreamScheduler:
    """Which messages to send now on one link: row ``row`` of ``table`` (None: a table of its own).

    ``default_rates_hz`` are the streams on at start (e.g. ``px4.GCS_STREAM_RATES_HZ``); ``streamable``
    names every message the daemon can build (default: just those), so a client can switch on one that
    is off by default.  Rates above ``max_rate_hz`` are capped to it.  The streams start at the first
    call at or after ``start_s`` (simulated s), which sets their phase: a fleet's vehicles start theirs
    in different steps, so that their messages are not all due in the same one.  Due messages come in
    the table's column order.
    """

    def __init__(
        self,
        default_rates_hz: dict[str, float],
        streamable: Iterable[str] | None = None,
        max_rate_hz: float = 1000.0,
        start_s: float = -math.inf,
        table: StreamTable | None = None,
        row: int = 0,
    ) -> None:
        self._default_interval_s = {name: 1.0 / rate for name, rate in default_rates_hz.items() if rate > 0}
        self._streamable = frozenset(streamable if streamable is not None else default_rates_hz) | frozenset(
            self._default_interval_s
        )
        if table is None:
            table = StreamTable(1, [*default_rates_hz, *sorted(self._streamable - set(default_rates_hz))])
        missing = self._streamable - set(table.columns)
        if missing:
            raise ValueError(f"the stream table has no column for {sorted(missing)}")
        self.table, self.row = table, row
        self._min_interval_s = 1.0 / max_rate_hz
        for name, interval in self._default_interval_s.items():
            table.interval[row, table.column[name]] = interval
        table.next_s[row] = start_s  # earliest time any stream is due: most loop steps stop at this comparison
        table.earliest[0] = min(table.earliest[0], start_s)

    def due(self, sim_now: float) -> list[str]:
        """The messages whose time has come at simulated time ``sim_now`` (s), each at most once."""
        t = self.table
        n = row_due(t.interval, t.t0, t.k, t.next_s, self.row, sim_now, t.scratch)
        return [t.columns[m] for m in t.scratch[:n].tolist()]

    def set_interval(self, message: int | str, interval_us: float) -> int:
        """MAV_CMD_SET_MESSAGE_INTERVAL: −1 disables, 0 restores the default, > 0 is the interval in µs.
        Returns the MAV_RESULT for the COMMAND_ACK."""
        name = self._name(message)
        if name is None or name not in self._streamable:
            return mavlink2.MAV_RESULT_UNSUPPORTED
        if interval_us != interval_us or (interval_us < 0 and interval_us != -1):  # NaN or nonsense
            return mavlink2.MAV_RESULT_DENIED
        if interval_us == -1 and name in _ALWAYS_ON:
            return mavlink2.MAV_RESULT_DENIED
        if interval_us == -1:
            interval_s = math.inf
        elif interval_us == 0:
            interval_s = self._default_interval_s.get(name, math.inf)  # inf: off by default
        else:
            interval_s = max(interval_us * 1e-6, self._min_interval_s)
        t, j = self.table, self.table.column[name]
        if t.interval[self.row, j] != interval_s:  # a new or changed stream starts its phase at the next call
            t.interval[self.row, j], t.t0[self.row, j] = interval_s, math.nan
        t.next_s[self.row] = t.earliest[0] = -math.inf
        return mavlink2.MAV_RESULT_ACCEPTED

    def interval_us(self, message: int | str) -> int:
        """For MESSAGE_INTERVAL: the interval in µs, −1 if the stream is off, 0 if we cannot stream it."""
        name = self._name(message)
        if name is None or name not in self._streamable:
            return 0
        interval_s = float(self.table.interval[self.row, self.table.column[name]])
        return -1 if interval_s == math.inf else round(interval_s * 1e6)

    def rates_hz(self) -> dict[str, float]:
        """The active streams and their rates, for logs and telemetry."""
        intervals = self.table.interval[self.row].tolist()
        return {name: 1.0 / interval for name, interval in zip(self.table.columns, intervals) if interval != math.inf}

    @staticmethod
    def _name(message: int | str) -> str | None:
        if isinstance(message, str):
            return message if message_id(message) is not None else None
        try:
            msgid = int(message)
        except (TypeError, ValueError, OverflowError):
            return None
        return message_name(msgid)
