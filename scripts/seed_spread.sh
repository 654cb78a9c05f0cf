#!/usr/bin/env bash
# Retrains small configs with other training seeds and evaluates them, to show how far a result
# moves when nothing but the seed changes (RESULTS.md, "Seed spread").
#   SEEDS="2 3" bash scripts/seed_spread.sh [name ...]    (default: every small config)
# Run folders: checkpoints/seeds/<name>_seed<N> (test.txt, test.json); the seeded configs go to
# checkpoints/seeds/configs/; driving_fcn_pccn starts from checkpoints/small_driving_fcn (seed 1) as in
# its config, so run scripts/small_results.sh first.
set -euo pipefail
cd "$(dirname "$0")/.."
names=("$@")
if [ ${#names[@]} -eq 0 ]; then
    names=(s3dis driving driving_fcn driving_fcn_pccn driving_pointnet flow modelnet40)
fi
bin="${PCCN_BIN:-${CARGO_TARGET_DIR:-target}/debug}"
for seed in ${SEEDS:-2 3}; do
    for name in "${names[@]}"; do
        run="checkpoints/seeds/${name}_seed${seed}"
        rm -rf "$run"
        mkdir -p checkpoints/seeds/configs
        config="checkpoints/seeds/configs/${name}_seed${seed}.ron"
        sed -e "s/seed: 1,/seed: ${seed},/" "configs/small/${name}.ron" > "$config"
        grep -q "seed: ${seed}," "$config" || { echo "configs/small/${name}.ron has no 'seed: 1,' to replace" >&2; exit 1; }
        start=$(date +%s)
        "$bin/pccn-train" --config "$config" --output "$run" --quiet
        trained=$(date +%s)
        "$bin/pccn-eval" --checkpoint "$run" --json "$run/test.json" > "$run/test.txt"
        echo "$name seed $seed: $(grep -E '^(mIoU|accuracy|network)' "$run/test.txt"), train $((trained - start)) s"
    done
done
