"""The indoor PCCN re-implemented in plain PyTorch, run on weights exported by pccn, to check
that another tool reads them the way pccn means them.

    pccn-export --checkpoint checkpoints/demo --output demo.safetensors
    pccn-predict --checkpoint demo.safetensors --input room.txt --output pred/
    python examples/torch_reference.py --weights demo.safetensors --cloud room.txt --predictions pred/room.pred.ply

`room.txt` holds `x y z red green blue` per line (a header line naming them is allowed); the
script computes pccn's input features (xyz from the centre of the cloud's floor, colour in 0..1),
finds each point's K nearest neighbours with scipy (the point itself included), runs the network
with its batch norms in evaluation mode, and prints how many points get pccn's class. Needs
torch, numpy, scipy and safetensors (pip install torch numpy scipy safetensors). By hand, not in CI.
"""
import argparse
import re

import numpy as np
import torch
from safetensors import safe_open
from scipy.spatial import cKDTree

BATCH_NORM_EPSILON = 1e-5  # burn's BatchNormConfig default


def read_cloud(path):
    """[n, 3] positions and [n, 3] colours in 0..1, divided as pccn divides them."""
    with open(path) as f:
        first = f.readline().split()
    has_header = not all(re.fullmatch(r"[-+0-9.eE]+", v) for v in first)
    values = np.loadtxt(path, dtype=np.float32, skiprows=1 if has_header else 0)
    positions, colours = values[:, :3], values[:, 3:6]
    top = colours.max() if len(colours) else 0.0
    divisor = 1.0 if top <= 1.0 else 255.0 if top <= 255.0 else 65535.0
    return positions, colours / divisor


def read_ply_property(path, name):
    """One scalar property of a PLY file's vertices (ASCII or binary little-endian)."""
    types = {"char": "i1", "uchar": "u1", "short": "<i2", "ushort": "<u2", "int": "<i4", "uint": "<u4",
             "float": "<f4", "double": "<f8", "int8": "i1", "uint8": "u1", "int32": "<i4", "uint32": "<u4", "float32": "<f4"}
    with open(path, "rb") as f:
        header, fields, count, fmt = [], [], 0, None
        while True:
            line = f.readline().decode("ascii").strip()
            header.append(line)
            words = line.split()
            if words[:1] == ["format"]:
                fmt = words[1]
            elif words[:2] == ["element", "vertex"]:
                count = int(words[2])
            elif words[:1] == ["property"] and count and len(words) == 3:
                fields.append((words[2], types[words[1]]))
            elif line == "end_header":
                break
        if fmt == "ascii":
            table = np.loadtxt(f, max_rows=count, ndmin=2)
            return table[:, [n for n, _ in fields].index(name)]
        data = np.frombuffer(f.read(), dtype=np.dtype(fields), count=count)
        return data[name]


class IndoorPccn(torch.nn.Module):
    """pccn's `IndoorPccn`: continuous convolution blocks (conv, batch norm, ReLU, a skip where
    the width stays the same), the global max over the cloud joined to every point, a linear head."""

    def __init__(self, tensors, residual):
        super().__init__()
        self.t = tensors
        self.blocks = sorted({int(m.group(1)) for m in (re.match(r"Indoor\.blocks\.(\d+)\.", k) for k in tensors) if m})
        self.residual = residual

    def kernel(self, block, relative):
        """The kernel MLP g(y_i - x_j): linear layers, ReLU between them. [m * k, o]"""
        prefix = f"Indoor.blocks.{block}.conv.kernel.layers."
        layers = sorted({int(k[len(prefix):].split(".")[0]) for k in self.t if k.startswith(prefix)})
        h = relative
        for i, layer in enumerate(layers):
            h = h @ self.t[f"{prefix}{layer}.weight"] + self.t[f"{prefix}{layer}.bias"]
            if i < len(layers) - 1:
                h = torch.relu(h)
        return h

    def conv(self, block, features, positions, neighbors):
        """h_i = 1/K sum_j g(y_i - x_j) * (W f_j) + b over the K neighbours j of i. [n, o]"""
        n, k = neighbors.shape
        p = f"Indoor.blocks.{block}.conv."
        relative = (positions[:, None, :] - positions[neighbors]).reshape(n * k, 3)
        g = self.kernel(block, relative).reshape(n, k, -1)
        projected = features @ self.t[p + "weight.weight"]
        return (g * projected[neighbors]).sum(1) / k + self.t[p + "bias"]

    def forward(self, features, positions, neighbors):
        h = features
        for block in self.blocks:
            p = f"Indoor.blocks.{block}.norm."
            y = self.conv(block, h, positions, neighbors)
            if p + "gamma" in self.t:
                y = (y - self.t[p + "running_mean"]) / torch.sqrt(self.t[p + "running_var"] + BATCH_NORM_EPSILON)
                y = y * self.t[p + "gamma"] + self.t[p + "beta"]
            y = torch.relu(y)
            h = h + y if self.residual and h.shape[1] == y.shape[1] else y
        joined = torch.cat([h, h.max(0, keepdim=True).values.expand_as(h)], 1)
        return joined @ self.t["Indoor.head.weight"] + self.t["Indoor.head.bias"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--weights", required=True, help="a pccn-export safetensors file of an IndoorPccn")
    ap.add_argument("--cloud", required=True, help="x y z red green blue per line")
    ap.add_argument("--predictions", help="pccn-predict's <stem>.pred.ply for the same cloud, to compare with")
    args = ap.parse_args()

    with safe_open(args.weights, framework="pt") as f:
        experiment = f.metadata()["pccn.experiment"]
        tensors = {k: f.get_tensor(k).float() for k in f.keys()}
    if not any(k.startswith("Indoor.") for k in tensors):
        raise SystemExit(f"{args.weights}: not an IndoorPccn (its tensors: {sorted(tensors)[:3]} ...)")
    k = int(re.search(r"Knn\(\s*k:\s*(\d+)", experiment).group(1))
    residual = re.search(r"residual:\s*true", experiment) is not None

    positions, colours = read_cloud(args.cloud)
    lo, hi = positions.min(0), positions.max(0)
    origin = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]], dtype=np.float32)
    features = np.concatenate([positions - origin, colours], 1)
    _, neighbors = cKDTree(positions).query(positions, k=k, workers=-1)

    torch.set_num_threads(2)
    with torch.no_grad():
        logits = IndoorPccn(tensors, residual)(torch.from_numpy(features), torch.from_numpy(positions), torch.from_numpy(neighbors.astype(np.int64)))
    ours = logits.argmax(1).numpy()
    print(f"{len(ours)} points, K = {k}, {len(IndoorPccn(tensors, residual).blocks)} blocks, classes predicted: {np.bincount(ours).tolist()}")
    if args.predictions:
        theirs = read_ply_property(args.predictions, "class").astype(np.int64)
        same = int((theirs == ours).sum())
        print(f"same class as pccn-predict: {same} of {len(ours)} points ({100 * same / len(ours):.3f}%)")
        differ = np.nonzero(theirs != ours)[0]
        if len(differ):
            top2 = logits[differ].topk(2, dim=1).values
            gap = (top2[:, 0] - top2[:, 1]).max().item()
            print(f"where they differ, the two best classes' logits are at most {gap:.2g} apart (logits span {logits.abs().max().item():.3g})")


if __name__ == "__main__":
    main()
