"""The snapshot a run is evaluated with: the periodic validation evaluation (eval.csv) with the
highest success, the earlier on a tie, never the start. Prints its step.

Usage: python3 scripts/choose_snapshot.py RUN/eval.csv
"""
import csv
import sys

rows = [r for r in csv.DictReader(open(sys.argv[1])) if int(r["step"]) > 0]
if not rows:
    sys.exit(f"{sys.argv[1]}: no evaluation after the start")
best = max(rows, key=lambda r: (float(r["success_rate"]), -int(r["step"])))
print(best["step"])
