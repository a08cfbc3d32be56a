#!/usr/bin/env python3
"""Independent fixture for tagnav's ROS 2 message layer (crates/tagnav-io/src/ros).

Writes, with the `rosbags` package (its own CDR serializer and its built-in ROS 2 Humble
types; apriltag_msgs registered from their .msg text):

  crates/tagnav-io/tests/data/rosbags_fixture.mcap   a ROS 2 bag (MCAP storage) with every
                                                     input type tagnav reads
  crates/tagnav-io/tests/data/rosbags_fixture.jsonl  one line per message: topic, type,
                                                     log_time_ns, direction ("in": in the
                                                     bag; "out": an output type, jsonl
                                                     only), cdr (hex) and the field values

The Rust test `crates/tagnav-io/tests/ros_fixture.rs` decodes each hex blob with tagnav's
structs, compares the fields and re-encodes to the same bytes. Deterministic: fixed values,
no clock, no randomness.

Regenerate (from the repository root):

    python3 -m venv /tmp/venv-ros && /tmp/venv-ros/bin/pip install rosbags==0.11.9 pillow numpy
    /tmp/venv-ros/bin/python tools/ros_fixture.py
"""

import dataclasses
import io
import json
import shutil
import tempfile
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "crates" / "tagnav-io" / "tests" / "data"

# christianrauch/apriltag_msgs 2.0.1, msg/*.msg (comments dropped).
APRILTAG_MSGS = {
    "apriltag_msgs/msg/Point": "float64 x\nfloat64 y\n",
    "apriltag_msgs/msg/AprilTagDetection": (
        "string family\nint32 id\nint32 hamming\nfloat32 goodness\nfloat32 decision_margin\n"
        "Point centre\nPoint[4] corners\nfloat64[9] homography\n"
    ),
    "apriltag_msgs/msg/AprilTagDetectionArray": (
        "std_msgs/Header header\nAprilTagDetection[] detections\n"
    ),
}

TS = get_typestore(Stores.ROS2_HUMBLE)
for name, text in APRILTAG_MSGS.items():
    TS.register(get_types_from_msg(text, name))
T = TS.types


def to_json(v):
    """Field values as JSON: messages as objects, arrays as lists, bytes as hex."""
    if isinstance(v, np.ndarray):
        if v.dtype == np.uint8:
            return {"hex": v.tobytes().hex()}
        return [to_json(x) for x in v.tolist()]
    if isinstance(v, (bytes, bytearray)):
        return {"hex": bytes(v).hex()}
    if isinstance(v, (list, tuple)):
        return [to_json(x) for x in v]
    if isinstance(v, (bool, int, str)) or v is None:
        return v
    if isinstance(v, (float, np.floating)):
        return float(v)
    if isinstance(v, np.integer):
        return int(v)
    if dataclasses.is_dataclass(v):
        # ROS 2 field names are lower case; upper-case names are constants (Marker.ARROW)
        return {f.name: to_json(getattr(v, f.name)) for f in dataclasses.fields(v)
                if f.name != "__msgtype__" and not f.name.isupper()}
    raise TypeError(f"cannot express {type(v)} as JSON")


def time(ns):
    return T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)


def header(ns, frame):
    return T["std_msgs/msg/Header"](stamp=time(ns), frame_id=frame)


def f64(values):
    return np.array(values, dtype=np.float64)


def f32(values):
    return np.array(values, dtype=np.float32)


def u8(values):
    return np.frombuffer(bytes(values), dtype=np.uint8).copy()


def vec3(x, y, z):
    return T["geometry_msgs/msg/Vector3"](x=x, y=y, z=z)


def point(x, y, z):
    return T["geometry_msgs/msg/Point"](x=x, y=y, z=z)


def quat(x, y, z, w):
    return T["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w)


def pose(x, y, z, q):
    return T["geometry_msgs/msg/Pose"](position=point(x, y, z), orientation=quat(*q))


def cov(scale):
    return f64([scale * (i + 1) if i % 7 == 0 else 0.001 * i for i in range(36)])


# A small test pattern, 8 wide and 6 high: distinct values in every channel.
W, H = 8, 6


def pattern(channels, seed):
    return [(seed + 37 * i + 11 * c) % 256 for i in range(W * H) for c in range(channels)]


def image(ns, encoding, channels_bytes, data_bytes, step, big=0):
    return T["sensor_msgs/msg/Image"](
        header=header(ns, "camera_optical"), height=H, width=W, encoding=encoding,
        is_bigendian=big, step=step, data=u8(data_bytes))


def raw_images(ns0):
    """(topic, msg) for every supported raw encoding, including a padded step."""
    out = []
    for k, (enc, ch) in enumerate([("mono8", 1), ("rgb8", 3), ("bgr8", 3), ("rgba8", 4),
                                   ("bgra8", 4)]):
        data = pattern(ch, 3 + k)
        out.append((f"/camera/{enc}", image(ns0 + k, enc, ch, data, W * ch)))
    # mono16 little- and big-endian
    vals = [(1000 * i + 7) % 65536 for i in range(W * H)]
    le = b"".join(v.to_bytes(2, "little") for v in vals)
    be = b"".join(v.to_bytes(2, "big") for v in vals)
    out.append(("/camera/mono16", image(ns0 + 10, "mono16", 2, le, 2 * W, big=0)))
    out.append(("/camera/mono16_be", image(ns0 + 11, "mono16", 2, be, 2 * W, big=1)))
    # yuv422 (UYVY) and yuyv (YUYV), 2 bytes per pixel
    uyvy, yuyv = [], []
    ys = pattern(1, 99)
    for i in range(0, W * H, 2):
        u, v = (i * 5) % 256, (200 + i) % 256
        uyvy += [u, ys[i], v, ys[i + 1]]
        yuyv += [ys[i], u, ys[i + 1], v]
    out.append(("/camera/yuv422", image(ns0 + 12, "yuv422", 2, uyvy, 2 * W)))
    out.append(("/camera/yuyv", image(ns0 + 13, "yuyv", 2, yuyv, 2 * W)))
    # mono8 with a padded row (step 12 for width 8)
    padded = []
    rows = pattern(1, 50)
    for r in range(H):
        padded += rows[r * W:(r + 1) * W] + [0xEE] * 4
    out.append(("/camera/mono8_padded", image(ns0 + 14, "mono8", 1, padded, 12)))
    return out


def expected_gray(msg):
    """tagnav's documented gray conversion of a raw Image, computed here independently."""
    enc, data, step = msg.encoding, bytes(msg.data), msg.step
    out = []
    for r in range(msg.height):
        row = data[r * step:(r + 1) * step]
        for c in range(msg.width):
            if enc == "mono8":
                out.append(row[c])
            elif enc == "mono16":
                hi = row[2 * c] if msg.is_bigendian else row[2 * c + 1]
                out.append(hi)
            elif enc in ("rgb8", "bgr8", "rgba8", "bgra8"):
                n = 3 if enc in ("rgb8", "bgr8") else 4
                px = row[n * c:n * c + 3]
                red, green, blue = (px[0], px[1], px[2]) if enc.startswith("rgb") else \
                    (px[2], px[1], px[0])
                out.append((77 * red + 150 * green + 29 * blue) >> 8)
            elif enc == "yuv422":
                out.append(row[2 * c + 1])
            elif enc == "yuyv":
                out.append(row[2 * c])
    return bytes(out).hex()


def compressed(ns, fmt, kind):
    from PIL import Image as PilImage  # noqa: PLC0415 (only needed here)
    gray = PilImage.frombytes("L", (W, H), bytes(pattern(1, 17)))
    buf = io.BytesIO()
    gray.save(buf, format=kind)
    return T["sensor_msgs/msg/CompressedImage"](header=header(ns, "camera_optical"),
                                                format=fmt, data=u8(buf.getvalue()))


def camera_info(ns):
    roi = T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0,
                                                 do_rectify=False)
    return T["sensor_msgs/msg/CameraInfo"](
        header=header(ns, "camera_optical"), height=480, width=640,
        distortion_model="plumb_bob", d=f64([0.1, -0.25, 0.001, -0.002, 0.05]),
        k=f64([615.0, 0.0, 319.5, 0.0, 616.0, 239.5, 0.0, 0.0, 1.0]),
        r=f64([1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]),
        p=f64([615.0, 0.0, 319.5, 0.0, 0.0, 616.0, 239.5, 0.0, 0.0, 0.0, 1.0, 0.0]),
        binning_x=0, binning_y=0, roi=roi)


def odometry(ns):
    twist = T["geometry_msgs/msg/Twist"](linear=vec3(0.3, 0.0, 0.0), angular=vec3(0, 0, 0.2))
    return T["nav_msgs/msg/Odometry"](
        header=header(ns, "odom"), child_frame_id="base_link",
        pose=T["geometry_msgs/msg/PoseWithCovariance"](
            pose=pose(1.0, 2.0, 0.0, (0.0, 0.0, 0.38268343236508984, 0.9238795325112867)),
            covariance=cov(0.01)),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=cov(0.02)))


def joint_state(ns):
    return T["sensor_msgs/msg/JointState"](
        header=header(ns, ""), name=["left_wheel_joint", "right_wheel_joint"],
        position=f64([12.5, -3.25]), velocity=f64([1.5, 1.25]), effort=f64([]))


def twist_stamped(ns):
    return T["geometry_msgs/msg/TwistStamped"](
        header=header(ns, "base_link"),
        twist=T["geometry_msgs/msg/Twist"](linear=vec3(0.25, 0.0, 0.0),
                                           angular=vec3(0.0, 0.0, -0.5)))


def transform(ns, parent, child, t, q):
    return T["geometry_msgs/msg/TransformStamped"](
        header=header(ns, parent), child_frame_id=child,
        transform=T["geometry_msgs/msg/Transform"](translation=vec3(*t), rotation=quat(*q)))


def tf(ns, static):
    if static:
        tfs = [transform(ns, "base_link", "camera_link", (0.1, 0.0, 0.2), (0, 0, 0, 1)),
               transform(ns, "camera_link", "camera_optical", (0, 0, 0), (-0.5, 0.5, -0.5, 0.5))]
    else:
        tfs = [transform(ns, "odom", "base_link", (1.0, 2.0, 0.0),
                         (0.0, 0.0, 0.38268343236508984, 0.9238795325112867))]
    return T["tf2_msgs/msg/TFMessage"](transforms=tfs)


def apriltag_point(x, y):
    return T["apriltag_msgs/msg/Point"](x=x, y=y)


def detections(ns):
    det = T["apriltag_msgs/msg/AprilTagDetection"](
        family="tag36h11", id=7, hamming=0, goodness=0.0, decision_margin=87.25,
        centre=apriltag_point(320.25, 240.75),
        corners=[apriltag_point(300.0, 260.0), apriltag_point(340.0, 261.0),
                 apriltag_point(341.0, 221.0), apriltag_point(301.0, 220.0)],
        homography=f64([20.0, 0.5, 320.25, -0.5, -20.0, 240.75, 0.001, 0.002, 1.0]))
    det2 = T["apriltag_msgs/msg/AprilTagDetection"](
        family="36h11", id=12, hamming=1, goodness=0.0, decision_margin=35.5,
        centre=apriltag_point(100.5, 50.5),
        corners=[apriltag_point(90.0, 60.0), apriltag_point(110.0, 60.0),
                 apriltag_point(110.0, 40.0), apriltag_point(90.0, 40.0)],
        homography=f64([10.0, 0.0, 100.5, 0.0, -10.0, 50.5, 0.0, 0.0, 1.0]))
    return T["apriltag_msgs/msg/AprilTagDetectionArray"](header=header(ns, "camera_optical"),
                                                         detections=[det, det2])


def pose_cov_stamped(ns):
    return T["geometry_msgs/msg/PoseWithCovarianceStamped"](
        header=header(ns, "map"),
        pose=T["geometry_msgs/msg/PoseWithCovariance"](
            pose=pose(3.5, -1.25, 0.0, (0.0, 0.0, -0.19509032201612825, 0.9807852804032304)),
            covariance=cov(0.05)))


def path(ns):
    poses = [T["geometry_msgs/msg/PoseStamped"](
        header=header(ns + i, "map"),
        pose=pose(0.5 * i, 0.25 * i, 0.0, (0.0, 0.0, 0.0, 1.0))) for i in range(3)]
    return T["nav_msgs/msg/Path"](header=header(ns, "map"), poses=poses)


def marker_array(ns):
    dur = T["builtin_interfaces/msg/Duration"](sec=0, nanosec=0)
    color = T["std_msgs/msg/ColorRGBA"](r=1.0, g=0.5, b=0.0, a=1.0)
    empty_img = T["sensor_msgs/msg/CompressedImage"](header=header(0, ""), format="",
                                                     data=u8([]))
    mesh = T["visualization_msgs/msg/MeshFile"](filename="", data=u8([]))
    cube = T["visualization_msgs/msg/Marker"](
        header=header(ns, "map"), ns="tags", id=7, type=1, action=0,
        pose=pose(2.0, 1.0, 0.5, (0.0, 0.0, 0.0, 1.0)), scale=vec3(0.16, 0.16, 0.01),
        color=color, lifetime=dur, frame_locked=False, points=[], colors=[],
        texture_resource="", texture=empty_img, uv_coordinates=[], text="", mesh_resource="",
        mesh_file=mesh, mesh_use_embedded_materials=False)
    line = T["visualization_msgs/msg/Marker"](
        header=header(ns, "map"), ns="path", id=0, type=4, action=0,
        pose=pose(0.0, 0.0, 0.0, (0.0, 0.0, 0.0, 1.0)), scale=vec3(0.02, 0.0, 0.0),
        color=color, lifetime=T["builtin_interfaces/msg/Duration"](sec=1, nanosec=500000000),
        frame_locked=True, points=[point(0, 0, 0), point(1, 0.5, 0)],
        colors=[color, T["std_msgs/msg/ColorRGBA"](r=0.0, g=0.0, b=1.0, a=0.5)],
        texture_resource="", texture=empty_img,
        uv_coordinates=[T["visualization_msgs/msg/UVCoordinate"](u=0.25, v=0.75)],
        text="robot", mesh_resource="", mesh_file=mesh, mesh_use_embedded_materials=False)
    return T["visualization_msgs/msg/MarkerArray"](markers=[cube, line])


def laser_scan(ns):
    return T["sensor_msgs/msg/LaserScan"](
        header=header(ns, "laser"), angle_min=-1.5, angle_max=1.5, angle_increment=0.75,
        time_increment=0.0, scan_time=0.1, range_min=0.05, range_max=8.0,
        ranges=f32([1.0, 2.5, 9.5, 0.75, 3.0]), intensities=f32([]))


def gray_image(ns):
    data = pattern(1, 23)
    return image(ns, "mono8", 1, data, W)


def main():
    t0 = 1_700_000_000_000_000_000
    inputs = raw_images(t0)
    inputs += [
        ("/camera/compressed_png", compressed(t0 + 20, "mono8; png compressed mono8", "PNG")),
        ("/camera/compressed_jpeg", compressed(t0 + 21, "jpeg", "JPEG")),
        ("/camera/camera_info", camera_info(t0 + 22)),
        ("/odom", odometry(t0 + 30)),
        ("/joint_states", joint_state(t0 + 31)),
        ("/cmd_vel_stamped", twist_stamped(t0 + 32)),
        ("/tf", tf(t0 + 33, static=False)),
        ("/tf_static", tf(t0, static=True)),
        ("/detections", detections(t0 + 40)),
    ]
    outputs = [
        ("/tagnav/pose", pose_cov_stamped(t0 + 50)),
        ("/tagnav/path", path(t0 + 51)),
        ("/tagnav/markers", marker_array(t0 + 52)),
        ("/scan", laser_scan(t0 + 53)),
        ("/tagnav/image", gray_image(t0 + 54)),
        ("/tagnav/image/compressed", compressed(t0 + 55, "png", "PNG")),
        ("/tagnav/camera_info", camera_info(t0 + 56)),
        ("/tagnav/tf", tf(t0 + 57, static=True)),
        ("/tagnav/detections", detections(t0 + 58)),
    ]
    lines = []
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "bag"
        with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
            conns = {}
            for k, (topic, msg) in enumerate(inputs):
                if topic not in conns:
                    conns[topic] = writer.add_connection(topic, msg.__msgtype__, typestore=TS)
                stamp = msg.header.stamp if hasattr(msg, "header") else \
                    msg.transforms[0].header.stamp
                log_ns = stamp.sec * 10**9 + stamp.nanosec + k
                cdr = bytes(TS.serialize_cdr(msg, msg.__msgtype__))
                writer.write(conns[topic], log_ns, cdr)
                lines.append(("in", topic, msg, log_ns, cdr))
        mcaps = list(bag.glob("*.mcap"))
        assert len(mcaps) == 1, mcaps
        OUT.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(mcaps[0], OUT / "rosbags_fixture.mcap")
    for k, (topic, msg) in enumerate(outputs):
        cdr = bytes(TS.serialize_cdr(msg, msg.__msgtype__))
        lines.append(("out", topic, msg, t0 + 100 + k, cdr))
    with open(OUT / "rosbags_fixture.jsonl", "w", encoding="utf-8") as f:
        for direction, topic, msg, log_ns, cdr in lines:
            # the decoded values as rosbags reads its own bytes back
            back = TS.deserialize_cdr(cdr, msg.__msgtype__)
            line = {"direction": direction, "topic": topic, "type": msg.__msgtype__,
                    "log_time_ns": log_ns, "cdr": cdr.hex(), "fields": to_json(back)}
            if msg.__msgtype__ == "sensor_msgs/msg/Image":
                line["expected_gray"] = expected_gray(back)
            elif msg.__msgtype__ == "sensor_msgs/msg/CompressedImage" and "png" in msg.format:
                line["expected_gray"] = bytes(pattern(1, 17)).hex()  # PNG is lossless
            f.write(json.dumps(line, sort_keys=True) + "\n")
    print(f"wrote {len(lines)} messages to {OUT}")


if __name__ == "__main__":
    main()
