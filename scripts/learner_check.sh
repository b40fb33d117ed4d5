#!/usr/bin/env bash
# One row group of the learner checks (docs/training.md, "Checks of the learner"): trains a
# preset on several seeds, chooses each run's snapshot on the validation set (the periodic
# evaluations in eval.csv; the highest success, the earlier on a tie; never the start), and
# evaluates that snapshot on the evaluation set (100 episodes), the pose source as in training.
#
#   scripts/learner_check.sh PRESET NAME [SEED...]     (seeds default to 0 1 2)
#
# PRESET is a training config (e.g. configs/train/checks/gallery-her-small-ln.toml); runs go to
# runs/learner-check/NAME-sS, and their records (config, CSVs, progress.json, eval.json) are
# copied to docs/runs/learner-check/NAME-sS. Tables: scripts/learner_check_table.py and
# scripts/ablation_table.py. BIN_DIR=dir uses the slamnav-sim and slamnav-policy-export there
# instead of building them.
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -ge 2 ] || { sed -n 2,11p "$0" >&2; exit 2; }
preset=$1 name=$2
shift 2
seeds=("$@")
[ ${#seeds[@]} -gt 0 ] || seeds=(0 1 2)
if [ -n "${BIN_DIR:-}" ]; then
  bin=$BIN_DIR
else
  cargo build --release -q -p slamnav-sim -p slamnav-policy-export
  bin=${CARGO_TARGET_DIR:-target}/release
fi
world=$(sed -n 's/^world *= *"\(.*\)"/\1/p' "$preset")
pose=$(sed -n 's/^pose_source *= *"\(.*\)"/\1/p' "$preset")
for seed in "${seeds[@]}"; do
  run=runs/learner-check/$name-s$seed
  "$bin/slamnav-sim" train --config "$preset" --out "$run" --seed "$seed"
  step=$(python3 scripts/choose_snapshot.py "$run/eval.csv")
  snapshot=$(printf '%s/checkpoints/step-%09d' "$run" "$step")
  [ -d "$snapshot" ] || { echo "no checkpoint at the chosen step $step: $snapshot" >&2; exit 1; }
  "$bin/slamnav-policy-export" export --checkpoint "$snapshot" --out "$run/chosen.policy"
  "$bin/slamnav-sim" eval --policy "$run/chosen.policy" --pose-source "${pose:-slam}" --world "$world" \
      --episodes 100 --json > "$run/eval.json"
  record=docs/runs/learner-check/$name-s$seed
  mkdir -p "$record"
  cp "$run"/{config.toml,episodes.csv,eval.csv,train.csv,progress.json,eval.json} "$record/"
done
