"""The PyTorch baseline (../shared/bench/torch_pccn.py) run on its random cloud sorted into
Morton order, as pccn's data path orders every drawn example: how much of pccn's gain from the
order the baseline would also get. The baseline's own `main` runs unchanged (same arguments,
seeds, layers, timing and JSON line); only its `knn` is wrapped so that it first sorts the
points it is given in place. The features and labels are drawn independently of the positions,
so the sorted cloud is as random a cloud as the original.

  python bench/torch_morton.py layer|train [the baseline's options]
"""
import os, sys
import numpy as np

BASE = os.environ.get("TORCH_PCCN", os.path.join(os.path.dirname(os.path.abspath(__file__)), "../../shared/bench/torch_pccn.py"))
sys.path.insert(0, os.path.dirname(os.path.abspath(BASE)))
import torch_pccn  # noqa: E402


def morton_order(xyz):
    """Rows sorted by the Morton code of their position over the bounding box (21 bits per axis)."""
    low, high = xyz.min(0), xyz.max(0)
    q = ((xyz - low) / np.maximum(high - low, 1e-30) * (2**21 - 1)).astype(np.uint64)
    code = np.zeros(len(xyz), dtype=np.uint64)
    for bit in range(21):
        for axis in range(3):
            code |= ((q[:, axis] >> np.uint64(bit)) & np.uint64(1)) << np.uint64(3 * bit + axis)
    return np.argsort(code, kind="stable")


def sorted_knn(points, k, _knn=torch_pccn.knn):
    """The baseline's knn, after sorting `points` into Morton order in place (timed with it)."""
    points[:] = points[morton_order(points)]
    return _knn(points, k)


if __name__ == "__main__":
    if len(sys.argv) < 2 or sys.argv[1] not in ("layer", "train"):
        sys.exit("usage: torch_morton.py layer|train [options of torch_pccn.py]")
    torch_pccn.knn = sorted_knn
    torch_pccn.main()
