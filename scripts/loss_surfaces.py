"""What the camera faced when greedy-slam lost tracking: for each lost episode, the last tracked
true pose and the surface its optical axis meets first (walls and box sides of the world file,
seen from above; a box lower than the camera still counts, so read furniture hits with that in
mind), with the distance and how many of nine rays across the 58° field of view meet a surface
within the 4 m depth range. Used to choose where a world needs texture (docs/worlds.md, "What
was tried on env1").

Usage:
  slamnav-sim baseline --controller greedy-slam --world W --plots P --detail-out D.json
  python3 scripts/loss_surfaces.py WORLD.toml D.json
(`--plots` makes the detail file keep every episode's trajectory.)
"""
import json
import math
import sys
import tomllib
from collections import Counter

HFOV_RAD = math.radians(58.0)
DEPTH_MAX_M = 4.0
RAYS = 9


def segments(world):
    """(start, end, left-side surface, right-side surface) of every wall and box side."""
    out = []
    for w in world["walls"]:
        s = w["surface"]
        out.append((tuple(w["start"]), tuple(w["end"]), s, w.get("back_surface", s)))
    for b in world.get("boxes", []):
        if "rect" not in b:
            continue
        (cx, cy), (sx, sy) = b["rect"]["centre"], b["rect"]["size"]
        pts = [(cx - sx / 2, cy - sy / 2), (cx + sx / 2, cy - sy / 2), (cx + sx / 2, cy + sy / 2), (cx - sx / 2, cy + sy / 2)]
        name = f"{b.get('name', 'box')}:{b['surface']}"
        out.extend((pts[i], pts[(i + 1) % 4], name, name) for i in range(4))
    return out


def cast(segs, x, y, yaw):
    """Distance to and surface of the first segment a ray from (x, y) along yaw meets."""
    dx, dy = math.cos(yaw), math.sin(yaw)
    best = (math.inf, None)
    for a, b, left, right in segs:
        ex, ey = b[0] - a[0], b[1] - a[1]
        den = dx * ey - dy * ex
        if abs(den) < 1e-12:
            continue
        t = ((a[0] - x) * ey - (a[1] - y) * ex) / den
        u = ((a[0] - x) * dy - (a[1] - y) * dx) / den
        if t > 1e-6 and 0.0 <= u <= 1.0 and t < best[0]:
            side = ex * (y - a[1]) - ey * (x - a[0])
            best = (t, left if side > 0 else right)
    return best


def main():
    world = tomllib.load(open(sys.argv[1], "rb"))
    episodes = json.load(open(sys.argv[2]))
    segs = segments(world)
    hits = Counter()
    print("| episode | last tracked (x, y, yaw°) | path m | axis meets | at m | rays within 4 m |")
    print("|---|---|---|---|---|---|")
    for e in episodes:
        if e["outcome"] != "slam-lost":
            continue
        if not e.get("truth"):
            sys.exit("the detail file has no trajectories: run baseline with --plots")
        last = None
        for truth, est in zip(e["truth"], e["estimate"]):
            if est[0] is not None and not math.isnan(est[0]):
                last = truth
        if last is None:
            continue
        x, y, yaw = last
        rays = [cast(segs, x, y, yaw + HFOV_RAD * (k / (RAYS - 1) - 0.5)) for k in range(RAYS)]
        dist, surface = rays[RAYS // 2]
        near = sum(1 for d, _ in rays if d <= DEPTH_MAX_M)
        hits[surface] += 1
        print(f"| {e['index']} | ({x:.1f}, {y:.1f}, {math.degrees(yaw):.0f}) | {e['path_length_m']:.1f} | {surface} | {dist:.1f} | {near} / {RAYS} |")
    print()
    print("| surface on the axis | losses |")
    print("|---|---|")
    for surface, n in hits.most_common():
        print(f"| {surface} | {n} |")


if __name__ == "__main__":
    main()
