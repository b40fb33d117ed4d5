#!/usr/bin/env bash
# Training throughput of the chosen learner in each stepping mode: the learner check's preset
# (configs/train/checks/gallery-her-small-ln.toml) cut to 10 000 control periods (2 000 of
# warm-up) without periodic evaluations, as lock-step, lock-step with overlapped updates,
# round-robin, and round-robin with overlapped updates; 2 rounds. Run it on idle cores.
#   bench/train_throughput.sh [BASELINE_BIN_DIR]   (a second build's slamnav-sim, run as "baseline" in lock-step)
# WITH_EVALS=1: the preset as it is instead (30 000 periods, evaluations of 50 validation episodes
# at the start, 15 000 and 30 000), lock-step and round-robin with overlapped updates, 1 round:
# the throughput of a whole learner check, evaluations included.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q -p slamnav-sim
BIN=${CARGO_TARGET_DIR:-target}/release/slamnav-sim
BASE=${1:-}
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
PRESET=configs/train/checks/gallery-her-small-ln.toml
ROUNDS="1 2"
modes="lock-step lock-step+overlap round-robin round-robin+overlap"
if [ "${WITH_EVALS:-0}" = 1 ]; then
  cp "$PRESET" "$WORK/base.toml"
  ROUNDS=1
  modes="lock-step round-robin+overlap"
else
  sed -e 's/^total_steps = .*/total_steps = 10000/' -e 's/^warmup_steps = .*/warmup_steps = 2000/' \
      -e 's/^eval_every_steps = .*/eval_every_steps = 1000000/' -e 's/^eval_episodes = .*/eval_episodes = 2/' \
      "$PRESET" > "$WORK/base.toml"
fi
mode_lines() {
  case $1 in
    lock-step|baseline) echo "" ;;
    lock-step+overlap) echo "overlap_updates = true" ;;
    round-robin) echo 'stepping = "round-robin"' ;;
    round-robin+overlap) printf 'stepping = "round-robin"\\noverlap_updates = true' ;;
  esac
}
[ -n "$BASE" ] && modes="baseline $modes"
echo "| round | mode | periods | wall (s) | periods/s | CPU | updates |"
echo "|---|---|---|---|---|---|---|"
for round in $ROUNDS; do
  for m in $modes; do
    sed "s/^envs = 2/envs = 2\n$(mode_lines "$m")/" "$WORK/base.toml" > "$WORK/$m.toml"
    bin=$BIN; [ "$m" = baseline ] && bin=$BASE/slamnav-sim
    /usr/bin/time -f "%P" -o "$WORK/$m.time" "$bin" train --config "$WORK/$m.toml" --out "$WORK/$m-r$round" --seed 0 > /dev/null 2>&1
    python3 - "$WORK/$m-r$round/progress.json" "$WORK/$m.time" "$m" "$round" <<'PY'
import json, sys
p = json.load(open(sys.argv[1])); cpu = open(sys.argv[2]).read().split()[-1]
print(f"| {sys.argv[4]} | {sys.argv[3]} | {p['steps']} | {p['wall_s']:.1f} | {p['steps'] / p['wall_s']:.0f} | {cpu} | {p['updates']} |")
PY
  done
done
