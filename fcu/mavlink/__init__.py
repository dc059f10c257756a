"""The MAVLink layer of ``fcu run``: framing, UDP links, the px4 personality, parameters, streams, outbound messages.

* ``codec``    — :class:`Encoder` (MAVLink 2 out) and :class:`Parser` (v1/v2 in, never raises)
* ``link``     — :class:`UdpLink` with an injected transport delay; :class:`DatagramDelay`
* ``px4``      — mode encoding, HEARTBEAT flags, capabilities, bytewise params, SITL ports and stream rates
* ``params``   — :class:`ParamTable`: the PARAM protocol
* ``streams``  — :class:`StreamScheduler`: per-link rates on simulated time, SET_MESSAGE_INTERVAL
* ``outbound`` — :class:`Telemetry` and the message builders (NWU/FLU core -> NED/FRD wire)
"""

from fcu.mavlink.codec import Encoder, Parser, mavlink2
from fcu.mavlink.link import DatagramDelay, LinkError, UdpLink
from fcu.mavlink.outbound import BUILDERS, Telemetry
from fcu.mavlink.params import Param, ParamReply, ParamTable
from fcu.mavlink.streams import StreamScheduler

__all__ = [
    "BUILDERS",
    "DatagramDelay",
    "Encoder",
    "LinkError",
    "Param",
    "ParamReply",
    "ParamTable",
    "Parser",
    "StreamScheduler",
    "Telemetry",
    "UdpLink",
    "mavlink2",
]
