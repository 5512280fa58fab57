"""A tiny static-route router to test the node driver without a real protocol.

Each node forwards data along a fixed next-hop table and broadcasts a 4-byte "beacon" every
``beacon_s`` seconds (so broadcasts, jitter and timers are exercised). Stateless apart from
counters; it records what it saw for assertions.
"""

from __future__ import annotations

from typing import Any

from ugvnet.routing.base import (
    BROADCAST,
    AppSend,
    ControlReceived,
    DataReceived,
    Deliver,
    Drop,
    DropReason,
    LinkFailure,
    LocationEstimate,
    Router,
    SendControl,
    SendData,
    SetTimer,
    TimerExpired,
)


class StaticRouteRouter(Router):
    """Forward by ``next_hop[(node, dst)]``; beacon every ``beacon_s`` (0 = never)."""

    def __init__(self, address: int, params: dict[str, Any] | None) -> None:
        params = params or {}
        self.address = address
        self.next_hop: dict[tuple[int, int], int] = params.get("next_hop", {})
        self.beacon_s: float = params.get("beacon_s", 0.0)
        self.stats = {"beacons_sent": 0, "beacons_heard": 0, "link_failures": 0, "locations": 0}
        self.heard: list[tuple[float, int, int]] = []

    def start(self, now: float) -> list:
        if self.beacon_s > 0:
            return [SetTimer("beacon", now + self.beacon_s * (1 + self.address % 7) / 8)]
        return []

    def _forward(self, packet) -> list:
        if packet.dst == self.address:
            return [Deliver(packet)]
        if packet.ttl <= 1 and packet.src != self.address:
            return [Drop(packet, DropReason.TTL_EXPIRED)]
        if packet.src != self.address:  # headers are immutable: forward an updated copy
            packet = packet.with_routing(
                packet.ttl - 1, packet.hops + 1, packet.visited, packet.local_hops
            )
        hop = self.next_hop.get((self.address, packet.dst))
        if hop is None:
            return [Drop(packet, DropReason.NO_ROUTE)]
        return [SendData(packet, hop)]

    def handle(self, now: float, event) -> list:
        kind = type(event)
        if kind is AppSend:
            return self._forward(event.packet)
        if kind is DataReceived:
            return self._forward(event.packet)
        if kind is ControlReceived:
            self.stats["beacons_heard"] += 1
            self.heard.append((now, event.sender, event.ttl))
            return []
        if kind is TimerExpired:
            self.stats["beacons_sent"] += 1
            return [
                SendControl(b"\x05\x00\x00\x00", BROADCAST, ttl=1),
                SetTimer("beacon", now + self.beacon_s),
            ]
        if kind is LinkFailure:
            self.stats["link_failures"] += 1
            if event.packet is not None:
                return [Drop(event.packet, DropReason.LINK_BREAK)]
            return []
        if kind is LocationEstimate:
            self.stats["locations"] += 1
            return []
        raise TypeError(event)


def chain_routes(k: int) -> dict[tuple[int, int], int]:
    """Next hops of a chain 0 - 1 - ... - k-1 for every (node, destination)."""
    table = {}
    for node in range(k):
        for dst in range(k):
            if dst != node:
                table[(node, dst)] = node + 1 if dst > node else node - 1
    return table
