"""AODV control messages in the RFC 3561 wire format (§5, §9).

Every message is a frozen dataclass; :func:`encode` turns it into the exact bytes of the
RFC (big-endian, network order) and :func:`decode` parses bytes back, rejecting anything
malformed with a :class:`MessageError` subclass that says what is wrong.

Layouts (byte offsets; one row = 4 bytes)::

    RREQ (type 1, 24 bytes)          RREP (type 2, 20 bytes)       RERR (type 3, 4 + 8 n bytes)
    0  type|J R G D U 0 0 0|0|hops   type|R A 0..|0 0 0 pfx|hops   type|N 0..|0|DestCount
    4  RREQ ID                       destination IP                unreachable IP (1)
    8  destination IP                destination seq               unreachable seq (1)
    12 destination seq               originator IP                 ... (DestCount pairs)
    16 originator IP                 lifetime (ms)
    20 originator seq

    RREP-ACK (type 4, 2 bytes): type|reserved

Extensions (§9) may follow any message: ``type (1 byte) | length (1 byte) | data``, where
length counts the data bytes only (0 to 255; §9 allows 0, although Wireshark 4.0 reports a
zero-length extension as malformed, so nothing in ugvnet sends one). They are exposed as
``extensions: tuple[Extension, ...]`` so that protocols built on AODV (AODV-LocPred) can
carry their own data while Wireshark still dissects the message. The codec decodes every
type; what to do with a type the receiver does not know is the router's decision (§9:
types 128-255 "may NOT be skipped", so protocol add-ons use 1-127; type 1 is the RFC's
Hello Interval extension, §9.1). Type 0 is unassigned and rejected on decode: a run of
zero bytes after a message is garbage, not an extension.

A Hello (§6.9) is an RREP broadcast with IP TTL 1 whose destination is the sender, with
hop count 0 and lifetime ``ALLOWED_HELLO_LOSS * HELLO_INTERVAL``; we set the originator
field to the sender (the RFC leaves it unspecified; ns-3 does the same). Receivers also
accept the originator 0.0.0.0 (:data:`UNSPECIFIED`, INET's choice), so a receiver tells a
Hello from a one-hop RREP by content alone (:func:`is_hello`).

Addresses inside messages are node indices (``int``); on the wire node ``i`` is the IPv4
address ``10.0.x.y`` with ``x.y`` the 16-bit number ``i + 1`` (:func:`node_to_ipv4`), so
node 0 is 10.0.0.1 and neither the subnet address 10.0.0.0 nor its broadcast 10.0.255.255
is ever a node. :data:`~ugvnet.routing.base.BROADCAST` is 255.255.255.255.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from dataclasses import dataclass
from enum import IntEnum
from typing import Any

from ugvnet.routing._frozen import slot_init
from ugvnet.routing.base import BROADCAST

# ----------------------------------------------------------------------------- addresses
_SUBNET = 0x0A000000  # 10.0.0.0/16
_LIMITED_BROADCAST = 0xFFFFFFFF
#: Largest node index that has an address in 10.0.0.0/16 (10.0.255.254).
MAX_NODE_INDEX = 0xFFFF - 2
SEQ_MAX = 0xFFFFFFFF
#: The address 0.0.0.0, accepted only as the originator of an RREP (a Hello from INET).
UNSPECIFIED = -2


def node_to_ipv4_int(node: int) -> int:
    """The IPv4 address of node ``node`` as a 32-bit integer (10.0.0.1 for node 0)."""
    if node == BROADCAST:
        return _LIMITED_BROADCAST
    if not 0 <= node <= MAX_NODE_INDEX:
        raise ValueError(f"node index {node} has no address (0..{MAX_NODE_INDEX} or BROADCAST)")
    return _SUBNET + node + 1


def ipv4_int_to_node(addr: int) -> int:
    """Inverse of :func:`node_to_ipv4_int`; :class:`InvalidField` for foreign addresses."""
    if addr == _LIMITED_BROADCAST:
        return BROADCAST
    host = addr - _SUBNET
    if not 1 <= host <= MAX_NODE_INDEX + 1:
        raise InvalidField(f"address {_dotted(addr)} is not a node address (10.0.0.1-10.0.255.254)")
    return host - 1


def _field_ip(node: int) -> int:
    """Address of a node inside a message (never the broadcast address)."""
    if node == BROADCAST:
        raise ValueError("the broadcast address cannot appear inside an AODV message")
    return node_to_ipv4_int(node)


def _field_node(addr: int, what: str) -> int:
    node = addr - _SUBNET - 1
    if 0 <= node <= MAX_NODE_INDEX:  # the common case, without a function call
        return node
    node = ipv4_int_to_node(addr)
    if node == BROADCAST:
        raise InvalidField(f"{what} address is 255.255.255.255 (a node address is required)")
    return node


def node_to_ipv4(node: int) -> str:
    """Dotted-quad IPv4 address of node ``node`` (``"10.0.0.1"`` for node 0)."""
    return _dotted(node_to_ipv4_int(node))


def ipv4_to_node(address: str) -> int:
    """Node index of a dotted-quad address produced by :func:`node_to_ipv4`."""
    parts = address.split(".")
    if len(parts) != 4 or not all(p.isdigit() and int(p) <= 255 for p in parts):
        raise InvalidField(f"{address!r} is not a dotted-quad IPv4 address")
    a, b, c, d = (int(p) for p in parts)
    return ipv4_int_to_node((a << 24) | (b << 16) | (c << 8) | d)


def _dotted(addr: int) -> str:
    return f"{addr >> 24 & 255}.{addr >> 16 & 255}.{addr >> 8 & 255}.{addr & 255}"


# ----------------------------------------------------------------------------- errors
class MessageError(ValueError):
    """Bytes that are not a well-formed AODV message (base class)."""


class TruncatedMessage(MessageError):
    """Fewer bytes than the message (or one of its extensions) needs."""


class TrailingBytes(MessageError):
    """Bytes after the message that do not form complete extensions (over-long input)."""


class UnknownMessageType(MessageError):
    """The type byte is not 1 (RREQ), 2 (RREP), 3 (RERR) or 4 (RREP-ACK)."""


class InvalidField(MessageError):
    """A field value the RFC does not allow (DestCount 0, foreign address, ...)."""


# ----------------------------------------------------------------------------- messages
class MessageType(IntEnum):
    """AODV message types (IANA registry, RFC 3561 §5)."""

    RREQ = 1
    RREP = 2
    RERR = 3
    RREP_ACK = 4


# The type octets as plain ints for the per-message tests of decode and peek_rreq_key: an
# IntEnum member read from its class goes through a descriptor on Python 3.11 (the same
# reason as table.ROUTE_VALID); the values compare equal to the members.
_TYPE_RREQ, _TYPE_RREP = int(MessageType.RREQ), int(MessageType.RREP)
_TYPE_RERR, _TYPE_RREP_ACK = int(MessageType.RERR), int(MessageType.RREP_ACK)


#: Extension type of the RFC's Hello Interval extension (§9.1): 4-byte interval in ms.
HELLO_INTERVAL_EXTENSION = 1


@slot_init
@dataclass(frozen=True, slots=True)
class Extension:
    """One RFC 3561 §9 extension: ``type`` (1-255) and 0 to 255 bytes of ``data``.

    Types 128-255 must not be skipped by a receiver that does not know them (§9).
    """

    type: int
    data: bytes

    def __post_init__(self) -> None:
        if not 1 <= self.type <= 255:
            raise ValueError(f"extension type {self.type} outside 1..255")
        if len(self.data) > 255:
            raise ValueError(f"extension data of {len(self.data)} bytes; allowed 0..255")

    @property
    def skippable(self) -> bool:
        """Whether a receiver that does not know this type may ignore it (§9: types
        128-255 "may NOT be skipped")."""
        return self.type < 128


Extensions = tuple[Extension, ...]


def _check_seq(name: str, value: int) -> None:
    if not 0 <= value <= SEQ_MAX:
        raise ValueError(f"{name} {value} outside 0..{SEQ_MAX}")


@slot_init
@dataclass(frozen=True, slots=True)
class Rreq:
    """Route Request (§5.1). Flags: J join, R repair, G gratuitous RREP wanted, D only
    the destination may answer, U destination sequence number unknown.

    Field ranges (32-bit numbers, 8-bit hop count, node addresses) are checked by
    :func:`encode`, not on construction, so that decoding stays cheap."""

    rreq_id: int
    dest: int
    dest_seq: int
    orig: int
    orig_seq: int
    hop_count: int = 0
    join: bool = False
    repair: bool = False
    gratuitous: bool = False
    destination_only: bool = False
    unknown_seq: bool = False
    extensions: Extensions = ()


@slot_init
@dataclass(frozen=True, slots=True)
class Rrep:
    """Route Reply (§5.2). Flags: R repair, A acknowledgment (RREP-ACK) required.
    ``prefix_size`` (0-31) is for subnet routes; ``lifetime_ms`` is how long receivers may
    consider the route valid. Field ranges are checked by :func:`encode`."""

    dest: int
    dest_seq: int
    orig: int
    lifetime_ms: int
    hop_count: int = 0
    repair: bool = False
    ack_required: bool = False
    prefix_size: int = 0
    extensions: Extensions = ()


@slot_init
@dataclass(frozen=True, slots=True)
class Rerr:
    """Route Error (§5.3): the ``(destination, sequence number)`` pairs that became
    unreachable (1-255 of them). N: no-delete flag (a local repair is under way)."""

    unreachable: tuple[tuple[int, int], ...]
    no_delete: bool = False
    extensions: Extensions = ()

    def __post_init__(self) -> None:
        if not 1 <= len(self.unreachable) <= 255:
            raise ValueError(f"RERR must list 1..255 destinations, got {len(self.unreachable)}")
        for dest, seq in self.unreachable:
            _field_ip(dest)
            _check_seq("unreachable destination sequence number", seq)


@slot_init
@dataclass(frozen=True, slots=True)
class RrepAck:
    """Route Reply Acknowledgment (§5.4): answers an RREP that had the A flag set."""

    extensions: Extensions = ()


Message = Rreq | Rrep | Rerr | RrepAck

_RREQ = struct.Struct(">BBBBIIIII")
_RREP = struct.Struct(">BBBBIIII")
_HEAD = struct.Struct(">BBBB")
_PAIR = struct.Struct(">II")

_J, _R, _G, _D, _U = 0x80, 0x40, 0x20, 0x10, 0x08
_RREP_R, _A = 0x80, 0x40  # RREP byte 1
_N = 0x80  # RERR byte 1


def _encode_extensions(extensions: Extensions) -> bytes:
    return b"".join(bytes((e.type, len(e.data))) + e.data for e in extensions)


def encode(msg: Message) -> bytes:
    """The RFC 3561 wire bytes of ``msg`` (fixed part followed by its extensions).

    Raises ``ValueError`` naming the message when a field is out of range.
    """
    try:
        return _encode(msg)
    except struct.error as exc:
        raise ValueError(f"cannot encode {msg!r}: a field is out of range ({exc})") from None


def _encode(msg: Message) -> bytes:
    if isinstance(msg, Rreq):
        flags = (
            (_J if msg.join else 0)
            | (_R if msg.repair else 0)
            | (_G if msg.gratuitous else 0)
            | (_D if msg.destination_only else 0)
            | (_U if msg.unknown_seq else 0)
        )
        head = _RREQ.pack(
            MessageType.RREQ,
            flags,
            0,
            msg.hop_count,
            msg.rreq_id,
            _field_ip(msg.dest),
            msg.dest_seq,
            _field_ip(msg.orig),
            msg.orig_seq,
        )
    elif isinstance(msg, Rrep):
        flags = (_RREP_R if msg.repair else 0) | (_A if msg.ack_required else 0)
        if not 0 <= msg.prefix_size <= 31:
            raise ValueError(f"RREP prefix size {msg.prefix_size} outside 0..31")
        head = _RREP.pack(
            MessageType.RREP,
            flags,
            msg.prefix_size,
            msg.hop_count,
            _field_ip(msg.dest),
            msg.dest_seq,
            0 if msg.orig == UNSPECIFIED else _field_ip(msg.orig),
            msg.lifetime_ms,
        )
    elif isinstance(msg, Rerr):
        head = _HEAD.pack(MessageType.RERR, _N if msg.no_delete else 0, 0, len(msg.unreachable))
        head += b"".join(_PAIR.pack(_field_ip(d), s) for d, s in msg.unreachable)
    elif isinstance(msg, RrepAck):
        head = bytes((MessageType.RREP_ACK, 0))
    else:
        raise TypeError(f"not an AODV message: {type(msg).__name__}")
    return head + _encode_extensions(msg.extensions) if msg.extensions else head


def _decode_extensions(payload: bytes, offset: int, what: str) -> Extensions:
    out: list[Extension] = []
    n = len(payload)
    while offset < n:
        if n - offset < 2:
            raise TrailingBytes(
                f"{what}: {n - offset} byte after the message is not a complete extension "
                "header (type + length)"
            )
        ext_type, length = payload[offset], payload[offset + 1]
        if ext_type == 0:
            raise TrailingBytes(
                f"{what}: byte {offset} has extension type 0 (unassigned): "
                f"{n - offset} trailing bytes are not extensions"
            )
        end = offset + 2 + length
        if end > n:
            raise TruncatedMessage(
                f"{what}: extension type {ext_type} at byte {offset} declares {length} data "
                f"bytes but only {n - offset - 2} remain"
            )
        out.append(Extension(ext_type, bytes(payload[offset + 2 : end])))
        offset = end
    return tuple(out)


def _require_length(payload: bytes, need: int, what: str) -> None:
    if len(payload) < need:
        raise TruncatedMessage(f"{what} needs {need} bytes, got {len(payload)}")


def decode(payload: bytes) -> Message:
    """Parse one AODV message from ``payload``.

    Raises :class:`TruncatedMessage`, :class:`TrailingBytes`, :class:`UnknownMessageType`
    or :class:`InvalidField` (all :class:`MessageError`, a ``ValueError``) naming the
    problem. Reserved bits are ignored, as the RFC says receivers must.
    """
    if not payload:
        raise TruncatedMessage("empty payload: an AODV message needs at least 2 bytes")
    kind = payload[0]
    n = len(payload)
    if kind == _TYPE_RREQ:
        _require_length(payload, _RREQ.size, "RREQ")
        _, flags, _, hops, rid, dst, dseq, org, oseq = _RREQ.unpack_from(payload)
        return Rreq(
            rid,
            _field_node(dst, "destination"),
            dseq,
            _field_node(org, "originator"),
            oseq,
            hops,
            bool(flags & _J),
            bool(flags & _R),
            bool(flags & _G),
            bool(flags & _D),
            bool(flags & _U),
            () if n == _RREQ.size else _decode_extensions(payload, _RREQ.size, "RREQ"),
        )
    if kind == _TYPE_RREP:
        _require_length(payload, _RREP.size, "RREP")
        _, flags, pfx, hops, dst, dseq, org, life = _RREP.unpack_from(payload)
        return Rrep(
            _field_node(dst, "destination"),
            dseq,
            UNSPECIFIED if org == 0 else _field_node(org, "originator"),
            life,
            hops,
            bool(flags & _RREP_R),
            bool(flags & _A),
            pfx & 0x1F,
            () if n == _RREP.size else _decode_extensions(payload, _RREP.size, "RREP"),
        )
    if kind == _TYPE_RERR:
        _require_length(payload, _HEAD.size, "RERR header")
        _, flags, _, count = _HEAD.unpack_from(payload)
        if count == 0:
            raise InvalidField("RERR with DestCount 0 (at least one destination required)")
        end = _HEAD.size + _PAIR.size * count
        _require_length(payload, end, f"RERR with DestCount {count}")
        pairs = []
        for k in range(count):
            addr, seq = _PAIR.unpack_from(payload, _HEAD.size + _PAIR.size * k)
            pairs.append((_field_node(addr, f"unreachable destination {k + 1}"), seq))
        return Rerr(
            unreachable=tuple(pairs),
            no_delete=bool(flags & _N),
            extensions=_decode_extensions(payload, end, "RERR"),
        )
    if kind == _TYPE_RREP_ACK:
        _require_length(payload, 2, "RREP-ACK")
        return RrepAck(extensions=_decode_extensions(payload, 2, "RREP-ACK"))
    raise UnknownMessageType(
        f"unknown AODV message type {kind} (known: 1 RREQ, 2 RREP, 3 RERR, 4 RREP-ACK)"
    )


class SharedDecoder:
    """A pure decoder memoised for the bytes object it decoded last.

    Every receiver of one broadcast is handed the same ``bytes`` object, one after the other,
    so remembering the last ``(payload, result)`` pair lets them share one decoded, frozen
    message instead of parsing the same bytes again (a 100-node LocPred run: ~7 receivers
    per transmission). The key is the object's identity, not its value: the memo holds a
    reference to the payload, so the identity cannot be reused while it is remembered, and
    only immutable ``bytes`` are remembered. Failures are not remembered (the decoder raises
    again for every receiver, so each counts the malformed message itself).

    Per-reception call sites hold the bound ``__call__`` (``SharedDecoder(f).__call__``):
    Python 3.11 runs a bound method's call in the caller's evaluation loop, while calling
    the instance goes through the type's call slot (about 70 ns against 120 ns, ``timeit``).
    """

    __slots__ = ("_decoder", "_last")

    def __init__(self, decoder: Callable[[bytes], Any]) -> None:
        self._decoder = decoder
        self._last: tuple[bytes, Any] | None = None

    def __call__(self, payload: bytes) -> Any:
        """``decoder(payload)``, shared with the previous caller of the same object."""
        last = self._last
        if last is not None and last[0] is payload:
            return last[1]
        value = self._decoder(payload)
        if type(payload) is bytes:
            self._last = (payload, value)
        return value


#: :func:`decode` shared among the receivers of one transmission (see :class:`SharedDecoder`).
decode_shared: Callable[[bytes], Message] = SharedDecoder(decode).__call__


_RREQ_KEY = struct.Struct(">4xII4xI4x")  # RREQ ID, destination IP, originator IP


def peek_rreq_key(payload: bytes) -> tuple[int, int] | None:
    """``(originator, RREQ ID)`` of a payload that :func:`decode` would return as an RREQ
    without extensions whose addresses are node addresses, else None.

    Lets a router drop duplicate RREQs (most RREQs a node hears) without building the
    message; anything else goes through :func:`decode`.
    """
    if len(payload) != _RREQ.size or payload[0] != _TYPE_RREQ:
        return None
    rreq_id, dest_ip, orig_ip = _RREQ_KEY.unpack(payload)
    orig = orig_ip - _SUBNET - 1
    if 0 <= orig <= MAX_NODE_INDEX and 0 <= dest_ip - _SUBNET - 1 <= MAX_NODE_INDEX:
        return orig, rreq_id
    return None


@slot_init
@dataclass(frozen=True, slots=True)
class Heard:
    """A received payload as a router needs it before acting on it (:func:`hear`).

    ``message``: the decoded message, None when :func:`decode` rejects the payload.
    ``rreq_key``: :func:`peek_rreq_key` of the payload. ``hello_of``: the node whose Hello
    this is (``is_hello(message, sender)`` holds exactly for ``sender == hello_of``), None
    for anything that is no Hello from any sender. ``unskippable``: the extension types
    >= 128 it carries (§9: a receiver that does not know one must discard the message).
    """

    message: Message | None
    rreq_key: tuple[int, int] | None
    hello_of: int | None
    unskippable: frozenset[int]


def hear(payload: bytes) -> Heard:
    """Everything :class:`Heard` lists about ``payload``; never raises."""
    try:
        msg = decode(payload)
    except MessageError:
        return Heard(None, peek_rreq_key(payload), None, frozenset())
    hello_of = None
    rreq_key = None
    if isinstance(msg, Rrep):
        if msg.hop_count == 0 and msg.orig in (msg.dest, UNSPECIFIED):
            hello_of = msg.dest  # is_hello's test, with the sender left open
    elif isinstance(msg, Rreq) and not msg.extensions:
        rreq_key = peek_rreq_key(payload)  # (None for any other payload that decodes)
    extensions = msg.extensions
    unskippable = _NONE_UNSKIPPABLE
    for e in extensions:  # (most messages carry none: no set to build)
        if e.type >= 128:
            unskippable = frozenset(e.type for e in extensions if e.type >= 128)
            break
    return Heard(msg, rreq_key, hello_of, unskippable)


_NONE_UNSKIPPABLE: frozenset[int] = frozenset()


#: :func:`hear` shared among the receivers of one transmission (see :class:`SharedDecoder`):
#: each receiver of a broadcast then does one identity test instead of decoding and
#: classifying the same bytes again.
hear_shared: Callable[[bytes], Heard] = SharedDecoder(hear).__call__


# ----------------------------------------------------------------------------- Hellos
def make_hello(address: int, seq: int, lifetime_ms: int, extensions: Extensions = ()) -> Rrep:
    """The Hello of node ``address`` (§6.9): an RREP about itself with hop count 0."""
    return Rrep(
        dest=address,
        dest_seq=seq,
        orig=address,
        lifetime_ms=lifetime_ms,
        hop_count=0,
        extensions=extensions,
    )


def is_hello(msg: Message, sender: int) -> bool:
    """Whether ``msg`` received from ``sender`` is a Hello (see module docstring): an RREP
    with hop count 0 about its sender, originator the sender or 0.0.0.0."""
    return (
        isinstance(msg, Rrep)
        and msg.hop_count == 0
        and msg.dest == sender
        and (msg.orig == sender or msg.orig == UNSPECIFIED)
    )
