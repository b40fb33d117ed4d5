#!/usr/bin/env bash
# The final runs' evaluation (docs/training.md, "The final runs"): for each trained run folder,
# choose the snapshot on the validation set (the periodic evaluations in eval.csv: the highest
# success, the earlier on a tie; never the start), export it, evaluate it on the world's
# evaluation set (100 episodes, the pose source of the policy's method), and copy the records
# (config, CSVs, progress.json, eval.json, the chosen step) to docs/runs/final/<run name>.
#
#   scripts/final_runs.sh RUN_DIR...          e.g. scripts/final_runs.sh runs/final/ours-24-s0
#
# BIN_DIR=dir uses the slamnav-sim and slamnav-policy-export there instead of building them;
# THREADS=n evaluation threads (default 1, so that two evaluations share a 2-core machine).
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -ge 1 ] || { sed -n 2,11p "$0" >&2; exit 2; }
if [ -n "${BIN_DIR:-}" ]; then
  bin=$BIN_DIR
else
  cargo build --release -q -p slamnav-sim -p slamnav-policy-export
  bin=${CARGO_TARGET_DIR:-target}/release
fi
for run in "$@"; do
  name=$(basename "$run")
  world=$(sed -n 's/^world *= *"\(.*\)"/\1/p' "$run/config.toml")
  step=$(python3 scripts/choose_snapshot.py "$run/eval.csv")
  snapshot=$(printf '%s/checkpoints/step-%09d' "$run" "$step")
  [ -d "$snapshot" ] || { echo "no checkpoint at the chosen step $step: $snapshot" >&2; exit 1; }
  "$bin/slamnav-policy-export" export --checkpoint "$snapshot" --out "$run/chosen.policy"
  "$bin/slamnav-sim" eval --policy "$run/chosen.policy" --world "$world" --episodes 100 \
      --threads "${THREADS:-1}" --json > "$run/eval.json"
  echo "$step" > "$run/chosen-step.txt"
  record=docs/runs/final/$name
  mkdir -p "$record"
  cp "$run"/{config.toml,episodes.csv,eval.csv,train.csv,progress.json,eval.json,chosen-step.txt} "$record/"
done
