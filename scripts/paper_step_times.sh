#!/usr/bin/env bash
# Times two training steps of every full experiment of the paper's tables on synthetic data in
# the datasets' own layouts at full per-file size (pccn-bench synth), with the full configs'
# networks, batches and sampling, and prints a Markdown table: seconds per step, peak memory,
# and what an epoch and the config's whole schedule would take at that speed. RESULTS.md
# ("How long the paper's experiments take") holds what it printed.
#   bash scripts/paper_step_times.sh [WORK_DIR] [name ...]     (default: a temporary folder, all)
# Binaries: $PCCN_BIN, else ${CARGO_TARGET_DIR:-target}/debug.
set -euo pipefail
cd "$(dirname "$0")/.."
work="${1:-$(mktemp -d)}"
shift || true
names=("$@")
if [ ${#names[@]} -eq 0 ]; then
    names=(s3dis driving driving_pointnet driving_fcn driving_fcn_pccn lidar_flow_fcn lidar_flow modelnet40)
fi
bin="${PCCN_BIN:-${CARGO_TARGET_DIR:-target}/debug}"
mkdir -p "$work"

# The data, enough for two full batches of each config: 16 S3DIS rooms of 300,000 points (13
# of them in training areas; a step draws 8,192 points of each, so the room's size matters
# little), SemanticKITTI scans of about 120,000 points (4 in sequence 00), KITTI tracking sweeps
# of about 120,000 points (5 in 0000: 4 pairs), a ModelNet40 mesh per class and split.
[ -d "$work/s3dis" ] || "$bin/pccn-bench" synth --dataset s3dis --out "$work/s3dis" --clouds 16 --points 300000 --quiet >/dev/null
[ -d "$work/semantic_kitti" ] || "$bin/pccn-bench" synth --dataset semantic-kitti --out "$work/semantic_kitti" --clouds 12 --sequences 00,08,10 --quiet >/dev/null
[ -d "$work/kitti_tracking" ] || "$bin/pccn-bench" synth --dataset kitti-tracking --out "$work/kitti_tracking" --clouds 5 --sequences 0000,0017 --quiet >/dev/null
[ -d "$work/modelnet40" ] || "$bin/pccn-bench" synth --dataset modelnet40 --out "$work/modelnet40" --clouds 1 --quiet >/dev/null

# Training examples per epoch on the real datasets (their published sizes): S3DIS Areas 1-4
# and 6 hold 204 rooms; SemanticKITTI 00-07 and 09 hold 17,929 scans; KITTI tracking 0000-0016
# hold 5,628 sweeps (5,611 consecutive pairs); ModelNet40's training split 9,843 meshes.
declare -A examples=([s3dis]=204 [driving]=17929 [driving_pointnet]=17929 [driving_fcn]=17929 [driving_fcn_pccn]=17929
    [lidar_flow_fcn]=5611 [lidar_flow]=5611 [modelnet40]=9843)

settings() {
    case "$1" in
        s3dis) echo "--data-root $work/s3dis/Stanford3dDataset_v1.2_Aligned_Version" ;;
        driving*) echo "--data-root $work/semantic_kitti" ;;
        modelnet40) echo "--data-root $work/modelnet40/ModelNet40" ;;
        lidar_flow*) ;;
    esac
}

echo "| config | batch | s / step | peak RSS | steps / epoch | epochs | one epoch | the schedule |"
echo "|---|---|---:|---:|---:|---:|---:|---:|"
for name in "${names[@]}"; do
    run="$work/run_$name"
    rm -rf "$run" "$run.0"
    extra=()
    case "$name" in
        driving*) extra=(--set 'dataset.train=[(sequence: "00")]' --set 'dataset.val=[]' --set 'dataset.test=[(sequence: "08")]'
            --set "dataset.cache=\"$work/cache_kitti\"") ;;
        lidar_flow*) extra=(--set "dataset.kitti_tracking=\"$work/kitti_tracking/training\""
            --set 'dataset.train=[(source: KittiTracking, sequence: "0000")]' --set 'dataset.test=[(source: KittiTracking, sequence: "0017")]') ;;
        s3dis) extra=(--set "dataset.cache=\"$work/cache_s3dis\"") ;;
    esac
    case "$name" in
        driving_fcn_pccn) extra+=(--set "model.init_from=Some(\"$work/run_driving_fcn\")") ;;
        lidar_flow) extra+=(--set "model.init_from=\"$work/run_lidar_flow_fcn\"") ;;
    esac
    args=(--config "configs/$name.ron" --quiet $(settings "$name") "${extra[@]}")
    # Start-up alone (listing and indexing the data, building the network: --steps 0), then two
    # steps: a step costs half the difference.
    /usr/bin/time -f "%e %M" -o "$work/$name.startup" "$bin/pccn-train" "${args[@]}" --steps 0 --output "$run.0" >"$work/$name.log" 2>&1 &&
        /usr/bin/time -f "%e %M" -o "$work/$name.steps" "$bin/pccn-train" "${args[@]}" --steps 2 --output "$run" >>"$work/$name.log" 2>&1 ||
        { echo "| \`$name\` | failed: $work/$name.log |"; continue; }
    python3 - "$name" "$work/$name.startup" "$work/$name.steps" "configs/$name.ron" "${examples[$name]}" <<'EOF'
import re, sys
name, startup, steps_file, config, examples = sys.argv[1:6]
wall = lambda path: [float(v) for v in open(path).read().split()[-2:]]
t0, _ = wall(startup)
t2, peak_kb = wall(steps_file)
per_step = max(t2 - t0, 0.0) / 2
text = open(config).read()
batch = int(re.search(r"batch_size:\s*(\d+)", text).group(1))
epochs = int(re.search(r"epochs:\s*(\d+)", text).group(1))
steps = -(-int(examples) // batch)
def span(seconds):
    for unit, size in (("d", 86400), ("h", 3600), ("min", 60)):
        if seconds >= size:
            return f"{seconds / size:.1f} {unit}"
    return f"{seconds:.0f} s"
print(f"| `{name}` | {batch} | {per_step:.1f} | {peak_kb / 1e6:.2f} GB | {steps:,} | {epochs} | {span(per_step * steps)} | {span(per_step * steps * epochs)} |")
EOF
done
