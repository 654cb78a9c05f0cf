#!/usr/bin/env bash
# Dumps every host kernel this CPU has (and the CubeCL kernels on wgpu, unless NO_WGPU=1) on the
# cases the fast paths special-case, the reference path on each, and the four networks, then
# recomputes every dump in PyTorch (examples/check_dumps.py): one line per file, the largest
# relative error per dump and over all.
#
#   bash bench/check_kernels.sh [OUT]      (OUT: a new folder, default /tmp/pccn-kernel-dumps)
#
# Needs torch and numpy in python3. By hand, not in CI.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-/tmp/pccn-kernel-dumps}
rm -rf "$out" && mkdir -p "$out/refused"
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-target}
cargo build --quiet --bin pccn-bench
bench="$CARGO_TARGET_DIR/debug/pccn-bench"

# name | options (every case on 2,000 points in the 10 m cube, f = o)
cases=(
    "knn50-rows|--points 2000 --neighbors 50"
    "knn21-slots-norm-bias|--points 2000 --neighbors 21 --slot-weights --normalize --bias"
    "radius-padded-queries|--points 2000 --neighbors 16 --radius 1.2 --queries 700 --normalize"
    "small-second-cloud|--points 2000 --neighbors 20 --second-cloud 9 --normalize"
    "tanh-16|--points 2000 --neighbors 20 --channels 16 --kernel-hidden 16 --activation tanh"
    "o8-h9-queries|--points 2000 --neighbors 20 --channels 8 --kernel-hidden 9 --queries 600"
    "o64-h64|--points 2000 --neighbors 30 --channels 64 --kernel-hidden 64"
)
kernels="avx512 avx2-paired-flipped avx2-paired avx2 scalar"
dumps=()
for case in "${cases[@]}"; do
    name=${case%%|*} options=${case#*|}
    # shellcheck disable=SC2086
    "$bench" layer $options --reps 1 --path reference --dump "$out/$name/reference" >/dev/null
    dumps+=("$out/$name/reference")
    for kernel in $kernels; do
        # shellcheck disable=SC2086
        if "$bench" layer $options --reps 1 --kernel "$kernel" --dump "$out/$name/$kernel" >/dev/null 2>"$out/refused/$name.$kernel"; then
            dumps+=("$out/$name/$kernel")
        else
            echo "$name, $kernel: not run: $(cat "$out/refused/$name.$kernel")"
        fi
    done
    if [ "${NO_WGPU:-0}" != 1 ]; then
        # shellcheck disable=SC2086
        "$bench" layer $options --reps 1 --device wgpu --dump "$out/$name/wgpu" >/dev/null && dumps+=("$out/$name/wgpu")
    fi
done
for model in indoor driving modelnet flow; do
    "$bench" network --model "$model" --dump "$out/network-$model" >/dev/null
    dumps+=("$out/network-$model")
    "$bench" network --model "$model" --kernel scalar --dump "$out/network-$model-scalar" >/dev/null
    dumps+=("$out/network-$model-scalar")
done
python3 examples/check_dumps.py "${dumps[@]}"
