"""MAVLink 2 frames written into a byte buffer by compiled code: the same bytes as :func:`fcu.mavlink.wire.frame`.

A fleet's streams are hundreds of messages per vehicle and second; packed by Python, each costs
microseconds of building and packing (see :mod:`fcu.mavlink.fleet_telemetry`).  These helpers are
``register_jitable``: numba compiles them into the fleet's telemetry kernel, and the interpreted
kernel (while numba compiles it) runs them as Python on the same arrays, with the same bytes.  A
payload's field offsets come from pymavlink's message class (:func:`offsets`), so the wire order is
the dialect's, not a copy of it.  Unsigned frames only: a signed link packs through pymavlink.
"""

from __future__ import annotations

import re
import struct

import numpy as np
from numba.extending import register_jitable
from pymavlink.dialects.v20 import common as mavlink2

HEADER_BYTES = 10  # magic, length, incompat, compat, seq, sysid, compid, msgid (3 bytes)
CRC_BYTES = 2
MAGIC = mavlink2.PROTOCOL_MARKER_V2
_TOKEN = re.compile(r"(\d*)([a-zA-Z?])")


def message_class(name: str) -> type:
    return mavlink2.mavlink_map[getattr(mavlink2, f"MAVLINK_MSG_ID_{name}")]


def offsets(name: str, *fields: str) -> tuple[int, ...]:
    """The byte offsets in message ``name``'s payload of ``fields`` (an array field: its first element)."""
    cls = message_class(name)
    at: dict[str, int] = {}
    position = 0
    for field, (count, code) in zip(cls.ordered_fieldnames, _TOKEN.findall(cls.unpacker.format.lstrip("<"))):
        at[field] = position
        position += struct.calcsize(f"<{count}{code}")
    return tuple(at[field] for field in fields)


def payload_bytes(name: str) -> int:
    """The full (untrimmed) payload size of message ``name``, extensions included."""
    return message_class(name).unpacker.size


@register_jitable
def crc16_byte(crc, byte):  # noqa: ANN001, ANN201 - kernel
    """CRC-16/MCRF4XX ``crc`` continued by one byte."""
    tmp = (byte ^ (crc & 0xFF)) & 0xFF
    tmp = (tmp ^ (tmp << 4)) & 0xFF
    return ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF


@register_jitable
def crc16(buf, start, end, crc):  # noqa: ANN001, ANN201 - kernel
    """CRC-16/MCRF4XX of ``buf[start:end]`` continued from ``crc``."""
    for i in range(start, end):
        crc = crc16_byte(crc, int(buf[i]))
    return crc


@register_jitable
def clear(buf, start, count):  # noqa: ANN001, ANN201 - kernel
    for i in range(start, start + count):
        buf[i] = 0


@register_jitable
def put_f32(buf, p, value):  # noqa: ANN001, ANN201 - kernel
    """A float as float32; beyond its range ±inf (as :func:`fcu.mavlink.wire.saturate` makes it)."""
    buf[p:p + 4].view(np.float32)[0] = value


@register_jitable
def put_uint(buf, p, value, width):  # noqa: ANN001, ANN201 - kernel
    """An integer in ``width`` bytes, little-endian, two's complement for a negative one."""
    for b in range(width):
        buf[p + b] = (value >> (8 * b)) & 0xFF


@register_jitable
def finish(buf, start, size, msgid, crc_extra, seq, sysid, compid):  # noqa: ANN001, ANN201 - kernel
    """Make the payload of ``size`` bytes at ``buf[start + HEADER_BYTES:]`` a frame: its trailing zeros
    cut (one byte kept), the header before it, the CRC after; returns where the frame ends."""
    body = start + HEADER_BYTES
    n = size
    while n > 1 and buf[body + n - 1] == 0:
        n -= 1
    buf[start] = MAGIC
    buf[start + 1] = n
    buf[start + 2] = 0
    buf[start + 3] = 0
    buf[start + 4] = seq
    buf[start + 5] = sysid
    buf[start + 6] = compid
    put_uint(buf, start + 7, msgid, 3)
    crc = crc16_byte(crc16(buf, start + 1, body + n, 0xFFFF), crc_extra)
    put_uint(buf, body + n, crc, 2)
    return body + n + CRC_BYTES
