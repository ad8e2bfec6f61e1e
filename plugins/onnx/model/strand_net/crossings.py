#!/usr/bin/env python3
"""Where strand_net's error on combed hair comes from: crossing strands finer than a field.

    cargo run --release -p hairloop-sim --example orientation_data -- combed 60 DATA/combed
    python3 plugins/onnx/model/strand_net/crossings.py DATA/combed [MODEL.onnx]
    python3 plugins/onnx/model/strand_net/crossings.py DATA/loop-held-out [MODEL.onnx]

For every frame, over the pipeline's eroded hair pixels (closed 9, eroded 15, where the truth
has hair), the mean undirected error of the network's field (the model next to this file unless
given) against: the renderer's truth; the truth smoothed at sigma 2 px (doubled-angle vectors:
the dominant flow); and of the smoothed truth against the truth itself; and the directed
error (root -> tip flips counted) (the structure finer than
a smooth field). Pixels whose truth axis has a coherence below 0.9 over 7 x 7 are "crossing"
(strands of different direction within a few pixels). Grouped by the frame's stroke count (scripted combing) or its loop's iterations so far
(`loop_orientation_data`); the last column is the share of pixels whose direction is off by
more than 90 degrees (root -> tip flipped).
Needs the training script's environment and scipy:
    pip install "jax[cpu]" onnx onnxruntime numpy scipy
"""
import os
import sys

import numpy as np
import onnxruntime
from scipy.ndimage import gaussian_filter, uniform_filter

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import train  # noqa: E402  (its data loader and pipeline mask)


def undirected_deg(p, q):
    e = np.abs(np.angle(np.exp(1j * (p - q))))
    return np.degrees(np.minimum(e, np.pi - e))


def main():
    folder = sys.argv[1]
    model = sys.argv[2] if len(sys.argv) > 2 else os.path.join(HERE, "strand_net.onnx")
    meta, rgb, mask, angle = train.load(folder)
    session = onnxruntime.InferenceSession(model)
    rows = []
    for i, f in enumerate(meta["frames"]):
        # scripted frames count strokes, a loop's frames iterations
        kind = "combed " if "combed " in f["what"] else "looped "
        strokes = int(f["what"].split(kind)[1].split()[0])
        m_in, x = train.network_input(rgb[i], mask[i])
        d = 2.0 * session.run(None, {"image": x})[0][0] - 1.0
        field = np.arctan2(d[1], d[0])
        hair = mask[i] > 0
        c, s, w = np.cos(2 * angle[i]) * hair, np.sin(2 * angle[i]) * hair, hair.astype(float)
        coherence = np.hypot(uniform_filter(c, 7), uniform_filter(s, 7)) / np.maximum(uniform_filter(w, 7), 1e-9)
        smooth = 0.5 * np.arctan2(gaussian_filter(s, 2), gaussian_filter(c, 2))
        sel = m_in & hair
        err = undirected_deg(field, angle[i])[sel]
        flipped = np.abs(np.angle(np.exp(1j * (field - angle[i]))))[sel]
        crossing = coherence[sel] < 0.9
        rows.append([
            strokes,
            err.mean(),
            undirected_deg(field, smooth)[sel].mean(),
            undirected_deg(smooth, angle[i])[sel].mean(),
            100.0 * crossing.mean(),
            err[crossing].mean() if crossing.any() else np.nan,
            err[~crossing].mean(),
            np.degrees(flipped.mean()),
            100.0 * (flipped > np.pi / 2).mean(),
        ])
    r = np.array(rows)
    looped = "looped " in meta["frames"][0]["what"]
    groups = [("1-5", (r[:, 0] > 0) & (r[:, 0] <= 5)), ("6-15", (r[:, 0] > 5) & (r[:, 0] <= 15)), ("16-30", r[:, 0] > 15)]
    if not looped:
        groups = [("0", r[:, 0] == 0), ("1-10", (r[:, 0] > 0) & (r[:, 0] <= 10)), ("11-150", r[:, 0] > 10)]
    print("iterations" if looped else "strokes", end="")
    print("   frames  error  vs smoothed truth  smoothed truth vs truth  crossing px  error there  elsewhere  directed  flipped px")
    for name, sel in groups:
        if sel.any():
            v = np.nanmean(r[sel], axis=0)
            print(f"{name:9s} {sel.sum():6d}  {v[1]:5.1f}  {v[2]:17.1f}  {v[3]:23.1f}  {v[4]:10.0f}%  {v[5]:11.1f}  {v[6]:9.1f}  {v[7]:8.1f}  {v[8]:9.1f}%")


if __name__ == "__main__":
    main()
