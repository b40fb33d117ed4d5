#!/usr/bin/env python3
"""The before/after table of `bench/before_after.sh OUT_DIR` as Markdown.

Each figure is the median of a benchmark's samples (criterion's point estimate; the runtime's
and `bench-td3`'s own medians), per round;
the table gives both rounds of each build and the ratio of their means (after / before: below 1
is faster).

    python3 scripts/bench_table.py OUT_DIR
"""
import json
import re
import sys
from pathlib import Path

UNITS_MS = {"ns": 1e-6, "µs": 1e-3, "us": 1e-3, "ms": 1.0, "s": 1e3}
BENCHES = ["orb", "tracking", "encode", "policy", "render"]
TIME = re.compile(r"time:\s+\[\S+ \S+ (\S+) (\S+) \S+ \S+\]")


def criterion_medians(path):
    """{benchmark name: median ms} of one criterion output."""
    medians, name = {}, None
    for line in path.read_text().splitlines():
        m = TIME.search(line)
        if m and not line.startswith(" "):
            name = line.split("time:")[0].strip()
        if m and name:
            medians[name] = float(m.group(1)) * UNITS_MS[m.group(2)]
            name = None
        elif line and not line.startswith(("Benchmarking", " ", "Found", "Gnuplot", "change", "No change",
                                             "Performance", "Change")):
            name = line.strip()
    return medians


def fmt(ms):
    return f"{ms * 1e3:.1f} µs" if ms < 1.0 else f"{ms:.2f} ms"


def main():
    out = Path(sys.argv[1])
    rows = []
    for bench in BENCHES:
        if not (out / f"{bench}-before-1.txt").exists():
            continue
        runs = {(who, r): criterion_medians(out / f"{bench}-{who}-{r}.txt")
                for who in ("before", "after") for r in (1, 2)}
        for name in runs[("before", 1)]:
            vals = {k: v.get(name) for k, v in runs.items()}
            if None in vals.values():
                continue
            rows.append((name, [fmt(vals[k]) for k in sorted(vals, key=lambda k: (k[0] != "before", k[1]))],
                         (vals[("after", 1)] + vals[("after", 2)]) / (vals[("before", 1)] + vals[("before", 2)])))

    def loaded(kind, who, r):
        # The soak summary is one pretty-printed object; bench-env prints one JSON line last.
        text = (out / f"{kind}-{who}-{r}.json").read_text().strip()
        try:
            return json.loads(text)
        except json.JSONDecodeError:
            return json.loads(text.splitlines()[-1])

    for label, kind, get, show in [
        ("env steps/s (env1, 320×240, one thread)", "env", lambda d: d["steps_per_s"], lambda v: f"{v:.1f}/s"),
        ("TD3 update, presets' sizes (median of 200)", "td3", lambda d: d["median_ms"], fmt),
        ("soak: frame → command median (640×480)", "soak", lambda d: d["frame_to_command"]["median_ms"], fmt),
        ("soak: frame → command p99", "soak", lambda d: d["frame_to_command"]["p99_ms"], fmt),
        ("soak: SLAM median", "soak", lambda d: d["slam"]["median_ms"], fmt),
        ("soak: loop overhead median", "soak", lambda d: d["loop_overhead"]["median_ms"], fmt),
        ("soak: max RSS", "soak", lambda d: d["max_rss_mb"], lambda v: f"{v:.0f} MB"),
    ]:
        vals = {(w, r): get(loaded(kind, w, r)) for w in ("before", "after") for r in (1, 2)}
        ratio = (vals[("after", 1)] + vals[("after", 2)]) / (vals[("before", 1)] + vals[("before", 2)])
        rows.append((label, [show(vals[k]) for k in [("before", 1), ("before", 2), ("after", 1), ("after", 2)]],
                     ratio))
    print("| benchmark | before, round 1 | before, round 2 | after, round 1 | after, round 2 | after / before |")
    print("|---|---|---|---|---|---|")
    for name, cells, ratio in rows:
        print(f"| {name} | {' | '.join(cells)} | {ratio:.3f} |")


if __name__ == "__main__":
    main()
