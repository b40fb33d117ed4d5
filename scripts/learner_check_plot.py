"""The learner check as a picture: validation success against control periods, one thin line
per seed and the mean thick, with each run's evaluation-set result (100 episodes, the chosen
snapshot) as a marker.

Usage: python3 scripts/learner_check_plot.py OUT.png RUN_DIR...   (needs matplotlib)
"""
import csv, json, os, re, sys
from collections import defaultdict
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt

out, dirs = sys.argv[1], sys.argv[2:]
runs = defaultdict(list)
for d in sorted(dirs):
    m = re.match(r"(.+)-s(\d+)$", os.path.basename(d.rstrip("/")))
    if not m or not os.path.exists(os.path.join(d, "eval.json")):
        continue
    rows = list(csv.DictReader(open(os.path.join(d, "eval.csv"))))
    steps = [int(r["step"]) / 1000 for r in rows]
    success = [100 * float(r["success_rate"]) for r in rows]
    ev = json.load(open(os.path.join(d, "eval.json")))
    runs[m.group(1)].append((steps, success, ev["training_steps"] / 1000, 100 * ev["success_rate"]))

colours = {"small": "tab:orange", "small-ln": "tab:blue", "paper": "tab:green"}
fig, ax = plt.subplots(figsize=(7, 4.2), dpi=120)
for name, rs in runs.items():
    c = colours.get(name, "tab:gray")
    for steps, success, ev_step, ev_success in rs:
        ax.plot(steps, success, color=c, alpha=0.35, lw=1)
        ax.scatter([ev_step], [ev_success], color=c, marker="D", s=28, zorder=3)
    n = min(len(r[0]) for r in rs)
    mean = [sum(r[1][i] for r in rs) / len(rs) for i in range(n)]
    ax.plot(rs[0][0][:n], mean, color=c, lw=2.5, label=f"{name}: validation, mean of {len(rs)} seeds")
ax.scatter([], [], color="k", marker="D", s=28, label="chosen snapshot on the evaluation set (100 episodes)")
ax.set_xlabel("control periods (thousands)")
ax.set_ylabel("success (%)")
ax.set_ylim(0, 100)
ax.set_title("Learner check: gallery, map-point state, true pose, naive reward")
ax.grid(alpha=0.3)
ax.legend(fontsize=8, loc="upper left")
fig.tight_layout()
fig.savefig(out)
print(out)
