"""The learner check's table (docs/training.md, "Sizing the learner") from its run folders.

Usage: python3 scripts/learner_check_table.py RUN_DIR...   (e.g. docs/runs/learner-check/*)
Each run folder holds eval.csv (validation, 50 episodes at 15 k and 30 k periods) and eval.json
(the snapshot chosen on validation, on the evaluation set, 100 episodes).
"""
import csv, json, os, re, sys
from collections import defaultdict

groups = defaultdict(list)
for d in sorted(sys.argv[1:]):
    m = re.match(r"(.+)-s(\d+)$", os.path.basename(d.rstrip("/")))
    if not m:
        continue
    rows = [r for r in csv.DictReader(open(os.path.join(d, "eval.csv"))) if int(r["step"]) > 0]
    val = {int(r["step"]) // 1000: float(r["success_rate"]) for r in rows}
    ev = None
    p = os.path.join(d, "eval.json")
    if os.path.exists(p) and os.path.getsize(p) > 0:
        ev = json.load(open(p))
    progress = json.load(open(os.path.join(d, "progress.json")))
    groups[m.group(1)].append((int(m.group(2)), val, ev, progress))

print("| learner | seed | validation 15 k / 30 k | chosen | evaluation set, 100 episodes (95 % interval) | collision / timeout | wall (shared cores) |")
print("|---|---|---|---|---|---|---|")
for name, runs in groups.items():
    evs = []
    for seed, val, ev, progress in runs:
        v = " / ".join(f"{100 * val[k]:.0f} %" for k in sorted(val))
        if ev:
            lo, hi = ev["success_ci95"]
            e = f"{100 * ev['success_rate']:.0f} % ({100 * lo:.0f}–{100 * hi:.0f})"
            ct = f"{100 * ev['collision_rate']:.0f} / {100 * ev['timeout_rate']:.0f} %"
            chosen = f"{ev['training_steps'] // 1000} k"
            evs.append(ev["success_rate"])
        else:
            e, ct, chosen = "—", "—", "—"
        print(f"| {name} | {seed} | {v} | {chosen} | {e} | {ct} | {progress['wall_s'] / 60:.0f} min |")
    if evs:
        mean = sum(evs) / len(evs)
        print(f"| **{name}** | mean of {len(evs)} | | | **{100 * mean:.0f} %** (range {100 * min(evs):.0f}–{100 * max(evs):.0f}) | | |")
