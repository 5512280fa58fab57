"""ns-3 3.44's 802.11b channel access on a three-node chain: the timeline behind
``link.dcf.response_rate_bps`` and ``link.dcf.arrival_access = "defer"`` (item 18 of
docs/ns3-validation.md; tests/netsim/test_dcf_ns3_access.py checks ugvnet against it).

Nodes 0, 1, 2 on a line ``--hop`` metres apart (neighbours only, 250 m range), 802.11b ad
hoc with the settings of ``validate_ns3.py`` (``ConstantRateWifiManager`` DsssRate11Mbps /
DsssRate1Mbps, ``RangePropagationLossModel``, ``ConstantSpeedPropagationDelayModel``),
static routes 0 -> 1 -> 2 and static ARP, so that nothing but the packets below is on the
air. Node 0 gets a 512-byte UDP packet at 1 s and, after ``--gap`` ms, three more; then two
at once at 2 s; node 1 broadcasts one at 2.5 s. Every PSDU put on the air is printed
(``PhyTxPsduBegin``): time, node, mode, size, type, and the gap since the previous one.
Then the same chain in ugvnet (``dcf`` with propagation delay, AODV without Hellos, one
CBR flow 0 -> 2 at 10 packets/s from 1 s, the motion from a setdest trace of the three
fixed positions), by default and with ns-3's channel access (``response_rate_bps =
11e6``, ``arrival_access = "defer"``), and one hop's time on each side: from the source's
DATA to the relay's, which is DATA + d/c + SIFS + ACK + DIFS and, by default, the relay's
backoff::

    pip install -e '.[ns3]'
    python benchmarks/ns3_dcf_chain.py

``--eifs-arrival-us US`` runs another layout in ns-3 only: nodes 0 and 2 hidden from each
other, node 1 between them hearing both, node 3 beside node 1 hearing only it; 0 and 2
broadcast 100 bytes at 11 Mb/s, 2 starting 20 us after 0 (outside ns-3's 4 us preamble
window), so that node 1 decodes 0's frame until it ends in error (``RX_ERROR``); node 1
is handed a unicast to 3 US microseconds after 1 s. It shows where ns-3 counts the EIFS
from (``link.dcf.eifs_start``); tests/netsim/test_dcf_ns3_access.py holds ugvnet to it.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from validate_ns3 import NS3_ACCESS, NS3_WIFI_CPP, compile_ns3

_CHAIN_CPP = (
    NS3_WIFI_CPP
    + r"""
#include "ns3/internet-module.h"
#include "ns3/mobility-module.h"
#include <iostream>
#include <vector>
using namespace ns3;

static void PsduBegin(std::string context, WifiConstPsduMap psdus, WifiTxVector tx, double)
{
    // context: /NodeList/<i>/DeviceList/...
    std::string node = context.substr(10, context.find('/', 10) - 10);
    for (auto& [id, psdu] : psdus)
    {
        std::cout << Simulator::Now().GetNanoSeconds() << " " << node << " "
                  << tx.GetMode().GetUniqueName() << " " << psdu->GetSize() << " "
                  << psdu->GetHeader(0).GetTypeString() << "\n";
    }
}

static void RxError(std::string context, Ptr<const Packet>, double)
{
    std::string node = context.substr(10, context.find('/', 10) - 10);
    std::cout << Simulator::Now().GetNanoSeconds() << " " << node << " - 0 RX_ERROR\n";
}

// Fixed nodes at ``where`` with the 802.11b devices, IPv4 10.0.0.(i+1)/16 in node order.
static Ipv4InterfaceContainer
Install(NodeContainer& nodes, const std::vector<Vector>& where, double range)
{
    nodes.Create(where.size());
    Ptr<ListPositionAllocator> positions = CreateObject<ListPositionAllocator>();
    for (const Vector& v : where) positions->Add(v);
    MobilityHelper mobility;
    mobility.SetPositionAllocator(positions);
    mobility.SetMobilityModel("ns3::ConstantPositionMobilityModel");
    mobility.Install(nodes);
    NetDeviceContainer devices = ugvval::InstallAdhocWifi(nodes, range);
    InternetStackHelper stack;
    stack.Install(nodes);
    Ipv4AddressHelper address;
    address.SetBase("10.0.0.0", "255.255.0.0");
    return address.Assign(devices);
}

static uint32_t g_payload = 512;
static void Send(Ptr<Socket> socket) { socket->Send(Create<Packet>(g_payload)); }

static Ptr<Socket> Broadcaster(Ptr<Node> node)
{
    Ptr<Socket> socket = Socket::CreateSocket(node, UdpSocketFactory::GetTypeId());
    socket->SetAllowBroadcast(true);
    socket->Connect(InetSocketAddress(Ipv4Address("10.0.255.255"), 9));
    return socket;
}

// EIFS: 0 and 2 hidden from each other, 1 between them hears both, 3 beside 1 hears only 1.
// 0 and 2 broadcast 100 bytes at 11 Mb/s, 2 starting 20 us after 0 (outside ns-3's 4 us
// preamble window), so 1 decodes 0's frame until it ends in error; 1 is handed a unicast
// to 3 at 1 s + arrive_us.
static void EifsScenario(double hop, double range, int arrive_us)
{
    g_payload = 100;
    Config::SetDefault("ns3::WifiRemoteStationManager::NonUnicastMode",
                       StringValue("DsssRate11Mbps"));
    NodeContainer nodes;
    Ipv4InterfaceContainer ifs = Install(
        nodes,
        {Vector(0, 0, 0), Vector(hop, 0, 0), Vector(2 * hop, 0, 0), Vector(hop, hop, 0)},
        range);
    NeighborCacheHelper().PopulateNeighborCache();
    Ptr<Socket> sink = Socket::CreateSocket(nodes.Get(3), UdpSocketFactory::GetTypeId());
    sink->Bind(InetSocketAddress(Ipv4Address::GetAny(), 9));
    Simulator::Schedule(Seconds(1.0), &Send, Broadcaster(nodes.Get(0)));
    Simulator::Schedule(Seconds(1.0) + MicroSeconds(20), &Send, Broadcaster(nodes.Get(2)));
    Ptr<Socket> unicast = Socket::CreateSocket(nodes.Get(1), UdpSocketFactory::GetTypeId());
    unicast->Connect(InetSocketAddress(ifs.GetAddress(3), 9));
    Simulator::Schedule(Seconds(1.0) + MicroSeconds(arrive_us), &Send, unicast);
    Config::Connect("/NodeList/*/DeviceList/*/$ns3::WifiNetDevice/Phy/State/RxError",
                    MakeCallback(&RxError));
}

// Print every PSDU put on the air and run until ``stop_s``.
static int TraceAndRun(double stop_s)
{
    Config::Connect("/NodeList/*/DeviceList/*/$ns3::WifiNetDevice/Phy/PhyTxPsduBegin",
                    MakeCallback(&PsduBegin));
    Simulator::Stop(Seconds(stop_s));
    Simulator::Run();
    Simulator::Destroy();
    return 0;
}

int main(int argc, char** argv)
{
    double hop = 200, range = 250;
    int gap_ms = 100, eifs = 0, arrive_us = 400;
    uint32_t rts_threshold = 65535;  // ns-3's default: no RTS/CTS
    CommandLine cmd;
    cmd.AddValue("hop", "m between neighbours", hop);
    cmd.AddValue("gap", "ms between the first packets", gap_ms);
    cmd.AddValue("rts", "RTS/CTS above this many bytes", rts_threshold);
    cmd.AddValue("eifs", "1: the EIFS layout instead of the chain", eifs);
    cmd.AddValue("arrive", "EIFS layout: us after 1 s that node 1 gets its frame", arrive_us);
    cmd.Parse(argc, argv);
    Config::SetDefault("ns3::WifiRemoteStationManager::RtsCtsThreshold",
                       UintegerValue(rts_threshold));
    if (eifs)
    {
        EifsScenario(hop, range, arrive_us);
        return TraceAndRun(2.0);
    }
    NodeContainer nodes;
    Ipv4InterfaceContainer ifs =
        Install(nodes, {Vector(0, 0, 0), Vector(hop, 0, 0), Vector(2 * hop, 0, 0)}, range);
    Ipv4StaticRoutingHelper routing;
    routing.GetStaticRouting(nodes.Get(0)->GetObject<Ipv4>())
        ->AddHostRouteTo(ifs.GetAddress(2), ifs.GetAddress(1), 1);
    routing.GetStaticRouting(nodes.Get(2)->GetObject<Ipv4>())
        ->AddHostRouteTo(ifs.GetAddress(0), ifs.GetAddress(1), 1);
    NeighborCacheHelper().PopulateNeighborCache();
    Ptr<Socket> sink = Socket::CreateSocket(nodes.Get(2), UdpSocketFactory::GetTypeId());
    sink->Bind(InetSocketAddress(Ipv4Address::GetAny(), 9));
    Ptr<Socket> source = Socket::CreateSocket(nodes.Get(0), UdpSocketFactory::GetTypeId());
    source->Connect(InetSocketAddress(ifs.GetAddress(2), 9));
    for (int k = 0; k < 4; ++k)
        Simulator::Schedule(Seconds(1.0) + MilliSeconds(gap_ms * k), &Send, source);
    Simulator::Schedule(Seconds(2.0), &Send, source);  // two at once: the second queues
    Simulator::Schedule(Seconds(2.0), &Send, source);
    Simulator::Schedule(Seconds(2.5), &Send, Broadcaster(nodes.Get(1)));  // on an idle medium
    return TraceAndRun(3.0);
}
"""
)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--hop", type=float, default=200.0, help="m between neighbours")
    parser.add_argument("--gap", type=int, default=100, help="ms between the first packets")
    parser.add_argument(
        "--rts-threshold",
        type=int,
        default=None,
        metavar="BYTES",
        help="RTS/CTS before MPDUs longer than this, on both sides (default: none)",
    )
    parser.add_argument(
        "--eifs-arrival-us",
        type=int,
        default=None,
        metavar="US",
        help="instead of the chain, the EIFS layout (module docstring) with node 1's frame "
        "handed over US microseconds after 1 s; prints ns-3's side only",
    )
    parser.add_argument("--cache", default=".ns3-cache", help="where the program is built")
    args = parser.parse_args(argv)
    if not 0 < args.hop <= 250:
        parser.error(f"--hop {args.hop}: expected 0 < m <= 250 (neighbours in range)")
    if not 1 <= args.gap <= 200:
        parser.error(f"--gap {args.gap}: expected 1 .. 200 ms")
    if args.rts_threshold is not None and not 0 <= args.rts_threshold < 65535:
        parser.error(f"--rts-threshold {args.rts_threshold}: expected 0 .. 65534 bytes")
    if args.eifs_arrival_us is not None and not 0 <= args.eifs_arrival_us <= 100_000:
        parser.error(f"--eifs-arrival-us {args.eifs_arrival_us}: expected 0 .. 100000 us")
    rts = [] if args.rts_threshold is None else [f"--rts={args.rts_threshold}"]
    if args.eifs_arrival_us is not None:
        rts += ["--eifs=1", f"--arrive={args.eifs_arrival_us}"]
    program = compile_ns3(_CHAIN_CPP, Path(args.cache), "ns3-dcf-chain", shared=False)
    out = subprocess.run(
        [str(program), f"--hop={args.hop}", f"--gap={args.gap}", *rts],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    rows = [line.split() for line in out.splitlines() if line.strip()]
    print("ns-3 3.44:")
    print()
    print("| t (ns) | node | mode | bytes | type | since the previous PSDU's start (us) |")
    print("|---|---|---|---|---|---|")
    previous = None
    for t, node, mode, size, kind in rows:
        since = "-" if previous is None else f"{(int(t) - previous) / 1e3:.3f}"
        print(f"| {t} | {node} | {mode} | {size} | {kind} | {since} |")
        previous = int(t)
    if args.eifs_arrival_us is not None:
        return 0
    data = [(int(t), node) for t, node, _, _, kind in rows if kind == "DATA"]
    pairs = zip(data[:-1], data[1:], strict=True)
    ns3_hops = [(b - a) / 1e3 for (a, x), (b, y) in pairs if (x, y) == ("0", "1")]
    print()
    print("one hop (us), source's DATA to the relay's:")
    print()
    print("| simulator | packets | min | median | max |")
    print("|---|---|---|---|---|")
    print(_hop_row("ns-3 3.44", ns3_hops))
    extra = {} if args.rts_threshold is None else {"rts_threshold_bytes": args.rts_threshold}
    for label, dcf in (("ugvnet `dcf` defaults", {}), ("ugvnet with ns-3's access", NS3_ACCESS)):
        print(_hop_row(label, ugvnet_hops(args.hop, dcf | extra)))
    return 0


def ugvnet_hops(hop_m: float, dcf: dict) -> list[float]:
    """One hop's time (us) of every packet relayed 0 -> 1 -> 2 in a ugvnet run of the
    chain: the relay's transmission start minus the source's (``RunResult.paths``)."""
    from ugvnet.netsim.config import config_from_dict
    from ugvnet.netsim.simulation import simulate

    with tempfile.TemporaryDirectory(prefix="ns3-dcf-chain-") as tmp:
        trace = Path(tmp) / "chain.ns_movements"
        trace.write_text(
            "".join(
                f"$node_({i}) set X_ {hop_m * i:.9f}\n$node_({i}) set Y_ 0.000000000\n"
                for i in range(3)
            )
        )
        config = config_from_dict(
            {
                "nodes": 3,
                "area": {"width_m": 3 * hop_m, "height_m": 100.0},
                "duration_s": 3.0,
                "seed": 1,
                "mobility": {"model": "trace", "params": {"path": str(trace)}},
                "channel": {"model": "unit-disk", "range_m": 250.0},
                "link": {"mac": "dcf", "dcf": {"propagation_delay": True, **dcf}},
                "traffic": {
                    "flows": [{"src": 0, "dst": 2}],
                    "rate_pps": 10.0,
                    "size_bytes": 512,
                    "start_s": 1.0,
                },
                "protocol": {"name": "aodv", "params": {"hello_mode": "off"}},
            }
        )
        result = simulate(config)
    hops = []
    for path in result.paths.values():
        starts = {(a, b): t for t, a, b in path}
        if (0, 1) in starts and (1, 2) in starts:
            hops.append((starts[1, 2] - starts[0, 1]) * 1e6)
    return hops


def _hop_row(label: str, hops: list[float]) -> str:
    if not hops:
        return f"| {label} | 0 | - | - | - |"
    a = np.asarray(hops)
    return f"| {label} | {a.size} | {a.min():.3f} | {np.median(a):.3f} | {a.max():.3f} |"


if __name__ == "__main__":
    sys.exit(main())
