#!/usr/bin/env bash
# Re-measures the tracker with its map refinement deferred to between frames: the tours against
# the truth, the shipped policies and greedy-slam on the evaluation sets. Two lanes (one per
# core); run from the repository root after `cargo build --release --workspace --bins`.
#   docs/runs/slam-deferred-refinement/run.sh 1   # tours, policies, greedy-slam at 320 x 240
#   docs/runs/slam-deferred-refinement/run.sh 2   # greedy-slam at 640 x 480
set -euo pipefail
out=${OUT:-docs/runs/slam-deferred-refinement}
sim=target/release/slamnav-sim
skip() { [[ -s "$1" ]]; }   # resumable: a finished file is kept
case "${1:?lane 1 or 2}" in
1)
  skip "$out/tours.json" || scripts/slam_table.py --bin "$sim" --frames 900 --seeds 1,2,3 \
      --worlds gallery,env1,env1-harsh,env2,env3,configs/worlds/checks/home-textured.toml \
      --json-out "$out/tours.json.part" > "$out/tours.md.part" && mv "$out/tours.json.part" "$out/tours.json" && mv "$out/tours.md.part" "$out/tours.md"
  for p in ours-24 np-slam; do
    f="$out/eval-$p-s0-env1.json"
    skip "$f" || { "$sim" eval --policy "configs/policies/$p.policy" --world env1 --episodes 100 --threads 1 --json > "$f.part" && mv "$f.part" "$f"; }
  done
  for w in env1 env2; do
    f="$out/greedy-$w-320.json"
    skip "$f" || { "$sim" baseline --controller greedy-slam --world "$w" --episodes 100 --threads 1 --width 320 --height 240 --json > "$f.part" && mv "$f.part" "$f"; }
  done ;;
2)
  for w in env1 env2; do
    f="$out/greedy-$w-640.json"
    skip "$f" || { "$sim" baseline --controller greedy-slam --world "$w" --episodes 100 --threads 1 --width 640 --height 480 --json > "$f.part" && mv "$f.part" "$f"; }
  done ;;
esac
