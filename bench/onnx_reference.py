#!/usr/bin/env python3
"""The reference side of `cargo bench -p hairloop-onnx --bench vs_onnxruntime`.

    python3 onnx_reference.py make MODEL          writes the bench network (below) to MODEL
    python3 onnx_reference.py run MODEL IN OUT    times onnxruntime on IN, writes its output to
                                                  OUT, prints {"best_s": ..., "median_s": ...,
                                                  "library": the wheel's libonnxruntime}

The network has HairStep's strand-map layout (the published `Model`: a plain U-Net) with
random weights, seeded, so its cost is the real one and its output is comparable between
engines: encoder blocks of two [Conv3x3 -> BatchNorm -> LeakyReLU(0.01)] with 16/32/64/128/256
channels, a stride-2 Conv3x3 between blocks, decoder steps of nearest x2 upsampling -> Conv1x1
-> concatenation with the skip -> a block, head Conv3x3 16 -> 2 and a sigmoid (the map is in
[0, 1]). About 2.0 M weights, 12.8 GMAC at 512x512. IN and OUT are raw little-endian float32,
1x3x512x512 and 1x2x512x512. onnxruntime's CPU session uses every core (intra-op threads =
the core count), best and median of 5 after one warm-up.

    pip install onnx onnxruntime numpy
"""
import json
import os
import sys
import time

import numpy as np

SIZE = 512
CHANNELS = [16, 32, 64, 128, 256]


def make(path):
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    rng = np.random.default_rng(2024)
    nodes, inits = [], []
    count = [0]

    def name(stem):
        count[0] += 1
        return f"{stem}{count[0]}"

    def conv(x, cin, cout, k, stride=1):
        w, b, y = name("w"), name("b"), name("conv")
        fan_in = cin * k * k
        inits.append(numpy_helper.from_array(
            (rng.standard_normal((cout, cin, k, k)) * np.sqrt(2.0 / fan_in)).astype(np.float32), w))
        inits.append(numpy_helper.from_array(np.zeros(cout, np.float32), b))
        nodes.append(helper.make_node("Conv", [x, w, b], [y], kernel_shape=[k, k],
                                      strides=[stride, stride], pads=[k // 2] * 4))
        return y

    def bn_relu(x, c):
        s, bias, mean, var, y, z = (name(n) for n in ("s", "bb", "m", "v", "bn", "act"))
        for arr, n in [(1.0 + 0.1 * rng.standard_normal(c), s), (0.1 * rng.standard_normal(c), bias),
                       (0.1 * rng.standard_normal(c), mean), (1.0 + 0.1 * rng.random(c), var)]:
            inits.append(numpy_helper.from_array(arr.astype(np.float32), n))
        nodes.append(helper.make_node("BatchNormalization", [x, s, bias, mean, var], [y]))
        nodes.append(helper.make_node("LeakyRelu", [y], [z], alpha=0.01))
        return z

    def block(x, cin, cout):
        x = bn_relu(conv(x, cin, cout, 3), cout)
        return bn_relu(conv(x, cout, cout, 3), cout)

    x, skips, cin = "image", [], 3
    for i, c in enumerate(CHANNELS):
        if i > 0:
            x = conv(x, cin, cin, 3, stride=2)
        x = block(x, cin, c)
        skips.append((x, c))
        cin = c
    for x_skip, c in reversed(skips[:-1]):
        up, sc = name("up"), name("scales")
        inits.append(numpy_helper.from_array(np.array([1, 1, 2, 2], np.float32), sc))
        nodes.append(helper.make_node("Resize", [x, "", sc], [up], mode="nearest"))
        y = conv(up, cin, c, 1)
        cat = name("cat")
        nodes.append(helper.make_node("Concat", [y, x_skip], [cat], axis=1))
        x = block(cat, 2 * c, c)
        cin = c
    head = conv(x, cin, 2, 3)
    nodes.append(helper.make_node("Sigmoid", [head], ["strand_map"]))
    graph = helper.make_graph(
        nodes, "hairstep_layout_unet",
        [helper.make_tensor_value_info("image", TensorProto.FLOAT, [1, 3, SIZE, SIZE])],
        [helper.make_tensor_value_info("strand_map", TensorProto.FLOAT, [1, 2, SIZE, SIZE])],
        inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)],
                              producer_name="hairloop bench/onnx_reference.py")
    model.ir_version = 8
    onnx.checker.check_model(model)
    onnx.save(model, path)
    weights = sum(int(np.prod(t.dims)) for t in inits)
    print(json.dumps({"model": path, "weights": weights}))


def run(path, inp, out):
    import onnxruntime as ort

    options = ort.SessionOptions()
    options.intra_op_num_threads = os.cpu_count() or 1
    session = ort.InferenceSession(path, options, providers=["CPUExecutionProvider"])
    x = np.fromfile(inp, dtype="<f4").reshape(1, 3, SIZE, SIZE)
    session.run(None, {"image": x})
    times = []
    for _ in range(5):
        start = time.perf_counter()
        y = session.run(None, {"image": x})[0]
        times.append(time.perf_counter() - start)
    y.astype("<f4").tofile(out)
    times.sort()
    # the wheel's own C library, so hairloop's engine "onnxruntime" can run the very same one
    capi = os.path.join(os.path.dirname(ort.__file__), "capi")
    library = next(os.path.join(capi, f) for f in sorted(os.listdir(capi)) if f.startswith("libonnxruntime.so"))
    print(json.dumps({"best_s": times[0], "median_s": times[2], "threads": options.intra_op_num_threads, "library": library}))


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "make":
        make(sys.argv[2])
    elif len(sys.argv) == 5 and sys.argv[1] == "run":
        run(sys.argv[2], sys.argv[3], sys.argv[4])
    else:
        sys.exit(__doc__)
