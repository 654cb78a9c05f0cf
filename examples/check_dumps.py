"""Recompute pccn's dumps in PyTorch, from their manifests alone, and print how far pccn is.

    pccn-bench layer --points 2000 --neighbors 20 --kernel avx2-paired-flipped --dump dumps/flipped
    pccn-bench network --model indoor --dump dumps/indoor
    python examples/check_dumps.py dumps/flipped dumps/indoor

A folder holding `layer.json` is one layer evaluation; one holding `network.json` is a whole
network (indoor, driving, modelnet or flow) evaluated three ways (eval, folded, train), its ops
run here one by one as the manifest lists them. Each is rebuilt here in float64 from the
files the manifest names, with torch's autograd for the gradients, and every output, loss,
gradient and updated running statistic is compared with pccn's: the line per file gives
max |pccn - torch| / max(|torch|) over the file. Exits 1 when any exceeds --tolerance.
Needs torch and numpy (pip install torch numpy). By hand, not in CI.
"""
import argparse
import json
import os
import sys

import numpy as np
import torch

torch.set_default_dtype(torch.float64)


def load(folder, name, grad=False):
    t = torch.from_numpy(np.load(os.path.join(folder, name)))
    if t.is_floating_point():
        t = t.double()
    return t.requires_grad_(grad)


class Report:
    def __init__(self, tolerance):
        self.tolerance, self.worst, self.failed = tolerance, 0.0, False

    def compare(self, what, pccn, torch_value, band=None, floor=0.0):
        """Relative error of `pccn` against `torch_value`, beyond an allowed `band` per element,
        relative to max |torch_value| or `floor`, whichever is larger."""
        pccn = pccn.detach().double()
        ours = torch_value.detach().double()
        own_scale = ours.abs().max().item() if ours.numel() else 0.0
        scale = max(own_scale, floor)
        excess = (pccn - ours).abs() - (band.reshape(ours.shape) if band is not None else 0.0)
        diff = excess.clamp(min=0.0).max().item() if ours.numel() else 0.0
        rel = diff / scale if scale > 0 else diff
        self.worst = max(self.worst, rel)
        flag = "" if rel <= self.tolerance else "   <-- over the tolerance"
        self.failed |= rel > self.tolerance
        beyond = " beyond the kink band" if band is not None else ""
        against = f"max |torch| {own_scale:.3g}" + (f", against its terms' size {floor:.3g}" if floor > own_scale else "")
        print(f"  {what:48s} rel {rel:.2e}  (max |diff|{beyond} {diff:.2e}, {against}){flag}")


def kernel_mlp(layers, activation, x):
    """g(x): linear layers with the activation between them. layers: [(weight [in, out], bias or None)]"""
    act = torch.relu if activation == "relu" else torch.tanh
    for i, (w, b) in enumerate(layers):
        x = x @ w + (b if b is not None else 0.0)
        if i < len(layers) - 1:
            x = act(x)
    return x


def conv(structure, params, features, support, queries, neighbors, mask):
    """A ContinuousConv as the manifest's formula says. params: the layer's tensors by their short
    names (kernel.layers.I.weight, ..., weight.weight, bias)."""
    m, k = neighbors.shape
    widths = structure["widths"]
    layers = [(params[f"kernel.layers.{i}.weight"], params.get(f"kernel.layers.{i}.bias")) for i in range(len(widths) - 1)]
    relative = queries[:, None, :] - support[neighbors]  # [m, k, d]
    g = kernel_mlp(layers, structure["activation"], relative)  # [m, k, o] or [m, k, f * o]
    f, o = structure["in_features"], structure["out_features"]
    if structure["form"] == "separable":
        contributions = g * (features @ params["weight.weight"])[neighbors]
    else:
        contributions = torch.einsum("mkf,mkfo->mko", features[neighbors], g.reshape(m, k, f, o))
    out = (contributions * mask[:, :, None]).sum(1)
    if structure["normalize"]:
        out = out / mask.sum(1, keepdim=True).clamp(min=1.0)
    if "bias" in params:
        out = out + params["bias"]
    return out


def kink_bands(structure, params, features, support, queries, neighbors, mask, out):
    """How far each position and first-layer gradient may move when the ReLU units whose
    pre-activation (y_i - x_j) W0 + b0 lies within 1e-5 of 0 take their derivative on the other
    side: the fused path computes that pre-activation as (y_i W0 + b0) - x_j W0, whose rounding
    can cross the kink. Per such slot and unit the gradient term is c = w_ij * sum_c out_ic P_jc
    W1[t, c] (P = features @ weight.weight); an element's band is the sum of |its terms|. No
    bands where the layer is not a separable ReLU one with one hidden layer (it does not fuse)."""
    if structure["activation"] != "relu" or structure["form"] != "separable" or len(structure["widths"]) != 3:
        return {}, 0
    with torch.no_grad():
        w0, b0, w1 = params["kernel.layers.0.weight"], params["kernel.layers.0.bias"], params["kernel.layers.1.weight"]
        relative = queries[:, None, :] - support[neighbors]
        near = ((relative @ w0 + b0).abs() < 1e-5) & (mask[:, :, None] > 0)
        weight = mask / (mask.sum(1, keepdim=True).clamp(min=1.0) if structure["normalize"] else 1.0)
        projected = (features @ params["weight.weight"])[neighbors]  # [m, k, o]
        c = (weight[:, :, None] * ((out[:, None, :] * projected) @ w1.T)).abs() * near  # [m, k, h]
        per_slot = torch.einsum("mkt,at->mka", c, w0.abs())
        support_band = torch.zeros_like(support).index_add_(0, neighbors.reshape(-1), per_slot.reshape(-1, 3))
        return {"support": support_band, "queries": per_slot.sum(1),
                "kernel.layers.0.weight": torch.einsum("mka,mkt->at", relative.abs(), c),
                "kernel.layers.0.bias": c.sum((0, 1))}, int(near.sum())


def check_layer(folder, report):
    meta = json.load(open(os.path.join(folder, "layer.json")))
    files = meta["files"]
    features = load(folder, files["features"], grad=True)
    support = load(folder, files["support"], grad=True)
    queries = load(folder, files["queries"], grad=True)
    neighbors = load(folder, files["neighbors"]).long()
    mask = load(folder, files["mask"])
    params = {p["name"]: load(folder, p["value"], grad=True) for p in meta["parameters"]}
    structure = dict(meta["kernel"], normalize=meta["normalize"], in_features=meta["shapes"]["f"], out_features=meta["shapes"]["o"])
    out = conv(structure, params, features, support, queries, neighbors, mask)
    (out.square().sum() / 2).backward()
    bands, kinks = kink_bands(structure, params, features, support, queries, neighbors, mask, out.detach())
    print(f"{folder}: layer, path {meta['path']}, kernels {json.dumps(meta['kernels_ran'])}, device {meta['device']}, "
          f"n {meta['shapes']['n']} m {meta['shapes']['m']} k {meta['shapes']['k']} f {meta['shapes']['f']} o {meta['shapes']['o']}, "
          f"{meta['padded_slots']} padded slots, weights {meta['fused_weights']}")
    if kinks:
        print(f"  {kinks} (slot, unit) pairs have their ReLU pre-activation within 1e-5 of 0: position and first-layer gradients "
              f"are compared beyond the band their terms span (either side of a kink is a right derivative)")
    report.compare("output", load(folder, files["output"]), out)
    report.compare("grad features", load(folder, files["grad_features"]), features.grad)
    report.compare("grad support", load(folder, files["grad_support"]), support.grad, band=bands.get("support"))
    report.compare("grad queries", load(folder, files["grad_queries"]), queries.grad, band=bands.get("queries"))
    for p in meta["parameters"]:
        report.compare(f"grad {p['name']}", load(folder, p["grad"]), params[p["name"]].grad, band=bands.get(p["name"]))


def cloud_rows(offsets):
    return list(zip(offsets[:-1], offsets[1:]))


def run_graph(ops, values, params, stats, offsets, mode, updated, term_scales=None):
    """Runs the ops over `values` (the named inputs and tables) in `mode`; batch norms in training
    mode put their updated running statistics into `updated`. With `term_scales`, the backward
    pass fills it with, per convolution bias (continuous or 3D), the largest over channels of the
    sum of |dL/dh| over the rows or voxels: the size of the terms its gradient sums."""
    values = dict(values)
    for op in ops:
        kind = op["op"]
        if kind == "continuous_conv":
            layer_params = {short: params[name] for short, name in op["parameters"].items()}
            indices, mask = values[op["neighbors"]]
            y = conv(op["structure"], layer_params, values[op["features"]], values[op["support"]], values[op["queries"]], indices, mask)
            if term_scales is not None and "bias" in op["parameters"] and y.requires_grad:
                name = op["parameters"]["bias"]
                y.register_hook(lambda g, name=name: term_scales.__setitem__(name, g.abs().sum(0).max().item()))
        elif kind == "batch_norm":
            x = values[op["input"]]
            axes = [a for a in range(x.dim()) if a != 1]
            shape = [1, -1] + [1] * (x.dim() - 2)
            mean, var = stats[op["running_mean"]], stats[op["running_var"]]
            if mode == "train":
                batch_mean = x.mean(axes)
                batch_var = (x - batch_mean.reshape(shape)).square().mean(axes)  # biased, as burn
                momentum = op["momentum"]
                updated[op["running_mean"]] = (1 - momentum) * mean + momentum * batch_mean.detach()
                updated[op["running_var"]] = (1 - momentum) * var + momentum * batch_var.detach()
                mean, var = batch_mean, batch_var
            y = (x - mean.reshape(shape)) / torch.sqrt(var.reshape(shape) + op["epsilon"]) * params[op["gamma"]].reshape(shape) + params[op["beta"]].reshape(shape)
        elif kind == "relu":
            y = torch.relu(values[op["input"]])
        elif kind == "add":
            y = values[op["inputs"][0]] + values[op["inputs"][1]]
        elif kind == "linear":
            y = values[op["input"]] @ params[op["weight"]]
            if op["bias"] is not None:
                y = y + params[op["bias"]]
        elif kind == "concat":
            y = torch.cat([values[name] for name in op["inputs"]], 1)
        elif kind == "cloud_max":
            x = values[op["input"]]
            y = torch.stack([x[a:b].max(0).values for a, b in cloud_rows(offsets)])
        elif kind == "to_points":
            x = values[op["input"]]
            y = torch.cat([x[c].expand(b - a, -1) for c, (a, b) in enumerate(cloud_rows(offsets))])
        elif kind == "conv3d":
            bias = params[op["bias"]] if op["bias"] is not None else None
            y = torch.nn.functional.conv3d(values[op["input"]], params[op["weight"]], bias, op["stride"], op["padding"], op["dilation"], op["groups"])
            if term_scales is not None and bias is not None and y.requires_grad:
                name = op["bias"]
                y.register_hook(lambda g, name=name: term_scales.__setitem__(name, g.abs().sum((0, 2, 3, 4)).max().item()))
        elif kind == "max_pool3d":
            y = torch.nn.functional.max_pool3d(values[op["input"]], op["kernel_size"], op["stride"], op["padding"])
        elif kind == "sample_points":
            volume = values[op["input"]]
            rows = volume.permute(0, 2, 3, 4, 1).reshape(-1, volume.shape[1])
            indices, weights = values[op["indices"]].long(), values[op["weights"]]
            y = (rows[indices] * weights[:, :, None]).sum(1)
        elif kind == "ones":
            y = torch.ones(values[op["rows_of"]].shape[0], 1)
        else:
            raise SystemExit(f"unknown op {kind!r}")
        values[op["output"]] = y
    return values


def network_loss(meta, folder, outputs):
    loss = meta["loss"]
    if "truth" in loss:
        truth = load(folder, loss["truth"])
        return sum((flow - truth).square().sum() for flow in outputs) / truth.shape[0]
    logits = outputs[0]
    labels = load(folder, loss["labels"]).long()
    log_p = torch.log_softmax(logits, 1).gather(1, labels[:, None])[:, 0]
    if "class_weights" not in loss:
        return -log_p.mean()
    weights = load(folder, loss["class_weights"])[labels] * load(folder, loss["labelled"])
    return -(weights * log_p).sum() / weights.sum()


def check_network(folder, report):
    meta = json.load(open(os.path.join(folder, "network.json")))
    values, offsets = {}, None
    for name, entry in meta["inputs"].items():
        if name == "cloud_offsets":
            offsets = entry
        elif isinstance(entry, dict) and "file" in entry:
            values[name] = load(folder, entry["file"])
    for name, table in meta["neighbors"].items():
        values[name] = (load(folder, table["indices"]).long(), load(folder, table["mask"]))
    graph = meta["graph"]
    print(f"{folder}: network {meta['model']}, device {meta['device']}, kernel asked {meta['host_kernel_asked']}, "
          f"{len(meta['parameters'])} parameters, {len(graph['ops'])} ops, outputs {len(graph['outputs'])}")
    stats = {s["name"]: load(folder, s["value"]) for s in meta["running_statistics"]}
    for mode in ["eval", "folded", "train"]:
        entries = meta["folded"]["parameters"] if mode == "folded" else meta["parameters"]
        ops = meta["folded"]["ops"] if mode == "folded" else graph["ops"]
        params = {p["name"]: load(folder, p["value"], grad=mode == "train") for p in entries}
        updated, term_scales = {}, {}
        computed = run_graph(ops, values, params, stats, offsets, mode, updated, term_scales)
        outputs = [computed[name] for name in (meta["folded"] if mode == "folded" else graph)["outputs"]]
        loss = network_loss(meta, folder, outputs)
        result = meta["results"][mode]
        for entry, output in zip(result["outputs"], outputs):
            report.compare(f"{mode} {entry['file']}", load(folder, entry["file"]), output)
        report.compare(f"{mode} loss", torch.tensor(result["loss"]), loss)
        if mode != "train":
            continue
        loss.backward()
        # A convolution's bias gradient sums dL/dh over the points; before a training batch norm
        # that sum is zero (the norm takes the batch mean away), so it is measured against the
        # size of its terms (sum_i |dL/dh_i|), not against zero.
        for p in meta["parameters"]:
            floor = term_scales.get(p["name"], 0.0)
            report.compare(f"train grad {p['name']}", load(folder, p["train_grad"]), params[p["name"]].grad, floor=floor)
        for s in meta["running_statistics"]:
            report.compare(f"train {s['name']} after", load(folder, s["after_train_forward"]), updated[s["name"]])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folders", nargs="+", help="dump folders (layer.json or network.json)")
    ap.add_argument("--tolerance", type=float, default=1e-4, help="largest relative error accepted (default 1e-4)")
    args = ap.parse_args()
    torch.set_num_threads(2)
    overall = Report(args.tolerance)
    for folder in args.folders:
        report = Report(args.tolerance)
        if os.path.exists(os.path.join(folder, "layer.json")):
            check_layer(folder, report)
        elif os.path.exists(os.path.join(folder, "network.json")):
            check_network(folder, report)
        else:
            raise SystemExit(f"{folder}: neither layer.json nor network.json")
        print(f"  largest relative error: {report.worst:.2e}")
        overall.worst, overall.failed = max(overall.worst, report.worst), overall.failed or report.failed
    print(f"largest relative error over {len(args.folders)} dumps: {overall.worst:.2e} (tolerance {args.tolerance:g})")
    sys.exit(1 if overall.failed else 0)


if __name__ == "__main__":
    main()
