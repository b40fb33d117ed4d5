"""One row per setting of the learner checks (docs/training.md, "The checks as one table").

Usage: python3 scripts/ablation_table.py RUN_DIR...   (e.g. docs/runs/learner-check/*)

Run folders named SETTING-sSEED are grouped by SETTING, in the order given. Each holds eval.json
(the snapshot chosen on validation, on the evaluation set, 100 episodes), train.csv (the
critic's loss), episodes.csv (every training episode, warm-up included, all of them stored in
replay) and progress.json (the relabelled decisions and the arrivals among them).
"""
import csv, json, os, re, statistics, sys
from collections import OrderedDict


def load(d):
    ev = json.load(open(os.path.join(d, "eval.json")))
    train = list(csv.DictReader(open(os.path.join(d, "train.csv"))))
    episodes = list(csv.DictReader(open(os.path.join(d, "episodes.csv"))))
    progress = json.load(open(os.path.join(d, "progress.json")))
    return {
        "success": ev["success_rate"],
        "collision": ev["collision_rate"],
        "timeout": ev["timeout_rate"],
        "loss": float(train[-1]["critic_loss"]) if train else float("nan"),
        "arrivals": sum(1 for e in episodes if e["outcome"] == "success"),
        "relabelled_arrivals": progress.get("relabelled_arrivals", 0),
    }


def spread(values, fmt, scale=1.0):
    values = [v * scale for v in values]
    mean = statistics.mean(values)
    if len(values) == 1:
        return fmt.format(mean)
    return f"{fmt.format(mean)} ({fmt.format(min(values))}–{fmt.format(max(values))})"


groups = OrderedDict()
for d in sys.argv[1:]:
    m = re.match(r"(.+)-s(\d+)$", os.path.basename(d.rstrip("/")))
    if m and os.path.exists(os.path.join(d, "eval.json")):
        groups.setdefault(m.group(1), []).append(load(d))

print("| setting | seeds | success, evaluation set (mean, range) | collision / timeout (mean) | critic loss at the end | arrivals in replay: episodes + relabelled (mean) |")
print("|---|---|---|---|---|---|")
for name, runs in groups.items():
    col = lambda k: [r[k] for r in runs]
    print(
        f"| {name} | {len(runs)} | {spread(col('success'), '{:.0f} %', 100)} "
        f"| {100 * statistics.mean(col('collision')):.0f} / {100 * statistics.mean(col('timeout')):.0f} % "
        f"| {spread(col('loss'), '{:.2f}')} "
        f"| {statistics.mean(col('arrivals')):.0f} + {statistics.mean(col('relabelled_arrivals')):.0f} |"
    )
