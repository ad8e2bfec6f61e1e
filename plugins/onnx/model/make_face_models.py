#!/usr/bin/env python3
"""Writes the tiny ONNX models the tests of segmenter `onnx` and aligner `onnx-landmarks` run,
made of fixed operations (no training): they follow the contracts of those stages, not any
published network's weights.

    pip install onnx numpy && python3 make_face_models.py     (writes next to this script)

hair_seg.onnx — segmenter contract: input `image` 1x3xHxW (RGB in [0, 1], H and W symbolic),
output `scores` 1x2xHxW: class 0 background, class 1 hair, as logits. Hair is "dark": the hair
logit is 20 * (0.35 - luma), the background's 0 (a 1x1 convolution), so softmax puts the
boundary at luma 0.35.

dot_landmarks.onnx — landmark contract: input `image` 1x3x64x64, output `points` 1x3x2: the
normalised (x, y) of the reddest, the greenest and the bluest spot, each the soft-argmax of a
colour-difference heat map (1x1 convolution, x40, softmax over the pixels, times the pixel-centre
grid): a heat-map landmark network's last layers with the first ones replaced by a colour filter.
"""
import os

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

HERE = os.path.dirname(os.path.abspath(__file__))


def const(name, array):
    return numpy_helper.from_array(np.asarray(array, dtype=np.float32), name)


def model(graph):
    m = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)],
                          producer_name="hairloop make_face_models.py")
    m.ir_version = 8
    onnx.checker.check_model(m)
    return m


def hair_seg():
    k, t = 20.0, 0.35
    w = np.zeros((2, 3, 1, 1))
    w[1, :, 0, 0] = [-k * 0.299, -k * 0.587, -k * 0.114]
    b = np.array([0.0, k * t])
    graph = helper.make_graph(
        [helper.make_node("Conv", ["image", "w", "b"], ["scores"])],
        "hair_seg",
        [helper.make_tensor_value_info("image", TensorProto.FLOAT, [1, 3, "H", "W"])],
        [helper.make_tensor_value_info("scores", TensorProto.FLOAT, [1, 2, "H", "W"])],
        [const("w", w), const("b", b)],
    )
    return model(graph)


def dot_landmarks(size=64, sharpness=40.0):
    w = np.array([[1, -0.5, -0.5], [-0.5, 1, -0.5], [-0.5, -0.5, 1]]) * sharpness
    ys, xs = np.mgrid[0:size, 0:size]
    grid = np.stack([(xs.ravel() + 0.5) / size, (ys.ravel() + 0.5) / size], axis=1)
    graph = helper.make_graph(
        [
            helper.make_node("Conv", ["image", "w"], ["heat"]),
            helper.make_node("Reshape", ["heat", "flat_shape"], ["flat"]),
            helper.make_node("Softmax", ["flat"], ["weights"], axis=2),
            helper.make_node("MatMul", ["weights", "grid"], ["points"]),
        ],
        "dot_landmarks",
        [helper.make_tensor_value_info("image", TensorProto.FLOAT, [1, 3, size, size])],
        [helper.make_tensor_value_info("points", TensorProto.FLOAT, [1, 3, 2])],
        [
            const("w", w.reshape(3, 3, 1, 1)),
            numpy_helper.from_array(np.array([1, 3, size * size], dtype=np.int64), "flat_shape"),
            const("grid", grid),
        ],
    )
    return model(graph)


if __name__ == "__main__":
    for name, m in [("hair_seg.onnx", hair_seg()), ("dot_landmarks.onnx", dot_landmarks())]:
        path = os.path.join(HERE, name)
        onnx.save(m, path)
        print(path, os.path.getsize(path), "bytes")
