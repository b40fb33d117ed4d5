#!/usr/bin/env python3
"""A ROS 2 camera driver and rviz, played by another zenoh implementation: publish a recorded TUM
RGB-D sequence as sensor_msgs/Image (colour and depth) and sensor_msgs/CameraInfo, serialised by
rosbags, on rmw_zenoh or zenoh-bridge-ros2dds keys; then a goal on goal_pose; and check what the
runtime (configs/turtlebot4.toml) answers:

- before the goal it holds still (status stop "no-goal"); after it, cmd_vel carries motion;
- its nav_msgs/Odometry decodes with rosbags and follows the sequence's ground truth (ATE after a
  rigid alignment);
- odometry, pose and tf carry the stamp of the image they were computed from, to the nanosecond
  (the images are stamped with nanoseconds that seconds as f64 cannot hold);
- playing the base too, it publishes nav_msgs/Odometry `odom -> base_link` (the ground truth
  seen from an odometry frame 0.5 m and 0.3 rad away from the start): tf carries `map -> odom`
  (REP 105), and `map -> odom` chained with that odometry gives the runtime's own SLAM pose;
- a batch of malformed images (wrong encoding, truncated data) is counted by reason in its
  status, and tracking goes on;
- a goal far beyond the trained range, a truncated message, a NaN goal and one in another frame
  are refused and counted by reason (the status keeps the earlier goal, `goals_refused` 4, and
  one of each in `goals_refused_by`).

    python3 scripts/ros2_camera_client.py --dataset SEQ --connect tcp/127.0.0.1:7450 --key-style rmw-zenoh

The keys' type hashes come from rosbags, so a wrong hash in the runtime shows as silence. Exits
non-zero, naming the check, when one fails.
"""
import argparse
import json
import math
import queue
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import zenoh
from PIL import Image
from rosbags.typesys import Stores, get_typestore

STORE = get_typestore(Stores.ROS2_JAZZY)
T = STORE.types


def key(style: str, domain: int, topic: str, msgtype: str) -> str:
    topic = topic.strip("/")
    if style == "bridge":
        return topic
    pkg, _, name = msgtype.split("/")
    return f"{domain}/{topic}/{pkg}::msg::dds_::{name}_/{STORE.hash_rihs01(msgtype)}"


NS = 1_000_000_000


def stamp(t_ns: int):
    """A builtin_interfaces/Time from integer nanoseconds: exact, as a camera driver stamps."""
    return T["builtin_interfaces/msg/Time"](sec=t_ns // NS, nanosec=t_ns % NS)


def header(t_ns: int, frame: str):
    return T["std_msgs/msg/Header"](stamp=stamp(t_ns), frame_id=frame)


def image(t: int, frame: str, pixels: np.ndarray, encoding: str, bpp: int, data: bytes | None = None):
    h, w = pixels.shape[:2]
    raw = pixels.tobytes() if data is None else data
    return bytes(STORE.serialize_cdr(
        T["sensor_msgs/msg/Image"](
            header=header(t, frame), height=h, width=w, encoding=encoding, is_bigendian=0, step=w * bpp,
            data=np.frombuffer(raw, dtype=np.uint8),
        ),
        "sensor_msgs/msg/Image",
    ))


def camera_info(t: int, k: dict):
    fx, fy, cx, cy = k["fx"], k["fy"], k["cx"], k["cy"]
    roi = T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
    msg = T["sensor_msgs/msg/CameraInfo"](
        header=header(t, "camera_color_optical_frame"), height=k["height"], width=k["width"],
        distortion_model="plumb_bob", d=np.zeros(5), k=np.array([fx, 0, cx, 0, fy, cy, 0, 0, 1.0]),
        r=np.eye(3).flatten(), p=np.array([fx, 0, cx, 0, 0, fy, cy, 0, 0, 0, 1.0, 0]),
        binning_x=0, binning_y=0, roi=roi,
    )
    return bytes(STORE.serialize_cdr(msg, "sensor_msgs/msg/CameraInfo"))


def goal(t: int, x: float, y: float, frame: str = "map"):
    pose = T["geometry_msgs/msg/Pose"](
        position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
        orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
    )
    return bytes(STORE.serialize_cdr(T["geometry_msgs/msg/PoseStamped"](header=header(t, frame), pose=pose),
                                     "geometry_msgs/msg/PoseStamped"))


def odometry(t: int, pose):
    """The base's nav_msgs/Odometry, odom -> base_link, for a planar pose (x, y, yaw)."""
    x, y, yaw = pose
    p = T["geometry_msgs/msg/Pose"](
        position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
        orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)),
    )
    zero = T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
    msg = T["nav_msgs/msg/Odometry"](
        header=header(t, "odom"), child_frame_id="base_link",
        pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=p, covariance=np.zeros(36)),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](
            twist=T["geometry_msgs/msg/Twist"](linear=zero, angular=zero), covariance=np.zeros(36)),
    )
    return bytes(STORE.serialize_cdr(msg, "nav_msgs/msg/Odometry"))


def compose(a, b):
    """a ∘ b for planar transforms (x, y, yaw): x_from_y ∘ y_from_z = x_from_z."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], math.remainder(a[2] + b[2], math.tau))


def inverse(a):
    c, s = math.cos(a[2]), math.sin(a[2])
    return (-c * a[0] - s * a[1], s * a[0] - c * a[1], -a[2])


def yaw_of(q) -> float:
    """Heading (about z) of a planar pose's quaternion (x, y, z, w)."""
    x, y, z, w = q
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def base_yaw(q) -> float:
    """The base's heading from the camera's optical-frame quaternion: where its z axis points."""
    x, y, z, w = q
    return math.atan2(2 * (y * z - w * x), 2 * (x * z + w * y))


# The base's odometry frame, seen from the start pose: as if its odometry began elsewhere.
ODOM_OFFSET = (0.5, -0.2, 0.3)


def read_list(path: Path):
    rows = []
    for line in path.read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            rows.append(line.split())
    return rows


def rigid_ate(est: np.ndarray, ref: np.ndarray) -> float:
    """RMSE after the best rotation and translation (no scale) of est onto ref (Umeyama)."""
    mu_e, mu_r = est.mean(0), ref.mean(0)
    u, _, vt = np.linalg.svd((ref - mu_r).T @ (est - mu_e))
    d = np.ones(est.shape[1])
    d[-1] = np.sign(np.linalg.det(u @ vt))
    rot = u @ np.diag(d) @ vt
    aligned = (rot @ (est - mu_e).T).T + mu_r
    return float(np.sqrt(np.mean(np.sum((aligned - ref) ** 2, axis=1))))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dataset", required=True, type=Path)
    ap.add_argument("--connect", required=True, help="the runtime's zenoh listen endpoint")
    ap.add_argument("--key-style", choices=["rmw-zenoh", "bridge"], default="rmw-zenoh")
    ap.add_argument("--domain", type=int, default=0)
    ap.add_argument("--depth-encoding", choices=["16UC1", "32FC1"], default="16UC1")
    ap.add_argument("--colour-encoding", choices=["rgb8", "bgr8"], default="rgb8")
    ap.add_argument("--rate", type=float, default=10.0, help="frames per second published")
    ap.add_argument("--malformed", type=int, default=10, help="bad images of each kind in the batch")
    ap.add_argument("--max-ate", type=float, default=0.05, help="metres")
    args = ap.parse_args()

    cam = tomllib.loads((args.dataset / "camera.toml").read_text())
    k, factor = cam["intrinsics"], cam["depth_factor"]
    rgb = read_list(args.dataset / "rgb.txt")
    depth = read_list(args.dataset / "depth.txt")
    gt_rows = read_list(args.dataset / "groundtruth.txt")
    truth = {round(float(r[0]), 6): np.array([float(r[1]), float(r[2])]) for r in gt_rows}
    # The base in the world (the mount has no forward offset), and as its odometry reports it.
    base_world = {round(float(r[0]), 6): (float(r[1]), float(r[2]), base_yaw([float(v) for v in r[4:8]])) for r in gt_rows}
    base0 = inverse(base_world[round(float(rgb[0][0]), 6)])
    style, dom = args.key_style, args.domain
    k_colour = key(style, dom, "camera/color/image_raw", "sensor_msgs/msg/Image")
    k_depth = key(style, dom, "camera/depth/image_raw", "sensor_msgs/msg/Image")
    k_info = key(style, dom, "camera/color/camera_info", "sensor_msgs/msg/CameraInfo")
    k_goal = key(style, dom, "goal_pose", "geometry_msgs/msg/PoseStamped")
    k_odom = key(style, dom, "slamnav/odom", "nav_msgs/msg/Odometry")
    k_pose = key(style, dom, "slamnav/pose", "geometry_msgs/msg/PoseStamped")
    k_tf = key(style, dom, "tf", "tf2_msgs/msg/TFMessage")
    k_base_odom = key(style, dom, "odom", "nav_msgs/msg/Odometry")
    k_status = key(style, dom, "slamnav/status", "std_msgs/msg/String")
    k_cmd = key(style, dom, "cmd_vel", "geometry_msgs/msg/Twist")

    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("connect/endpoints", json.dumps([args.connect]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    odom: "queue.Queue[bytes]" = queue.Queue()
    poses: "queue.Queue[bytes]" = queue.Queue()
    tfs: "queue.Queue[bytes]" = queue.Queue()
    status: "queue.Queue[bytes]" = queue.Queue()
    cmds: "queue.Queue[bytes]" = queue.Queue()
    failures = []
    with zenoh.open(conf) as session:
        session.declare_subscriber(k_odom, lambda s: odom.put(s.payload.to_bytes()))
        session.declare_subscriber(k_pose, lambda s: poses.put(s.payload.to_bytes()))
        session.declare_subscriber(k_tf, lambda s: tfs.put(s.payload.to_bytes()))
        session.declare_subscriber(k_status, lambda s: status.put(s.payload.to_bytes()))
        session.declare_subscriber(k_cmd, lambda s: cmds.put(s.payload.to_bytes()))
        # Blocking, as a camera driver on a reliable QoS: a drop in the transport would pass
        # for a message the runtime failed to count.
        pubs = {n: session.declare_publisher(kk, congestion_control=zenoh.CongestionControl.BLOCK) for n, kk in
                [("colour", k_colour), ("depth", k_depth), ("info", k_info), ("goal", k_goal),
                 ("base_odom", k_base_odom)]}
        time.sleep(1.0)  # let the runtime's subscribers meet ours
        stamps = {}  # published stamp (ns) -> ground-truth time
        base_odom = {}  # published stamp (ns) -> the base's odom -> base_link
        statuses = []  # (phase, status dict)
        moving = {"before": 0, "between": 0, "after": 0}
        n = min(len(rgb), len(depth))
        goal_at, bad_at, far_at = n // 3, n // 2, (2 * n) // 3
        goal_xy = (3.5, -0.5)

        def drain(phase: str):
            while True:
                try:
                    s = json.loads(STORE.deserialize_cdr(status.get_nowait(), "std_msgs/msg/String").data)
                    statuses.append((phase, s))
                except queue.Empty:
                    break
            while True:
                try:
                    tw = STORE.deserialize_cdr(cmds.get_nowait(), "geometry_msgs/msg/Twist")
                    if abs(tw.linear.x) > 1e-9 or abs(tw.angular.z) > 1e-9:
                        moving[phase] += 1
                except queue.Empty:
                    break

        for i in range(n):
            t0 = time.monotonic()
            # Full nanoseconds: seconds as an f64 near 1.7e9 hold them only to about 240 ns.
            now = time.time_ns()
            col = np.asarray(Image.open(args.dataset / rgb[i][1]).convert("RGB"), dtype=np.uint8)
            if args.colour_encoding == "bgr8":
                col = np.ascontiguousarray(col[:, :, ::-1])
            dep = np.asarray(Image.open(args.dataset / depth[i][1]), dtype=np.uint16)
            if args.depth_encoding == "16UC1":
                dimg = image(now, "camera_color_optical_frame", np.round(dep * (1000.0 / factor)).astype("<u2"), "16UC1", 2)
            else:
                dimg = image(now, "camera_color_optical_frame", (dep / factor).astype("<f4"), "32FC1", 4)
            odom_from_base = compose(ODOM_OFFSET, compose(base0, base_world[round(float(rgb[i][0]), 6)]))
            base_odom[now] = odom_from_base
            pubs["base_odom"].put(odometry(now, odom_from_base))
            pubs["info"].put(camera_info(now, k))
            pubs["colour"].put(image(now, "camera_color_optical_frame", col, args.colour_encoding, 3))
            pubs["depth"].put(dimg)
            stamps[now] = round(float(rgb[i][0]), 6)
            # The goal takes a period or two to arrive: commands then belong to neither side.
            phase = "before" if i < goal_at else "after" if i > goal_at + 5 else "between"
            if i == goal_at:
                drain("before")
                pubs["goal"].put(goal(now, *goal_xy))
            if i == bad_at:
                shape = (k["height"], k["width"], 3)
                for j in range(args.malformed):
                    bad_t = now + 100_000 * (j + 1)
                    pubs["colour"].put(image(bad_t, "x", np.zeros(shape, np.uint8), "yuv422", 2))
                    pubs["depth"].put(image(bad_t, "x", np.zeros(shape[:2], np.uint16), "16UC1", 2, data=b"\0" * 100))
            if i == far_at:
                pubs["goal"].put(goal(now, 40.0, 0.0))
            if i == far_at + 3:
                pubs["goal"].put(b"\x00\x01\x00\x00 truncated")  # not a PoseStamped: refused and counted
            if i == far_at + 5:
                pubs["goal"].put(goal(now, float("nan"), 0.0))
            if i == far_at + 7:
                pubs["goal"].put(goal(now, 1.0, 0.0, frame="base_link"))  # no transforms here
            drain(phase)
            time.sleep(max(0.0, 1.0 / args.rate - (time.monotonic() - t0)))
        time.sleep(1.0)
        drain("after")

    def ns_of(t) -> int:
        return t.sec * NS + t.nanosec

    # Odometry against ground truth, matched by the exact stamp of the image it came from.
    est, ref, inexact = [], [], 0
    slam_at = {}  # stamp (ns) -> the runtime's SLAM pose (x, y, yaw)
    while not odom.empty():
        m = STORE.deserialize_cdr(odom.get(), "nav_msgs/msg/Odometry")
        p = m.pose.pose
        slam_at[ns_of(m.header.stamp)] = (p.position.x, p.position.y, yaw_of((p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w)))
        if m.header.frame_id != "map" or m.child_frame_id != "base_link":
            failures.append(f"odometry frames {m.header.frame_id} -> {m.child_frame_id}, expected map -> base_link")
            break
        gt_t = stamps.get(ns_of(m.header.stamp))
        if gt_t is None:
            inexact += 1
        elif gt_t in truth:
            est.append([m.pose.pose.position.x, m.pose.pose.position.y])
            ref.append(truth[gt_t])
    if inexact:
        failures.append(f"{inexact} odometry messages carry a stamp no image had (exact to the nanosecond)")
    tf_msgs = [STORE.deserialize_cdr(tfs.get(), "tf2_msgs/msg/TFMessage") for _ in range(tfs.qsize())]
    for name, msgs, stamps_of in [
        ("pose", [STORE.deserialize_cdr(poses.get(), "geometry_msgs/msg/PoseStamped") for _ in range(poses.qsize())],
         lambda m: [m.header.stamp]),
        ("tf", tf_msgs, lambda m: [t.header.stamp for t in m.transforms]),
    ]:
        got = [ns_of(t) for m in msgs for t in stamps_of(m)]
        off = [t for t in got if t not in stamps]
        print(f"{name}: {len(got)} stamps, {len(got) - len(off)} equal to an image's")
        if len(got) < n // 2 or off:
            failures.append(f"{name}: {len(got)} messages, {len(off)} with a stamp no image had (e.g. {off[:1]})")
    if len(est) < n // 2:
        failures.append(f"only {len(est)} odometry messages matched {n} published frames")
    else:
        ate = rigid_ate(np.array(est), np.array(ref))
        print(f"odometry: {len(est)} poses, ATE {100 * ate:.2f} cm against ground truth")
        if ate > args.max_ate:
            failures.append(f"odometry ATE {ate:.3f} m > {args.max_ate} m")

    # REP 105: map -> odom, which chained with the base's odometry at the stamp is SLAM's pose.
    chain_err, offsets = [], []
    for m in tf_msgs:
        for t in m.transforms:
            if (t.header.frame_id, t.child_frame_id) != ("map", "odom"):
                failures.append(f"tf {t.header.frame_id} -> {t.child_frame_id}, expected map -> odom (REP 105)")
                break
            ns = ns_of(t.header.stamp)
            r = t.transform.rotation
            map_from_odom = (t.transform.translation.x, t.transform.translation.y, yaw_of((r.x, r.y, r.z, r.w)))
            offsets.append(map_from_odom)
            if ns in slam_at and ns in base_odom:
                chained = compose(map_from_odom, base_odom[ns])
                slam = slam_at[ns]
                chain_err.append(max(abs(chained[0] - slam[0]), abs(chained[1] - slam[1]),
                                     abs(math.remainder(chained[2] - slam[2], math.tau))))
    if len(chain_err) < n // 2:
        failures.append(f"only {len(chain_err)} map -> odom transforms matched an odometry message and a base pose")
    else:
        spread = max(np.ptp(np.array(offsets), axis=0))
        print(f"tf map -> odom: {len(chain_err)} transforms, chain to SLAM's pose within {max(chain_err):.1e}, "
              f"map -> odom spread {100 * spread:.2f} cm/crad")
        if max(chain_err) > 1e-6:
            failures.append(f"map -> odom -> base_link is {max(chain_err):.3g} from SLAM's pose")
        if spread > 0.05:
            failures.append(f"map -> odom moves by {spread:.3f} while the base's odometry has no drift")

    before = [s for p, s in statuses if p == "before"]
    after = [s for p, s in statuses if p == "after"]
    if not before or not any(s["stop"] == "no-goal" for s in before):
        failures.append(f"no 'no-goal' stop before the goal ({len(before)} statuses)")
    if moving["before"]:
        failures.append(f"{moving['before']} moving commands before any goal")
    if not moving["after"]:
        failures.append("no moving cmd_vel after the goal")
    last = after[-1] if after else None
    if last is None:
        failures.append("no status after the goal")
    else:
        rej = last["frames_rejected"]
        print(f"status: tracking {last['tracking']}, goal {last['goal']}, rejected {rej}, {moving['after']} moving commands")
        if rej["encoding"] < args.malformed or rej["step"] < args.malformed:
            failures.append(f"malformed images not counted by reason: {rej}")
        if last["tracking"] != "ok":
            failures.append(f"tracking {last['tracking']} at the end")
        if last["goal"] is None or abs(last["goal"][0] - goal_xy[0]) > 1e-9 or abs(last["goal"][1] - goal_xy[1]) > 1e-9:
            failures.append(f"goal {last['goal']} at the end: expected {goal_xy} (the far goal refused)")
        want = {"malformed": 1, "not_finite": 1, "frame": 1, "distance": 1}
        if last["goals_refused"] != 4 or last["goals_refused_by"] != want:
            failures.append(f"goals refused {last['goals_refused']}, by reason {last['goals_refused_by']}: expected 4, {want}")
    for f in failures:
        print(f"FAIL: {f}", file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
