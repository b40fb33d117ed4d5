#!/usr/bin/env python3
"""Decode the runtime's ROS 2 messages with rosbags' CDR implementation, as a ROS 2 node would:
`slamnav-runtime cdr-samples | python3 scripts/check_cdr.py`."""
import json
import sys

from rosbags.typesys import Stores, get_typestore


def main() -> int:
    store = get_typestore(Stores.ROS2_HUMBLE)
    failures = 0
    samples = json.load(sys.stdin)
    for s in samples:
        data = bytes(s["data"])
        msg = store.deserialize_cdr(data, s["type"])
        twist = msg.twist if hasattr(msg, "twist") else msg
        checks = {"linear_x": twist.linear.x, "angular_z": twist.angular.z}
        if hasattr(msg, "header"):
            checks.update(sec=msg.header.stamp.sec, nanosec=msg.header.stamp.nanosec, frame_id=msg.header.frame_id)
        for key, got in checks.items():
            if got != s[key]:
                print(f"{s['type']}: {key} decodes as {got!r}, the runtime sent {s[key]!r}")
                failures += 1
        again = store.serialize_cdr(msg, s["type"])
        if bytes(again) != data:
            print(f"{s['type']}: rosbags serialises {len(again)} bytes {bytes(again).hex()}, the runtime {len(data)} {data.hex()}")
            failures += 1
        print(f"{s['type']}: {len(data)} bytes")
    print("OK" if failures == 0 else f"{failures} mismatches")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
