#!/usr/bin/env python3
"""SLAM against the truth on the worlds' tours: one markdown row per world and image size.

Runs `slamnav-sim slam-check` (every Ok pose compared with the simulator's truth) for each
image size over several depth-noise seeds, and prints per world and size: aligned ATE (mean
over seeds), the worst Ok error (over seeds), the share of Ok frames more than 10 cm off,
lost frames, relocalisations (wrong ones > 15 cm in brackets), keyframes and map points at the
end (means), and tracking time per frame (median of the seeds' medians, worst p99).

    scripts/slam_table.py --bin target/release/slamnav-sim --frames 900 --seeds 1,2,3 \
        --worlds gallery,env1,env2,env3,configs/worlds/checks/home-textured.toml
    scripts/slam_table.py ... --tracker "configs/bench/tracker-unrefined-{w}.toml" --label before
"""
import argparse
import json
import statistics
import subprocess
import sys


def run(args, width, height):
    cmd = [args.bin, "slam-check", "--world", args.worlds, "--frames", str(args.frames),
           "--seeds", args.seeds, "--width", str(width), "--height", str(height), "--json"]
    if args.tracker:
        cmd += ["--tracker", args.tracker.replace("{w}", str(width))]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])["tours"]


def cm(x):
    return "–" if x is None else f"{100 * x:.1f}"


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--bin", required=True, help="the slamnav-sim executable")
    p.add_argument("--worlds", default="gallery,env1,env2,env3")
    p.add_argument("--frames", type=int, default=900)
    p.add_argument("--seeds", default="1,2,3")
    p.add_argument("--sizes", default="320x240,640x480")
    p.add_argument("--tracker", help="tracker settings over the defaults (slam-check --tracker)")
    p.add_argument("--label", default="", help="a first column naming these settings")
    p.add_argument("--json-out", help="also write every tour's report here")
    args = p.parse_args()

    tours = []
    for size in args.sizes.split(","):
        w, h = (int(v) for v in size.split("x"))
        tours += run(args, w, h)
    if args.json_out:
        with open(args.json_out, "w") as f:
            json.dump(tours, f, indent=1)

    head = ("| | world | size | ATE (cm) | worst Ok error (cm) | Ok > 10 cm | lost frames | relocs (wrong) "
            "| keyframes | map points | ms/frame median | p99 |")
    print(head)
    print("|" + "---|" * (head.count("|") - 1))
    groups = {}
    for t in tours:
        groups.setdefault((t["world"], t["width"], t["height"]), []).append(t)
    for (world, w, h), ts in groups.items():
        ates = [t["ate_aligned_m"] for t in ts if t["ate_aligned_m"] is not None]
        worst = [t["worst_ok_error_m"] for t in ts if t["worst_ok_error_m"] is not None]
        ok_frames = sum(t["ok_frames"] for t in ts)
        over10 = sum(t["ok_over_10cm"] * t["ok_frames"] for t in ts) / ok_frames if ok_frames else 0.0
        row = [
            args.label, world.rsplit("/", 1)[-1].removesuffix(".toml"), f"{w}×{h}",
            cm(statistics.mean(ates)) if ates else "–",
            cm(max(worst)) if worst else "–",
            f"{100 * over10:.0f} %",
            f"{sum(t['lost_frames'] for t in ts)} / {sum(t['frames'] for t in ts)}",
            f"{sum(t['relocalisations'] for t in ts)} ({sum(t['wrong_relocalisations'] for t in ts)})",
            f"{statistics.mean(t['keyframes'] for t in ts):.0f}",
            f"{statistics.mean(t['map_points'] for t in ts):.0f}",
            f"{statistics.median(t['median_ms'] for t in ts):.1f}",
            f"{max(t['p99_ms'] for t in ts):.1f}",
        ]
        print("| " + " | ".join(row) + " |")
    worst_all = max((t["worst_ok_error_m"] or 0.0) for t in tours)
    wrong = sum(t["wrong_relocalisations"] for t in tours)
    print(f"\nworst Ok error over every tour: {cm(worst_all)} cm; wrong relocalisations: {wrong}", file=sys.stderr)


if __name__ == "__main__":
    main()
