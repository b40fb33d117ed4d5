#!/usr/bin/env python3
"""Decode the runtime's CAN frames with cantools and the DBC, and compare with what the runtime
meant to send: `slamnav-runtime can-frames | python3 scripts/check_can.py deploy/can/slamnav_drive.dbc`."""
import json
import sys

import cantools


def main() -> int:
    db = cantools.database.load_file(sys.argv[1])
    frames = json.load(sys.stdin)
    failures = 0
    for f in frames:
        msg = db.get_message_by_frame_id(f["id"])
        decoded = msg.decode(bytes(f["data"]), decode_choices=False)
        for name, want in f["expect"].items():
            got = decoded[name]
            if abs(float(got) - float(want)) > 1e-3 + 1e-9:
                print(f"0x{f['id']:03x} {name}: DBC decodes {got}, the runtime meant {want}")
                failures += 1
        # Checksum rule from the DBC comment: 0xFF - (sum(bytes 0..6) + id low byte) mod 256.
        data = f["data"]
        expected = 0xFF - ((sum(data[:7]) + (f["id"] & 0xFF)) % 256)
        if data[7] != expected:
            print(f"0x{f['id']:03x}: checksum {data[7]} != {expected}")
            failures += 1
    print(f"{len(frames)} frames checked against {sys.argv[1]}: {'OK' if failures == 0 else f'{failures} mismatches'}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
