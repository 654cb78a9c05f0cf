#!/bin/bash
# Issue 33's measurements (BENCHMARKS.md, "Large clouds"), a baseline build and this one side by
# side in one run:
#   1. pccn-bench infer (8 layers of 32, K = 16) on a lidar scan and on 16 and 64 shifted copies of
#      it (2 M and 8 M points): time per neighbour entry of the search, kernel and row products;
#   2. pccn-predict EveryPoint on a generated 2 M-point S3DIS room (an 8-layer IndoorPccn of the
#      S3DIS config's shape after one training step);
#   3. pccn-predict Blocks(points: 65536) on generated aerial LAS files of 1 M and 50 M points
#      with the demo checkpoint (this build only at 50 M: the baseline needs about 9 GB there);
#   4. the same on generated aerial text files (x y z red green blue) of 1 M and 8 M points;
#   5. the same points as ascii PLY files.
# usage: bench/large_clouds.sh OLD_BIN_DIR NEW_BIN_DIR DEMO_CHECKPOINT WORK_DIR > log
set -euo pipefail
old=$1; new=$2; demo=$3; work=$4
frame=${FRAME:-../shared/data/semantic_kitti/sequences/00/velodyne/000000.bin}
mkdir -p "$work"
python3 - "$frame" "$work" <<'PY'
import sys, numpy as np
s = np.fromfile(sys.argv[1], dtype=np.float32).reshape(-1, 4)
for copies, name in [(16, "x16"), (64, "x64")]:
    side = int(np.sqrt(copies)); out = []
    for i in range(copies):
        t = s.copy(); t[:, 0] += 200 * (i % side); t[:, 1] += 200 * (i // side); out.append(t)
    np.concatenate(out).tofile(f"{sys.argv[2]}/{name}.bin")
PY
echo "== 1. cost per neighbour entry (JSON lines)"
for f in "$frame" "$work/x16.bin" "$work/x64.bin"; do
    for bin in "$old" "$new"; do
        echo "$bin $f $("$bin/pccn-bench" infer --frame "$f" --neighbors 16 --layers 8 --channels 32 --reps 2 --device flex)"
    done
done
echo "== 2. EveryPoint on a 2 M-point room"
rm -rf "$work/room2m"
"$new/pccn-bench" synth --dataset s3dis --out "$work/room2m" --clouds 1 --points 2000000 --seed 4 --quiet
root="$work/room2m/Stanford3dDataset_v1.2_Aligned_Version"
cat > "$work/room.ron" <<RON
Experiment(
    name: "room",
    dataset: S3dis(root: "$root", test_area: 1, test_area_cut: (axis: X, train_fraction: 0.01), cache: "$work/room-cache"),
    sampling: (train: Nearest(points: 8192), eval: EveryPoint),
    model: IndoorPccn(layers: 8, hidden: 32, last: 128, kernel_hidden: [32]),
    training: (epochs: 1, batch_size: 1, learning_rate: 0.001),
    neighbors: Knn(k: 32),
    output: "$work/room-run",
)
RON
"$new/pccn-train" --config "$work/room.ron" --steps 1 --quiet > /dev/null
cat "$root"/Area_1/*/Annotations/*.txt > "$work/room2m.txt"
for bin in "$old" "$new"; do
    rm -rf "$work/room-out"
    echo "$bin: $("$bin/pccn-predict" --checkpoint "$work/room-run" --input "$work/room2m.txt" --output "$work/room-out" --quiet --set 'sampling.eval=EveryPoint' | tail -1)"
done
echo "== 3. Blocks on aerial LAS files"
for points in 1000000 50000000; do
    rm -rf "$work/aerial-$points"
    "$new/pccn-bench" synth --dataset aerial-las --out "$work/aerial-$points" --clouds 1 --points $points --quiet > /dev/null
    bins="$new"; [ $points = 1000000 ] && bins="$old $new"
    for bin in $bins; do
        rm -rf "$work/aerial-out"
        echo "$bin $points: $("$bin/pccn-predict" --checkpoint "$demo" --input "$work/aerial-$points/tile_000.las" --output "$work/aerial-out" --quiet --set 'sampling.eval=Blocks(points: 65536)' | tail -1)"
    done
done
echo "== 4. Blocks on aerial text files"
python3 - "$work" <<'PY'
import sys, numpy as np
rng = np.random.default_rng(3)
for n, name in [(1_000_000, "t1m.txt"), (8_000_000, "t8m.txt")]:
    side = np.sqrt(n / 20.0)  # about 20 points a square metre
    x = rng.uniform(0, side, n); y = rng.uniform(0, side, n)
    z = 0.05 * np.sin(x / 7) + 0.02 * rng.standard_normal(n)
    roof = ((x // 25) % 3 == 0) & ((y // 25) % 3 == 0)
    z[roof] += rng.uniform(3, 12, roof.sum())
    colour = np.clip(np.where(roof[:, None], [[180, 60, 50]], [[90, 140, 70]]) + rng.integers(-20, 20, (n, 3)), 0, 255)
    with open(f"{sys.argv[1]}/{name}", "w") as f:
        f.write("x y z red green blue\n")
        for i in range(0, n, 500_000):
            rows = slice(i, i + 500_000)
            block = np.column_stack([x[rows] + 637000, y[rows] + 4850000, z[rows] + 200, colour[rows]])
            np.savetxt(f, block, fmt=["%.3f", "%.3f", "%.3f", "%d", "%d", "%d"])
PY
for name in t1m t8m; do
    for bin in "$old" "$new"; do
        rm -rf "$work/text-out"
        /usr/bin/time -f "$bin $name: %e s wall, %M KB peak" "$bin/pccn-predict" --checkpoint "$demo" --input "$work/$name.txt" --output "$work/text-out" --quiet --set 'sampling.eval=Blocks(points: 65536)' 2>&1 | tail -2
    done
done
echo "== 5. Blocks on the same points as ascii PLY"
for name in t1m t8m; do
    n=$(($(wc -l < "$work/$name.txt") - 1))
    { printf 'ply\nformat ascii 1.0\nelement vertex %d\nproperty double x\nproperty double y\nproperty double z\n' "$n"
      printf 'property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n'
      tail -n +2 "$work/$name.txt"; } > "$work/$name.ply"
    for bin in "$old" "$new"; do
        rm -rf "$work/ply-out"
        /usr/bin/time -f "$bin $name.ply: %e s wall, %M KB peak" "$bin/pccn-predict" --checkpoint "$demo" --input "$work/$name.ply" --output "$work/ply-out" --quiet --set 'sampling.eval=Blocks(points: 65536)' 2>&1 | tail -2
    done
done
