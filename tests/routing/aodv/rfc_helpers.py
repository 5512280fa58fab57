"""Small helpers for driving one AodvRouter with events (no clock, no network)."""

from __future__ import annotations

from ugvnet.routing.aodv.messages import Rerr, Rrep, Rreq, decode, encode
from ugvnet.routing.aodv.params import AodvParams
from ugvnet.routing.aodv.router import AodvRouter
from ugvnet.routing.base import ControlReceived, DataPacket, SendControl, SendData, SetTimer


def sent(actions: list, kind: type | None = None) -> list[tuple[object, SendControl]]:
    """Decoded ``(message, SendControl)`` pairs among ``actions``, optionally of one type."""
    out = []
    for a in actions:
        if isinstance(a, SendControl):
            m = decode(a.payload)
            if kind is None or isinstance(m, kind):
                out.append((m, a))
    return out


def data_sent(actions: list) -> list[DataPacket]:
    """The headers of the ``SendData`` actions among ``actions``, in order."""
    return [a.packet for a in actions if isinstance(a, SendData)]


def timers(actions: list, tag: str) -> list[SetTimer]:
    """The SetTimer actions whose key starts with ``tag``."""
    return [a for a in actions if isinstance(a, SetTimer) and a.key[0] == tag]


def pkt(uid: int = 0, src: int = 0, dst: int = 5, t: float = 0.0, ttl: int = 64) -> DataPacket:
    """A 512-byte data packet."""
    return DataPacket(uid=uid, src=src, dst=dst, size_bytes=512, created_s=t, ttl=ttl)


def fwd_pkt(uid: int = 0, src: int = 0, dst: int = 5, t: float = 0.0) -> DataPacket:
    """A packet as it arrives from its source ``src``: the header the source sent, which
    records the source's visit and no link crossed yet."""
    return DataPacket(uid=uid, src=src, dst=dst, size_bytes=512, created_s=t, visited=(src,))


def rx(router: AodvRouter, now: float, msg: object, sender: int, ttl: int = 1) -> list:
    """Deliver ``msg`` (encoded) from ``sender`` with IP TTL ``ttl``."""
    return router.handle(now, ControlReceived(encode(msg), sender, ttl))  # type: ignore[arg-type]


def relay_with_route(
    params: AodvParams | None = None, seq: int = 8, hops_beyond: int = 2, now: float = 0.0
) -> tuple[AodvRouter, list]:
    """Node 1 relaying for originator 0 towards destination 5 via next hop 2.

    An RREQ of 0 (received from 0) and the RREP of 5 (received from 2, ``hops_beyond``
    hops behind 2) leave node 1 with a reverse route to 0, a forward route to 5 via 2 with
    sequence number ``seq`` and ``hops_beyond + 1`` hops, and 0 as its precursor. Returns
    the router and the actions of the RREP's reception.
    """
    r = AodvRouter(1, params)
    rx(r, now, Rreq(1, dest=5, dest_seq=0, orig=0, orig_seq=1, unknown_seq=True), 0, ttl=5)
    actions = rx(
        r,
        now,
        Rrep(dest=5, dest_seq=seq, orig=0, lifetime_ms=6000, hop_count=hops_beyond),
        2,
        ttl=hops_beyond + 2,
    )
    return r, actions


def rerr(*pairs: tuple[int, int], no_delete: bool = False) -> Rerr:
    """A RERR listing ``(destination, sequence number)`` pairs."""
    return Rerr(tuple(pairs), no_delete=no_delete)
