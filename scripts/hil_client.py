#!/usr/bin/env python3
"""A ROS 2-style consumer of the runtime's drive commands, in another language and another
zenoh implementation: subscribe to `cmd_vel` with the Python `eclipse-zenoh` package and decode
each sample as geometry_msgs/msg/Twist with rosbags' CDR, as a ROS 2 node behind
zenoh-bridge-ros2dds would. Also reads the runtime's JSON status.

    python3 scripts/hil_client.py --connect tcp/127.0.0.1:7449 --count 50

Exits non-zero unless `--count` commands arrive within `--timeout` seconds and every one
decodes as a 52-byte Twist within the configured limits.
"""
import argparse
import json
import math
import queue
import sys
import time

import zenoh
from rosbags.typesys import Stores, get_typestore

TWIST = "geometry_msgs/msg/Twist"
TWIST_CDR_BYTES = 52


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--connect", required=True, help="zenoh endpoint of the runtime (its [zenoh] listen)")
    ap.add_argument("--key", default="cmd_vel")
    ap.add_argument("--status-key", default="slamnav/status")
    ap.add_argument("--count", type=int, default=50)
    ap.add_argument("--timeout", type=float, default=60.0)
    ap.add_argument("--max-linear", type=float, default=0.06, help="m/s, the config's limits.max_linear_mps")
    ap.add_argument("--max-angular", type=float, default=0.1, help="rad/s, limits.max_angular_radps")
    args = ap.parse_args()

    store = get_typestore(Stores.ROS2_HUMBLE)
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("connect/endpoints", json.dumps([args.connect]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    commands: "queue.Queue[bytes]" = queue.Queue()
    statuses: "queue.Queue[bytes]" = queue.Queue()
    with zenoh.open(conf) as session:
        session.declare_subscriber(args.key, lambda s: commands.put(s.payload.to_bytes()))
        session.declare_subscriber(args.status_key, lambda s: statuses.put(s.payload.to_bytes()))
        deadline = time.monotonic() + args.timeout
        got, failures, moving = [], [], 0
        while len(got) < args.count:
            left = deadline - time.monotonic()
            if left <= 0:
                print(f"only {len(got)} of {args.count} commands within {args.timeout} s", file=sys.stderr)
                return 1
            try:
                data = commands.get(timeout=left)
            except queue.Empty:
                continue
            if len(data) != TWIST_CDR_BYTES:
                failures.append(f"{len(data)} bytes, a Twist is {TWIST_CDR_BYTES}")
                continue
            msg = store.deserialize_cdr(data, TWIST)
            v, w = msg.linear.x, msg.angular.z
            if not (math.isfinite(v) and math.isfinite(w)):
                failures.append(f"non-finite command ({v}, {w})")
            if not (0.0 <= v <= args.max_linear + 1e-9 and abs(w) <= args.max_angular + 1e-9):
                failures.append(f"command ({v}, {w}) outside the limits")
            if (msg.linear.y, msg.linear.z, msg.angular.x, msg.angular.y) != (0.0, 0.0, 0.0, 0.0):
                failures.append("a planar base gets only linear.x and angular.z")
            moving += int(v != 0.0 or w != 0.0)
            got.append((v, w))
        status_fields = set()
        while not statuses.empty():
            status_fields |= set(json.loads(statuses.get()).keys())
    missing = {"pose", "tracking", "command", "stop", "slam_ms"} - status_fields
    if not status_fields:
        failures.append("no status message")
    elif missing:
        failures.append(f"status lacks {sorted(missing)}")
    print(json.dumps({"commands": len(got), "moving": moving, "status_fields": sorted(status_fields), "failures": failures}))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
