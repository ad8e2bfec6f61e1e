#!/usr/bin/env python3
"""Writes tiny ONNX models with HairStep's strand-map contract, made of fixed operations.

    pip install onnx numpy && python3 make_model.py     (writes next to this script)

strands.onnx — input `image` 1x3xHxW (RGB in [0, 1], multiplied by the hair mask), output
`strand_map` 1x2xHxW in [0, 1]: channel 0 = 0.5 + 0.5*dx, channel 1 = 0.5 + 0.5*dy, where
(dx, dy) is the strand direction in image axes (x right, y down), scaled by the local
orientation coherence (so |(dx, dy)| is a confidence in [0, 1]).

How: luma (1x1 conv) -> Sobel gradients (3x3 conv) -> structure tensor (products, 7x7 Gaussian
depthwise conv) -> doubled-angle strand vector (Jyy - Jxx, -2 Jxy) -> half angle, choosing the
direction that points down the image (root above, tip below, as front hair hangs) -> scaled by
coherence |J_aniso| / trace -> mapped to [0, 1]. The height and width are symbolic.

Also writes three broken models for the error tests: wrong_input.onnx (1 input channel),
wrong_output.onnx (3 output channels), nan_output.onnx (sqrt of a negative number).
"""
import os

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

HERE = os.path.dirname(os.path.abspath(__file__))
EPS = 1e-6


def const(name, array):
    return numpy_helper.from_array(np.asarray(array, dtype=np.float32), name)


def gaussian(size, sigma):
    r = size // 2
    x = np.arange(-r, r + 1, dtype=np.float64)
    g = np.exp(-x * x / (2 * sigma * sigma))
    k = np.outer(g, g)
    return k / k.sum()


def strand_graph(in_channels=3, extra_output_channel=False, nan=False):
    inits = [
        const("w_luma", np.array([0.299, 0.587, 0.114], dtype=np.float32)[:in_channels].reshape(1, in_channels, 1, 1)
              if in_channels == 3 else np.ones((1, in_channels, 1, 1))),
        const("w_sobel", np.array([
            [[[-1, 0, 1], [-2, 0, 2], [-1, 0, 1]]],
            [[[-1, -2, -1], [0, 0, 0], [1, 2, 1]]],
        ]) / 8.0),
        const("w_pick_x", np.array([1, 0]).reshape(1, 2, 1, 1)),
        const("w_pick_y", np.array([0, 1]).reshape(1, 2, 1, 1)),
        const("w_blur", np.stack([gaussian(7, 2.0)[None]] * 3)),
        # (Jxx, Jyy, Jxy) -> (Jyy - Jxx, -2 Jxy): the strand's doubled-angle vector
        const("w_aniso", np.array([[-1, 1, 0], [0, 0, -2]]).reshape(2, 3, 1, 1)),
        const("w_trace", np.array([1, 1, 0]).reshape(1, 3, 1, 1)),
        const("w_first", np.array([1, 0]).reshape(1, 2, 1, 1)),
        const("w_second", np.array([0, 1]).reshape(1, 2, 1, 1)),
        const("eps", [EPS]),
        const("tiny", [1e-7]),
        const("zero", [0.0]),
        const("half", [0.5]),
        const("one", [1.0]),
    ]
    n = helper.make_node
    nodes = [
        n("Conv", ["image", "w_luma"], ["luma"]),
        n("Conv", ["luma", "w_sobel"], ["grad"], pads=[1, 1, 1, 1]),
        n("Conv", ["grad", "w_pick_x"], ["gx"]),
        n("Conv", ["grad", "w_pick_y"], ["gy"]),
        n("Mul", ["gx", "gx"], ["gxx"]),
        n("Mul", ["gy", "gy"], ["gyy"]),
        n("Mul", ["gx", "gy"], ["gxy"]),
        n("Concat", ["gxx", "gyy", "gxy"], ["products"], axis=1),
        n("Conv", ["products", "w_blur"], ["tensor"], pads=[3, 3, 3, 3], group=3),
        n("Conv", ["tensor", "w_aniso"], ["aniso"]),
        n("Conv", ["tensor", "w_trace"], ["trace"]),
        n("Mul", ["aniso", "aniso"], ["aniso_sq"]),
        n("Conv", ["aniso_sq", "w_first"], ["u2"]),
        n("Conv", ["aniso_sq", "w_second"], ["v2"]),
        n("Add", ["u2", "v2"], ["norm_sq"]),
        n("Add", ["norm_sq", "eps"], ["norm_sq_eps"]),
        n("Sqrt", ["norm_sq_eps"], ["norm"]),
        n("Conv", ["aniso", "w_first"], ["u"]),
        n("Conv", ["aniso", "w_second"], ["v"]),
        n("Div", ["u", "norm"], ["cos2"]),
        n("Div", ["v", "norm"], ["sin2"]),
        # half angle with dy >= 0: dx = sign(sin2) sqrt((1 + cos2) / 2), dy = sqrt((1 - cos2) / 2)
        n("Add", ["one", "cos2"], ["one_plus"]),
        n("Sub", ["one", "cos2"], ["one_minus"]),
        n("Mul", ["one_plus", "half"], ["hx2"]),
        n("Mul", ["one_minus", "half"], ["hy2"]),
        n("Max", ["hx2", "zero"], ["hx2_pos"]),
        n("Max", ["hy2", "zero"], ["hy2_pos"]),
        n("Sqrt", ["hx2_pos"], ["abs_dx"]),
        n("Sqrt", ["hy2_pos"], ["dy_unit"]),
        n("Add", ["sin2", "tiny"], ["sin2_shift"]),
        n("Sign", ["sin2_shift"], ["sx"]),
        n("Mul", ["abs_dx", "sx"], ["dx_unit"]),
        # coherence = |aniso| / trace, in [0, 1]
        n("Add", ["trace", "eps"], ["trace_eps"]),
        n("Div", ["norm", "trace_eps"], ["coherence_raw"]),
        n("Min", ["coherence_raw", "one"], ["coherence"]),
        n("Mul", ["dx_unit", "coherence"], ["dx"]),
        n("Mul", ["dy_unit", "coherence"], ["dy"]),
        n("Concat", ["dx", "dy"] + (["dy"] if extra_output_channel else []), ["direction"], axis=1),
        n("Mul", ["direction", "half"], ["direction_half"]),
        n("Add", ["direction_half", "half"], ["encoded"]),
    ]
    out = "encoded"
    if nan:
        nodes.append(n("Sub", ["zero", "one"], ["minus_one"]))
        nodes.append(n("Add", ["encoded", "minus_one"], ["below"]))
        nodes.append(n("Sub", ["below", "one"], ["negative"]))
        nodes.append(n("Sqrt", ["negative"], ["strand_map"]))
    else:
        nodes.append(n("Identity", [out], ["strand_map"]))
    channels = 3 if extra_output_channel else 2
    graph = helper.make_graph(
        nodes,
        "hairloop_tiny_strand_map",
        [helper.make_tensor_value_info("image", TensorProto.FLOAT, [1, in_channels, "H", "W"])],
        [helper.make_tensor_value_info("strand_map", TensorProto.FLOAT, [1, channels, "H", "W"])],
        inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)],
                              producer_name="hairloop make_model.py")
    model.ir_version = 8
    onnx.checker.check_model(model)
    return model


def main():
    for name, kwargs in [
        ("strands.onnx", {}),
        ("wrong_input.onnx", {"in_channels": 1}),
        ("wrong_output.onnx", {"extra_output_channel": True}),
        ("nan_output.onnx", {"nan": True}),
    ]:
        path = os.path.join(HERE, name)
        onnx.save(strand_graph(**kwargs), path)
        print(f"wrote {path} ({os.path.getsize(path)} bytes)")


if __name__ == "__main__":
    main()
