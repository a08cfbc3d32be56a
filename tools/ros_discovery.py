#!/usr/bin/env python3
"""Listens on a DDS domain with an independent DDS (Eclipse Cyclone DDS, the `cyclonedds`
package) for what `ros2 node list` reads: the `ros_discovery_info` announcements
(rmw_dds_common/msg/ParticipantEntitiesInfo, written here as a Cyclone IDL struct from the
ROS 2 message definitions, gids of 16 bytes as in Iron and later, or 24 as in Humble), and
the participants and endpoints DDS discovery itself reports (the builtin topics), so that
a test can check the gids name real entities. Unicast discovery on 127.0.0.1; bounded.

    ros_discovery.py --out got.json [--domain 42] [--seconds 6] [--gid-bytes 16]

Output (JSON): {"nodes": [{"gid", "namespace", "name", "readers", "writers"}],
"participants": [guid], "publications": [[guid, topic]], "subscriptions": [[guid, topic]]},
guids as 32 hex digits.
"""
import argparse
import json
import os
import time

CYCLONE_LOOPBACK = """<CycloneDDS><Domain Id="any">
<General><Interfaces><NetworkInterface address="127.0.0.1"/></Interfaces>
<AllowMulticast>false</AllowMulticast></General>
<Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>40</MaxAutoParticipantIndex>
<Peers><Peer address="127.0.0.1"/></Peers></Discovery>
</Domain></CycloneDDS>"""


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--domain", type=int, default=42)
    ap.add_argument("--seconds", type=float, default=6.0)
    ap.add_argument("--gid-bytes", type=int, default=16, choices=[16, 24])
    args = ap.parse_args()
    os.environ["CYCLONEDDS_URI"] = CYCLONE_LOOPBACK

    from dataclasses import dataclass
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.topic import Topic
    from cyclonedds.sub import DataReader
    from cyclonedds.core import Qos, Policy
    from cyclonedds.util import duration
    from cyclonedds.idl import IdlStruct
    from cyclonedds.idl.types import uint8, sequence, array, bounded_str
    from cyclonedds.builtin import (BuiltinDataReader, BuiltinTopicDcpsParticipant,
                                    BuiltinTopicDcpsPublication, BuiltinTopicDcpsSubscription)

    n = args.gid_bytes

    # rmw_dds_common/msg: Gid, NodeEntitiesInfo, ParticipantEntitiesInfo
    @dataclass
    class Gid(IdlStruct, typename="rmw_dds_common::msg::dds_::Gid_"):
        data: array[uint8, n]

    @dataclass
    class NodeEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::NodeEntitiesInfo_"):
        node_namespace: bounded_str[256]
        node_name: bounded_str[256]
        reader_gid_seq: sequence[Gid]
        writer_gid_seq: sequence[Gid]

    @dataclass
    class ParticipantEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_"):
        gid: Gid
        node_entities_info_seq: sequence[NodeEntitiesInfo]

    dp = DomainParticipant(args.domain)
    qos = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.TransientLocal,
              Policy.History.KeepLast(1))
    reader = DataReader(dp, Topic(dp, "ros_discovery_info", ParticipantEntitiesInfo), qos=qos)
    parts = BuiltinDataReader(dp, BuiltinTopicDcpsParticipant)
    pubs = BuiltinDataReader(dp, BuiltinTopicDcpsPublication)
    subs = BuiltinDataReader(dp, BuiltinTopicDcpsSubscription)

    def hexgid(g):
        return bytes(g.data[:16]).hex()

    nodes, participants, publications, subscriptions = {}, set(), set(), set()
    end = time.monotonic() + args.seconds
    while time.monotonic() < end:
        for m in reader.take(N=100):
            if not isinstance(m, ParticipantEntitiesInfo):
                continue
            for node in m.node_entities_info_seq:
                nodes[(hexgid(m.gid), node.node_namespace, node.node_name)] = {
                    "gid": hexgid(m.gid), "padding": [int(b) for b in m.gid.data[16:]],
                    "namespace": node.node_namespace, "name": node.node_name,
                    "readers": [hexgid(g) for g in node.reader_gid_seq],
                    "writers": [hexgid(g) for g in node.writer_gid_seq]}
        for p in parts.take(N=100):
            participants.add(p.key.hex)
        for e in pubs.take(N=200):
            publications.add((e.key.hex, e.topic_name))
        for e in subs.take(N=200):
            subscriptions.add((e.key.hex, e.topic_name))
        time.sleep(0.05)
    with open(args.out, "w") as f:
        json.dump({"nodes": list(nodes.values()), "participants": sorted(participants),
                   "publications": sorted(publications), "subscriptions": sorted(subscriptions)}, f)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
