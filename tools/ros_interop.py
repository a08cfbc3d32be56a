#!/usr/bin/env python3
"""Plays a ROS 2 bag's camera, calibration, odometry and /tf_static through an independent
DDS (Eclipse Cyclone DDS, the `cyclonedds` package) in the ROS 2 wire format, and records
what a ROS 2 node (tagnav ros) publishes back on /tf and its pose topic.

The message types are written here as Cyclone IDL structs (ROS 2 Humble's fields, DDS type
names `pkg::msg::dds_::Type_`, topics `rt/<name>`); the bag's CDR payloads are decoded by
Cyclone's own deserializer, then published by Cyclone. Discovery is unicast on 127.0.0.1
(the loopback interface here has no multicast), and the run is bounded in time.

    ros_interop.py --bag run.mcap --out got.json [--domain 42] [--speed 1.0]

Output (JSON): {"published": {topic: count}, "poses": [[t, x, y, yaw, cov_xx, cov_yy,
cov_yawyaw]], "tf": [[t, parent, child, x, y, yaw]], "odom": [[t, x, y, yaw]] (the odometry
published), "matched": bool}
"""
import argparse
import json
import math
import os
import sys
import time

CYCLONE_LOOPBACK = """<CycloneDDS><Domain Id="any">
<General><Interfaces><NetworkInterface address="127.0.0.1"/></Interfaces>
<AllowMulticast>false</AllowMulticast></General>
<Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>40</MaxAutoParticipantIndex>
<Peers><Peer address="127.0.0.1"/></Peers></Discovery>
</Domain></CycloneDDS>"""


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bag", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--domain", type=int, default=42)
    ap.add_argument("--speed", type=float, default=1.0, help="playback speed (1 = real time)")
    ap.add_argument("--image-topic", default="/camera/image_raw")
    ap.add_argument("--camera-info-topic", default="/camera/camera_info")
    ap.add_argument("--odom-topic", default="/odom")
    ap.add_argument("--pose-topic", default="/tagnav/pose")
    ap.add_argument("--match-timeout", type=float, default=30.0)
    ap.add_argument("--linger", type=float, default=3.0, help="seconds to listen after the last message")
    ap.add_argument("--skip-camera-info", action="store_true", help="never publish the calibration (fault test)")
    args = ap.parse_args()
    os.environ["CYCLONEDDS_URI"] = CYCLONE_LOOPBACK

    from dataclasses import dataclass, field
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.topic import Topic
    from cyclonedds.pub import DataWriter
    from cyclonedds.sub import DataReader
    from cyclonedds.core import Qos, Policy
    from cyclonedds.util import duration
    from cyclonedds.idl import IdlStruct
    from cyclonedds.idl.types import int32, uint32, uint8, float64, sequence, array
    from mcap.reader import make_reader

    # ROS 2 Humble message definitions (ros2/common_interfaces, rcl_interfaces, geometry2)
    @dataclass
    class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
        sec: int32 = 0
        nanosec: uint32 = 0

    @dataclass
    class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
        stamp: Time = field(default_factory=Time)
        frame_id: str = ""

    @dataclass
    class Image(IdlStruct, typename="sensor_msgs::msg::dds_::Image_"):
        header: Header
        height: uint32
        width: uint32
        encoding: str
        is_bigendian: uint8
        step: uint32
        data: sequence[uint8]

    @dataclass
    class RegionOfInterest(IdlStruct, typename="sensor_msgs::msg::dds_::RegionOfInterest_"):
        x_offset: uint32
        y_offset: uint32
        height: uint32
        width: uint32
        do_rectify: bool

    @dataclass
    class CameraInfo(IdlStruct, typename="sensor_msgs::msg::dds_::CameraInfo_"):
        header: Header
        height: uint32
        width: uint32
        distortion_model: str
        d: sequence[float64]
        k: array[float64, 9]
        r: array[float64, 9]
        p: array[float64, 12]
        binning_x: uint32
        binning_y: uint32
        roi: RegionOfInterest

    @dataclass
    class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
        x: float64
        y: float64
        z: float64

    @dataclass
    class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
        x: float64
        y: float64
        z: float64
        w: float64

    @dataclass
    class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
        x: float64
        y: float64
        z: float64

    @dataclass
    class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
        position: Point
        orientation: Quaternion

    @dataclass
    class PoseWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovariance_"):
        pose: Pose
        covariance: array[float64, 36]

    @dataclass
    class PoseWithCovarianceStamped(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovarianceStamped_"):
        header: Header
        pose: PoseWithCovariance

    @dataclass
    class Twist(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
        linear: Vector3
        angular: Vector3

    @dataclass
    class TwistWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::TwistWithCovariance_"):
        twist: Twist
        covariance: array[float64, 36]

    @dataclass
    class Odometry(IdlStruct, typename="nav_msgs::msg::dds_::Odometry_"):
        header: Header
        child_frame_id: str
        pose: PoseWithCovariance
        twist: TwistWithCovariance

    @dataclass
    class Transform(IdlStruct, typename="geometry_msgs::msg::dds_::Transform_"):
        translation: Vector3
        rotation: Quaternion

    @dataclass
    class TransformStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TransformStamped_"):
        header: Header
        child_frame_id: str
        transform: Transform

    @dataclass
    class TFMessage(IdlStruct, typename="tf2_msgs::msg::dds_::TFMessage_"):
        transforms: sequence[TransformStamped]

    reliable = Policy.Reliability.Reliable(duration(seconds=1))
    sensor_qos = Qos(reliable, Policy.Durability.Volatile, Policy.History.KeepLast(50))
    latched = Qos(reliable, Policy.Durability.TransientLocal, Policy.History.KeepLast(1))
    dp = DomainParticipant(args.domain)

    def rt(name):
        return "rt" + name

    plays = {
        args.image_topic: (Image, sensor_qos),
        args.odom_topic: (Odometry, sensor_qos),
        "/tf_static": (TFMessage, latched),
    }
    if not args.skip_camera_info:
        plays[args.camera_info_topic] = (CameraInfo, sensor_qos)
    writers = {}
    for name, (ty, qos) in plays.items():
        writers[name] = DataWriter(dp, Topic(dp, rt(name), ty), qos=qos)
    pose_reader = DataReader(dp, Topic(dp, rt(args.pose_topic), PoseWithCovarianceStamped),
                             qos=Qos(reliable, Policy.History.KeepLast(1000)))
    tf_reader = DataReader(dp, Topic(dp, rt("/tf"), TFMessage),
                           qos=Qos(reliable, Policy.History.KeepLast(1000)))

    poses, tfs = [], []

    def yaw_of(q):
        return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))

    def stamp_of(h):
        return h.stamp.sec + h.stamp.nanosec * 1e-9

    def collect():
        for m in pose_reader.take(N=1000):
            if not isinstance(m, PoseWithCovarianceStamped):
                continue
            p, c = m.pose.pose, m.pose.covariance
            poses.append([stamp_of(m.header), p.position.x, p.position.y, yaw_of(p.orientation),
                          c[0], c[7], c[35]])
        for m in tf_reader.take(N=1000):
            if not isinstance(m, TFMessage):
                continue
            for t in m.transforms:
                tr = t.transform
                tfs.append([stamp_of(t.header), t.header.frame_id, t.child_frame_id,
                            tr.translation.x, tr.translation.y, yaw_of(tr.rotation)])

    # wait until the node reads the images and we read its pose
    deadline = time.monotonic() + args.match_timeout
    matched = False
    while time.monotonic() < deadline:
        if (writers[args.image_topic].get_matched_subscriptions()
                and writers[args.odom_topic].get_matched_subscriptions()
                and pose_reader.get_matched_publications()
                and tf_reader.get_matched_publications()):
            matched = True
            break
        time.sleep(0.05)
    if not matched:
        print("ros_interop: no ROS 2 node matched the topics within %.0f s" % args.match_timeout, file=sys.stderr)
    time.sleep(0.5)  # the node's other readers match in the same discovery round

    published = {name: 0 for name in plays}
    odom = []
    with open(args.bag, "rb") as f:
        reader = make_reader(f)
        t0_wall, t0_log = None, None
        for _schema, channel, message in reader.iter_messages(log_time_order=True):
            if channel.topic not in plays:
                continue
            ty, _ = plays[channel.topic]
            sample = ty.deserialize(message.data)
            log = message.log_time * 1e-9
            if t0_wall is None:
                t0_wall, t0_log = time.monotonic(), log
            wait = t0_wall + (log - t0_log) / args.speed - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            writers[channel.topic].write(sample)
            if channel.topic == args.odom_topic:
                p = sample.pose.pose
                odom.append([stamp_of(sample.header), p.position.x, p.position.y, yaw_of(p.orientation)])
            published[channel.topic] += 1
            collect()
    end = time.monotonic() + args.linger
    while time.monotonic() < end:
        collect()
        time.sleep(0.05)
    collect()
    with open(args.out, "w") as f:
        json.dump({"published": published, "poses": poses, "tf": tfs, "odom": odom, "matched": matched}, f)
    print("ros_interop: published %s; received %d poses, %d transforms" % (
        published, len(poses), len(tfs)), file=sys.stderr)
    return 0 if matched else 2


if __name__ == "__main__":
    sys.exit(main())
