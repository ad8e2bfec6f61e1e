#!/usr/bin/env python3
"""Reference Gabor orientation bank, the straightforward way (OpenCV, opencv-python-headless < 5).

For each of N orientations theta_i = i*pi/N: cv2.getGaborKernel + cv2.filter2D (CV_32F, default
border), then the per-pixel argmax over the N responses. Reads a raw little-endian float32 gray
image, writes the argmax bins as raw little-endian uint16, prints one JSON line of timings.

    python3 gabor_reference.py --input gray.f32 --width 512 --height 512 --orientations 32 \
        --output bins.u16 [--ksize 17 --sigma 1.8 --lambd 4 --gamma 0.75 --repeat 5]

Install: pip install "opencv-python-headless<5" numpy
"""
import argparse
import json
import statistics
import time

import cv2
import numpy as np


def bank(n, ksize, sigma, lambd, gamma):
    return [
        cv2.getGaborKernel((ksize, ksize), sigma, i * np.pi / n, lambd, gamma, 0, ktype=cv2.CV_32F)
        for i in range(n)
    ]


def orientation_bins(gray, kernels):
    responses = np.stack([cv2.filter2D(gray, cv2.CV_32F, k) for k in kernels])
    # |response|: a dark line answers as strongly as a bright one (Chai et al. 2012)
    return np.argmax(np.abs(responses), axis=0).astype(np.uint16)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--input", required=True)
    p.add_argument("--width", type=int, required=True)
    p.add_argument("--height", type=int, required=True)
    p.add_argument("--orientations", type=int, required=True)
    p.add_argument("--output", required=True)
    p.add_argument("--ksize", type=int, default=17)
    p.add_argument("--sigma", type=float, default=1.8)
    p.add_argument("--lambd", type=float, default=4.0)
    p.add_argument("--gamma", type=float, default=0.75)
    p.add_argument("--repeat", type=int, default=5)
    a = p.parse_args()

    gray = np.fromfile(a.input, dtype="<f4").reshape(a.height, a.width)
    times = []
    bins = None
    for _ in range(a.repeat):
        start = time.perf_counter()
        kernels = bank(a.orientations, a.ksize, a.sigma, a.lambd, a.gamma)
        bins = orientation_bins(gray, kernels)
        times.append(time.perf_counter() - start)
    bins.astype("<u2").tofile(a.output)
    print(json.dumps({
        "best_s": min(times),
        "median_s": statistics.median(times),
        "opencv": cv2.__version__,
        "threads": cv2.getNumThreads(),
    }))


if __name__ == "__main__":
    main()
