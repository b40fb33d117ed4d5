#!/usr/bin/env bash
# The benchmark figures of two builds in one run, on one machine: ORB, tracking, encoder, actor
# and renderer (criterion, where the executables are in the folders), environment steps/s
# (`bench-env`), a TD3 update at the presets' sizes (`bench-td3`) and the runtime loop (a
# lock-step soak at 640×480, SOAK_S seconds of robot time, default 300). Rounds alternate
# before/after, after/before, so that drift of the machine hits both builds alike. Run it on idle
# cores.
#
#   bench/before_after.sh BEFORE_DIR AFTER_DIR OUT_DIR
#
# Each *_DIR holds one build's binaries, copied from the target folder after
#   cargo bench --no-run -p slamnav-runtime -p slamnav-world && cargo build --release -p slamnav-sim -p slamnav-runtime
# as orb, tracking, encode, policy, render (the criterion executables), slamnav-sim and
# slamnav-runtime. `python3 scripts/bench_table.py OUT_DIR` prints the table.
set -euo pipefail
cd "$(dirname "$0")/.."
before=$(realpath "$1"); after=$(realpath "$2"); out=$3
mkdir -p "$out"
out=$(realpath "$out")
soak="$out/soak.toml"
# The shipped 30-minute soak, shortened to SOAK_S of robot time (5 minutes: 3000 periods).
sed -e "s/^max_duration_s = .*/max_duration_s = ${SOAK_S:-300}.0/" \
    -e "s|^file = \"../policies/|file = \"$PWD/configs/policies/|" configs/bench/soak-640.toml > "$soak"
criterion_flags=(--bench --warm-up-time 1 --measurement-time 3 --noplot)
for round in 1 2; do
    if [ "$round" = 1 ]; then order=(before after); else order=(after before); fi
    for who in "${order[@]}"; do
        dir=$before; [ "$who" = after ] && dir=$after
        for bench in orb tracking encode policy render; do
            [ -x "$dir/$bench" ] || continue
            CRITERION_HOME="$out/criterion-$who-$round" "$dir/$bench" "${criterion_flags[@]}" > "$out/$bench-$who-$round.txt" 2>&1
        done
        "$dir/slamnav-sim" bench-env --world env1 --steps 2000 --json > "$out/env-$who-$round.json" 2>/dev/null
        "$dir/slamnav-sim" bench-td3 --batch 128 --actor-hidden 256,256,256 --critic-hidden 256,256 --layer-norm \
            --updates 200 --json > "$out/td3-$who-$round.json" 2>/dev/null
        "$dir/slamnav-runtime" --config "$soak" --summary-json "$out/soak-$who-$round.json" > /dev/null 2>&1
    done
done
