#!/usr/bin/env python3
"""Checks that a folder is a valid TUM RGB-D sequence, reading it the way TUM tools do.

Uses evo's TUM trajectory reader for groundtruth.txt and Pillow for the images; associates
rgb.txt and depth.txt by nearest timestamp as the benchmark's associate.py does.

    python3 scripts/check_tum.py SEQ_DIR [--frames N]
"""
import argparse
import sys
from pathlib import Path

import numpy as np
from evo.tools import file_interface
from PIL import Image

DEPTH_FACTOR = 5000.0  # TUM: 5000 = 1 m
MAX_DT = 0.02  # s, the benchmark's default association tolerance


def read_list(path):
    entries = []
    for line in path.read_text().splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        stamp, name = line.split()[:2]
        entries.append((float(stamp), name))
    return entries


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("seq", type=Path)
    ap.add_argument("--frames", type=int, default=None, help="expected number of frames")
    args = ap.parse_args()
    seq = args.seq

    rgb = read_list(seq / "rgb.txt")
    depth = read_list(seq / "depth.txt")
    traj = file_interface.read_tum_trajectory_file(str(seq / "groundtruth.txt"))
    if args.frames is not None:
        assert len(rgb) == args.frames, f"{len(rgb)} rgb frames, expected {args.frames}"
    assert len(rgb) == len(depth) == traj.num_poses, (len(rgb), len(depth), traj.num_poses)

    stamps = np.array([t for t, _ in depth])
    assert np.all(np.diff(stamps) > 0), "timestamps must increase"
    for t, name in rgb:
        j = int(np.argmin(np.abs(stamps - t)))
        assert abs(stamps[j] - t) <= MAX_DT, f"no depth within {MAX_DT}s of rgb {t}"

    # Spot-check images: colour is 8-bit RGB, depth 16-bit with plausible metres.
    step = max(1, len(rgb) // 10)
    for i in range(0, len(rgb), step):
        im = Image.open(seq / rgb[i][1])
        assert im.mode == "RGB", im.mode
        d = np.asarray(Image.open(seq / depth[i][1]))
        assert d.dtype in (np.uint16, np.int32), d.dtype
        assert d.shape == (im.height, im.width), (d.shape, im.size)
        valid = d[d > 0] / DEPTH_FACTOR
        assert valid.size > 0.2 * d.size, "too little valid depth"
        assert valid.min() >= 0.45 and valid.max() <= 4.1, (valid.min(), valid.max())

    # Camera poses: unit quaternions, camera height constant (level camera on a ground robot).
    q = traj.orientations_quat_wxyz
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-5)
    z = traj.positions_xyz[:, 2]
    assert np.ptp(z) < 1e-6, "camera height should not change"
    length = traj.path_length
    print(f"OK: {len(rgb)} frames, {im.width}x{im.height}, path {length:.2f} m, "
          f"duration {traj.timestamps[-1] - traj.timestamps[0]:.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
