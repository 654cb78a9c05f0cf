"""Medians over rounds of bench/vs_torch.sh's JSON lines, with ratios to the baseline.

    python3 bench/table.py bench-results.jsonl
"""
import json, statistics, sys
from collections import defaultdict

rows = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
by = defaultdict(list)
for r in rows:
    by[(r["case"], r["run"])].append(r)

def med(runs, key):
    vals = [r[key] for r in runs if r.get(key) is not None]
    return statistics.median(vals) if vals else None

def time_of(case, runs):
    if case == "knn":
        return med(runs, "knn_ms")
    if case == "layer":
        return med([dict(t=r["forward_ms"] + r["backward_ms"]) for r in runs], "t")
    if case == "train":
        return med(runs, "step_ms")
    if case == "infer":
        return med([dict(t=r["forward_ms"] + r["knn_ms"]) for r in runs], "t")

base = {"knn": "scipy", "layer": "torch", "train": "torch", "infer": "torch"}
what = {"knn": "build + 50-NN (ms)", "layer": "forward + backward (ms)", "train": "step (ms)",
        "infer": "knn + forward (ms)"}
print("| case | implementation | time | ratio to baseline | peak RSS (MB) | memory ratio | rounds | load (1 min) |")
print("|---|---|---|---|---|---|---|---|")
for case in ["knn", "layer", "train", "infer"]:
    ref = by.get((case, base[case]))
    if not ref:
        continue
    t_ref, m_ref = time_of(case, ref), med(ref, "peak_rss_mb")
    for (c, run), runs in sorted(by.items(), key=lambda kv: (kv[0][0], kv[0][1] != base[case], kv[0][1])):
        if c != case:
            continue
        t, m = time_of(case, runs), med(runs, "peak_rss_mb")
        loads = ", ".join(f"{r['load1']:.2f}" for r in runs)
        extra = ""
        if case == "train":
            extra = f" ({med(runs, 'points_per_s'):,.0f} points/s)"
        if case == "infer":
            extra = f" (knn {med(runs, 'knn_ms'):.0f} + forward {med(runs, 'forward_ms'):.0f})"
        print(f"| {what[case]} | {run} | {t:.0f}{extra} | {t / t_ref:.3f} | {m:.0f} | {m / m_ref:.3f} | {len(runs)} | {loads} |")
