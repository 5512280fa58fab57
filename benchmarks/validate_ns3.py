"""Validate ugvnet's network simulator against ns-3 on identical mobility traces and flows.

For every network size N and seed, this script

1. runs ugvnet's :func:`~ugvnet.netsim.simulation.simulate` on the paper's scenario (Random
   Waypoint at 45 m/s without pauses, 2000 m x 1500 m, 100 s, unit-disk channel of 250 m,
   one CBR/UDP flow of 4 packets/s x 512 bytes from 1 s drawn from the seed, AODV), then
   writes ugvnet's own ns-2 setdest trace of the motion
   (:func:`~ugvnet.mobility.ns2_trace.write_setdest`, what ``outputs.trace_out`` writes);
2. replays that trace and the same flow in ns-3 (3.44, the ``ns3`` package from PyPI, in a
   child process): ``Ns2MobilityHelper``; 802.11b ad hoc with ``ConstantRateWifiManager``
   (data DsssRate11Mbps, control DsssRate1Mbps, broadcasts at ns-3's default non-unicast
   rate, the 1 Mb/s basic rate); ``RangePropagationLossModel`` with ugvnet's range;
   static ARP (every ARP cache pre-filled with permanent entries) or, as further columns,
   ns-3's default ARP and ``NeighborCacheHelper``'s entries; ``AodvHelper`` with every
   RFC 3561 constant set to ugvnet's :class:`~ugvnet.routing.aodv.params.AodvParams`;
   UDP CBR with the same packet size, generation instants, source and destination;
3. counts the AODV messages both simulators put on the air: in ns-3 by parsing the AODV
   header of every IPv4 datagram leaving a node (``Ipv4L3Protocol/Tx``); in ugvnet from
   the routers' counters. A Hello is an RREP with hop count 0 whose destination and
   originator are the same address (both simulators build it so);
4. checks that the motion matches: ns-3's ``MobilityModel`` positions sampled at every
   packet generation instant and at 21 evenly spaced times against ugvnet's
   ``PositionTable`` (max error in metres), and ugvnet's reachability bound recomputed on
   ns-3's positions.

It prints one table per link layer, per N and averaged over the seeds: PDR (ugvnet, ns-3
static ARP, ns-3 default ARP), the reachability bound, mean and median delay from
generation (the median over the runs of each run's median packet delay), RREQ / RREP / RERR /
Hello transmissions, and the CPU time (``time.process_time``) of ugvnet's ``simulate()``
(set-up, run and reachability bound; not the trace export for ns-3, as ns-3's reading of
it is not in its column either) and of ns-3's ``Simulator::Run()`` with their ratio, per
run and per datagram handed to the link layer (:data:`DATAGRAMS`: the cost of the same
unit of work where the two simulators' routers send different amounts of traffic).

ns-3 results do not depend on ugvnet's link layer; they are cached per trace, flow and
settings under ``--cache`` so that ``--mac csma`` after ``--mac ideal`` only reruns ugvnet.

``--fates DIR`` replays ns-3 once more with a per-packet event log (IPv4 transmissions and
drops, Wi-Fi MAC drops, the flow sources' IPv4 receptions) and prints the fate of every
data packet on both sides and the RREPs by kind (docs/ns3-validation.md, "Packet by
packet"). ``--aodv-param NAME=VALUE`` sets ugvnet's ``AodvParams`` fields;
``--ns3-aodv`` sets every switch that reproduces a departure of ns-3 3.44's AODV from
RFC 3561 (:data:`NS3_AODV_SWITCHES`). ``--replicates K`` replays every trace and flow K
times on each side with other random draws (ugvnet's seed, ns-3's ``RngRun``) and prints
each simulator against itself beside ugvnet against ns-3: the noise that a comparison of
single runs carries (docs/ns3-validation.md, "Each simulator against itself").

Usage (docs/ns3-validation.md)::

    pip install -e '.[ns3]'
    PYTHONPATH=src python benchmarks/validate_ns3.py --nodes 50,75,100,125 --seeds 1-5 \\
        --mac dcf --json dcf.json

This is a benchmark, not a test: a 125-node run takes minutes of ns-3 CPU time.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from ugvnet.routing.aodv.params import NS3_AODV_SWITCHES

#: Ports: AODV (RFC 3561 §10) and the CBR sink (ugvnet's traffic.port default).
AODV_PORT = 654
#: Packets per second of every CBR flow (512-byte payloads).
CBR_RATE_PPS = 4.0
#: Number of evenly spaced instants (0 .. duration) at which positions are compared, on top
#: of every packet generation instant.
MOTION_SAMPLES = 21
#: ns-3 3.44's AODV draws its broadcast jitter as ``MilliSeconds(GetInteger(0, 10))``:
#: ``--ns3-aodv`` sets ugvnet's ``link.jitter_step_s`` to this (``--jitter-step-s`` overrides).
NS3_JITTER_STEP_S = 0.001
#: ns-3's ``WifiPhy::GetPreambleDetectionDuration()``, 4 us: a PHY decides on a preamble
#: that long after it arrives, for the strongest of the frames that arrived meanwhile
#: (``PhyEntity::EndPreambleDetectionPeriod``); ``--ns3-aodv`` sets ugvnet's
#: ``link.phy.preamble_window_s`` to it (``--preamble-window-s`` overrides).
NS3_PREAMBLE_WINDOW_S = 4e-6
#: ns-3's ``WifiMacQueue`` (item 17): MaxSize 500 packets, the one in service included
#: (ugvnet's MAC holds that one outside ``link.queue_frames``), and MaxDelay 500 ms, with
#: every MAC drop reported to AODV (``NotifyTxError`` ignores the reason); ``--ns3-queue``.
NS3_QUEUE = {"queue_frames": 499, "queue_lifetime_s": 0.5, "queue_expiry_feedback": True}
#: ns-3 3.44's 802.11b channel access (item 18, ``--ns3-access``): ACK and CTS at the highest
#: basic rate not above the frame answered (its basic set holds all four DSSS rates: an
#: ACK to 11 Mb/s DATA goes at 11 Mb/s), a frame that finds the medium idle goes DIFS
#: after it arrives without a backoff, and an EIFS runs from the end of the frame received
#: in error (``ChannelAccessManager``).
NS3_ACCESS = {"response_rate_bps": 11e6, "arrival_access": "defer", "eifs_start": "error-end"}
#: Seeds of a run's replicates (``--replicates``) are the run's seed plus multiples of this,
#: far from every seed a table uses.
REPLICATE_SEED_STRIDE = 1_000_000
#: Bump when the ns-3 side changes, so that cached results are not reused.
NS3_SIDE_VERSION = 1
#: ns-3 ARP variants (the ``--arp`` names): ``static`` fills every ARP cache with permanent
#: entries before the run; ``default`` is ns-3's ARP; ``helper`` fills the caches with
#: ``NeighborCacheHelper``, whose auto-generated entries ns-3's AODV cannot map to MAC
#: addresses, so MAC retry failures never reach AODV (docs/ns3-validation.md).
ARP_MODES = {"default": 0, "static": 1, "helper": 2}
#: Cache tag of each variant (``helper`` was the first version's ``static``; the tags keep
#: results cached by it valid).
_ARP_CACHE_TAG = {"default": "default", "static": "static-permanent", "helper": "static"}

# ----------------------------------------------------------------------------- ns-3 side
# Compiled once with the system C++ compiler against the headers and libraries of the ns3
# wheel (cached by source hash) and loaded with ctypes in a child process per run. Counting
# and the CBR endpoints live in C++ so that ns-3's Run() is not slowed down by Python
# callbacks, and no cling interpreter has to parse ns-3's headers in every run.
#: The 802.11b ad hoc devices of every ns-3 program here (the replay, and
#: ``ns3_dcf_chain.py``'s chain): 11 Mb/s data, 1 Mb/s control and non-unicast mode,
#: ``RangePropagationLossModel`` and ``ConstantSpeedPropagationDelayModel``.
NS3_WIFI_CPP = r"""
#include "ns3/core-module.h"
#include "ns3/network-module.h"
#include "ns3/propagation-module.h"
#include "ns3/wifi-module.h"

namespace ugvval
{
ns3::NetDeviceContainer
InstallAdhocWifi(ns3::NodeContainer nodes, double range_m)
{
    using namespace ns3;
    WifiHelper wifi;
    wifi.SetStandard(WIFI_STANDARD_80211b);
    wifi.SetRemoteStationManager("ns3::ConstantRateWifiManager",
                                 "DataMode", StringValue("DsssRate11Mbps"),
                                 "ControlMode", StringValue("DsssRate1Mbps"));
    YansWifiChannelHelper channel;
    channel.SetPropagationDelay("ns3::ConstantSpeedPropagationDelayModel");
    channel.AddPropagationLoss("ns3::RangePropagationLossModel",
                               "MaxRange", DoubleValue(range_m));
    YansWifiPhyHelper phy;
    phy.SetChannel(channel.Create());
    WifiMacHelper mac;
    mac.SetType("ns3::AdhocWifiMac");
    return wifi.Install(phy, mac, nodes);
}
} // namespace ugvval
"""

_NS3_CPP = (
    NS3_WIFI_CPP
    + r"""
#include "ns3/aodv-module.h"
#include "ns3/arp-cache.h"
#include "ns3/core-module.h"
#include "ns3/internet-module.h"
#include "ns3/mobility-module.h"
#include "ns3/network-module.h"
#include "ns3/seq-ts-header.h"
#include "ns3/wifi-module.h"
#include "ns3/wifi-mpdu.h"
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace ugvval
{
using namespace ns3;

// AODV datagrams handed to a device, by type (a Hello is counted apart from the RREPs).
uint64_t g_rreq = 0, g_rrep = 0, g_rerr = 0, g_rrep_ack = 0, g_hello = 0, g_aodv_bad = 0;
uint64_t g_data_tx = 0;
std::map<uint32_t, double> g_delay_s; // packet index -> delay from generation, first copy
std::vector<double> g_pos;            // x, y of every node at every sample instant
NodeContainer g_nodes;
uint16_t g_aodv_port = 654, g_data_port = 9;

void
IpTx(Ptr<const Packet> packet, Ptr<Ipv4> ipv4, uint32_t interface)
{
    Ptr<Packet> p = packet->Copy();
    Ipv4Header ip;
    p->RemoveHeader(ip);
    if (ip.GetProtocol() != 17 || ip.GetDestination().IsLocalhost())
    {
        return;
    }
    UdpHeader udp;
    p->RemoveHeader(udp);
    if (udp.GetDestinationPort() == g_data_port)
    {
        g_data_tx++;
        return;
    }
    if (udp.GetDestinationPort() != g_aodv_port)
    {
        return;
    }
    aodv::TypeHeader type;
    p->RemoveHeader(type);
    if (!type.IsValid())
    {
        g_aodv_bad++;
        return;
    }
    switch (type.Get())
    {
    case aodv::AODVTYPE_RREQ:
        g_rreq++;
        break;
    case aodv::AODVTYPE_RREP: {
        aodv::RrepHeader rrep;
        p->RemoveHeader(rrep);
        if (rrep.GetHopCount() == 0 && rrep.GetDst() == rrep.GetOrigin())
        {
            g_hello++;
        }
        else
        {
            g_rrep++;
        }
        break;
    }
    case aodv::AODVTYPE_RERR:
        g_rerr++;
        break;
    case aodv::AODVTYPE_RREP_ACK:
        g_rrep_ack++;
        break;
    }
}

void
SinkRecv(Ptr<Socket> socket)
{
    Address from;
    Ptr<Packet> p;
    while ((p = socket->RecvFrom(from)))
    {
        SeqTsHeader head;
        p->RemoveHeader(head);
        uint32_t index = head.GetSeq();
        if (g_delay_s.find(index) == g_delay_s.end())
        {
            g_delay_s[index] = (Simulator::Now() - head.GetTs()).GetSeconds();
        }
    }
}

void
SendOne(Ptr<Socket> socket, Ipv4Address dst, uint32_t bytes, uint32_t index)
{
    SeqTsHeader head; // stamps Simulator::Now()
    head.SetSeq(index);
    Ptr<Packet> p = Create<Packet>(bytes - head.GetSerializedSize());
    p->AddHeader(head);
    socket->SendTo(p, 0, InetSocketAddress(dst, g_data_port));
}

void
SamplePositions()
{
    for (uint32_t i = 0; i < g_nodes.GetN(); ++i)
    {
        Vector v = g_nodes.Get(i)->GetObject<MobilityModel>()->GetPosition();
        g_pos.push_back(v.x);
        g_pos.push_back(v.y);
    }
}

// ---- optional per-packet event log (the "events" spec key; validate_ns3.py --fates) ----
// One line per event: "T t node WHAT" an IPv4 datagram handed to the Wi-Fi device, "L t node
// WHAT via TO" one handed to the loopback instead (no valid route to node TO: AODV defers
// it and may start a discovery for TO), "X t node
// reason D index" an IPv4 drop of a data packet (Ipv4L3Protocol::DropReason), "M t node
// reason WHAT to RECEIVER" a Wi-Fi MPDU dropped by the MAC (WifiMacDropReason, the
// receiver's node or -1 for a broadcast), "R t node WHAT from SENDER ENTRY" an IPv4
// datagram received by a flow source (SENDER: its IPv4 source; ENTRY: the receiver's route
// entry for SENDER before the datagram is routed, as in "L" lines). WHAT is "D index src
// dst" for data, "Q orig dst id hop dst_seq unknown ttl" for an RREQ (ttl: the IP TTL),
// "P dst orig hop dst_seq class" for an RREP (class: dest, inter or fwd), "E count to
// dest..." for a RERR (count unreachable destinations; to: the IPv4 destination's node, -1
// for a broadcast), "K" RREP-ACK, "H" Hello.
// Connecting trace sources draws no random numbers: the run is the same as without them.
std::ofstream g_events;
std::map<Mac48Address, uint32_t> g_mac_node; // a device's MAC address -> its node
std::vector<std::set<std::tuple<uint32_t, uint32_t, uint32_t, uint32_t>>> g_rrep_heard;

uint32_t
NodeOfContext(const std::string& context)
{
    auto a = context.find("/NodeList/") + 10;
    return std::stoul(context.substr(a, context.find('/', a) - a));
}

uint32_t
NodeOfAddress(Ipv4Address a)
{
    return (a.Get() & 0xffff) - 1; // node i = 10.0.0.(i+1)
}

// What an IPv4 datagram (from its IPv4 header on) is; "" for other traffic. A received
// RREP is remembered so that the same RREP sent on with one more hop counts as forwarded.
std::string
Describe(Ptr<Packet> p, uint32_t node, bool received)
{
    Ipv4Header ip;
    p->RemoveHeader(ip);
    if (ip.GetProtocol() != 17)
    {
        return "";
    }
    UdpHeader udp;
    p->RemoveHeader(udp);
    std::ostringstream o;
    if (udp.GetDestinationPort() == g_data_port)
    {
        SeqTsHeader head;
        p->RemoveHeader(head);
        o << "D " << head.GetSeq() << " " << NodeOfAddress(ip.GetSource()) << " "
          << NodeOfAddress(ip.GetDestination());
        return o.str();
    }
    if (udp.GetDestinationPort() != g_aodv_port)
    {
        return "";
    }
    aodv::TypeHeader type;
    p->RemoveHeader(type);
    switch (type.Get())
    {
    case aodv::AODVTYPE_RREQ: {
        aodv::RreqHeader q;
        p->RemoveHeader(q);
        o << "Q " << NodeOfAddress(q.GetOrigin()) << " " << NodeOfAddress(q.GetDst()) << " "
          << q.GetId() << " " << int(q.GetHopCount()) << " " << q.GetDstSeqno() << " "
          << q.GetUnknownSeqno() << " " << int(ip.GetTtl());
        break;
    }
    case aodv::AODVTYPE_RREP: {
        aodv::RrepHeader r;
        p->RemoveHeader(r);
        if (r.GetHopCount() == 0 && r.GetDst() == r.GetOrigin())
        {
            return "H";
        }
        uint32_t dst = NodeOfAddress(r.GetDst()), orig = NodeOfAddress(r.GetOrigin());
        uint32_t hop = r.GetHopCount();
        std::string cls = "rx";
        if (received)
        {
            g_rrep_heard[node].insert({dst, orig, r.GetDstSeqno(), hop});
        }
        else if (hop > 0 && g_rrep_heard[node].count({dst, orig, r.GetDstSeqno(), hop - 1}))
        {
            cls = "fwd";
        }
        else
        {
            cls = hop == 0 ? "dest" : "inter";
        }
        o << "P " << dst << " " << orig << " " << hop << " " << r.GetDstSeqno() << " " << cls;
        break;
    }
    case aodv::AODVTYPE_RERR: {
        aodv::RerrHeader e;
        p->RemoveHeader(e);
        // the IPv4 destination: a node (unicast) or -1 (10.0.255.255, broadcast)
        bool bcast = (ip.GetDestination().Get() & 0xffff) == 0xffff;
        int to = bcast ? -1 : int(NodeOfAddress(ip.GetDestination()));
        o << "E " << int(e.GetDestCount()) << " " << to;
        std::pair<Ipv4Address, uint32_t> un;
        while (e.RemoveUnDestination(un))
        {
            o << " " << NodeOfAddress(un.first);
        }
        break;
    }
    case aodv::AODVTYPE_RREP_ACK:
        o << "K";
        break;
    default:
        o << "?";
    }
    return o.str();
}

// The routing-table entry of NODE's AODV for address TO as "flag expire_s hops" (flag UP,
// DOWN or IN_SEARCH), or "none": read from PrintRoutingTable, which changes nothing.
std::string
RouteEntryText(uint32_t node, Ipv4Address to)
{
    Ptr<Ipv4RoutingProtocol> routing = g_nodes.Get(node)->GetObject<Ipv4>()->GetRoutingProtocol();
    Ptr<aodv::RoutingProtocol> aodv = DynamicCast<aodv::RoutingProtocol>(routing);
    if (!aodv)
    {
        return "none";
    }
    std::ostringstream table;
    aodv->PrintRoutingTable(Create<OutputStreamWrapper>(&table), Time::S);
    std::ostringstream name;
    name << to;
    std::istringstream lines(table.str());
    std::string line;
    while (std::getline(lines, line))
    {
        std::istringstream f(line);
        std::string dst, gw, iface, flag, expire, hops;
        if (f >> dst >> gw >> iface >> flag >> expire >> hops && dst == name.str())
        {
            return flag + " " + expire + " " + hops;
        }
    }
    return "none";
}

void
EventTx(std::string context, Ptr<const Packet> packet, Ptr<Ipv4> ipv4, uint32_t interface)
{
    uint32_t node = NodeOfContext(context);
    Ipv4Header ip;
    packet->PeekHeader(ip);
    std::string what = Describe(packet->Copy(), node, false);
    if (what.empty())
    {
        return;
    }
    if (interface == 0)
    {
        // The loopback: RouteOutput found no valid route to the IPv4 destination, so the
        // datagram loops back to RouteInput and DeferredRouteOutput queues it (and calls
        // SendRequest unless a discovery for that address is under way).
        g_events << "L " << Simulator::Now().GetSeconds() << " " << node << " " << what
                 << " via " << NodeOfAddress(ip.GetDestination()) << " "
                 << RouteEntryText(node, ip.GetDestination()) << "\n";
        return;
    }
    g_events << "T " << Simulator::Now().GetSeconds() << " " << node << " " << what << "\n";
}

std::set<uint32_t> g_rx_logged; // the flow sources: their receptions get "R" lines

void
EventRx(std::string context, Ptr<const Packet> packet, Ptr<Ipv4> ipv4, uint32_t interface)
{
    uint32_t node = NodeOfContext(context);
    std::string what = Describe(packet->Copy(), node, true); // remembers RREPs
    if (!what.empty() && g_rx_logged.count(node))
    {
        Ipv4Header ip;
        packet->PeekHeader(ip);
        g_events << "R " << Simulator::Now().GetSeconds() << " " << node << " " << what
                 << " from " << NodeOfAddress(ip.GetSource()) << " "
                 << RouteEntryText(node, ip.GetSource()) << "\n";
    }
}

void
EventIpDrop(std::string context,
            const Ipv4Header& ip,
            Ptr<const Packet> packet,
            Ipv4L3Protocol::DropReason reason,
            Ptr<Ipv4> ipv4,
            uint32_t interface)
{
    if (ip.GetProtocol() != 17)
    {
        return;
    }
    Ptr<Packet> p = packet->Copy();
    UdpHeader udp;
    p->RemoveHeader(udp);
    if (udp.GetDestinationPort() == g_data_port)
    {
        SeqTsHeader head;
        p->RemoveHeader(head);
        g_events << "X " << Simulator::Now().GetSeconds() << " " << NodeOfContext(context)
                 << " " << int(reason) << " D " << head.GetSeq() << "\n";
    }
}

void
EventMacDrop(std::string context, WifiMacDropReason reason, Ptr<const WifiMpdu> mpdu)
{
    uint32_t node = NodeOfContext(context);
    std::string what = "C";
    if (mpdu->GetHeader().IsData())
    {
        Ptr<Packet> p = mpdu->GetPacket()->Copy();
        LlcSnapHeader llc;
        p->RemoveHeader(llc);
        what = llc.GetType() == 0x0800 ? Describe(p, node, true) : "O";
    }
    if (what.empty())
    {
        what = "O"; // UDP on another port
    }
    Mac48Address to = mpdu->GetHeader().GetAddr1();
    g_events << "M " << Simulator::Now().GetSeconds() << " " << node << " " << int(reason) << " "
             << what << " to " << (g_mac_node.count(to) ? int(g_mac_node[to]) : -1) << "\n";
}

void
InstallEventLog(const std::string& path, const NetDeviceContainer& devices)
{
    uint32_t n = devices.GetN();
    for (uint32_t i = 0; i < n; ++i)
    {
        g_mac_node[Mac48Address::ConvertFrom(devices.Get(i)->GetAddress())] = i;
    }
    g_events.open(path);
    g_events.precision(12);
    g_rrep_heard.resize(n);
    Config::Connect("/NodeList/*/$ns3::Ipv4L3Protocol/Tx", MakeCallback(&EventTx));
    Config::Connect("/NodeList/*/$ns3::Ipv4L3Protocol/Rx", MakeCallback(&EventRx));
    Config::Connect("/NodeList/*/$ns3::Ipv4L3Protocol/Drop", MakeCallback(&EventIpDrop));
    Config::Connect("/NodeList/*/DeviceList/*/$ns3::WifiNetDevice/Mac/DroppedMpdu",
                    MakeCallback(&EventMacDrop));
}

// Build the whole scenario from the spec file (one "key values..." per line, written by
// validate_ns3.py); the caller times Simulator::Run() and then calls Write().
int
Setup(const char* spec_path)
{
    std::ifstream in(spec_path);
    std::string line, key;
    uint32_t n = 0, run = 1, bytes = 512;
    std::string trace, events;
    double range_m = 250, duration_s = 100;
    int arp_mode = 1; // 0 ns-3 ARP, 1 permanent entries, 2 NeighborCacheHelper
    std::vector<std::pair<std::string, std::string>> aodv_attrs;
    std::vector<uint32_t> flow_src, flow_dst, gen_flow;
    std::vector<double> gen_time_s, sample_time_s;
    while (std::getline(in, line))
    {
        std::istringstream f(line);
        f >> key;
        if (key == "nodes") f >> n;
        else if (key == "trace") f >> trace;
        else if (key == "events") f >> events;
        else if (key == "range_m") f >> range_m;
        else if (key == "arp_mode") f >> arp_mode;
        else if (key == "run") f >> run;
        else if (key == "bytes") f >> bytes;
        else if (key == "port") f >> g_data_port;
        else if (key == "duration_s") f >> duration_s;
        else if (key == "aodv") { std::string a, v; f >> a >> v; aodv_attrs.emplace_back(a, v); }
        else if (key == "flow")
        {
            uint32_t s, d;
            f >> s >> d;
            flow_src.push_back(s);
            flow_dst.push_back(d);
            g_rx_logged.insert(s);
        }
        else if (key == "gen")
        {
            double t;
            uint32_t k;
            f >> t >> k;
            gen_time_s.push_back(t);
            gen_flow.push_back(k);
        }
        else if (key == "sample") { double t; f >> t; sample_time_s.push_back(t); }
        else return 1;
        if (f.fail()) return 2;
    }
    RngSeedManager::SetSeed(1);
    RngSeedManager::SetRun(run);
    g_nodes.Create(n);
    Ns2MobilityHelper(trace).Install();

    NetDeviceContainer devices = ugvval::InstallAdhocWifi(g_nodes, range_m);

    AodvHelper aodv;
    for (const auto& [name, value] : aodv_attrs)
    {
        aodv.Set(name, StringValue(value));
    }
    InternetStackHelper stack;
    stack.SetRoutingHelper(aodv);
    stack.Install(g_nodes);
    Ipv4AddressHelper address;
    address.SetBase("10.0.0.0", "255.255.0.0"); // node i = 10.0.0.(i+1), as in ugvnet
    address.Assign(devices);
    if (arp_mode == 1)
    {
        // Permanent entries, IP -> MAC of every other node. (AODV's link-layer feedback,
        // Neighbors::LookupMacAddress, accepts only alive or permanent ARP entries.)
        for (uint32_t i = 0; i < n; ++i)
        {
            Ptr<ArpCache> cache =
                g_nodes.Get(i)->GetObject<Ipv4L3Protocol>()->GetInterface(1)->GetArpCache();
            for (uint32_t j = 0; j < n; ++j)
            {
                if (i != j)
                {
                    Ptr<Ipv4> other = g_nodes.Get(j)->GetObject<Ipv4>();
                    ArpCache::Entry* e = cache->Add(other->GetAddress(1, 0).GetLocal());
                    e->SetMacAddress(devices.Get(j)->GetAddress());
                    e->MarkPermanent();
                }
            }
        }
    }
    else if (arp_mode == 2)
    {
        // ns-3's helper: auto-generated entries, which AODV's neighbour table cannot use
        NeighborCacheHelper().PopulateNeighborCache();
    }
    Config::ConnectWithoutContext("/NodeList/*/$ns3::Ipv4L3Protocol/Tx", MakeCallback(&IpTx));
    if (!events.empty())
    {
        InstallEventLog(events, devices);
    }

    std::set<uint32_t> sinks(flow_dst.begin(), flow_dst.end());
    for (uint32_t d : sinks)
    {
        Ptr<Socket> sink = Socket::CreateSocket(g_nodes.Get(d), UdpSocketFactory::GetTypeId());
        sink->Bind(InetSocketAddress(Ipv4Address::GetAny(), g_data_port));
        sink->SetRecvCallback(MakeCallback(&SinkRecv));
    }
    std::vector<Ptr<Socket>> senders;
    std::vector<Ipv4Address> dst_addr;
    for (size_t f = 0; f < flow_src.size(); ++f)
    {
        Ptr<Socket> s = Socket::CreateSocket(g_nodes.Get(flow_src[f]),
                                             UdpSocketFactory::GetTypeId());
        s->Bind();
        senders.push_back(s);
        dst_addr.push_back(
            g_nodes.Get(flow_dst[f])->GetObject<Ipv4>()->GetAddress(1, 0).GetLocal());
    }
    for (size_t k = 0; k < gen_time_s.size(); ++k)
    {
        uint32_t f = gen_flow[k];
        Simulator::Schedule(Seconds(gen_time_s[k]), &SendOne, senders[f], dst_addr[f], bytes,
                            static_cast<uint32_t>(k));
    }
    for (double t : sample_time_s)
    {
        Simulator::Schedule(Seconds(t), &SamplePositions);
    }
    Simulator::Stop(Seconds(duration_s));
    return 0;
}

int
Write(const char* out_path)
{
    std::ofstream out(out_path);
    out.precision(17);
    out << "rreq " << g_rreq << "\nrrep " << g_rrep << "\nrerr " << g_rerr << "\nrrep_ack "
        << g_rrep_ack << "\nhello " << g_hello << "\naodv_malformed " << g_aodv_bad
        << "\ndata_tx " << g_data_tx << "\n";
    for (const auto& [index, delay] : g_delay_s)
    {
        out << "rx " << index << " " << delay << "\n";
    }
    for (size_t k = 0; k + 1 < g_pos.size(); k += 2)
    {
        out << "pos " << g_pos[k] << " " << g_pos[k + 1] << "\n";
    }
    Simulator::Destroy();
    if (g_events.is_open())
    {
        g_events.close();
    }
    return out.good() ? 0 : 1;
}
} // namespace ugvval

extern "C" int ugvval_setup(const char* spec) { return ugvval::Setup(spec); }
extern "C" void ugvval_run() { ns3::Simulator::Run(); }
extern "C" int ugvval_write(const char* out) { return ugvval::Write(out); }
"""
)

#: ns-3 modules the replay links against.
_NS3_LIBS = (
    "core",
    "network",
    "internet",
    "mobility",
    "wifi",
    "aodv",
    "propagation",
    "applications",
)


def ns3_root() -> Path:
    """Folder of the ``ns3`` wheel (its ``include`` and ``lib64``)."""
    import importlib.util

    spec = importlib.util.find_spec("ns3")
    if spec is None or not spec.submodule_search_locations:
        raise SystemExit("ns-3 is not installed: pip install -e '.[ns3]'")
    return Path(next(iter(spec.submodule_search_locations)))


def build_replay_library(cache: Path, progress: Progress | None = None) -> Path:
    """Compile :data:`_NS3_CPP` into a shared library (once per source and ns-3 version)."""
    return compile_ns3(_NS3_CPP, cache, "ugvval-replay", shared=True, progress=progress)


def compile_ns3(
    code: str, cache: Path, stem: str, *, shared: bool, progress: Progress | None = None
) -> Path:
    """Compile C++ ``code`` against the ``ns3`` wheel into ``cache`` (a shared library or
    a program), once per source and ns-3 version; returns its path."""
    root = ns3_root()
    libs = []
    for module in _NS3_LIBS:
        found = sorted((root / "lib64").glob(f"libns3*-{module}.so"))
        if not found:
            raise SystemExit(f"ns-3 library {module} not found under {root / 'lib64'}")
        libs.append(found[0])
    tag = hashlib.sha256((code + "".join(map(str, libs))).encode()).hexdigest()[:16]
    target = cache / (f"{stem}-{tag}.so" if shared else f"{stem}-{tag}")
    if target.exists():
        return target
    cache.mkdir(parents=True, exist_ok=True)
    source = cache / f"{stem}-{tag}.cc"
    source.write_text(code)
    if progress:
        progress.say(f"compiling {stem} against ns-3 (once; about a minute)")
    cmd = [
        os.environ.get("CXX", "g++"),
        "-std=c++20",
        "-O2",
        *(["-shared", "-fPIC"] if shared else []),
        f"-I{root / 'include'}",
        str(source),
        *[str(lib) for lib in libs],
        f"-Wl,-rpath,{root / 'lib64'}",
        "-o",
        str(target) + ".tmp",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"compiling {stem} against ns-3 failed:\n{proc.stderr[-4000:]}")
    os.replace(str(target) + ".tmp", target)
    return target


def _ns3_worker(library: str, spec_path: str, out_path: str) -> None:
    """Child process: one ns-3 replay; prints the CPU and wall time of Simulator::Run()."""
    import ctypes

    lib = ctypes.CDLL(library)
    if lib.ugvval_setup(spec_path.encode()) != 0:
        raise SystemExit(f"bad ns-3 replay spec {spec_path}")
    cpu0 = time.process_time()
    wall0 = time.perf_counter()
    lib.ugvval_run()
    cpu_s = time.process_time() - cpu0
    wall_s = time.perf_counter() - wall0
    if lib.ugvval_write(out_path.encode()) != 0:
        raise SystemExit(f"cannot write {out_path}")
    print(json.dumps({"cpu_s": cpu_s, "wall_s": wall_s}))


def _spec_text(spec: dict[str, Any]) -> str:
    lines = [
        f"nodes {spec['nodes']}",
        f"trace {spec['trace']}",
        f"range_m {spec['range_m']!r}",
        f"arp_mode {ARP_MODES[spec['arp']]}",
        f"run {replicate_seed(spec['seed'], spec.get('replicate', 0))}",
        f"bytes {spec['size_bytes']}",
        f"port {spec['port']}",
        f"duration_s {spec['duration_s']!r}",
    ]
    lines += [f"aodv {k} {v}" for k, v in spec["aodv"].items()]
    lines += [f"flow {s} {d}" for s, d in spec["flows"]]
    lines += [f"gen {t!r} {f}" for t, f in zip(spec["gen_time_s"], spec["gen_flow"], strict=True)]
    lines += [f"sample {t!r}" for t in spec["sample_time_s"]]
    if spec.get("events"):
        lines.append(f"events {spec['events']}")
    return "\n".join(lines) + "\n"


def _parse_output(text: str, n_samples: int) -> dict[str, Any]:
    out: dict[str, Any] = {"received_index": [], "delay_s": []}
    pos: list[tuple[float, float]] = []
    for line in text.splitlines():
        key, *vals = line.split()
        if key == "rx":
            out["received_index"].append(int(vals[0]))
            out["delay_s"].append(float(vals[1]))
        elif key == "pos":
            pos.append((float(vals[0]), float(vals[1])))
        else:
            out[key] = int(vals[0])
    out["positions_m"] = np.asarray(pos).reshape(n_samples, -1, 2).tolist()
    return out


def _time_attr(seconds: float) -> str:
    return f"{seconds * 1e9:.0f}ns"  # exact for the ms-scale constants of the RFC


def ns3_aodv_attributes(params: Any) -> dict[str, str]:
    """ns-3 ``aodv::RoutingProtocol`` attributes equal to ugvnet's ``AodvParams``.

    Every RFC 3561 §10 constant and derived value that ns-3 exposes is set explicitly, so
    that ns-3's own defaults (e.g. MY_ROUTE_TIMEOUT 11.2 s, BLACKLIST_TIMEOUT 5.6 s) do not
    apply where ugvnet's differ."""
    return {
        "HelloInterval": _time_attr(params.hello_interval_s),
        "AllowedHelloLoss": str(params.allowed_hello_loss),
        "ActiveRouteTimeout": _time_attr(params.active_route_timeout_s),
        "MyRouteTimeout": _time_attr(params.my_route_timeout_s),
        "DeletePeriod": _time_attr(params.delete_period_s),
        "BlackListTimeout": _time_attr(params.blacklist_timeout_s),
        "NodeTraversalTime": _time_attr(params.node_traversal_time_s),
        "NextHopWait": _time_attr(params.next_hop_wait_s),
        "NetDiameter": str(params.net_diameter),
        "NetTraversalTime": _time_attr(params.net_traversal_time_s),
        "PathDiscoveryTime": _time_attr(params.path_discovery_time_s),
        "TtlStart": str(params.ttl_start),
        "TtlIncrement": str(params.ttl_increment),
        "TtlThreshold": str(params.ttl_threshold),
        "TimeoutBuffer": str(params.timeout_buffer),
        # ns-3 counts the first RREQ at NetDiameter as one of its RreqRetries (it gives up
        # when RreqCnt == RreqRetries); ugvnet makes RREQ_RETRIES more after that first
        # one (§6.3, "try again ... up to a maximum of RREQ_RETRIES times"): one more
        # here makes both send the same RREQs with the same waits (2.8, 5.6, 11.2 s)
        "RreqRetries": str(params.rreq_retries + 1),
        "RreqRateLimit": str(params.rreq_ratelimit),
        "RerrRateLimit": str(params.rerr_ratelimit),
        "MaxQueueLen": str(params.buffer_packets),
        "MaxQueueTime": _time_attr(params.buffer_timeout_s),
        "GratuitousReply": "true" if params.gratuitous_rrep else "false",
        "DestinationOnly": "true" if params.destination_only else "false",
        "EnableHello": "false" if params.hello_mode == "off" else "true",
    }


# ----------------------------------------------------------------------------- ugvnet side
def ugvnet_config(
    args: argparse.Namespace,
    nodes: int,
    seed: int,
    replay: tuple[Path, list[tuple[int, int]]] | None = None,
) -> Any:
    """The scenario as a validated :class:`~ugvnet.netsim.config.SimulationConfig`.

    ``replay`` (a setdest trace and the flows of an earlier run) makes a replicate: the
    motion read from the trace and those flows, so that only the link layer's and
    routers' random draws come from ``seed``."""
    from ugvnet.netsim.config import config_from_dict

    link: dict[str, Any] = {"mac": args.mac}
    if args.collisions:
        link["collisions"] = True
    if args.jitter_step_s:
        link["jitter_step_s"] = args.jitter_step_s
    if args.propagation_delay == "on":
        link["dcf"] = {"propagation_delay": True}
    if args.preamble_window_s:
        link["phy"] = {"preamble_window_s": args.preamble_window_s}
    if args.ns3_access == "on":
        link["dcf"] = link.get("dcf", {}) | NS3_ACCESS
    if args.ns3_queue == "on":
        link["queue_frames"] = NS3_QUEUE["queue_frames"]
        link["dcf"] = link.get("dcf", {}) | {
            "queue_lifetime_s": NS3_QUEUE["queue_lifetime_s"],
            "queue_expiry_feedback": NS3_QUEUE["queue_expiry_feedback"],
        }
    mobility: dict[str, Any] = {"model": "rwp", "params": {"speed_mps": 45.0, "pause_s": 0.0}}
    traffic: dict[str, Any] = {
        "pairs": args.pairs,
        "rate_pps": CBR_RATE_PPS,
        "size_bytes": 512,
        "start_s": 1.0,
    }
    if replay is not None:
        trace, flows = replay
        mobility = {"model": "trace", "params": {"path": str(trace)}}
        traffic["flows"] = [{"src": a, "dst": b} for a, b in flows]
    return config_from_dict(
        {
            "nodes": nodes,
            "area": {"width_m": 2000.0, "height_m": 1500.0},
            "duration_s": args.duration,
            "seed": seed,
            "mobility": mobility,
            "channel": {"model": "unit-disk", "range_m": args.range},
            "link": link,
            "traffic": traffic,
            # ns-3's AODV has no "Hellos only on active routes" mode: every node sends them
            "protocol": {"name": "aodv", "params": {"hello_mode": "all", **args.aodv_param}},
            "outputs": {"record_paths": bool(args.fates)},
        }
    )


def run_ugvnet(args: argparse.Namespace, nodes: int, seed: int, workdir: Path) -> dict[str, Any]:
    """One ugvnet run; returns its metrics plus everything ns-3 needs to replay it."""
    from ugvnet.mobility.ns2_trace import write_setdest
    from ugvnet.netsim.simulation import simulate
    from ugvnet.netsim.traffic import generation_times
    from ugvnet.routing.aodv.params import AodvParams

    trace = workdir / f"n{nodes}-s{seed}.ns_movements"
    config = ugvnet_config(args, nodes, seed)
    cpu0 = time.process_time()
    result = simulate(config)
    cpu_s = time.process_time() - cpu0
    write_setdest(trace, result.mobility, config.duration_s)  # for ns-3; not in cpu_s
    gen_time: list[float] = []
    gen_flow: list[int] = []
    for f, _ in enumerate(result.flows):
        times = generation_times(
            config.traffic.start_s, config.traffic_stop_s, CBR_RATE_PPS
        ).tolist()
        gen_time += times
        gen_flow += [f] * len(times)
    sample_t = sorted(set(gen_time) | set(np.linspace(0.0, args.duration, MOTION_SAMPLES)))
    sample_t = [float(t) for t in sample_t if t < args.duration]
    positions = np.stack([result.topology.positions(t) for t in sample_t])
    params = AodvParams(**config.protocol.params)
    fates = ugvnet_fates(result) if args.fates else None
    return {
        "metrics": _ugvnet_metrics(result.metrics, cpu_s) | {"fates": fates},
        "spec": {
            "nodes": nodes,
            "seed": seed,
            "trace": str(trace),
            "range_m": args.range,
            "duration_s": args.duration,
            "flows": [list(f) for f in result.flows],
            "gen_time_s": gen_time,
            "gen_flow": gen_flow,
            "size_bytes": config.traffic.size_bytes,
            "port": config.traffic.port,
            "sample_time_s": sample_t,
            "aodv": ns3_aodv_attributes(params),
        },
        "positions_m": positions,
    }


def _ugvnet_metrics(m: dict[str, Any], cpu_s: float) -> dict[str, Any]:
    """The table's quantities from one run's metrics, messages counted as ns-3 counts them."""
    r = m["router"]
    return {
        "pdr": m["pdr"],
        "reachable_frac": m["reachable_frac"],
        "reachable_instant_frac": m["reachable_instant_frac"],
        "delay_ms_mean": m["delay_ms_mean"],
        "delay_ms_p50": m["delay_ms_p50"],
        "rreq": r.get("rreq_sent", 0) + r.get("rreq_forwarded", 0),
        # every RREP put on the air, as ns-3 counts them: gratuitous ones included
        "rrep": r.get("rrep_sent", 0)
        + r.get("rrep_forwarded", 0)
        + r.get("rrep_gratuitous_sent", 0),
        "rerr": r.get("rerr_sent", 0),
        "rrep_ack": r.get("rrep_ack_sent", 0),
        "hello": r.get("hello_sent", 0),
        # each hop's first transmission of a data packet (ns-3: handed to the device)
        "data_tx": m["data_transmissions"],
        "cpu_s": cpu_s,
        "sent": m["sent"],
        "received": m["received"],
    }


def replicate_seed(seed: int, k: int) -> int:
    """Seed of replicate ``k`` of a run (0: the run itself): ugvnet's seed, and ns-3's
    ``RngRun``, of the k-th replay of the same trace and flows."""
    return seed + REPLICATE_SEED_STRIDE * k


def run_ugvnet_replicate(args: argparse.Namespace, base: dict[str, Any], k: int) -> dict[str, Any]:
    """Replicate ``k`` of ``base`` (a :func:`run_ugvnet` result) on ugvnet: the same trace
    and flows, the other random draws from :func:`replicate_seed`."""
    from ugvnet.netsim.simulation import simulate

    spec = base["spec"]
    replay = (Path(spec["trace"]), [tuple(f) for f in spec["flows"]])
    config = ugvnet_config(args, spec["nodes"], replicate_seed(spec["seed"], k), replay)
    cpu0 = time.process_time()
    result = simulate(config)
    return _ugvnet_metrics(result.metrics, time.process_time() - cpu0)


# ----------------------------------------------------------------------------- fates
#: Fate of each generated data packet, the same categories on both sides (``--fates``).
FATES = ("delivered", "dropped_unsent", "dropped_after_tx", "lost_unrecorded")
#: ns-3 3.44's drop reason numbers in the event log (``Ipv4L3Protocol::DropReason``,
#: ``WifiMacDropReason``).
_NS3_IP_DROP = {1: "ip_ttl", 2: "ip_no_route", 5: "aodv_route_error"}
_NS3_MAC_DROP = {0: "mac_queue_full", 1: "mac_queue_lifetime", 2: "mac_retry_limit"}
#: A flow source is *stuck* (docs/ns3-validation.md, item 11) during a run of at least
#: STUCK_MIN_DROPS of its own data packets dropped by its own MAC, consecutive drops at
#: most STUCK_GAP_S apart.
STUCK_MIN_DROPS = 20
STUCK_GAP_S = 0.3


def stuck_periods(drops: list[tuple[float, float]]) -> list[tuple[float, float, int]]:
    """A source's stuck periods from its MAC drops of its own data, ``(drop time s,
    generation time s)`` each: runs of at least :data:`STUCK_MIN_DROPS` drops, each at most
    :data:`STUCK_GAP_S` after the previous one, as ``(first, last, count)`` with first and
    last the generation times (s) of the run's first and last dropped packet."""
    runs: list[list[float]] = []  # [last drop time, first gen, last gen, count]
    for t, gen in sorted(drops):
        if runs and t - runs[-1][0] <= STUCK_GAP_S:
            run = runs[-1]
            run[0], run[1], run[2], run[3] = t, min(run[1], gen), max(run[2], gen), run[3] + 1
        else:
            runs.append([t, gen, gen, 1])
    return [(a, b, int(n)) for _, a, b, n in runs if n >= STUCK_MIN_DROPS]


def stuck_summary(
    periods: list[tuple[float, float, int]], packets: list[tuple[float, bool]]
) -> dict[str, float]:
    """Time stuck and one source's packets (``(generation time s, delivered)`` each)
    inside and outside its stuck periods: a packet generated within ``[first, last]`` of a
    period was sent while stuck; a period lasts ``last - first`` plus one CBR interval
    (its packets times the interval)."""
    stuck_s = sum(b - a + 1.0 / CBR_RATE_PPS for a, b, _ in periods)
    inside = [any(a <= t <= b for a, b, _ in periods) for t, _ in packets]
    out = [d for (_, d), i in zip(packets, inside, strict=True) if not i]
    return {
        "stuck_s": stuck_s,
        "periods": len(periods),
        "sent": len(packets),
        "sent_stuck": sum(inside),
        "delivered_outside": sum(out),
        "sent_outside": len(out),
    }


def ugvnet_fates(result: Any) -> dict[str, Any]:
    """Per-packet fates of one ugvnet run (``outputs.record_paths`` on): ``dropped_unsent``
    is dropped before its source ever transmitted it; ``dropped_after_tx`` dropped after at
    least one transmission; ``lost_unrecorded`` neither delivered nor dropped (in a queue or
    buffer when the run ended). ``reasons`` counts the drops by place and
    :class:`~ugvnet.routing.base.DropReason`; ``stuck`` sums :func:`stuck_summary` over
    the flow sources (their ``link_break`` drops of their own data)."""
    fate: dict[str, int] = dict.fromkeys(FATES, 0)
    reasons: dict[str, int] = {}
    dropped = {uid: (node, reason) for _, node, uid, reason in result.drop_events}
    for uid, _flow, src, _dst, _t in result.generated:
        if uid in result.delivered_uids:
            fate["delivered"] += 1
        elif uid in dropped:
            node, reason = dropped[uid]
            # no hop is recorded for a packet nobody received; a source drops one with
            # link_break only after the MAC gave up on it (link_failure_scope =
            # "neighbour-list"), so it was transmitted
            sent = bool(result.paths.get(uid)) or (node == src and reason == "link_break")
            fate["dropped_after_tx" if sent else "dropped_unsent"] += 1
            key = f"{'source' if node == src else 'relay'}_{reason}"
            reasons[key] = reasons.get(key, 0) + 1
        else:
            fate["lost_unrecorded"] += 1
    r = result.metrics["router"]
    sources = {src for src, _ in result.flows}
    by_source = sum(x.stats.get("rreq_sent", 0) for x in result.routers if x.address in sources)
    # the source's own link_break drops are its MAC giving up (see sent above)
    gen_of = {uid: (src, t) for uid, _flow, src, _dst, t in result.generated}
    stuck = []
    for source in sources:
        drops = [
            (t, gen_of[uid][1])
            for t, node, uid, reason in result.drop_events
            if node == source and reason == "link_break" and gen_of[uid][0] == source
        ]
        own = [
            (t, uid in result.delivered_uids)
            for uid, _f, src, _d, t in result.generated
            if src == source
        ]
        stuck.append(stuck_summary(stuck_periods(drops), own))
    return fate | {
        "stuck": _sum_stuck(stuck),
        "reasons": reasons,
        "rrep_originated": r.get("rrep_sent", 0) + r.get("rrep_gratuitous_sent", 0),
        "rrep_forwarded": r.get("rrep_forwarded", 0),
        "rreq_originated_by_source": by_source,
        "rreq_originated_by_others": r.get("rreq_sent", 0) - by_source,
    }


def _sum_stuck(parts: list[dict[str, float]]) -> dict[str, float]:
    keys = ("stuck_s", "periods", "sent", "sent_stuck", "delivered_outside", "sent_outside")
    return {k: sum(p[k] for p in parts) for k in keys}


#: What made ns-3 originate an RREQ (:func:`ns3_rreq_causes`).
RREQ_CAUSES = ("data", "rrep", "rerr", "rrep_ack", "retry", "other")
_DEFERRED_KIND = {"D": "data", "P": "rrep", "E": "rerr", "K": "rrep_ack"}


def ns3_rreq_causes(lines: list[list[str]], sources: set[int]) -> dict[str, int]:
    """ns-3's RREQ originations (a node transmits an RREQ of its own with hop count 0;
    every ring and retry counts, as ugvnet's ``rreq_sent`` does) by what started them, from
    the event log. ``SendRequest`` schedules its broadcast 0..10 ms after it is called, so
    an origination within 10.5 ms after the same node handed a datagram for that
    destination to the loopback (``L``: ``RouteOutput`` had no valid route and
    ``DeferredRouteOutput`` queued it) was started by that datagram: data, an RREP, a RERR
    or an RREP-ACK. Otherwise one within 11.2 s (the longest wait, 2.8 s * 2^2) of the
    node's previous RREQ for the same destination is a later ring or retry of that
    discovery (``RouteRequestTimerExpire``); the rest is ``other`` (for example a
    ``SendRequest`` postponed by the RREQ rate limit). Keys: ``source_`` (a node in
    ``sources``) or ``other_``, then a :data:`RREQ_CAUSES` entry."""
    deferred: dict[tuple[int, int], tuple[float, str]] = {}
    last: dict[tuple[int, int], float] = {}
    counts = {f"{who}_{c}": 0 for who in ("source", "other") for c in RREQ_CAUSES}
    for f in lines:
        if f[0] == "L":
            via = int(f[f.index("via") + 1])
            deferred[int(f[2]), via] = (float(f[1]), _DEFERRED_KIND.get(f[3], "other"))
        elif f[0] == "T" and f[3] == "Q" and f[7] == "0" and int(f[4]) == int(f[2]):
            t, key = float(f[1]), (int(f[2]), int(f[5]))
            cause = "other"
            earlier = deferred.get(key)
            if earlier is not None and t - earlier[0] <= 0.0105:
                cause = earlier[1]
            elif key in last and t - last[key] <= 11.2 + 0.02:
                cause = "retry"
            last[key] = t
            counts[f"{'source' if key[0] in sources else 'other'}_{cause}"] += 1
    return counts


def ns3_fates(events: Path, spec: dict[str, Any], received: list[int]) -> dict[str, Any]:
    """The same fates from ns-3's event log (``events`` spec key): a packet is sent when
    its source handed it to the device; its drop reason is the last IPv4 or MAC drop
    recorded for it. Also the RREP transmissions by kind (originated by the destination or
    an intermediate node, gratuitous ones included, or forwarded), the MAC retry-limit
    drops by message kind, and the largest destination sequence number the flow sources'
    RREQs asked for their destination."""
    flows = spec["flows"]
    source = [flows[f][0] for f in spec["gen_flow"]]
    got = set(received)
    left: set[int] = set()
    last_drop: dict[int, str] = {}
    rrep = {"dest": 0, "inter": 0, "fwd": 0}
    retry_drops: dict[str, int] = {}
    asked_seq = 0
    flow_pairs = {tuple(f) for f in flows}
    lines = [line.split() for line in events.read_text().splitlines()]
    gen_time = spec["gen_time_s"]
    # each source's MAC drops of its own data: (drop time, generation time)
    own_mac_drops: dict[int, list[tuple[float, float]]] = {f[0]: [] for f in flows}
    for f in lines:
        kind, node = f[0], int(f[2])
        if kind == "M" and len(f) > 6 and f[4] == "D" and int(f[6]) == node:
            own_mac_drops[node].append((float(f[1]), gen_time[int(f[5])]))
        if kind == "T" and f[3] == "D" and source[int(f[4])] == node:
            left.add(int(f[4]))
        elif kind == "T" and f[3] == "P":
            rrep[f[8]] += 1
        elif kind == "T" and f[3] == "Q" and f[7] == "0" and (int(f[4]), int(f[5])) in flow_pairs:
            asked_seq = max(asked_seq, int(f[8]))
        elif kind == "X" and f[4] == "D":
            last_drop[int(f[5])] = _NS3_IP_DROP.get(int(f[3]), f"ip_{f[3]}")
        elif kind == "M" and len(f) > 4:
            reason = _NS3_MAC_DROP.get(int(f[3]), f"mac_{f[3]}")
            if f[4] == "D":
                last_drop[int(f[5])] = reason
            if reason == "mac_retry_limit":
                retry_drops[f[4]] = retry_drops.get(f[4], 0) + 1
    fate: dict[str, int] = dict.fromkeys(FATES, 0)
    reasons: dict[str, int] = {}
    for index in range(len(source)):
        if index in got:
            fate["delivered"] += 1
        elif index not in left:  # dropped from AODV's discovery buffer (no trace source)
            fate["dropped_unsent"] += 1
        elif index in last_drop:
            fate["dropped_after_tx"] += 1
            reasons[last_drop[index]] = reasons.get(last_drop[index], 0) + 1
        else:
            fate["lost_unrecorded"] += 1
    stuck = [
        stuck_summary(
            stuck_periods(drops),
            [(t, i in got) for i, t in enumerate(gen_time) if source[i] == node],
        )
        for node, drops in own_mac_drops.items()
    ]
    return fate | {
        "stuck": _sum_stuck(stuck),
        "reasons": reasons,
        "rrep_originated": rrep["dest"] + rrep["inter"],
        "rrep_by_intermediate": rrep["inter"],
        "rrep_forwarded": rrep["fwd"],
        "mac_retry_limit_drops": retry_drops,
        "max_dest_seq_asked": asked_seq,
        "rreq_causes": ns3_rreq_causes(lines, {f[0] for f in flows}),
    }


def run_ns3_events(
    spec: dict[str, Any], arp: str, cache: Path, out_dir: Path, library: Path
) -> dict[str, Any]:
    """One ns-3 replay with the event log written to ``out_dir`` (reused from there when
    the same replay was logged before), plus its fates (:func:`ns3_fates`) and, when the
    plain replay is cached, whether both agree."""
    key = _cache_key(dict(spec, arp=arp))
    name = f"n{spec['nodes']}-s{spec['seed']}-{arp}-{key[:8]}"
    events = (out_dir / f"{name}.events").resolve()
    cached = cache / f"{key}.json"
    spec = dict(spec, arp=arp, events=str(events))
    done = out_dir / f"{name}.json"
    if done.exists() and events.exists():  # logged before in this folder (same settings)
        result = json.loads(done.read_text())
    else:
        result = _replay(spec, name, done, out_dir, library)
    result["fates"] = ns3_fates(events, spec, result["received_index"])
    if cached.exists():  # the log must not change the run: compare with the plain replay
        plain = json.loads(cached.read_text())
        result["fates"]["same_as_cached"] = all(
            plain[k] == result[k] for k in ("received_index", *COUNTS, "rrep_ack", "data_tx")
        )
    return result


# ----------------------------------------------------------------------------- ns-3 driver
def run_ns3(
    spec: dict[str, Any], arp: str, cache: Path, workdir: Path, library: Path
) -> dict[str, Any]:
    """One ns-3 replay in a child process (cached by trace, flows and settings)."""
    spec = dict(spec, arp=arp)
    key = _cache_key(spec)
    cached = cache / f"{key}.json"
    cache.mkdir(parents=True, exist_ok=True)
    lock = cache / f"{key}.lock"
    while True:  # another invocation sharing the cache may be running this replay
        if cached.exists():
            return json.loads(cached.read_text())
        try:
            os.close(os.open(lock, os.O_CREAT | os.O_EXCL))
            break
        except FileExistsError:
            time.sleep(2.0)
    try:
        return _replay(spec, key, cached, workdir, library)
    finally:
        lock.unlink()


def _cache_key(spec: dict[str, Any]) -> str:
    """Cache key of a replay: the trace's bytes and every other setting."""
    trace_text = Path(spec["trace"]).read_bytes()
    key_data = json.dumps(
        {k: v for k, v in spec.items() if k != "trace"}
        | {"v": NS3_SIDE_VERSION, "arp": _ARP_CACHE_TAG[spec["arp"]]},
        sort_keys=True,
    ).encode()
    return hashlib.sha256(trace_text + key_data).hexdigest()[:24]


def _replay(
    spec: dict[str, Any], key: str, cached: Path, workdir: Path, library: Path
) -> dict[str, Any]:
    spec_path = workdir / f"spec-{key}.txt"
    out_path = workdir / f"out-{key}.txt"
    spec_path.write_text(_spec_text(spec))
    proc = subprocess.run(
        [sys.executable, __file__, "--ns3-worker", str(library), str(spec_path), str(out_path)],
        capture_output=True,
        text=True,
    )
    if proc.returncode != 0 or not out_path.exists():
        raise RuntimeError(
            f"ns-3 worker failed (exit {proc.returncode}) for N={spec['nodes']} "
            f"seed {spec['seed']} arp {spec['arp']}:\n{proc.stderr[-4000:]}"
        )
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    result.update(_parse_output(out_path.read_text(), len(spec["sample_time_s"])))
    cached.write_text(json.dumps(result))
    return result


def compare(ug: dict[str, Any], ns3: dict[str, Any]) -> dict[str, Any]:
    """ns-3's metrics on ugvnet's definitions, plus the motion check."""
    from ugvnet.netsim.metrics import reachability

    spec = ug["spec"]
    gen_t = np.asarray(spec["gen_time_s"])
    flows = spec["flows"]
    src = np.array([flows[f][0] for f in spec["gen_flow"]])
    dst = np.array([flows[f][1] for f in spec["gen_flow"]])
    sent = len(gen_t)
    received = len(ns3["received_index"])
    pos = np.asarray(ns3["positions_m"])
    err = float(np.abs(pos - ug["positions_m"]).max())
    index = {t: i for i, t in enumerate(spec["sample_time_s"])}
    bound = reachability(lambda t: pos[index[t]], gen_t, src, dst, spec["range_m"])
    return {
        "pdr": received / sent if sent else 0.0,
        "delay_ms_mean": float(np.mean(ns3["delay_s"]) * 1e3) if received else None,
        "delay_ms_p50": float(np.median(ns3["delay_s"]) * 1e3) if received else None,
        "rreq": ns3["rreq"],
        "rrep": ns3["rrep"],
        "rerr": ns3["rerr"],
        "rrep_ack": ns3["rrep_ack"],
        "hello": ns3["hello"],
        "data_tx": ns3["data_tx"],
        "cpu_s": ns3["cpu_s"],
        "reachable_frac_ns3_positions": float(bound.mean()) if sent else None,
        "max_position_error_m": err,
        "fates": ns3.get("fates"),
    }


# ----------------------------------------------------------------------------- table
COUNTS = ("rreq", "rrep", "rerr", "hello")
#: Every datagram a router hands to its link layer, counted alike on both sides (ns-3: at
#: ``Ipv4L3Protocol``'s Tx trace): the work that CPU per datagram divides by.
DATAGRAMS = ("rreq", "rrep", "rerr", "rrep_ack", "hello", "data_tx")


def _mean(values: list[float | None]) -> float | None:
    vals = [v for v in values if v is not None]
    return float(np.mean(vals)) if vals else None


#: Per-run quantities summarised over the runs by their median, not their mean: a run's
#: median packet delay is in seconds when its median packet waited for a route, and one
#: such run would carry a mean over twenty.
MEDIAN_OVER_RUNS = ("delay_ms_p50",)


def _over_runs(key: str, values: list[float | None]) -> float | None:
    """``key``'s values of several runs summarised (mean, or median for
    :data:`MEDIAN_OVER_RUNS`); None and NaN (no delivery) are left out."""
    vals = [v for v in values if v is not None and not np.isnan(v)]
    if key in MEDIAN_OVER_RUNS:
        return float(np.median(vals)) if vals else None
    return _mean(vals)


def summarize(runs: list[dict[str, Any]], arps: list[str]) -> list[dict[str, Any]]:
    """Per N: the mean over seeds of every reported quantity (the median for
    :data:`MEDIAN_OVER_RUNS`)."""
    rows = []
    for n in sorted({r["nodes"] for r in runs}):
        sel = [r for r in runs if r["nodes"] == n]
        row: dict[str, Any] = {"nodes": n, "seeds": [r["seed"] for r in sel]}
        for key in ("pdr", "reachable_frac", "reachable_instant_frac", *PER_RUN, *COUNTS):
            row[f"ugvnet_{key}"] = _over_runs(key, [r["ugvnet"][key] for r in sel])
        row["ugvnet_cpu_us_per_datagram"] = _cpu_per_datagram_us([r["ugvnet"] for r in sel])
        for arp in arps:
            for key in ("pdr", *PER_RUN, *COUNTS):
                row[f"ns3_{arp}_{key}"] = _over_runs(key, [r[f"ns3_{arp}"][key] for r in sel])
            row[f"ns3_{arp}_cpu_us_per_datagram"] = _cpu_per_datagram_us(
                [r[f"ns3_{arp}"] for r in sel]
            )
        first = arps[0]
        row["ns3_bound"] = _mean([r[f"ns3_{first}"]["reachable_frac_ns3_positions"] for r in sel])
        row["max_position_error_m"] = max(
            r[f"ns3_{a}"]["max_position_error_m"] for r in sel for a in arps
        )
        row["cpu_ratio"] = (
            row[f"ns3_{first}_cpu_s"] / row["ugvnet_cpu_s"] if row["ugvnet_cpu_s"] else None
        )
        mine, theirs = row["ugvnet_cpu_us_per_datagram"], row[f"ns3_{first}_cpu_us_per_datagram"]
        row["cpu_ratio_per_datagram"] = theirs / mine if mine and theirs is not None else None
        rows.append(row)
    return rows


#: Per-run quantities summarised over the seeds beside the PDR and the counts.
PER_RUN = ("delay_ms_mean", "delay_ms_p50", "cpu_s")


def _cpu_per_datagram_us(metrics: list[dict[str, Any]]) -> float | None:
    """CPU time per datagram handed to the link layer (us), over all the runs: their CPU
    seconds summed over their datagrams summed. The two simulators do different amounts
    of work on the same trace when their routers send different amounts of traffic; this
    is the cost of the same unit of work (None: no datagram, or an old cache without
    ``data_tx``)."""
    if any(key not in m for m in metrics for key in DATAGRAMS):
        return None
    datagrams = sum(m[key] for m in metrics for key in DATAGRAMS)
    return 1e6 * sum(m["cpu_s"] for m in metrics) / datagrams if datagrams else None


def _f(v: Any, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def _times(ratio: float | None) -> str:
    return "-" if ratio is None else f"{ratio:.1f}x"


def format_table(rows: list[dict[str, Any]], arps: list[str], mac: str) -> str:
    """The table as GitHub Markdown."""
    ref = arps[0]
    head = ["N", "seeds", "PDR ugvnet"] + [f"PDR ns-3 {a} ARP" for a in arps]
    head += ["instant bound (ugvnet / ns-3 pos.)", "journey bound", "delay ms ugvnet / ns-3"]
    head += ["median delay ms ugvnet / ns-3"]
    head += [f"{c.upper()} ugvnet / ns-3" for c in COUNTS]
    head += ["CPU s ugvnet / ns-3 Run()", "ratio", "CPU us per datagram ugvnet / ns-3"]
    head += ["ratio per datagram"]
    head += ["max pos. err m"]
    lines = [
        f"link layer `{mac}`; ns-3 columns after the slash: {ref} ARP",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for r in rows:
        cells = [str(r["nodes"]), str(len(r["seeds"])), _f(r["ugvnet_pdr"], ".3f")]
        cells += [_f(r[f"ns3_{a}_pdr"], ".3f") for a in arps]
        cells.append(
            f"{_f(r['ugvnet_reachable_instant_frac'], '.3f')} / {_f(r['ns3_bound'], '.3f')}"
        )
        cells.append(_f(r["ugvnet_reachable_frac"], ".3f"))
        cells.append(
            f"{_f(r['ugvnet_delay_ms_mean'], '.1f')} / {_f(r[f'ns3_{ref}_delay_ms_mean'], '.1f')}"
        )
        cells.append(
            f"{_f(r['ugvnet_delay_ms_p50'], '.1f')} / {_f(r[f'ns3_{ref}_delay_ms_p50'], '.1f')}"
        )
        cells += [
            f"{_f(r[f'ugvnet_{c}'], '.0f')} / {_f(r[f'ns3_{ref}_{c}'], '.0f')}" for c in COUNTS
        ]
        cells.append(f"{_f(r['ugvnet_cpu_s'], '.2f')} / {_f(r[f'ns3_{ref}_cpu_s'], '.1f')}")
        cells.append(_times(r["cpu_ratio"]))
        cells.append(
            f"{_f(r['ugvnet_cpu_us_per_datagram'], '.0f')}"
            f" / {_f(r[f'ns3_{ref}_cpu_us_per_datagram'], '.0f')}"
        )
        cells.append(_times(r["cpu_ratio_per_datagram"]))
        cells.append(_f(r["max_position_error_m"], ".1e"))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _mean_se(values: list[float]) -> tuple[float, float]:
    """Mean and its standard error (sample SD / sqrt(n); 0 for one value)."""
    a = np.asarray(values, dtype=float)
    se = float(a.std(ddof=1) / np.sqrt(a.size)) if a.size > 1 else 0.0
    return float(a.mean()), se


def _replicate_values(run: dict[str, Any], side: str, key: str) -> list[float]:
    """``key`` of every replicate of one run on one side (``ugvnet`` or ``ns3_<arp>``),
    replicate 0 first; None (a delay without deliveries) is left out."""
    values = [run[side][key]] + [rep[key] for rep in run.get(f"{side}_replicates", [])]
    return [v for v in values if v is not None]


def summarize_replicates(runs: list[dict[str, Any]], arp: str) -> list[dict[str, Any]]:
    """Per N, from runs with at least two replicates on both sides: each simulator against
    itself (replicate 1 minus replicate 0 of the same trace and flows) beside ugvnet against
    ns-3, as paired means over the seeds with standard errors; the spread of one
    simulator's PDR over the replicates of one trace; and the control counts of the
    replicate means. The gaps of single runs against themselves are the noise any
    single-run comparison carries."""
    side = f"ns3_{arp}"
    rows = []
    for n in sorted({r["nodes"] for r in runs}):
        sel = [r for r in runs if r["nodes"] == n]
        u = [_replicate_values(r, "ugvnet", "pdr") for r in sel]
        m = [_replicate_values(r, side, "pdr") for r in sel]
        row: dict[str, Any] = {"nodes": n, "seeds": len(sel), "replicates": min(map(len, u + m))}
        row["gap_single"] = _mean_se([a[0] - b[0] for a, b in zip(u, m, strict=True)])
        row["gap_means"] = _mean_se([np.mean(a) - np.mean(b) for a, b in zip(u, m, strict=True)])
        row["ns3_self"] = _mean_se([b[1] - b[0] for b in m])
        row["ugvnet_self"] = _mean_se([a[1] - a[0] for a in u])
        row["ns3_sd"] = float(np.sqrt(np.mean([np.var(b, ddof=1) for b in m])))
        row["ugvnet_sd"] = float(np.sqrt(np.mean([np.var(a, ddof=1) for a in u])))
        for key in ("delay_ms_mean", "delay_ms_p50", *COUNTS):
            mine = [np.mean(_replicate_values(r, "ugvnet", key) or [np.nan]) for r in sel]
            theirs = [np.mean(_replicate_values(r, side, key) or [np.nan]) for r in sel]
            first = [r[side][key] for r in sel]
            second = [r[f"{side}_replicates"][0][key] for r in sel]
            keep = [i for i, v in enumerate(first) if v is not None and second[i] is not None]
            row[key] = _ratio(_over_runs(key, mine), _over_runs(key, theirs))
            row[f"{key}_ns3_self"] = _ratio(
                _over_runs(key, [second[i] for i in keep]),
                _over_runs(key, [first[i] for i in keep]),
            )
        rows.append(row)
    return rows


def _ratio(mine: float | None, theirs: float | None) -> float:
    """``mine / theirs - 1`` (NaN where either is missing)."""
    return mine / theirs - 1 if mine is not None and theirs else float("nan")


def format_replicates(rows: list[dict[str, Any]]) -> str:
    """The replicate table as GitHub Markdown (:func:`summarize_replicates`)."""

    def gap(v: tuple[float, float]) -> str:
        return f"{v[0]:+.3f} ({v[1]:.3f})"

    head = ["N", "seeds", "replicates", "PDR gap ugvnet − ns-3, single runs (SE)"]
    head += ["ns-3 − ns-3 (SE)", "ugvnet − ugvnet (SE)", "gap of replicate means (SE)"]
    head += ["PDR SD over replicates ugvnet / ns-3", "delay", "median delay"]
    head += [f"{c.upper()}" for c in COUNTS]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [str(r["nodes"]), str(r["seeds"]), str(r["replicates"]), gap(r["gap_single"])]
        cells += [gap(r["ns3_self"]), gap(r["ugvnet_self"]), gap(r["gap_means"])]
        cells.append(f"{r['ugvnet_sd']:.3f} / {r['ns3_sd']:.3f}")
        cells += [
            f"{r[k]:+.0%} (ns-3 − ns-3 {r[f'{k}_ns3_self']:+.0%})"
            for k in ("delay_ms_mean", "delay_ms_p50", *COUNTS)
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def format_fates(runs: list[dict[str, Any]], arp: str) -> str:
    """Per run: the data packets' fates and the RREPs by kind, ugvnet / ns-3."""
    head = ["N", "seed", *(f.replace("_", " ") for f in FATES)]
    head += ["RREP originated", "RREP forwarded", "ns-3 max dest seq asked", "ns-3 log = cached"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in runs:
        u, n = r["ugvnet"]["fates"], r[f"ns3_{arp}"]["fates"]
        cells = [str(r["nodes"]), str(r["seed"])]
        cells += [f"{u[k]} / {n[k]}" for k in (*FATES, "rrep_originated", "rrep_forwarded")]
        cells += [str(n["max_dest_seq_asked"]), str(n.get("same_as_cached", "-"))]
        lines.append("| " + " | ".join(cells) + " |")
    head = ["N", "seed", "RREQs originated by the source", "by other nodes"]
    head += [f"others, ns-3: {c.replace('_', '-')}" for c in RREQ_CAUSES]
    lines += ["", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in runs:
        u, c = r["ugvnet"]["fates"], r[f"ns3_{arp}"]["fates"]["rreq_causes"]
        cells = [str(r["nodes"]), str(r["seed"])]
        for who, key in (("source", "source"), ("others", "other")):
            ns3 = sum(c[f"{key}_{k}"] for k in RREQ_CAUSES)
            cells.append(f"{u[f'rreq_originated_by_{who}']} / {ns3}")
        cells += [str(c[f"other_{k}"]) for k in RREQ_CAUSES]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def format_stuck(runs: list[dict[str, Any]], arp: str) -> str:
    """Per N: the flow sources' stuck periods (:func:`stuck_periods`), ugvnet / ns-3."""
    head = ["N", "seeds", "stuck s per run", "runs with one"]
    head += ["share of packets sent while stuck", "PDR", "PDR outside stuck periods"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for n in sorted({r["nodes"] for r in runs}):
        sel = [r for r in runs if r["nodes"] == n]
        cells = [str(n), str(len(sel))]
        per_side = []
        for side in ("ugvnet", f"ns3_{arp}"):
            st = [r[side]["fates"]["stuck"] for r in sel]
            tot = _sum_stuck(st)
            per_side.append(
                (
                    f"{tot['stuck_s'] / len(sel):.1f}",
                    str(sum(x["periods"] > 0 for x in st)),
                    f"{tot['sent_stuck'] / tot['sent']:.3f}" if tot["sent"] else "-",
                    f"{_mean([r[side]['pdr'] for r in sel]):.3f}",
                    f"{tot['delivered_outside'] / tot['sent_outside']:.3f}"
                    if tot["sent_outside"]
                    else "-",
                )
            )
        cells += [f"{u} / {m}" for u, m in zip(*per_side, strict=True)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


# ----------------------------------------------------------------------------- main
def _check_aodv_params(parser: argparse.ArgumentParser, fields: dict[str, Any]) -> None:
    """Exit with one line (status 2) when ``--aodv-param``/``--ns3-aodv`` give fields
    ``AodvParams`` rejects, before any simulator runs."""
    from ugvnet.config_io import build_model
    from ugvnet.errors import InputError
    from ugvnet.routing.aodv.params import AodvParams

    try:
        build_model(AodvParams, {"hello_mode": "all", **fields})
    except InputError as exc:
        parser.error(f"--aodv-param {exc}")


def _aodv_param(text: str) -> tuple[str, Any]:
    """``NAME=VALUE`` of ``--aodv-param``; VALUE is read as JSON when it parses, else kept
    as a string (``seq_on_break=unchanged``, ``ttl_start=1``, ``gratuitous_rrep=false``)."""
    name, sep, value = text.partition("=")
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    try:
        return name, json.loads(value)
    except json.JSONDecodeError:
        return name, value


def _int_list(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        if "-" in part:
            a, b = part.split("-", 1)
            out += list(range(int(a), int(b) + 1))
        elif part:
            out.append(int(part))
    return out


class Progress:
    """Progress on stderr: one line per step, and :class:`ugvnet.progress.Heartbeat` on the
    current step (rich in a terminal; otherwise a plain line at least every 10 s, so a log
    file shows the script is alive)."""

    def __init__(self) -> None:
        from ugvnet.progress import Heartbeat

        self.t0 = time.monotonic()
        self.state = "starting"
        self._heartbeat = Heartbeat("validate_ns3", lambda: self.state)
        self._heartbeat.__enter__()

    def say(self, text: str) -> None:
        self.state = text
        print(f"[{time.monotonic() - self.t0:7.1f} s] {text}", file=sys.stderr, flush=True)

    def close(self) -> None:
        self._heartbeat.__exit__(None, None, None)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--nodes", default="50,75,100,125", help="comma list of N")
    parser.add_argument("--seeds", default="1-5", help="e.g. 1-5 or 1,3")
    parser.add_argument("--mac", default="ideal", help="ugvnet link.mac (ideal, csma, dcf)")
    parser.add_argument("--collisions", action="store_true", help="ugvnet link.collisions")
    parser.add_argument("--arp", default="static", help="ns-3 ARP: static, default, helper")
    parser.add_argument("--duration", type=float, default=100.0, help="simulated s")
    parser.add_argument("--range", type=float, default=250.0, help="radio range, m")
    parser.add_argument("--pairs", type=int, default=1, help="CBR flows per run")
    parser.add_argument("--jobs", type=int, default=1, help="ns-3 child processes at once")
    parser.add_argument("--cache", default=".ns3-cache", help="ns-3 result cache folder")
    parser.add_argument("--json", default=None, help="write runs and table here")
    parser.add_argument(
        "--fates",
        default=None,
        metavar="DIR",
        help="replay ns-3 with a per-packet event log in DIR (kept there for reuse) and "
        "print the fate of every data packet on both sides",
    )
    parser.add_argument(
        "--aodv-param",
        action="append",
        type=_aodv_param,
        default=[],
        metavar="NAME=VALUE",
        help="ugvnet AodvParams field (repeatable), e.g. seq_on_break=unchanged; the ns-3 "
        "attributes follow the fields ns-3 has",
    )
    parser.add_argument(
        "--ns3-aodv",
        action="store_true",
        help="ugvnet AODV with every reproduced ns-3 3.44 departure from RFC 3561 "
        "(NS3_AODV_SWITCHES; --aodv-param overrides single fields)",
    )
    parser.add_argument(
        "--jitter-step-s",
        type=float,
        default=None,
        metavar="S",
        help="ugvnet link.jitter_step_s: broadcast jitter in whole steps of S seconds "
        f"(0: continuous; default 0, or {NS3_JITTER_STEP_S} with --ns3-aodv, as ns-3's AODV)",
    )
    parser.add_argument(
        "--propagation-delay",
        choices=("on", "off"),
        default=None,
        help="ugvnet link.dcf.propagation_delay (--mac dcf only; default off, or on with "
        "--ns3-aodv, as ns-3's ConstantSpeedPropagationDelayModel)",
    )
    parser.add_argument(
        "--preamble-window-s",
        type=float,
        default=None,
        metavar="S",
        help="ugvnet link.phy.preamble_window_s (--mac dcf only; default 0, or "
        f"{NS3_PREAMBLE_WINDOW_S} with --ns3-aodv, ns-3's PreambleDetectionDuration)",
    )
    parser.add_argument(
        "--ns3-queue",
        choices=("on", "off"),
        default=None,
        help="ugvnet with ns-3's Wi-Fi MAC queue: 499 + 1 frames, 0.5 s lifetime, expired "
        "unicasts reported as link failures (--mac dcf only; default off, or on with "
        "--ns3-aodv)",
    )
    parser.add_argument(
        "--ns3-access",
        choices=("on", "off"),
        default=None,
        help="ugvnet with ns-3's 802.11b channel access: ACKs at the DATA's 11 Mb/s, a "
        "frame that finds the medium idle sent DIFS after it arrives, without a backoff, and "
        "EIFS from an erroneous frame's end (--mac dcf only; default off, or on with "
        "--ns3-aodv)",
    )
    parser.add_argument(
        "--replicates",
        type=int,
        default=1,
        metavar="K",
        help="replay every trace and flow K times on each side, with other random draws "
        "(ugvnet's seed, ns-3's RngRun), and print each simulator against itself (1 .. 10)",
    )
    parser.add_argument("--ns3-worker", nargs=3, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.ns3_worker:
        _ns3_worker(*args.ns3_worker)
        return 0
    args.aodv_param = (dict(NS3_AODV_SWITCHES) if args.ns3_aodv else {}) | dict(args.aodv_param)
    _check_aodv_params(parser, args.aodv_param)
    if args.jitter_step_s is None:
        args.jitter_step_s = NS3_JITTER_STEP_S if args.ns3_aodv else 0.0
    if not 0 <= args.jitter_step_s <= 0.010:  # ugvnet's jitter_max_s, 10 ms
        parser.error(f"--jitter-step-s {args.jitter_step_s}: expected 0 .. 0.010 s")
    if args.propagation_delay is None:
        args.propagation_delay = "on" if args.ns3_aodv and args.mac == "dcf" else "off"
    elif args.propagation_delay == "on" and args.mac != "dcf":
        parser.error("--propagation-delay on needs --mac dcf (the other MACs have no option)")
    if args.preamble_window_s is None:
        args.preamble_window_s = (
            NS3_PREAMBLE_WINDOW_S if args.ns3_aodv and args.mac == "dcf" else 0.0
        )
    elif args.preamble_window_s and args.mac != "dcf":
        parser.error("--preamble-window-s needs --mac dcf (the other MACs have no option)")
    if args.ns3_queue is None:
        args.ns3_queue = "on" if args.ns3_aodv and args.mac == "dcf" else "off"
    elif args.ns3_queue == "on" and args.mac != "dcf":
        parser.error("--ns3-queue on needs --mac dcf (the other MACs have no queue lifetime)")
    if args.ns3_access is None:
        args.ns3_access = "on" if args.ns3_aodv and args.mac == "dcf" else "off"
    elif args.ns3_access == "on" and args.mac != "dcf":
        parser.error("--ns3-access on needs --mac dcf (the other MACs have no option)")
    if not 0 <= args.preamble_window_s <= 144e-6:  # PhyConfig's bound
        parser.error(f"--preamble-window-s {args.preamble_window_s}: expected 0 .. 144e-6 s")
    if not 1 <= args.replicates <= 10:
        parser.error(f"--replicates {args.replicates}: expected 1 .. 10")
    if args.replicates > 1 and args.fates:
        parser.error("--replicates with --fates: the event logs are of replicate 0 only")
    arps = [a for a in args.arp.split(",") if a]
    if not arps or any(a not in ARP_MODES for a in arps):
        parser.error(f"--arp takes a comma list of {', '.join(ARP_MODES)}")
    nodes, seeds = _int_list(args.nodes), _int_list(args.seeds)
    progress = Progress()
    cache = Path(args.cache)
    library = build_replay_library(cache, progress)
    runs: list[dict[str, Any]] = []
    fates_dir = Path(args.fates) if args.fates else None
    if fates_dir is not None:
        fates_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="validate_ns3-") as tmp:
        workdir = Path(tmp)
        ugv = {}
        for n in nodes:
            for s in seeds:
                progress.say(f"ugvnet N={n} seed {s} mac {args.mac}")
                ugv[n, s] = run_ugvnet(args, n, s, workdir)
                ugv[n, s]["replicates"] = []
                for k in range(1, args.replicates):
                    progress.say(f"ugvnet N={n} seed {s} replicate {k}")
                    ugv[n, s]["replicates"].append(run_ugvnet_replicate(args, ugv[n, s], k))
        reps = range(args.replicates)
        jobs = [(n, s, a, k) for k in reps for a in arps for n in nodes for s in seeds]
        done: dict[tuple[int, int, str, int], dict[str, Any]] = {}

        def one(job: tuple[int, int, str, int]) -> None:
            n, s, a, k = job
            what = f"ns-3 N={n} seed {s} {a} ARP" + (f" replicate {k}" if k else "")
            progress.say(f"{what} ({len(done)}/{len(jobs)} done)")
            spec = ugv[n, s]["spec"] | ({"replicate": k} if k else {})
            if fates_dir is None:
                done[job] = run_ns3(spec, a, cache, workdir, library)
            else:
                done[job] = run_ns3_events(spec, a, cache, fates_dir, library)

        with ThreadPoolExecutor(max(1, args.jobs)) as pool:
            list(pool.map(one, jobs))
        for n in nodes:
            for s in seeds:
                run = {"nodes": n, "seed": s, "ugvnet": ugv[n, s]["metrics"]}
                if args.replicates > 1:
                    run["ugvnet_replicates"] = ugv[n, s]["replicates"]
                for a in arps:
                    run[f"ns3_{a}"] = compare(ugv[n, s], done[n, s, a, 0])
                    if args.replicates > 1:
                        run[f"ns3_{a}_replicates"] = [
                            compare(ugv[n, s], done[n, s, a, k]) for k in reps[1:]
                        ]
                runs.append(run)
    progress.close()
    rows = summarize(runs, arps)
    label = args.mac + (" + collisions" if args.collisions else "")
    label += f", jitter_step_s={args.jitter_step_s}" if args.jitter_step_s else ""
    label += ", propagation_delay" if args.propagation_delay == "on" else ""
    label += f", preamble_window_s={args.preamble_window_s}" if args.preamble_window_s else ""
    label += ", ns-3 MAC queue" if args.ns3_queue == "on" else ""
    label += ", ns-3 channel access" if args.ns3_access == "on" else ""
    label += "".join(f", {k}={v}" for k, v in args.aodv_param.items())
    table = format_table(rows, arps, label)
    print(table)
    replicate_rows = summarize_replicates(runs, arps[0]) if args.replicates > 1 else []
    if replicate_rows:
        print()
        print(f"each simulator against itself, {args.replicates} replicates per trace:")
        print(format_replicates(replicate_rows))
    if fates_dir is not None:
        print()
        print(format_fates(runs, arps[0]))
        print()
        print(format_stuck(runs, arps[0]))
    if args.json:
        Path(args.json).write_text(
            json.dumps(
                {"args": vars(args), "rows": rows, "replicates": replicate_rows, "runs": runs},
                indent=1,
            )
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
