#!/usr/bin/env bash
# pccn against the PyTorch baseline (../shared/bench/torch_pccn.py), interleaved on one machine.
# Every case runs ROUNDS times, alternating implementations, so that a change in background load
# hits both; each run appends one JSON line (tagged with the case, round and load) to $OUT.
#
#   bench/vs_torch.sh [OUT]        (env: PCCN_BENCH, TORCH_PY, FRAME, ROUNDS, DEVICES)
#   python3 bench/table.py OUT     (medians and ratios as a markdown table)
set -euo pipefail
OUT=${1:-bench-results.jsonl}
PCCN=${PCCN_BENCH:-target/debug/pccn-bench}
PY=${TORCH_PY:-/tmp/torchenv/bin/python}
BASE=${TORCH_PCCN:-$(dirname "$0")/../../shared/bench/torch_pccn.py}
FRAME=${FRAME:-$(dirname "$0")/../../shared/data/semantic_kitti/sequences/00/velodyne/000000.bin}
ROUNDS=${ROUNDS:-2}
DEVICES=${DEVICES:-flex ndarray}
CASES=${CASES:-knn layer train infer}
# The layer and training-step clouds are drawn in random order; pccn sorts them into Morton order
# first (--reorder: pccn's training data path orders every drawn example the same way), and the
# baseline runs twice, on the cloud as drawn (the reference) and sorted the same way (like for like).
MORTON=$(dirname "$0")/torch_morton.py

tag() { # case round impl -> prefix every JSON line with metadata
    local load; load=$(cut -d' ' -f1 /proc/loadavg)
    sed -e "s/^{/{\"case\":\"$1\",\"round\":$2,\"run\":\"$3\",\"load1\":$load,/" >>"$OUT"
}

scipy_knn() { # the baseline's own knn() (cKDTree, workers=-1), build + 50-NN, 3 timed runs
    "$PY" - "$BASE" "$FRAME" <<'PY'
import json, sys, time, resource, os
import numpy as np
sys.path.insert(0, os.path.dirname(os.path.abspath(sys.argv[1])))
from torch_pccn import knn
pts = np.fromfile(sys.argv[2], dtype=np.float32).reshape(-1, 4)[:, :3].copy()
knn(pts, 50)
ts = []
for _ in range(3):
    t = time.perf_counter(); knn(pts, 50); ts.append((time.perf_counter() - t) * 1e3)
print(json.dumps({"impl": "scipy", "points": len(pts), "neighbors": 50, "knn_ms": round(float(np.median(ts)), 2),
                  "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 2)}))
PY
}

for r in $(seq 1 "$ROUNDS"); do
  for c in $CASES; do
    case $c in
      knn)
        "$PCCN" knn --input "$FRAME" --k 50 --reps 3 | tag knn "$r" pccn
        scipy_knn | tag knn "$r" scipy ;;
      layer)
        for d in $DEVICES; do
          "$PCCN" layer --points 16384 --neighbors 32 --channels 32 --reps 5 --reorder --device "$d" | tag layer "$r" "pccn-$d"
        done
        "$PCCN" layer --points 16384 --neighbors 32 --channels 32 --reps 5 --reorder --path reference | tag layer "$r" pccn-flex-reference
        "$PY" "$BASE" layer --points 16384 --neighbors 32 --channels 32 --reps 5 | tag layer "$r" torch
        "$PY" "$MORTON" layer --points 16384 --neighbors 32 --channels 32 --reps 5 | tag layer "$r" torch-morton ;;
      train)
        for d in $DEVICES; do
          "$PCCN" train-step --points 16384 --neighbors 32 --layers 8 --reps 3 --reorder --device "$d" | tag train "$r" "pccn-$d"
        done
        "$PY" "$BASE" train --points 16384 --neighbors 32 --layers 8 --reps 3 | tag train "$r" torch
        "$PY" "$MORTON" train --points 16384 --neighbors 32 --layers 8 --reps 3 | tag train "$r" torch-morton ;;
      infer)
        for d in $DEVICES; do
          "$PCCN" infer --frame "$FRAME" --neighbors 50 --layers 8 --channels 32 --reps 2 --device "$d" | tag infer "$r" "pccn-$d"
        done
        "$PY" "$BASE" infer --frame "$FRAME" --neighbors 50 --layers 8 --channels 32 --reps 1 | tag infer "$r" torch ;;
    esac
  done
done
