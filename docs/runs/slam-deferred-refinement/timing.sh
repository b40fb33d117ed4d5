#!/usr/bin/env bash
# Tracking time against its baseline in the same run, alternating (single runs on a virtual
# machine differ by up to 30 %): the tracker as shipped, and without local mapping's refinement
# (configs/bench/no-local-mapping.toml). Run on idle cores, from the repository root:
#   docs/runs/slam-deferred-refinement/timing.sh 320 5 > docs/runs/slam-deferred-refinement/cli-timing-320.txt
# Columns: run, setting, world, width, tracking median, tracking mean, tracking p99,
# refinement median (per keyframe), refinement p99, work mean (per frame), work p99, keyframes (ms).
set -euo pipefail
w=${1:?width 320 or 640}; runs=${2:-5}; h=$((w * 3 / 4))
for run in $(seq 1 "$runs"); do
  for setting in default nolm; do
    extra=(); [[ $setting == nolm ]] && extra=(--tracker configs/bench/no-local-mapping.toml)
    target/release/slamnav-sim slam-check --world gallery,env2 --frames 900 --seeds 1 \
        --width "$w" --height "$h" "${extra[@]}" --json |
      python3 -c '
import json, sys
run, setting = sys.argv[1], sys.argv[2]
for r in json.load(sys.stdin)["tours"]:
    print(run, setting, r["world"], r["width"], *(round(r[k], 3) for k in (
        "median_ms", "mean_ms", "p99_ms", "refine_median_ms", "refine_p99_ms", "work_mean_ms", "work_p99_ms")), r["keyframes"])
' "$run" "$setting"
  done
done
