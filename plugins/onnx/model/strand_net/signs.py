#!/usr/bin/env python3
"""Where strand_net's root -> tip flips are: hair that points up in the image.

    cargo run --release -p hairloop --example loop_orientation_data -- held-out 24 DATA/loop-held-out
    python3 plugins/onnx/model/strand_net/signs.py DATA/loop-held-out [MODEL.onnx] [REACH_PX]

Over the pipeline's eroded hair pixels of every frame (closed 9, eroded 15, where the truth has
hair), with the network next to this file unless another is given:

- flipped: the share whose direction is more than 90 degrees off the truth's;
- up: the share whose true direction points up in the image (its root below its tip, dy < 0),
  the share of those the network flips, and their share of all flips;
- vote: the flipped share after each pixel takes the sign its streamline votes for: the
  network's directions summed along the pixel's own axis, REACH_PX (default 60) each way,
  traced pixel by pixel through the eroded mask. If flips were speckles on strands the network
  reads the right way elsewhere, the vote would remove them; it does not when whole stretches of
  strand are flipped.

Figures are means over frames. Needs the training script's environment (train.py's loader).
"""
import os
import sys

import numpy as np
import onnxruntime

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import train  # noqa: E402  (its data loader and pipeline mask)


def streamline_vote(d, inside, reach):
    """`d` (2 x H x W, the network's directions) with each pixel of `inside` turned to the sign
    its streamline votes for."""
    h, w = inside.shape
    ys, xs = np.nonzero(inside)
    length = np.hypot(d[0], d[1]) + 1e-12
    ux, uy = d[0][ys, xs] / length[ys, xs], d[1][ys, xs] / length[ys, xs]
    votes = length[ys, xs].copy()  # the pixel's own direction
    for way in (1.0, -1.0):
        px, py = xs.astype(float), ys.astype(float)
        tx, ty = way * ux, way * uy
        alive = np.ones(len(ys), bool)
        for _ in range(reach):
            px, py = px + tx, py + ty
            qx, qy = np.rint(px).astype(int), np.rint(py).astype(int)
            alive &= (qx >= 0) & (qx < w) & (qy >= 0) & (qy < h)
            qx, qy = np.clip(qx, 0, w - 1), np.clip(qy, 0, h - 1)
            alive &= inside[qy, qx]
            ax, ay = d[0][qy, qx], d[1][qy, qx]
            along = ax * tx + ay * ty  # > 0: the network points the way being traced
            votes += np.where(alive, way * along, 0.0)
            # follow the axis, keeping the way being traced
            turn = np.where(along < 0, -1.0, 1.0) / length[qy, qx]
            tx, ty = np.where(alive, turn * ax, tx), np.where(alive, turn * ay, ty)
    out = d.copy()
    flip = votes < 0
    out[:, ys[flip], xs[flip]] *= -1.0
    return out


def main():
    folder = sys.argv[1]
    model = sys.argv[2] if len(sys.argv) > 2 else os.path.join(HERE, "strand_net.onnx")
    reach = int(sys.argv[3]) if len(sys.argv) > 3 else 60
    meta, rgb, mask, angle = train.load(folder)
    session = onnxruntime.InferenceSession(model)
    rows = []
    for i in range(meta["count"]):
        m_in, x = train.network_input(rgb[i], mask[i])
        d = 2.0 * session.run(None, {"image": x})[0][0] - 1.0
        sel = m_in & (mask[i] > 0)
        tx, ty = np.cos(angle[i][sel]), np.sin(angle[i][sel])
        flipped = d[0][sel] * tx + d[1][sel] * ty < 0
        up = ty < 0
        v = streamline_vote(d, m_in, reach)
        voted = v[0][sel] * tx + v[1][sel] * ty < 0
        rows.append([
            flipped.mean(),
            up.mean(),
            flipped[up].sum(),
            up.sum(),
            flipped.sum(),
            voted.mean(),
        ])
    r = np.array(rows, float)
    print(f"{len(r)} frames: flipped {100 * r[:, 0].mean():.2f} %; up {100 * r[:, 1].mean():.2f} % of the hair, "
          f"{100 * r[:, 2].sum() / max(r[:, 3].sum(), 1):.0f} % of it flipped, {100 * r[:, 2].sum() / max(r[:, 4].sum(), 1):.0f} % of all flips; "
          f"after a streamline vote over {reach} px each way: flipped {100 * r[:, 5].mean():.2f} %")


if __name__ == "__main__":
    main()
