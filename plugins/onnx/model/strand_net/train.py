#!/usr/bin/env python3
"""Trains strand_net.onnx: a small U-Net in HairStep's strand-map format, on simulator renders.

    pip install "jax[cpu]" onnx onnxruntime numpy
    cargo run --release -p hairloop-sim --example orientation_data -- train 500 DATA/train
    cargo run --release -p hairloop-sim --example orientation_data -- held-out 60 DATA/held-out
    cargo run --release -p hairloop --example loop_orientation_data -- held-out 24 DATA/loop-held-out
    cargo run --release -p hairloop --example loop_orientation_data -- train 150 DATA/train-loop  (optional)
    python3 train.py DATA            (writes strand_net.onnx and held_out.json next to this file)
    python3 train.py --evaluate MODEL.onnx DATA/SPLIT [EVERY]   (a network's errors on a split)

STRAND_NET_TRAIN names the training folders, comma-separated (default `train`, the committed
network's; frames are drawn uniformly over all of them: `train,train-loop` adds the loop's
states, measured and not kept, see README.md), STRAND_NET_STEPS the steps (3000),
STRAND_NET_WIDTHS the channels per level (12,24,40,64; wider ones and a fifth level measured and
not kept, see README.md), STRAND_NET_CROP and STRAND_NET_BATCH the training crops' side (96) and
their number per step (8), STRAND_NET_UP_WEIGHT the loss weight of hair pointing up in the image
(1; 5 measured and not kept), STRAND_NET_OUT where the two files go.

Contract (the `onnx` extractor's): input `image` 1x3xHxW, RGB in [0, 1] multiplied by the hair
mask the pipeline gives the extractor (segmented, closed, eroded); output `strand_map` 1x2xHxW in
[0, 1], channel 0 = 0.5 + 0.5 dx, channel 1 = 0.5 + 0.5 dy, (dx, dy) the root -> tip direction in
image axes (x right, y down). H and W must be multiples of 8.

Network: three stride-2 levels below full resolution (12/24/40/64 channels), two 3x3 convs per
level, nearest x2 upsampling + 1x1 conv + concatenation with the skip on the way up, LeakyReLU
0.01 (HairStep's), no normalisation layers, sigmoid head. Loss per hair pixel the network sees:
squared error of (dx, dy) against the unit ground-truth direction, plus 1 - cos 2(error) so that
the undirected axis is learnt even where the direction's sign is unclear.

Masks during training imitate the pipeline's: the ground-truth mask closed (1..13 px) and eroded
(1..19 px), each drawn per sample; loss only where the ground truth has hair inside that mask.
"""
import json
import os
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
CROP = int(os.environ.get("STRAND_NET_CROP", "96"))
BATCH = int(os.environ.get("STRAND_NET_BATCH", "8"))
STEPS = int(os.environ.get("STRAND_NET_STEPS", "3000"))
LR_MAX, LR_MIN = 2e-3, 5e-5
UP_WEIGHT = float(os.environ.get("STRAND_NET_UP_WEIGHT", "1"))
WIDTHS = [int(w) for w in os.environ.get("STRAND_NET_WIDTHS", "12,24,40,64").split(",")]


# ---------------------------------------------------------------- data


def load(folder):
    meta = json.load(open(os.path.join(folder, "meta.json")))
    n, h, w = meta["count"], meta["height"], meta["width"]
    rgb = np.memmap(os.path.join(folder, "rgb.u8"), np.uint8, "r", shape=(n, h, w, 3))
    mask = np.memmap(os.path.join(folder, "mask.u8"), np.uint8, "r", shape=(n, h, w))
    angle = np.memmap(os.path.join(folder, "angle.f32"), "<f4", "r", shape=(n, h, w))
    return meta, rgb, mask, angle


def window_reduce(m, size, axis, op, fill):
    if size <= 1:
        return m
    r = size // 2
    pad = [(0, 0)] * m.ndim
    pad[axis] = (r, r)
    p = np.pad(m, pad, constant_values=fill)
    v = np.lib.stride_tricks.sliding_window_view(p, size, axis=axis)
    return op(v, axis=-1)


def dilate(m, size):
    return window_reduce(window_reduce(m, size, 0, np.max, False), size, 1, np.max, False)


def erode(m, size):
    """The pipeline's erosion: cells beyond the border count as outside."""
    return window_reduce(window_reduce(m, size, 0, np.min, False), size, 1, np.min, False)


def close(m, size):
    """The `sim` segmenter's closing: the border replicated for the erosion step."""
    if size <= 1:
        return m
    r = size // 2
    grown = np.pad(dilate(m, size), r, mode="edge")
    return erode(grown, size)[r:-r, r:-r]


def pipeline_mask(mask, close_px, erode_px):
    return erode(close(mask.astype(bool), close_px), erode_px)


def network_input(rgb, mask):
    """A frame as the pipeline hands it to the network: the eroded hair mask (the truth closed 9,
    eroded 15) and the masked image, 1x3xHxW."""
    m_in = pipeline_mask(mask, 9, 15)
    return m_in, (rgb.astype(np.float32) / 255.0 * m_in[..., None]).transpose(2, 0, 1)[None]


def batch(sets, rng):
    """BATCH crops centred on hair, frames drawn uniformly over all training sets (each a
    (data, boxes) pair); the pipeline's mask is computed on the crop plus a margin wider than
    the closing and erosion reach (hair never touches the frame's border)."""
    counts = np.array([d[2].shape[0] for d, _ in sets])
    margin = 16
    xs, ts, ws = [], [], []
    while len(xs) < BATCH:
        i = rng.integers(counts.sum())
        s = int(np.searchsorted(np.cumsum(counts), i, side="right"))
        i -= counts[:s].sum()
        (_, rgb, mask, angle), boxes = sets[s]
        n, h, w = mask.shape
        x_lo, y_lo, x_hi, y_hi = boxes[i]
        cy, cx = rng.integers(y_lo, y_hi), rng.integers(x_lo, x_hi)
        y0 = int(np.clip(cy - CROP // 2, margin, h - CROP - margin))
        x0 = int(np.clip(cx - CROP // 2, margin, w - CROP - margin))
        big = (slice(y0 - margin, y0 + CROP + margin), slice(x0 - margin, x0 + CROP + margin))
        m_big = pipeline_mask(mask[i][big], int(rng.choice([1, 5, 9, 9, 13])), int(rng.choice(range(1, 20, 2))))
        mi = m_big[margin:-margin, margin:-margin]
        if mi.sum() < 200:
            continue
        sl = (slice(y0, y0 + CROP), slice(x0, x0 + CROP))
        img = rgb[i][sl].astype(np.float32) / 255.0 * mi[..., None]
        a = angle[i][sl]
        xs.append(img.transpose(2, 0, 1))
        ts.append(np.stack([np.cos(a), np.sin(a)]))
        up = np.sin(a) < 0  # hair pointing up in the image: its root below its tip
        ws.append((mi & (mask[i][sl] > 0)).astype(np.float32) * np.where(up, UP_WEIGHT, 1.0).astype(np.float32))
    return np.stack(xs), np.stack(ts).astype(np.float32), np.stack(ws)


def hair_boxes(mask):
    boxes = []
    for m in mask:
        ys, xs = np.nonzero(m)
        boxes.append((xs.min(), ys.min(), xs.max() + 1, ys.max() + 1))
    return boxes


# ---------------------------------------------------------------- network


def layers():
    """(name, in, out, kernel) of every conv, in the order the forward pass uses them."""
    c = WIDTHS
    spec = [("in0", 3, c[0], 3), ("in1", c[0], c[0], 3)]
    for lv in range(1, len(c)):
        spec += [(f"down{lv}", c[lv - 1], c[lv], 3), (f"enc{lv}", c[lv], c[lv], 3)]
    for lv in range(len(c) - 1, 0, -1):
        spec += [(f"up{lv}", c[lv], c[lv - 1], 1), (f"dec{lv}", 2 * c[lv - 1], c[lv - 1], 3)]
    spec += [("head", c[0], 2, 3)]
    return spec


def init(key):
    params = {}
    for name, cin, cout, k in layers():
        key, sub = jax.random.split(key)
        std = np.sqrt(2.0 / (cin * k * k))
        params[name] = (jax.random.normal(sub, (cout, cin, k, k)) * std, jnp.zeros(cout))
    return params


def conv(x, p, stride=1):
    w, b = p
    k = w.shape[-1]
    pad = k // 2
    y = jax.lax.conv_general_dilated(
        x, w, (stride, stride), [(pad, pad), (pad, pad)], dimension_numbers=("NCHW", "OIHW", "NCHW")
    )
    return y + b[None, :, None, None]


def act(x):
    return jax.nn.leaky_relu(x, 0.01)


def up2(x):
    return jnp.repeat(jnp.repeat(x, 2, axis=2), 2, axis=3)


def forward(params, x):
    h = act(conv(act(conv(x, params["in0"])), params["in1"]))
    skips = [h]
    for lv in range(1, len(WIDTHS)):
        h = act(conv(h, params[f"down{lv}"], 2))
        h = act(conv(h, params[f"enc{lv}"]))
        skips.append(h)
    for lv in range(len(WIDTHS) - 1, 0, -1):
        h = conv(up2(h), params[f"up{lv}"])
        h = act(conv(jnp.concatenate([h, skips[lv - 1]], axis=1), params[f"dec{lv}"]))
    return jax.nn.sigmoid(conv(h, params["head"]))


def loss_fn(params, x, t, w):
    d = 2.0 * forward(params, x) - 1.0
    sq = jnp.sum((d - t) ** 2, axis=1)
    u = d / jnp.sqrt(jnp.sum(d * d, axis=1, keepdims=True) + 1e-6)  # smooth at d = 0
    axis = 2.0 - 2.0 * jnp.sum(u * t, axis=1) ** 2  # 1 - cos 2(error)
    return jnp.sum((sq + axis) * w) / (jnp.sum(w) + 1.0)


@jax.jit
def step(params, opt, x, t, w, lr):
    loss, g = jax.value_and_grad(loss_fn)(params, x, t, w)
    m, v, k = opt
    k = k + 1
    m = jax.tree.map(lambda m, g: 0.9 * m + 0.1 * g, m, g)
    v = jax.tree.map(lambda v, g: 0.999 * v + 0.001 * g * g, v, g)
    corr = jnp.sqrt(1 - 0.999**k) / (1 - 0.9**k)
    params = jax.tree.map(lambda p, m, v: p - lr * corr * m / (jnp.sqrt(v) + 1e-8), params, m, v)
    return params, (m, v, k), loss


# ---------------------------------------------------------------- evaluation

predict = jax.jit(forward)


def frame_errors(params, rgb, mask, angle, run=None):
    """Mean undirected and directed error (degrees) over the pipeline's eroded hair pixels
    (closed 9, eroded 15, where the ground truth has hair)."""
    m_in, x = network_input(rgb, mask)
    out = run(x) if run else np.asarray(predict(params, jnp.asarray(x)))
    d = 2.0 * out[0] - 1.0
    sel = m_in & (mask > 0)
    phi = np.arctan2(d[1], d[0])[sel]
    err = np.abs(np.angle(np.exp(1j * (phi - angle[sel]))))
    undirected = np.minimum(err, np.pi - err)
    return np.degrees(undirected.mean()), np.degrees(err.mean()), int(sel.sum())


def evaluate(params, data, run=None):
    """Per-frame errors of the trained network, or of `run` (an input -> strand map function)."""
    meta, rgb, mask, angle = data
    rows = []
    for i, f in enumerate(meta["frames"]):
        u, d, n = frame_errors(params, rgb[i], mask[i], angle[i], run)
        rows.append({"what": f["what"], "layout_seed": f["layout_seed"], "undirected_deg": float(u), "directed_deg": float(d), "pixels": n})
    return rows


# ---------------------------------------------------------------- ONNX export


def export(params, path):
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    nodes, inits = [], []

    def conv_node(x, name, stride=1):
        w, b = (np.asarray(a, np.float32) for a in params[name])
        k = w.shape[-1]
        inits.extend([numpy_helper.from_array(w, f"{name}.w"), numpy_helper.from_array(b, f"{name}.b")])
        nodes.append(
            helper.make_node("Conv", [x, f"{name}.w", f"{name}.b"], [name], kernel_shape=[k, k],
                             pads=[k // 2] * 4, strides=[stride, stride])
        )
        return name

    def act_node(x):
        nodes.append(helper.make_node("LeakyRelu", [x], [x + ".a"], alpha=0.01))
        return x + ".a"

    inits.append(numpy_helper.from_array(np.array([1, 1, 2, 2], np.float32), "scales"))
    h = act_node(conv_node(act_node(conv_node("image", "in0")), "in1"))
    skips = [h]
    for lv in range(1, len(WIDTHS)):
        h = act_node(conv_node(h, f"down{lv}", 2))
        h = act_node(conv_node(h, f"enc{lv}"))
        skips.append(h)
    for lv in range(len(WIDTHS) - 1, 0, -1):
        nodes.append(helper.make_node("Resize", [h, "", "scales"], [f"up{lv}.in"], mode="nearest",
                                      coordinate_transformation_mode="asymmetric", nearest_mode="floor"))
        h = conv_node(f"up{lv}.in", f"up{lv}")
        nodes.append(helper.make_node("Concat", [h, skips[lv - 1]], [f"cat{lv}"], axis=1))
        h = act_node(conv_node(f"cat{lv}", f"dec{lv}"))
    nodes.append(helper.make_node("Sigmoid", [conv_node(h, "head")], ["strand_map"]))
    graph = helper.make_graph(
        nodes, "strand_net",
        [helper.make_tensor_value_info("image", TensorProto.FLOAT, [1, 3, "H", "W"])],
        [helper.make_tensor_value_info("strand_map", TensorProto.FLOAT, [1, 2, "H", "W"])],
        inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)], producer_name="hairloop strand_net train.py")
    model.ir_version = 8
    onnx.checker.check_model(model)
    onnx.save(model, path)


def check_export(params, path, data):
    import onnxruntime

    _, rgb, mask, _ = data
    _, x = network_input(rgb[0], mask[0])
    ours = np.asarray(predict(params, jnp.asarray(x)))
    theirs = onnxruntime.InferenceSession(path).run(None, {"image": x})[0]
    diff = float(np.abs(ours - theirs).max())
    assert diff < 1e-4, f"ONNX export differs from the trained network by {diff}"
    return diff


def summarise(rows):
    return {
        "mean_undirected_deg": float(np.mean([r["undirected_deg"] for r in rows])),
        "mean_directed_deg": float(np.mean([r["directed_deg"] for r in rows])),
    }


def evaluate_onnx(model, folder, every=1):
    """`train.py --evaluate MODEL.onnx DIR [EVERY]`: a network's errors on a split (on every
    EVERY-th frame of it)."""
    import onnxruntime

    meta, rgb, mask, angle = load(folder)
    picked = range(0, meta["count"], every)
    meta = {**meta, "frames": [meta["frames"][i] for i in picked]}
    data = (meta, rgb[picked.start::every], mask[picked.start::every], angle[picked.start::every])
    session = onnxruntime.InferenceSession(model)
    rows = evaluate(None, data, lambda x: session.run(None, {"image": x})[0])
    print(json.dumps(summarise(rows), indent=1))


def main():
    if len(sys.argv) < 2 or (sys.argv[1] == "--evaluate" and len(sys.argv) < 4):
        sys.exit("usage: train.py DATA | train.py --evaluate MODEL.onnx DATA/SPLIT [EVERY]")
    if sys.argv[1] == "--evaluate":
        return evaluate_onnx(sys.argv[2], sys.argv[3], int(sys.argv[4]) if len(sys.argv) > 4 else 1)
    folder = sys.argv[1]
    out = os.environ.get("STRAND_NET_OUT", HERE)
    names = [n.strip() for n in os.environ.get("STRAND_NET_TRAIN", "train").split(",")]
    sets = [(d, hair_boxes(d[2])) for d in (load(os.path.join(folder, n)) for n in names)]
    held = load(os.path.join(folder, "held-out"))
    loop_held = load(os.path.join(folder, "loop-held-out"))
    rng = np.random.default_rng(0)
    params = init(jax.random.PRNGKey(0))
    n_weights = sum(int(np.prod(w.shape)) + int(b.shape[0]) for w, b in params.values())
    frames = {n: d[0]["count"] for n, (d, _) in zip(names, sets)}
    print(f"{n_weights} weights; training frames {frames}, {held[0]['count']} + {loop_held[0]['count']} held out", flush=True)
    zeros = jax.tree.map(jnp.zeros_like, params)
    opt = (zeros, zeros, jnp.zeros(()))
    start, recent = time.time(), []
    for k in range(STEPS):
        lr = LR_MIN + 0.5 * (LR_MAX - LR_MIN) * (1 + np.cos(np.pi * k / STEPS))
        params, opt, loss = step(params, opt, *batch(sets, rng), lr)
        recent.append(float(loss))
        if (k + 1) % 100 == 0 or k < 3:
            print(f"step {k + 1}/{STEPS} loss {np.mean(recent):.4f} ({time.time() - start:.0f} s)", flush=True)
            recent = []
    os.makedirs(out, exist_ok=True)
    onnx_path = os.path.join(out, "strand_net.onnx")
    export(params, onnx_path)
    diff = check_export(params, onnx_path, held)
    rows = evaluate(params, held)
    loop_rows = evaluate(params, loop_held)
    summary = {
        "weights": n_weights,
        "steps": STEPS,
        "training_frames": sum(frames.values()),
        "training_sets": frames,
        "training_seconds": round(time.time() - start),
        "onnx_max_abs_diff": diff,
        **{f"held_out_{k}": v for k, v in summarise(rows).items()},
        **{f"loop_held_out_{k}": v for k, v in summarise(loop_rows).items()},
        "frames": rows,
        "loop_frames": loop_rows,
    }
    by_style = {}
    for r in rows:
        by_style.setdefault(r["what"].split()[1], []).append(r["undirected_deg"])
    summary["held_out_by_initial_style_undirected_deg"] = {s: float(np.mean(v)) for s, v in by_style.items()}
    json.dump(summary, open(os.path.join(out, "held_out.json"), "w"), indent=1)
    print(json.dumps({k: v for k, v in summary.items() if not k.endswith("frames")}, indent=1))


if __name__ == "__main__":
    main()
