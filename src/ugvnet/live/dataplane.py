"""The data plane: a user-space forwarding plane over a TUN device (docs/emulate.md).

Why user space and not kernel host routes: every data packet must pass through the router
so that (a) route use refreshes route lifetimes exactly as RFC 3561 §6.2 says
(``AodvRouter.send_data``), (b) packets wait in the router's discovery buffer while a
route is found, and (c) LocPred's local forwarding can pick a next hop per packet and keep
its loop guard (``visited``) and local-hop count with the packet. Kernel routes would hide
(a) and (c) from the daemon. The cost is one user-space copy per hop, which is nothing at
the packet rates of a UGV team (a few hundred packets per second).

What :class:`TunDataPlane` sets up in the current network namespace (and removes again):

- a TUN device (default ``ugv0``, MTU :data:`TUN_MTU`) opened with ``python-pytun``;
  it vanishes when its file descriptor is closed, also when the daemon is killed;
- routing table :data:`TUN_TABLE` with ``10.0.0.0/16 dev ugv0 src <own address>`` and the
  rule ``to 10.0.0.0/16 lookup TUN_TABLE`` (priority :data:`TUN_RULE_PRIORITY`, before the
  main table, so it wins over a connected 10.0.0.0/16 route of the radio interface):
  every application packet to another node goes to the daemon;
- routing table :data:`RADIO_TABLE` with ``10.0.0.0/16 dev <iface> scope link`` and the
  rule ``fwmark RADIO_MARK lookup RADIO_TABLE``: the daemon's own sockets (marked with
  ``SO_MARK``) reach every neighbour directly on the radio;
- ``rp_filter = 2`` (loose) on the radio interface, because the strict check would drop
  datagrams from neighbours whose addresses the TUN route covers.

With ``netns`` set, :class:`TunDataPlane` does all of this inside that network namespace
(:func:`in_netns`), so one process can hold the data planes of many emulated nodes: a TUN
device, like a socket, stays in the namespace it was created in.

All netlink work goes through pyroute2; nothing here writes ioctls by hand.
"""

from __future__ import annotations

import contextlib
import os
import socket
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from ugvnet.errors import InputError
from ugvnet.routing.aodv.messages import ipv4_int_to_node, node_to_ipv4

#: 10.0.0.0/16: the ad hoc prefix (``routing.aodv.messages.node_to_ipv4``).
ADHOC_PREFIX = ("10.0.0.0", 16)
RADIO_MARK = 654
RADIO_TABLE = 654
TUN_TABLE = 655
RADIO_RULE_PRIORITY = 1000
TUN_RULE_PRIORITY = 1001
#: TUN MTU: 1500 minus the outer IPv4/UDP (28) and an encapsulation header with up to 64
#: visited nodes (133), rounded down, so encapsulated packets never fragment on the radio.
TUN_MTU = 1300
#: Where iproute2 (``ip netns add``) keeps the named network namespaces.
NETNS_DIR = "/run/netns"


def missing_privileges() -> str | None:
    """What is missing to create namespaces, links and routes (None if nothing)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("CapEff:"):
                    caps = int(line.split()[1], 16)
                    if not caps & (1 << 12):  # CAP_NET_ADMIN
                        return "CAP_NET_ADMIN (run as root or grant the capability)"
                    if not caps & (1 << 21):  # CAP_SYS_ADMIN, for setns/netns mounts
                        return "CAP_SYS_ADMIN (run as root; network namespaces need it)"
                    return None
    except OSError:
        pass
    return "root (cannot read the process capabilities)"


def interface_address(iface: str) -> int:
    """The node index of ``iface``'s IPv4 address in 10.0.0.0/16 (:class:`InputError`
    if the interface does not exist or has no such address)."""
    from pyroute2 import IPRoute

    with IPRoute() as ipr:
        found = ipr.link_lookup(ifname=iface)
        if not found:
            raise InputError("iface", iface, "an existing network interface")
        for addr in ipr.get_addr(index=found[0], family=socket.AF_INET):
            text = addr.get_attr("IFA_ADDRESS")
            if text and text.startswith("10.0."):
                a, b, c, d = (int(x) for x in text.split("."))
                return ipv4_int_to_node((a << 24) | (b << 16) | (c << 8) | d)
    raise InputError("iface", iface, "an interface with an IPv4 address in 10.0.0.0/16")


@contextlib.contextmanager
def in_netns(name: str | None) -> Iterator[None]:
    """Run the block with the calling thread in network namespace ``name`` (None: stay).

    Sockets, netlink handles and TUN devices opened in the block belong to ``name`` for
    their whole life; ``/proc/sys/net`` shows ``name``'s settings. A namespace that does not
    exist is an error (``FileNotFoundError``), never created.
    """
    if name is None:
        yield
        return
    from pyroute2 import netns

    # our own saved descriptor, not pyroute2's pushns/popns: their stack is one per process
    # (not per thread) and saves /proc/self, the main thread's namespace
    target = os.open(os.path.join(NETNS_DIR, name), os.O_RDONLY)
    try:
        here = os.open("/proc/thread-self/ns/net", os.O_RDONLY)
        try:
            netns.setns(target)  # an fd, not a name: pyroute2 would create a missing name
            try:
                yield
            finally:
                netns.setns(here)
        finally:
            os.close(here)
    finally:
        os.close(target)


def _write_sysctl(path: Path, value: str) -> str | None:
    """Write ``value`` to ``path``; return the previous value (None if absent)."""
    if not path.exists():
        return None
    old = path.read_text().strip()
    path.write_text(value)
    return old


@dataclass
class TunDataPlane:
    """TUN device and policy routing of one node (see the module docstring).

    ``address`` is the node index, ``iface`` the radio (or veth) interface, ``netns`` the
    network namespace of both (None: the caller's).
    """

    address: int
    iface: str
    tun_name: str = "ugv0"
    netns: str | None = None
    _tun: object | None = field(default=None, init=False, repr=False)
    _rp_filter_old: str | None = field(default=None, init=False, repr=False)

    @property
    def is_open(self) -> bool:
        """Whether the TUN device exists (between :meth:`open` and :meth:`close`)."""
        return self._tun is not None

    @property
    def fd(self) -> int:
        """File descriptor of the TUN device (one IPv4 packet per read/write)."""
        if self._tun is None:
            raise RuntimeError("data plane not open")
        return self._tun.fileno()  # type: ignore[attr-defined]

    def open(self) -> None:
        """Create the TUN device, the two routing tables and their rules."""
        with in_netns(self.netns):
            self._open()

    def _open(self) -> None:
        import pytun
        from pyroute2 import IPRoute

        own = node_to_ipv4(self.address)
        try:
            self._tun = pytun.TunTapDevice(
                name=self.tun_name, flags=pytun.IFF_TUN | pytun.IFF_NO_PI
            )
        except pytun.Error as exc:
            raise InputError(
                "tun_name", self.tun_name, f"a free TUN name (another ugvnet node? {exc})"
            ) from None
        os.set_blocking(self.fd, False)
        _write_sysctl(Path(f"/proc/sys/net/ipv6/conf/{self.tun_name}/disable_ipv6"), "1")
        try:
            with IPRoute() as ipr:
                radio = ipr.link_lookup(ifname=self.iface)
                if not radio:
                    raise InputError("iface", self.iface, "an existing network interface")
                tun = ipr.link_lookup(ifname=self.tun_name)[0]
                ipr.link("set", index=tun, state="up", mtu=TUN_MTU)
                net, plen = ADHOC_PREFIX
                ipr.route("replace", dst=f"{net}/{plen}", oif=tun, table=TUN_TABLE, prefsrc=own)
                ipr.route(
                    "replace", dst=f"{net}/{plen}", oif=radio[0], table=RADIO_TABLE, scope=253
                )
                ipr.rule("add", table=RADIO_TABLE, priority=RADIO_RULE_PRIORITY, fwmark=RADIO_MARK)
                ipr.rule("add", table=TUN_TABLE, priority=TUN_RULE_PRIORITY, dst=net, dst_len=plen)
            self._rp_filter_old = _write_sysctl(
                Path(f"/proc/sys/net/ipv4/conf/{self.iface}/rp_filter"), "2"
            )
        except BaseException:
            self._close()
            raise

    def close(self) -> None:
        """Remove the rules and routes and close (and so delete) the TUN device."""
        with in_netns(self.netns):
            self._close()

    def _close(self) -> None:
        from pyroute2 import IPRoute
        from pyroute2.netlink.exceptions import NetlinkError

        with IPRoute() as ipr:
            for table, prio in ((RADIO_TABLE, RADIO_RULE_PRIORITY), (TUN_TABLE, TUN_RULE_PRIORITY)):
                for rule in ipr.get_rules(family=socket.AF_INET):
                    if (
                        rule.get_attr("FRA_PRIORITY") == prio
                        and rule.get_attr("FRA_TABLE") == table
                    ):
                        try:
                            ipr.rule("del", table=table, priority=prio)
                        except NetlinkError as exc:  # removed meanwhile by someone else
                            if exc.code != 2:
                                raise
            for table in (RADIO_TABLE, TUN_TABLE):
                try:
                    ipr.flush_routes(table=table)
                except NetlinkError as exc:
                    if exc.code != 2:
                        raise
        if self._rp_filter_old is not None:
            _write_sysctl(
                Path(f"/proc/sys/net/ipv4/conf/{self.iface}/rp_filter"), self._rp_filter_old
            )
            self._rp_filter_old = None
        if self._tun is not None:
            self._tun.close()  # type: ignore[attr-defined]
            self._tun = None

    def read(self) -> bytes | None:
        """One packet from the TUN (None if none is waiting)."""
        try:
            return os.read(self.fd, 65535)
        except BlockingIOError:
            return None

    def write(self, packet: bytes) -> None:
        """Hand an IPv4 packet to the kernel (delivered to a local application)."""
        os.write(self.fd, packet)
