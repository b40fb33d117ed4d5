#!/usr/bin/env bash
# TD3 update time: our learner against PyTorch-CPU in the same run, at the paper's sizes
# (actor 3 × 512, critics 512-512, batch 256) and at the presets' (3 × 256, 256-256 with
# LayerNorm, batch 128), with 1 and 2 threads each. Run it on idle cores.
# Installs torch into bench/.venv on first use (large download).
#   bench/td3.sh [ROUNDS] [BASELINE_BIN_DIR]
# (default 3 rounds; the median over rounds of each mean update time; BASELINE_BIN_DIR: a second
# build's slamnav-sim, measured in the same rounds as "baseline")
set -euo pipefail
cd "$(dirname "$0")/.."
ROUNDS=${1:-3}
BASE=${2:-}
VENV=bench/.venv
[ -x "$VENV/bin/python" ] || python3 -m venv "$VENV"
"$VENV/bin/python" -c 'import torch' 2>/dev/null || "$VENV/bin/pip" install --quiet torch
cargo build --release -q -p slamnav-sim
BIN=${CARGO_TARGET_DIR:-target}/release/slamnav-sim
OUT=$(mktemp)
for round in $(seq "$ROUNDS"); do
  for size in paper presets; do
    if [ "$size" = paper ]; then
      ours=(--batch 256); torch=(--batch 256)
    else
      ours=(--batch 128 --actor-hidden 256,256,256 --critic-hidden 256,256 --layer-norm)
      torch=(--batch 128 --actor-hidden 256,256,256 --critic-hidden 256,256 --layer-norm)
    fi
    for threads in 1 2; do
      echo "$size $threads ours $("$BIN" bench-td3 "${ours[@]}" --threads "$threads" --updates 40 --json | tail -1)" >> "$OUT"
      if [ -n "$BASE" ]; then
        echo "$size $threads baseline $("$BASE/slamnav-sim" bench-td3 "${ours[@]}" --threads "$threads" --updates 40 --json | tail -1)" >> "$OUT"
      fi
      echo "$size $threads torch $("$VENV/bin/python" bench/td3_torch.py "${torch[@]}" --threads "$threads" --updates 40)" >> "$OUT"
    done
  done
done
python3 - "$OUT" <<'PY'
import json, statistics, sys
from collections import defaultdict
times = defaultdict(list)
for line in open(sys.argv[1]):
    size, threads, who, js = line.split(" ", 3)
    times[(size, int(threads), who)].append(json.loads(js)["mean_ms"])
print("mean time per update (every second update also steps the actor and the targets), median over rounds")
base = any(k[2] == "baseline" for k in times)
print("| sizes | threads | ours (ms) | PyTorch (ms) | ours / PyTorch |" + (" baseline (ms) | baseline / PyTorch |" if base else ""))
print("|---|---|---|---|---|" + ("---|---|" if base else ""))
for size in ("paper", "presets"):
    for threads in (1, 2):
        o, t = statistics.median(times[(size, threads, "ours")]), statistics.median(times[(size, threads, "torch")])
        row = f"| {size} | {threads} | {o:.2f} | {t:.2f} | {o / t:.2f} |"
        if base:
            b = statistics.median(times[(size, threads, "baseline")])
            row += f" {b:.2f} | {b / t:.2f} |"
        print(row)
PY
rm -f "$OUT"
