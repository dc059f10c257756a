"""MAVLink framing: the common dialect, MAVLink 2 out, v1 and v2 in, per-datagram parsing that never raises.

The dialect module is imported directly (``pymavlink.dialects.v20.common``) so nothing depends on the
``MAVLINK20``/``MAVLINK_DIALECT`` environment variables that ``mavutil`` reads.

:class:`Parser` does its own framing over each UDP datagram instead of pymavlink's byte-stream state
machine, and hands every candidate frame to pymavlink's ``MAVLink.decode`` (CRC, signature, unpacking),
or to its own decoder (below).
Each datagram is parsed on its own, so a truncated frame cannot poison the next datagram; a frame that
fails to decode is resynchronised from the byte after its start marker, so a valid frame hidden behind
garbage is still found.  The ``MAVLink`` object is kept (``parser.mav``) so signing can be switched on
later through ``parser.mav.signing``.

An unsigned frame while signing is off, of a message without arrays (every message a flood sends: setpoints,
commands, heartbeats), is decoded here instead, into the same message object pymavlink's ``decode`` builds
(its generic decoder cost a third of a setpoint's handling); a frame of a message its reader ignores
(``Parser(wanted=...)``) is checked and counted, not unpacked.
"""

from __future__ import annotations

import operator
import re
import struct
from collections.abc import Callable, Collection, Sequence
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from fcu.mavlink import wire

MAVLinkMessage = mavlink2.MAVLink_message

_V1 = mavlink2.PROTOCOL_MARKER_V1  # 0xFE
_V2 = mavlink2.PROTOCOL_MARKER_V2  # 0xFD
_SIGNED = mavlink2.MAVLINK_IFLAG_SIGNED
_SIGNATURE_LEN = mavlink2.MAVLINK_SIGNATURE_BLOCK_LEN
_MARKER = re.compile(b"[\xfd\xfe]")
_KNOWN = mavlink2.mavlink_map
_CRC = struct.Struct("<H")
_V1_HEAD = struct.Struct("<5B")  # marker, length, seq, sysid, compid
_V2_HEAD = struct.Struct("<7B")  # marker, length, incompat, compat, seq, sysid, compid


class _NullFile:
    """The MAVLink object's output file: bytes go back to the caller of :meth:`Encoder.encode` instead."""

    def write(self, data: bytes) -> None:
        pass


class _SharedSequence(mavlink2.MAVLink):
    """pymavlink's MAVLink object with its sequence number kept in ``seqs[row]``: a fleet's streams are
    packed by compiled code (:mod:`fcu.mavlink.fleet_telemetry`), which numbers the link's frames in
    the same counter as its replies, so that a link has one sequence."""

    def __init__(self, seqs: Any, row: int, sysid: int, compid: int) -> None:
        self._seqs, self._row = seqs, row
        super().__init__(_NullFile(), srcSystem=sysid, srcComponent=compid)

    @property
    def seq(self) -> int:
        return int(self._seqs[self._row])

    @seq.setter
    def seq(self, value: int) -> None:
        self._seqs[self._row] = value


class Encoder:
    """Packs messages as MAVLink 2 frames from (sysid, compid); one per link, so each link has its own sequence
    (in ``seqs[row]`` where given: an array shared with compiled packing).

    Build messages with the dialect's builders (``enc.mav.attitude_encode(...)``) or its message classes.
    """

    def __init__(self, sysid: int, compid: int = 1, seqs: Any = None, row: int = 0) -> None:
        self.mav = (mavlink2.MAVLink(_NullFile(), srcSystem=sysid, srcComponent=compid) if seqs is None
                    else _SharedSequence(seqs, row, sysid, compid))
        self._statustext_id = 0

    @property
    def sysid(self) -> int:
        return self.mav.srcSystem

    @property
    def compid(self) -> int:
        return self.mav.srcComponent

    def encode(self, msg: MAVLinkMessage) -> bytes:
        """The frame for ``msg``; the sequence number advances by one.

        A float beyond float32's range (a diverged state) is sent as ±inf instead of failing the pack.
        """
        try:
            data = msg.pack(self.mav)
        except (OverflowError, struct.error):
            _saturate_floats(msg)
            data = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) & 0xFF
        return data

    def frame(self, layout: wire.Layout, values: Sequence[Any]) -> bytes:
        """The frame of message ``layout`` with ``values`` (its constructor's order), the same bytes
        ``encode(layout.cls(*values))`` gives, packed without the message object where the link is
        unsigned; the sequence number advances by one."""
        mav = self.mav
        if mav.signing.sign_outgoing:
            return self.encode(layout.cls(*values))
        data = wire.frame(layout, values, mav.seq, mav.srcSystem, mav.srcComponent)
        mav.seq = (mav.seq + 1) & 0xFF
        return data

    def restamp(self, frame: bytes) -> bytes | None:
        """``frame``, built by another link's encoder of the same sysid and compid, with this link's next
        sequence number; None (and the sequence unchanged) where this link signs or the frame cannot be
        restamped: build it again with this encoder."""
        mav = self.mav
        if mav.signing.sign_outgoing:
            return None
        data = wire.restamp(frame, mav.seq)
        if data is not None:
            mav.seq = (mav.seq + 1) & 0xFF
        return data

    def next_statustext_id(self) -> int:
        """A fresh STATUSTEXT ``id`` (1..65535) for a text sent in several chunks."""
        self._statustext_id = self._statustext_id % 0xFFFF + 1
        return self._statustext_id


def _saturate_floats(msg: MAVLinkMessage) -> None:
    for name in msg.get_fieldnames():
        setattr(msg, name, wire.saturate(getattr(msg, name)))


class ProtocolVersionMessage(mavlink2.MAVLink_message):
    """PROTOCOL_VERSION (300), which pymavlink's dialects lack: MAVLink versions spoken and the dialect hashes."""

    id = 300
    msgname = "PROTOCOL_VERSION"
    crc_extra = 217
    _layout = struct.Struct("<HHH8s8s")

    def __init__(self, version: int, min_version: int, max_version: int,
                 spec_version_hash: bytes = bytes(8), library_version_hash: bytes = bytes(8)) -> None:
        mavlink2.MAVLink_message.__init__(self, self.id, self.msgname)
        self._fieldnames = ["version", "min_version", "max_version", "spec_version_hash", "library_version_hash"]
        self.version, self.min_version, self.max_version = version, min_version, max_version
        self.spec_version_hash, self.library_version_hash = spec_version_hash, library_version_hash

    def pack(self, mav: mavlink2.MAVLink, force_mavlink1: bool = False) -> bytes:
        payload = self._layout.pack(self.version, self.min_version, self.max_version,
                                     self.spec_version_hash, self.library_version_hash)
        return self._pack(mav, self.crc_extra, payload, force_mavlink1=force_mavlink1)


_EXTRA_IDS = {ProtocolVersionMessage.msgname: ProtocolVersionMessage.id}


def message_name(msgid: int) -> str | None:
    """'ATTITUDE' for 30; None for an id neither the common dialect nor this module defines."""
    cls = _KNOWN.get(msgid)
    if cls is None:
        return ProtocolVersionMessage.msgname if msgid == ProtocolVersionMessage.id else None
    return cls.msgname


def message_id(name: str) -> int | None:
    """30 for 'ATTITUDE'; None for a name neither the common dialect nor this module defines."""
    return getattr(mavlink2, f"MAVLINK_MSG_ID_{name}", _EXTRA_IDS.get(name))


class Parser:
    """Turns UDP datagrams into MAVLink messages; one per link.

    ``rejected`` counts stretches of unusable bytes: a contiguous run of garbage, truncated frames, bad
    CRCs, unknown message ids or payloads pymavlink cannot unpack counts once, ended by the next good
    frame or the end of the datagram (so a datagram of noise counts 1, a good frame followed by a bad one
    counts 1).  ``last_error`` is a one-line reason for the latest rejection, naming the message or problem.
    ``max_frames`` bounds the decode attempts per datagram, so a hostile datagram full of start markers
    costs at most that many decodes.
    """

    def __init__(self, max_frames: int = 128, wanted: Collection[int] | None = None) -> None:
        self.mav = mavlink2.MAVLink(_NullFile())
        self.max_frames = max_frames
        self.wanted = None if wanted is None else frozenset(wanted)  # message ids returned (None: all)
        self.accepted = 0
        self.rejected = 0
        self.last_error = ""

    def feed(self, datagram: bytes) -> list[MAVLinkMessage]:
        """Every valid message in ``datagram``, in order; never raises."""
        data = bytes(datagram)
        end = len(data)
        messages: list[MAVLinkMessage] = []
        if end == 0:
            self._reject("empty datagram")
            return messages
        pos = 0
        attempts = 0
        reason = ""  # first reason of the current run of unusable bytes; "" = no open run
        while pos < end:
            found = _MARKER.search(data, pos)
            if found is None:
                reason = reason or f"no MAVLink frame in {end - pos} bytes"
                break
            start = found.start()
            if start > pos and not reason:
                reason = f"no MAVLink frame in {start - pos} bytes"
            attempts += 1
            if attempts > self.max_frames:
                reason = reason or f"more than {self.max_frames} frames in one datagram"
                break
            msg, length, why = self._decode_at(data, start, end)
            if msg is _IGNORED:
                reason = self._end_run(reason)
                self.accepted += 1
                pos = start + length
                continue
            if msg is None:
                # A frame-level reason says more than the stray bytes that may precede it.
                if not reason or reason.startswith("no MAVLink frame"):
                    reason = why
                pos = start + 1
                continue
            reason = self._end_run(reason)
            messages.append(msg)
            pos = start + length
        if reason:
            self._reject(reason)
        self.accepted += len(messages)
        return messages

    def _reject(self, reason: str) -> None:
        self.rejected += 1
        self.last_error = reason

    def _end_run(self, reason: str) -> str:
        """A good frame ends the run of unusable bytes before it: counted once."""
        if reason:
            self._reject(reason)
        return ""

    def _decode_at(self, data: bytes, start: int, end: int) -> tuple[MAVLinkMessage | None, int, str]:
        """(message, frame length, "") for a good frame at ``start``, else (None, 0, reason)."""
        available = end - start
        if data[start] == _V2:
            if available < 10:
                return None, 0, f"truncated MAVLink 2 header: {available} of 10 bytes"
            incompat = data[start + 2]
            if incompat & ~_SIGNED:
                return None, 0, f"MAVLink 2 frame with unsupported incompat_flags 0x{incompat:02x}"
            length = 12 + data[start + 1] + (_SIGNATURE_LEN if incompat & _SIGNED else 0)
            msgid = data[start + 7] | data[start + 8] << 8 | data[start + 9] << 16
        else:
            incompat = 0
            if available < 6:
                return None, 0, f"truncated MAVLink 1 header: {available} of 6 bytes"
            length = 8 + data[start + 1]
            msgid = data[start + 5]
        cls = _KNOWN.get(msgid)
        if cls is None:
            return None, 0, f"unknown message id {msgid}"
        name = cls.msgname
        if available < length:
            return None, 0, f"truncated {name} frame: {available} of {length} bytes"
        frame = data[start : start + length]
        if wire.FAST_CRC16 and not incompat & _SIGNED and self.mav.signing.secret_key is None:
            if _CRC.unpack_from(frame, length - 2)[0] != wire.crc16(frame[1:-2] + bytes((cls.crc_extra,))):
                return None, 0, f"bad CRC in {name} (msgid {msgid})"
            if self.wanted is not None and msgid not in self.wanted:
                return _IGNORED, length, ""
            build = _builder(msgid)
            if build is not None:
                try:
                    return build(frame), length, ""
                except Exception as err:  # noqa: BLE001 - as pymavlink's decode below
                    return None, 0, f"cannot decode {name}: {type(err).__name__}: {err}"
        try:
            msg = self.mav.decode(bytearray(frame))
        except mavlink2.MAVError as err:
            text = err.message
            if "CRC" in text:
                return None, 0, f"bad CRC in {name} (msgid {msgid})"
            if "signature" in text:
                return None, 0, f"bad signature on {name} (msgid {msgid})"
            return None, 0, f"cannot decode {name}: {text}"
        except Exception as err:  # noqa: BLE001 - pymavlink raises more than MAVError on hostile payloads
            return None, 0, f"cannot decode {name}: {type(err).__name__}: {err}"
        return msg, length, ""


_IGNORED = mavlink2.MAVLink_message(0, "IGNORED")  # a valid frame of a message the reader does not want
_BUILDERS: dict[int, Callable[[bytes], MAVLinkMessage] | None] = {}


def _builder(msgid: int) -> Callable[[bytes], MAVLinkMessage] | None:
    """What turns a checked, unsigned frame of ``msgid`` into the message pymavlink's ``decode`` would
    return; None for a message with arrays or strings (pymavlink decodes those)."""
    if msgid not in _BUILDERS:
        cls = _KNOWN[msgid]
        plain = all(n == 1 for n in cls.lengths) and not any(c in cls.unpacker.format for c in "cs")
        _BUILDERS[msgid] = _make_builder(cls) if plain else None
    return _BUILDERS[msgid]


def _make_builder(cls: type) -> Callable[[bytes], MAVLinkMessage]:
    unpack, size, msgid = cls.unpacker.unpack, cls.unpacker.size, cls.id
    ordered = operator.itemgetter(*cls.orders) if len(cls.orders) > 1 else lambda t: (t[cls.orders[0]],)
    header = mavlink2.MAVLink_header

    def build(frame: bytes) -> MAVLinkMessage:
        if frame[0] == _V1:
            _, mlen, seq, src_system, src_component = _V1_HEAD.unpack_from(frame)
            incompat = compat = 0
            body = frame[6:-2]
        else:
            _, mlen, incompat, compat, seq, src_system, src_component = _V2_HEAD.unpack_from(frame)
            body = frame[10:-2]
        # MAVLink 2 trims trailing zeros off a payload; more than the message holds is an extension we lack
        body = body + bytes(size - len(body)) if len(body) < size else body[:size]
        msg = cls(*ordered(unpack(body)))
        msg._msgbuf = buf = bytearray(frame)
        msg._payload = buf[6:-2]
        msg._crc = _CRC.unpack_from(frame, len(frame) - 2)[0]
        msg._header = header(msgid, incompat, compat, mlen, seq, src_system, src_component)
        return msg

    return build
