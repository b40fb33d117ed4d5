#!/usr/bin/env python3
"""Decode the runtime's ROS 2 messages with rosbags' CDR implementation, as a ROS 2 node would,
check the fields against what the runtime meant, and that rosbags writes the same bytes back:
`slamnav-runtime cdr-samples | python3 scripts/check_cdr.py`."""
import json
import sys

from rosbags.typesys import Stores, get_typestore


def field(msg, path: str):
    """A dotted path into a message: attributes, and indices into sequences and arrays."""
    for part in path.split("."):
        msg = msg[int(part)] if part.isdigit() else getattr(msg, part)
    return msg.item() if hasattr(msg, "item") else msg


def main() -> int:
    store = get_typestore(Stores.ROS2_JAZZY)
    failures = 0
    samples = json.load(sys.stdin)
    for s in samples:
        data = bytes(s["data"])
        msg = store.deserialize_cdr(data, s["type"])
        for path, want in s["fields"].items():
            got = field(msg, path)
            ok = abs(got - want) < 1e-12 if isinstance(want, float) else got == want
            if not ok:
                print(f"{s['type']}: {path} decodes as {got!r}, the runtime sent {want!r}")
                failures += 1
        again = store.serialize_cdr(msg, s["type"])
        if bytes(again) != data:
            print(f"{s['type']}: rosbags serialises {len(again)} bytes {bytes(again).hex()}, the runtime {len(data)} {data.hex()}")
            failures += 1
        print(f"{s['type']}: {len(data)} bytes, {len(s['fields'])} fields as sent")
    print("OK" if failures == 0 else f"{failures} mismatches")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
