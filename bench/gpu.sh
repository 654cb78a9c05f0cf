#!/usr/bin/env bash
# The layer, inference and training benchmarks on a GPU machine: pccn on cuda and wgpu, with
# flex (CPU) in the same run as the reference the ratios are taken against, and the CPU PyTorch
# baseline when its Python has torch. Writes bench/results/gpu-<date>.jsonl (one JSON line per
# run), the table as bench/results/gpu-<date>.md, and that table into BENCHMARKS.md between the
# "gpu-table" markers.
#
#   bash bench/gpu.sh                 (env: ROUNDS=2, FRAME=a .bin scan, TORCH_PY, QUICK=1 for a smoke run)
#
# It builds pccn-bench with the `cuda` feature first. That build needs github.com reachable
# (burn 0.22.1's CUDA backend downloads CubeCL's LLVM while it builds); where it fails, the run
# measures flex and wgpu only and says so in the table.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-target}
ROUNDS=${ROUNDS:-2}
FRAME=${FRAME:-../shared/data/semantic_kitti/sequences/00/velodyne/000000.bin}
TORCH_PY=${TORCH_PY:-python3}
if [ "${QUICK:-0}" = 1 ]; then
    layer_points=2048 train_points=2048 layers=2 reps=1
    # The frame's first 8,192 points (16 bytes each).
    small=$(mktemp --suffix=.bin)
    head -c $((8192 * 16)) "$FRAME" >"$small"
    FRAME=$small
else
    layer_points=16384 train_points=16384 layers=8 reps=3
fi

devices="flex wgpu cuda"
note=""
if ! cargo build --quiet --bins --features cuda; then
    echo "gpu.sh: the build with the cuda feature failed (above); measuring flex and wgpu only" >&2
    cargo build --quiet --bins
    devices="flex wgpu"
    note="The build with the \`cuda\` feature failed on this machine, so cuda is not measured."
fi
bench="$CARGO_TARGET_DIR/debug/pccn-bench"
torch=""
if "$TORCH_PY" -c "import torch, scipy" 2>/dev/null; then
    torch="$TORCH_PY ../shared/bench/torch_pccn.py"
fi

stamp=$(date +%Y%m%d-%H%M)
out="bench/results/gpu-$stamp.jsonl"
mkdir -p bench/results
: >"$out"
tag() { # case device round: prefix each JSON line with them and the load
    local load; load=$(cut -d' ' -f1 /proc/loadavg)
    sed -e "s/^{/{\"case\":\"$1\",\"run\":\"$2\",\"round\":$3,\"load1\":$load,/" >>"$out"
}
for round in $(seq 1 "$ROUNDS"); do
    for device in $devices; do
        "$bench" layer --points "$layer_points" --neighbors 32 --channels 32 --reps "$reps" --device "$device" | tag layer "$device" "$round"
        "$bench" infer --frame "$FRAME" --neighbors 50 --layers "$layers" --channels 32 --reps "$reps" --device "$device" | tag infer "$device" "$round"
        "$bench" train-step --points "$train_points" --neighbors 32 --layers "$layers" --reps "$reps" --device "$device" | tag train "$device" "$round"
    done
    if [ -n "$torch" ]; then
        $torch layer --points "$layer_points" --neighbors 32 --channels 32 --reps "$reps" | tag layer torch-cpu "$round"
        $torch infer --frame "$FRAME" --neighbors 50 --layers "$layers" --channels 32 --reps 1 | tag infer torch-cpu "$round"
        $torch train --points "$train_points" --neighbors 32 --layers "$layers" --reps "$reps" | tag train torch-cpu "$round"
    fi
done

table="bench/results/gpu-$stamp.md"
gpu=$(nvidia-smi --query-gpu=name --format=csv,noheader 2>/dev/null | head -1 || true)
python3 - "$out" "$note" "$gpu" "$(date -u +%Y-%m-%d)" "$layers" >"$table" <<'PY'
import json, statistics, sys
rows = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
note, gpu, date, layers = sys.argv[2], sys.argv[3] or "none found by nvidia-smi", sys.argv[4], sys.argv[5]
def time_of(case, r):
    if case == "layer":
        return r["forward_ms"] + r["backward_ms"]
    if case == "infer":
        return r["knn_ms"] + r["forward_ms"]
    return r.get("step_ms")
what = {"layer": "one layer, forward + backward (ms)", "infer": f"{layers}-layer inference, K-NN + forward (ms)", "train": f"{layers}-layer training step (ms)"}
print(f"Measured {date} with `bash bench/gpu.sh` (GPU: {gpu}). Ratios are to flex on this machine's CPU in the same run.")
if note:
    print(f"\n{note}")
print("\n| case | device | time | ratio to flex | rounds |\n|---|---|---|---|---|")
for case in ["layer", "infer", "train"]:
    runs = {}
    for r in rows:
        if r["case"] == case and time_of(case, r) is not None:
            runs.setdefault(r["run"], []).append(time_of(case, r))
    if "flex" not in runs:
        continue
    ref = statistics.median(runs["flex"])
    for run, times in runs.items():
        t = statistics.median(times)
        print(f"| {what[case]} | {run} | {t:.1f} | {t / ref:.3f} | {len(times)} |")
PY
if [ "${QUICK:-0}" = 1 ]; then
    echo "QUICK=1: a smoke run, BENCHMARKS.md left as it is"
    echo "written: $out $table"
    exit 0
fi
python3 - "$table" <<'PY'
import sys, re
table = open(sys.argv[1]).read().strip()
text = open("BENCHMARKS.md").read()
start, end = "<!-- gpu-table:start -->", "<!-- gpu-table:end -->"
if start in text and end in text:
    text = re.sub(re.escape(start) + ".*?" + re.escape(end), start + "\n" + table.replace("\\", "\\\\") + "\n" + end, text, flags=re.S)
    open("BENCHMARKS.md", "w").write(text)
    print("BENCHMARKS.md: the GPU table replaced")
else:
    print("BENCHMARKS.md has no gpu-table markers; the table is in " + sys.argv[1])
PY
echo "written: $out $table"
