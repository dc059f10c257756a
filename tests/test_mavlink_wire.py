"""The frames packed without pymavlink's objects are pymavlink's own, byte for byte, for every message a
stream or a request sends: random seeded fields, NaN, ±inf, floats beyond float32, integer limits."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

from fcu.mavlink import outbound, px4, wire
from fcu.mavlink.codec import Encoder

STREAMED = sorted(outbound.make_builders(px4))
_INT_RANGES = {
    "int8_t": (-(1 << 7), (1 << 7) - 1), "uint8_t": (0, (1 << 8) - 1),
    "int16_t": (-(1 << 15), (1 << 15) - 1), "uint16_t": (0, (1 << 16) - 1),
    "int32_t": (-(1 << 31), (1 << 31) - 1), "uint32_t": (0, (1 << 32) - 1),
    "int64_t": (-(1 << 63), (1 << 63) - 1), "uint64_t": (0, (1 << 64) - 1),
}
_FLOATS = (math.nan, math.inf, -math.inf, 0.0, -0.0, 3.4e38, -3.4e38, 1e39, -1e300, 1e-45)


def _value(rng: random.Random, kind: str, zero: bool) -> object:
    """A random value of a MAVLink field type: often an edge, sometimes 0 (so trailing zeros get cut)."""
    if zero:
        return 0.0 if kind in ("float", "double") else 0
    if kind in ("float", "double"):
        return rng.choice(_FLOATS) if rng.random() < 0.3 else rng.uniform(-1e4, 1e4)
    lo, hi = _INT_RANGES[kind]
    return rng.choice((lo, hi, lo + 1, hi - 1)) if rng.random() < 0.3 else rng.randint(lo, hi)


def _fields(rng: random.Random, cls: type, zero_tail: int) -> list[object]:
    """Constructor-order values for ``cls``, the last ``zero_tail`` of them zero."""
    lengths = dict(zip((cls.orders.index(j) for j in range(len(cls.orders))), cls.array_lengths))
    values: list[object] = []
    count = len(cls.fieldnames)
    for index, kind in enumerate(cls.fieldtypes):
        zero = index >= count - zero_tail
        if lengths[index]:
            values.append([_value(rng, kind, zero or rng.random() < 0.3) for _ in range(lengths[index])])
        else:
            values.append(_value(rng, kind, zero))
    return values


@pytest.mark.parametrize("name", [n for n in STREAMED if n != "PROTOCOL_VERSION" and n != "MISSION_CURRENT"])
def test_frames_equal_pymavlink(name: str) -> None:
    layout = wire.layout(name)
    rng = random.Random(f"wire/{name}")
    for trial in range(300):
        values = _fields(rng, layout.cls, zero_tail=trial % (len(layout.cls.fieldnames) + 1))
        sysid, compid, seq = rng.randint(1, 255), rng.randint(0, 255), rng.randint(0, 255)
        ours, theirs = Encoder(sysid, compid), Encoder(sysid, compid)
        ours.mav.seq = theirs.mav.seq = seq
        expected = theirs.encode(layout.cls(*[list(v) if isinstance(v, list) else v for v in values]))
        assert ours.frame(layout, values) == expected, (name, values)
        assert ours.mav.seq == theirs.mav.seq == (seq + 1) & 0xFF


def test_all_zero_payload_keeps_one_byte() -> None:
    layout = wire.layout("ATTITUDE")
    frame = wire.frame(layout, (0,) * 7, 0, 1, 1)
    assert frame[1] == 1 and len(frame) == 12 + 1
    assert Encoder(1, 1).encode(mavlink2.MAVLink_attitude_message(*(0,) * 7)) == frame


def test_signed_link_signs_through_pymavlink() -> None:
    """A signed link's frames carry the signature: the same bytes pymavlink's own packing gives."""
    layout = wire.layout("ATTITUDE")
    values = (1234, 0.1, -0.2, 3.0, 0.0, 0.5, math.nan)
    ours, theirs = Encoder(7, 1), Encoder(7, 1)
    for enc in (ours, theirs):
        enc.mav.signing.secret_key = bytes(range(32))
        enc.mav.signing.sign_outgoing = True
        enc.mav.signing.link_id = 1
        enc.mav.signing.timestamp = 1000
    frame = ours.frame(layout, values)
    assert frame == theirs.encode(layout.cls(*values))
    assert frame[2] & mavlink2.MAVLINK_IFLAG_SIGNED


def test_a_frame_restamped_for_another_link_is_the_one_that_link_would_pack() -> None:
    """A message due on both links is built once: the other link's copy has its own sequence number."""
    rng = random.Random("wire/restamp")
    for name in ("ATTITUDE", "GLOBAL_POSITION_INT", "ATTITUDE_TARGET", "SYS_STATUS", "HEARTBEAT"):
        layout = wire.layout(name)
        values = _fields(rng, layout.cls, zero_tail=2)
        first, second, reference = Encoder(4, 1), Encoder(4, 1), Encoder(4, 1)
        first.mav.seq, second.mav.seq, reference.mav.seq = 17, 200, 200
        assert second.restamp(first.frame(layout, values)) == reference.frame(layout, values)
        assert second.mav.seq == 201
    signed = Encoder(4, 1)
    signed.mav.signing.sign_outgoing = True
    assert signed.restamp(Encoder(4, 1).frame(wire.layout("ATTITUDE"), (1,) * 7)) is None and signed.mav.seq == 0
    unknown = bytearray(Encoder(4, 1).frame(wire.layout("ATTITUDE"), (1,) * 7))
    unknown[7] = 0xEE  # no such message id in the common dialect
    assert wire.restamp(bytes(unknown), 3) is None


# ------------------------------------------------------------------ the fleet's compiled streams

def _fleet_in_flight():
    """Four vehicles, both plant models, predictor on one: two flying (one still climbing), two on the ground."""
    from fcu.autopilot.fleet import Fleet
    from fcu.config import Config, with_override
    from fcu.core.frames import nwu_to_global

    cfg = Config()
    configs = []
    for i, model in enumerate(("rigid_body", "euler", "rigid_body", "euler")):
        c = with_override(with_override(cfg, "vehicle.model", model), "home.lon_deg",
                          nwu_to_global(0.0, -3.0 * i, cfg.home.lat_deg, cfg.home.lon_deg)[1])
        configs.append(with_override(c, "home.alt_m", 10.0 * i))
    fleet = Fleet(configs, [1, 2, 3, 4])
    for ap in fleet.autopilots[:2]:
        ap.arm(False, 0.0)
        ap.takeoff(3.0, 0.0)
    for _ in range(2500):
        fleet.step(fleet.t)
    return fleet, configs


def _compiled_frames(fleet, configs, names, seq, unix_t):
    """Each of ``names`` (compiled messages) for each vehicle, packed by the telemetry kernel: one row
    per (vehicle, message), that message alone on, due now."""
    from fcu.core.compiling import compile_kernel
    from fcu.mavlink.fleet_telemetry import TELEMETRY, pack_streams, telemetry_arrays
    from fcu.mavlink.streams import StreamTable

    compile_kernel(TELEMETRY)  # the compiled kernel is what flies (cached after the first run)
    pairs = [(i, name) for i in range(fleet.n) for name in names]
    table = StreamTable(len(pairs), names)
    for r, (_, name) in enumerate(pairs):
        table.interval[r, names.index(name)] = 0.02
    table.seq[:] = seq
    rows = [(i, fleet.autopilots[i].sysid, 1, 0) for i, _ in pairs]
    schedule, work = telemetry_arrays(table, rows, configs)
    datagrams, python = pack_streams(schedule, work, fleet, unix_t)
    assert python == 0
    out = {}
    for r, start, end in work.datagrams[:datagrams].tolist():
        out[pairs[r]] = work.buf[start:end].tobytes()
    return out


def _python_frames(fleet, configs, names, seq, unix_t):
    builders = outbound.make_builders(px4)
    out = {}
    for i, ap in enumerate(fleet.autopilots):
        home = configs[i].home
        surroundings = outbound.Surroundings(home.lat_deg, home.lon_deg, home.alt_m, unix_t)
        for name in names:
            enc = Encoder(ap.sysid, 1)
            enc.mav.seq = seq
            frame = builders[name](enc, ap.snapshot, surroundings)
            if frame:
                out[(i, name)] = frame
    return out


_EDGES = tuple(x for x in _FLOATS if not math.isinf(x)) + (1e12, -1e12, 2.5e-3, 123.456, 0.5, -0.5)


def _scramble(fleet, rng):
    """Edge values in the arrays the messages read: NaN, beyond float32, beyond the integer fields, halves
    (rounding).  Not ±inf: the builders' math.cos raises on an infinite angle, which the core's divergence
    check faults and resets before any snapshot shows it."""
    from fcu.autopilot.reference_filter import OUTPUT
    from fcu.core.control.cascade import FILTER, MISC, THRUST
    from fcu.core.kernel import ROTORS

    v, a = fleet.core.vehicles, fleet.arrays
    for block in (v.state[:, :19], v.registers[:, FILTER:FILTER + 2], v.registers[:, MISC, THRUST:THRUST + 1],
                  v.outputs[:, ROTORS:ROTORS + 4], a.filters[:, OUTPUT]):
        for index in np.ndindex(block.shape):
            if rng.random() < 0.3:
                block[index] = rng.choice(_EDGES)


def _fields_of(frame):
    msg = mavlink2.MAVLink(None).decode(bytearray(frame))
    return [[math.nan if x != x else x for x in v] if isinstance(v, list) else ("nan" if v != v else v)
            for v in (getattr(msg, name) for name in msg.get_fieldnames())]


def _same_frame(ours, theirs):
    """Byte for byte, but for the sign of a NaN (which the C library and CPython's math module give
    differently, and which says nothing): then the same header and the same fields, NaN where NaN."""
    if ours == theirs:
        return True
    return ours[:10] == theirs[:10] and repr(_fields_of(ours)) == repr(_fields_of(theirs))


@pytest.mark.parametrize("scrambled", [False, True])
def test_the_fleets_compiled_streams_are_the_builders_frames(scrambled):
    """Every message the telemetry kernel packs from the fleet's arrays is byte for byte what the
    message's builder packs from the vehicle's snapshot (a NaN's sign aside): flying, on the ground,
    and over NaN and out-of-range values; no target: no POSITION_TARGET_LOCAL_NED from either."""
    from fcu.mavlink.fleet_messages import COMPILED

    fleet, configs = _fleet_in_flight()
    rng = random.Random(f"wire/fleet/{scrambled}")
    for trial in range(40 if scrambled else 1):
        if scrambled:
            fleet.step(fleet.t)
            _scramble(fleet, rng)
        seq, unix_t = rng.randint(0, 255), 1.7e9 + rng.random()
        names = list(COMPILED)
        python = _python_frames(fleet, configs, names, seq, unix_t)
        compiled = _compiled_frames(fleet, configs, names, seq, unix_t)
        assert set(compiled) == set(python)
        for key, frame in python.items():
            assert _same_frame(compiled[key], frame), (trial, key)
    if not scrambled:  # the flying vehicles track a target
        assert {i for i, name in python if name == "POSITION_TARGET_LOCAL_NED"} == {0, 1}


def test_a_step_of_the_fleets_streams_is_joined_into_datagrams_as_the_link_joins_them():
    """A link's due messages of one step: sequence numbers one after the other, datagrams of at most
    ``datagram_bytes`` (0: one frame each) that split where the link's own joining splits."""
    from fcu.mavlink.fleet_messages import COMPILED
    from fcu.mavlink.fleet_telemetry import pack_streams, telemetry_arrays
    from fcu.mavlink.link import _joined
    from fcu.mavlink.streams import StreamTable

    fleet, configs = _fleet_in_flight()
    names = list(COMPILED)
    for limit in (0, 1, 60, 200, 1400):
        table = StreamTable(1, names)
        table.interval[0, :] = 0.02
        table.seq[0] = 250
        schedule, work = telemetry_arrays(table, [(0, 1, 1, limit)], configs)
        datagrams, _ = pack_streams(schedule, work, fleet, 1.7e9)
        got = [work.buf[s:e].tobytes() for _, s, e in work.datagrams[:datagrams].tolist()]
        frames = list(_python_frames(fleet, configs, names, 0, 1.7e9).items())
        singles = [frame for (i, _), frame in frames if i == 0]
        expected = []
        for k, frame in enumerate(singles):  # the builders' frames renumbered 250, 251, ...
            expected.append(wire.restamp(frame, (250 + k) & 0xFF))
        assert got == _joined(expected, limit), limit
        assert table.seq[0] == (250 + len(singles)) & 0xFF


def test_the_kernel_leaves_the_earliest_due_time_and_a_rate_change_lowers_it():
    """A step before ``StreamTable.earliest`` skips the kernel: so it must be the least due time of any
    row after a call, and a schedule changed between calls must pull it back to at once."""
    from fcu.mavlink.fleet_telemetry import pack_streams, telemetry_arrays
    from fcu.mavlink.streams import StreamScheduler, StreamTable

    fleet, configs = _fleet_in_flight()
    table = StreamTable(2, ["ATTITUDE", "LOCAL_POSITION_NED"])
    links = [StreamScheduler({"ATTITUDE": 50.0}, streamable=table.columns, table=table, row=0),
             StreamScheduler({"LOCAL_POSITION_NED": 30.0}, streamable=table.columns, table=table, row=1)]
    schedule, work = telemetry_arrays(table, [(0, 1, 1, 0), (0, 1, 1, 0)], configs)
    t0 = fleet.t
    pack_streams(schedule, work, fleet, 1.7e9)  # both streams start now
    assert table.earliest[0] == pytest.approx(t0 + 0.02) == table.next_s.min()
    assert links[1].set_interval("ATTITUDE", 1e6 / 200.0) == mavlink2.MAV_RESULT_ACCEPTED
    assert table.earliest[0] == -np.inf  # the new stream of row 1 is due at the next call
    datagrams, _ = pack_streams(schedule, work, fleet, 1.7e9)
    assert datagrams == 1 and table.earliest[0] == pytest.approx(t0 + 0.005) == table.next_s.min()
