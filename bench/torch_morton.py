"""The PyTorch baseline (../shared/bench/torch_pccn.py) with its random cloud sorted into Morton
order first, as pccn's data path orders every drawn example: to see how much of pccn's gain from
the order the baseline would also get. Same cloud, seeds, layers and timing as the baseline's
`layer` and `train` modes; prints one JSON line like it.

  python bench/torch_morton.py layer|train [--points N --neighbors K --channels C --layers L --reps R]
"""
import argparse, json, os, sys, time
import numpy as np
import torch
from torch import nn

BASE = os.environ.get("TORCH_PCCN", os.path.join(os.path.dirname(os.path.abspath(__file__)), "../../shared/bench"))
sys.path.insert(0, os.path.dirname(BASE) if BASE.endswith(".py") else BASE)
from torch_pccn import PCCN, Net, knn, peak_mb  # noqa: E402


def morton_order(xyz):
    """Rows sorted by the Morton code of their position over the bounding box (21 bits per axis)."""
    low, high = xyz.min(0), xyz.max(0)
    q = ((xyz - low) / np.maximum(high - low, 1e-30) * (2**21 - 1)).astype(np.uint64)
    code = np.zeros(len(xyz), dtype=np.uint64)
    for bit in range(21):
        for axis in range(3):
            code |= ((q[:, axis] >> np.uint64(bit)) & np.uint64(1)) << np.uint64(3 * bit + axis)
    return np.argsort(code, kind="stable")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("mode", choices=["layer", "train"])
    ap.add_argument("--points", type=int, default=16384)
    ap.add_argument("--neighbors", type=int, default=32)
    ap.add_argument("--channels", type=int, default=32)
    ap.add_argument("--layers", type=int, default=8)
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--threads", type=int, default=2)
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    xyz = rng.uniform(0, 10, (a.points, 3)).astype(np.float32)
    feat = rng.standard_normal((a.points, a.channels)).astype(np.float32)
    n = len(xyz)
    t = time.perf_counter()
    order = morton_order(xyz)
    xyz, feat = xyz[order].copy(), feat[order].copy()
    idx_np = knn(xyz, a.neighbors)
    t_knn = time.perf_counter() - t
    x = torch.from_numpy(xyz); f = torch.from_numpy(feat); idx = torch.from_numpy(idx_np).long()
    out = {"impl": "torch-morton", "torch": torch.__version__, "points": n, "neighbors": a.neighbors,
           "channels": a.channels, "knn_ms": t_knn * 1e3}
    if a.mode == "layer":
        layer = PCCN(a.channels, a.channels)
        fw, bw = [], []
        for r in range(a.reps + 1):
            fr = f.clone().requires_grad_(True)
            t0 = time.perf_counter(); h = layer(fr, x, x, idx); t1 = time.perf_counter()
            h.square().mean().backward(); t2 = time.perf_counter()
            if r: fw.append(t1 - t0); bw.append(t2 - t1)
        out.update(forward_ms=np.median(fw) * 1e3, backward_ms=np.median(bw) * 1e3)
    else:
        net = Net(f.shape[1], a.channels, a.layers).train()
        opt = torch.optim.Adam(net.parameters(), 1e-3)
        labels = torch.from_numpy(rng.integers(0, 13, n)).long()
        ts = []
        for r in range(a.reps + 1):
            t0 = time.perf_counter()
            loss = nn.functional.cross_entropy(net(f, x, idx), labels)
            opt.zero_grad(); loss.backward(); opt.step()
            if r: ts.append(time.perf_counter() - t0)
        out.update(step_ms=np.median(ts) * 1e3, points_per_s=n / np.median(ts))
    out["peak_rss_mb"] = peak_mb()
    print(json.dumps({k: (round(v, 2) if isinstance(v, float) else v) for k, v in out.items()}))


if __name__ == "__main__":
    main()
