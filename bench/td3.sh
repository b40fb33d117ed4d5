#!/usr/bin/env bash
# TD3 update time: our learner (burn) against PyTorch-CPU, in the same run, at batch 256 and 64.
# Installs torch into bench/.venv on first use (large download).
#   bench/td3.sh
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=bench/.venv
[ -x "$VENV/bin/python" ] || python3 -m venv "$VENV"
"$VENV/bin/python" -c 'import torch' 2>/dev/null || "$VENV/bin/pip" install --quiet torch
cargo build --release -q -p slamnav-sim
for batch in 256 64; do
    ours=$(target_dir=${CARGO_TARGET_DIR:-target}; "$target_dir/release/slamnav-sim" bench-td3 --batch "$batch" --updates 40 --json | tail -1)
    torch=$("$VENV/bin/python" bench/td3_torch.py --batch "$batch" --updates 40 --threads 2)
    python3 - "$ours" "$torch" <<'PY'
import json, sys
ours, torch = json.loads(sys.argv[1]), json.loads(sys.argv[2])
print(f"batch {ours['batch_size']}: burn {ours['median_ms']:.1f} ms, {torch['framework']} {torch['median_ms']:.1f} ms, ratio {ours['median_ms'] / torch['median_ms']:.2f}")
PY
done
