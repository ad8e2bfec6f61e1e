#!/usr/bin/env python3
"""One RGB-D frame from an Intel RealSense, written in hairloop's frame folder layout.

    python3 scripts/capture-realsense.py DIR                # a frame from the camera
    python3 scripts/capture-realsense.py --synthetic DIR    # a generated frame, no camera

As world `camera`'s capture command (paths relative to the experiment file):

    capture = ["python3", "../scripts/capture-realsense.py", "{dir}"]

DIR receives rgb.png (8-bit RGB), depth.png (16-bit grey, millimetres along the optical axis,
registered to the colour image, 0 = no reading) and intrinsics.json (the colour stream's
pinhole fx, fy, cx, cy, width, height) — the layout plugins/camera/src/frame.rs reads.

The camera path needs `pyrealsense2` and `numpy` (pip install pyrealsense2 numpy). It aligns
depth to the colour stream (rs.align), takes the intrinsics from the colour stream's profile
and converts depth units to millimetres with the device's depth scale. Distortion is not
written: the layout assumes an undistorted colour image (the D400 series' colour stream has
near-zero coefficients; calibrate and undistort otherwise). Everything after the frames are
taken — the unit conversion and the file writers — is shared with --synthetic, which a test
runs, so only the few pyrealsense2 calls are untested without a camera.
"""

import argparse
import json
import os
import struct
import sys
import zlib


def write_png(path, width, height, pixels, channels, bit_depth):
    """A PNG from row-major `pixels` bytes (16-bit samples big-endian), written atomically."""
    color_type = {1: 0, 3: 2}[channels]
    stride = width * channels * bit_depth // 8
    if len(pixels) != stride * height:
        raise ValueError(f"{path}: {len(pixels)} bytes for {width}x{height}x{channels}")
    raw = b"".join(b"\x00" + pixels[y * stride:(y + 1) * stride] for y in range(height))

    def chunk(tag, data):
        crc = zlib.crc32(tag + data) & 0xFFFFFFFF
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", crc)

    header = struct.pack(">IIBBBBB", width, height, bit_depth, color_type, 0, 0, 0)
    data = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header)
            + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))
    part = path + ".part"
    with open(part, "wb") as f:
        f.write(data)
    os.replace(part, path)


def depth_to_mm(raw, depth_scale):
    """Depth units (a device's uint16 readings) to big-endian uint16 millimetres: rounded,
    0 kept as "no reading", beyond 65.535 m clipped."""
    factor = depth_scale * 1000.0
    out = bytearray(2 * len(raw))
    for i, v in enumerate(raw):
        mm = min(65535, int(round(v * factor))) if v > 0 else 0
        out[2 * i] = mm >> 8
        out[2 * i + 1] = mm & 0xFF
    return bytes(out)


def write_frame(folder, width, height, rgb, depth_raw, depth_scale, fx, fy, cx, cy):
    """rgb: row-major RGB bytes; depth_raw: row-major depth units registered to the colour
    image. intrinsics.json goes last, so a folder with it is complete."""
    os.makedirs(folder, exist_ok=True)
    write_png(os.path.join(folder, "rgb.png"), width, height, bytes(rgb), 3, 8)
    write_png(os.path.join(folder, "depth.png"), width, height,
              depth_to_mm(depth_raw, depth_scale), 1, 16)
    intrinsics = {"fx": fx, "fy": fy, "cx": cx, "cy": cy, "width": width, "height": height}
    part = os.path.join(folder, "intrinsics.json.part")
    with open(part, "w") as f:
        json.dump(intrinsics, f)
    os.replace(part, os.path.join(folder, "intrinsics.json"))


def synthetic(folder, width, height, depth_scale):
    """A frame with known content: colour (x, y, 128) mod 256; depth 0.4 m + 1 mm per column
    in the device's units, no reading in column 0."""
    rgb = bytearray()
    depth = []
    for y in range(height):
        for x in range(width):
            rgb += bytes((x % 256, y % 256, 128))
            depth.append(0 if x == 0 else int(round((0.4 + 0.001 * x) / depth_scale)))
    write_frame(folder, width, height, rgb, depth, depth_scale,
                fx=0.9 * width, fy=0.9 * width, cx=(width - 1) / 2, cy=(height - 1) / 2)


def from_camera(folder, width, height, fps, warmup):
    import numpy as np
    import pyrealsense2 as rs

    pipeline = rs.pipeline()
    config = rs.config()
    config.enable_stream(rs.stream.color, width, height, rs.format.rgb8, fps)
    config.enable_stream(rs.stream.depth, width, height, rs.format.z16, fps)
    profile = pipeline.start(config)
    try:
        depth_scale = profile.get_device().first_depth_sensor().get_depth_scale()
        align = rs.align(rs.stream.color)
        for _ in range(warmup):  # auto-exposure settles
            pipeline.wait_for_frames()
        frames = align.process(pipeline.wait_for_frames())
        color, depth = frames.get_color_frame(), frames.get_depth_frame()
        if not color or not depth:
            raise RuntimeError("the camera gave no colour or no depth frame")
        k = color.profile.as_video_stream_profile().intrinsics
        rgb = np.asanyarray(color.get_data())
        raw = np.asanyarray(depth.get_data())
        write_frame(folder, k.width, k.height, rgb.tobytes(), raw.ravel().tolist(),
                    depth_scale, k.fx, k.fy, k.ppx, k.ppy)
    finally:
        pipeline.stop()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir", help="the frame folder to write (world camera's {dir})")
    ap.add_argument("--synthetic", action="store_true", help="write a generated frame, no camera")
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--fps", type=int, default=30)
    ap.add_argument("--warmup", type=int, default=30, help="frames dropped first")
    ap.add_argument("--depth-scale", type=float, default=0.001,
                    help="metres per depth unit (--synthetic only; a camera reports its own)")
    a = ap.parse_args()
    try:
        if a.synthetic:
            synthetic(a.dir, a.width, a.height, a.depth_scale)
        else:
            from_camera(a.dir, a.width, a.height, a.fps, a.warmup)
    except ImportError as e:
        sys.exit(f"capture-realsense: {e}: pip install pyrealsense2 numpy")
    except Exception as e:  # the capture command's error, for world camera's message
        sys.exit(f"capture-realsense: {e}")
    print(f"wrote {a.dir}")


if __name__ == "__main__":
    main()
