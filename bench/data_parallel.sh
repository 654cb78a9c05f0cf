#!/usr/bin/env bash
# Data-parallel training on CPU replicas against one device, side by side in one run: the demo
# experiment for 2 epochs on `flex`, then on `--devices flex,flex` (and more when asked), each
# epoch's points per second from metrics.jsonl and the peak memory pccn-train prints.
#   bash bench/data_parallel.sh ["flex" "flex,flex" "flex,flex,flex" ...]
set -euo pipefail
cd "$(dirname "$0")/.."
bin="${PCCN_BIN:-${CARGO_TARGET_DIR:-target}/debug}/pccn-train"
runs=("$@")
[ ${#runs[@]} -eq 0 ] && runs=(flex flex,flex flex flex,flex)
work=$(mktemp -d)
for devices in "${runs[@]}"; do
    out="$work/run-$RANDOM"
    memory=$("$bin" --config configs/demo.ron --epochs 2 --devices "$devices" --output "$out" 2>&1 | grep -o "peak memory [0-9]* MB" || true)
    python3 - "$out/metrics.jsonl" "$devices" "$memory" "$(cut -d' ' -f1 /proc/loadavg)" <<'PY'
import json, sys
epochs = [json.loads(l) for l in open(sys.argv[1])]
pps = ", ".join(f"{e['points_per_second']:.0f}" for e in epochs)
print(json.dumps({"devices": sys.argv[2], "points_per_second": pps, "final_loss": round(epochs[-1]["train_loss"], 4),
                  "val_miou": round(epochs[-1].get("val_miou", 0), 4), "memory": sys.argv[3], "load1": float(sys.argv[4])}))
PY
done
rm -rf "$work"
