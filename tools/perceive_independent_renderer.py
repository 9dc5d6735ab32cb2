#!/usr/bin/env python3
"""`deckland perceive` on frames that another renderer drew: OpenCV's warpPerspective of a deck
image under a known motion, global and rolling shutter.

The deck is a textured plate with the 1 m red square at its centre, seen by a pinhole camera
(640 x 480, 90 degrees, looking straight down) from a vehicle that descends from 4 m while it
drifts and rolls and pitches at 1.5 and 2 Hz. Each frame is the homography of the deck plane
into the image (a rolling shutter: each band of rows with its own pose, its calibration saying
`rolling_shutter_readout_ms`). The IMU is the motion's own: the mean body rate over each
millisecond and the attitude. `perceive` then measures q and W, which this script compares
with the motion's q = R^T (T - p) / d and W = R^T v / d.

Checks (exit 1 if one fails; the figures are printed):
- global shutter: q in all but 3 frames and within 0.004 RMS, W in every frame after the first
  and within 6 % of its peak RMS (measured: 0.00005 and 0.66 %);
- rolling shutter (20 ms) with the readout in the calibration: W within twice the global
  shutter's error and at least 3 times better than the same frames without the readout key
  (measured: 1.0 % and 20 % of the peak).

Usage: perceive_independent_renderer.py --deckland target/release/deckland
"""

import argparse
import os
import subprocess
import sys
import tempfile

import cv2
import numpy as np

WIDTH, HEIGHT, FX = 640, 480, 320.0
CX, CY = (WIDTH - 1) / 2.0, (HEIGHT - 1) / 2.0
FPS, FRAMES = 30.0, 60
DECK_M, DECK_PX = 6.0, 3000  # 2 mm per pixel
READOUT_S = 0.020
BANDS = 30  # rows per band: 16


def rot_x(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def attitude(t):
    """world_from_body (NED from FRD), ZYX Euler angles."""
    roll = 0.10 * np.sin(2 * np.pi * 2.0 * t)
    pitch = 0.08 * np.sin(2 * np.pi * 1.5 * t + 0.7)
    yaw = 0.3 + 0.1 * t
    return rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)


VELOCITY = np.array([0.6, -0.3, 0.25])  # NED m/s: drifting, descending


def position(t):
    return np.array([-0.4, 0.3, -4.0]) + VELOCITY * t


# The camera looks down, image-up toward the nose: camera x = body y (right), camera y =
# -body x (down the image is aft), camera z = body z (down).
CAMERA_FROM_BODY = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
K = np.array([[FX, 0, CX], [0, FX, CY], [0, 0, 1.0]])


def deck_image(seed=7):
    """A textured grey deck (smooth noise at several scales) with the red square at its centre."""
    rng = np.random.default_rng(seed)
    texture = np.zeros((DECK_PX, DECK_PX), np.float32)
    for cells, weight in [(12, 0.5), (48, 0.35), (190, 0.3), (750, 0.25), (DECK_PX // 2, 0.2)]:
        small = rng.random((cells, cells)).astype(np.float32)
        texture += weight * cv2.resize(small, (DECK_PX, DECK_PX), interpolation=cv2.INTER_CUBIC)
    texture = (texture - texture.min()) / (texture.max() - texture.min())
    grey = (60 + 140 * texture).astype(np.uint8)
    image = np.dstack([grey, grey, grey])  # BGR
    half = int(round(0.5 / (DECK_M / DECK_PX)))
    c = DECK_PX // 2
    image[c - half : c + half, c - half : c + half] = (23, 28, 199)  # BGR red
    return image


def deck_pixel_to_plane():
    """Deck image pixel (column, row) -> deck plane (north, east, 1): rows run aft (north
    decreasing), columns to starboard (east), pixel centres at whole numbers."""
    s = DECK_M / DECK_PX
    return np.array([[0, -s, DECK_M / 2 - s / 2], [s, 0, -DECK_M / 2 + s / 2], [0, 0, 1.0]])


def homography(t):
    """Deck plane (north, east, 1) at z = 0 -> image pixels, at time t."""
    r_cw = CAMERA_FROM_BODY @ attitude(t).T
    c = position(t)
    m = np.column_stack([r_cw[:, 0], r_cw[:, 1], -r_cw @ c])
    return K @ m @ deck_pixel_to_plane()


def render(deck, t, readout_s):
    if readout_s <= 0:
        return cv2.warpPerspective(deck, homography(t), (WIDTH, HEIGHT), flags=cv2.INTER_AREA)
    frame = np.zeros((HEIGHT, WIDTH, 3), np.uint8)
    rows = HEIGHT // BANDS
    for band in range(BANDS):
        first = band * rows
        middle = first + (rows - 1) / 2.0
        row_t = t + readout_s * (middle / (HEIGHT - 1) - 0.5)
        # Render the band's rows: shift the homography so they land at the top.
        shift = np.array([[1, 0, 0], [0, 1, -first], [0, 0, 1.0]])
        part = cv2.warpPerspective(
            deck, shift @ homography(row_t), (WIDTH, rows), flags=cv2.INTER_AREA
        )
        frame[first : first + rows] = part
    return frame


def mean_rate(t0, t1):
    """Body rate over [t0, t1]: the rotation between the attitudes."""
    rotation = attitude(t0).T @ attitude(t1)
    vector, _ = cv2.Rodrigues(rotation)
    return vector.ravel() / (t1 - t0)


def quaternion(r):
    w = np.sqrt(max(0.0, 1 + r[0, 0] + r[1, 1] + r[2, 2])) / 2
    x = np.copysign(np.sqrt(max(0.0, 1 + r[0, 0] - r[1, 1] - r[2, 2])) / 2, r[2, 1] - r[1, 2])
    y = np.copysign(np.sqrt(max(0.0, 1 - r[0, 0] + r[1, 1] - r[2, 2])) / 2, r[0, 2] - r[2, 0])
    z = np.copysign(np.sqrt(max(0.0, 1 - r[0, 0] - r[1, 1] + r[2, 2])) / 2, r[1, 0] - r[0, 1])
    return w, x, y, z


def write_inputs(directory, readout_s, readout_key):
    deck = deck_image()
    frames = os.path.join(directory, "frames")
    os.makedirs(frames)
    with open(os.path.join(frames, "frames.csv"), "w") as f:
        f.write("t_ns,file\n")
        for k in range(FRAMES):
            t = 0.1 + k / FPS
            name = f"frame_{k:05d}.png"
            cv2.imwrite(os.path.join(frames, name), render(deck, t, readout_s))
            f.write(f"{int(round(t * 1e9))},{name}\n")
    with open(os.path.join(directory, "imu.csv"), "w") as f:
        f.write("t_ns,gyro_x_rps,gyro_y_rps,gyro_z_rps,qw,qx,qy,qz\n")
        for ms in range(1, int((0.1 + FRAMES / FPS + 0.1) * 1000)):
            t = ms * 1e-3
            values = [*mean_rate(t - 1e-3, t), *quaternion(attitude(t))]
            f.write(f"{ms * 1000000}," + ",".join(repr(float(v)) for v in values) + "\n")
    with open(os.path.join(directory, "camera.yaml"), "w") as f:
        f.write(
            f"image_width: {WIDTH}\nimage_height: {HEIGHT}\ncamera_name: opencv_warp\n"
            f"camera_matrix:\n  rows: 3\n  cols: 3\n  data: [{FX}, 0, {CX}, 0, {FX}, {CY}, 0, 0, 1]\n"
            "distortion_model: plumb_bob\n"
            "distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [0, 0, 0, 0, 0]\n"
        )
        if readout_key:
            f.write(f"rolling_shutter_readout_ms: {readout_s * 1e3}\n")


def measure(deckland, directory):
    out = os.path.join(directory, "measurements.csv")
    subprocess.run(
        [
            deckland,
            "perceive",
            "--frames",
            os.path.join(directory, "frames"),
            "--calib",
            os.path.join(directory, "camera.yaml"),
            "--imu",
            os.path.join(directory, "imu.csv"),
            "--out",
            out,
        ],
        check=True,
        capture_output=True,
    )
    rows = np.genfromtxt(out, delimiter=",", names=True, dtype=None, encoding="utf-8")
    q_err, w_err, w_peak = [], [], 0.0
    previous_t = None
    for row in rows:
        t = row["t_ns"] * 1e-9
        r = attitude(t)
        d = -position(t)[2]
        q_true = r.T @ (-position(t)) / d
        q = np.array([row["q_x"], row["q_y"], row["q_z"]])
        if np.all(np.isfinite(q)):
            q_err.append(np.linalg.norm(q - q_true))
        w = np.array([row["w_x"], row["w_y"], row["w_z"]])
        if previous_t is not None and np.all(np.isfinite(w)):
            # The flow over the interval: the truth at its middle.
            tm = 0.5 * (t + previous_t)
            w_true = attitude(tm).T @ VELOCITY / -position(tm)[2]
            w_err.append(np.linalg.norm(w - w_true))
            w_peak = max(w_peak, np.linalg.norm(w_true))
        previous_t = t
    rms = lambda e: float(np.sqrt(np.mean(np.square(e)))) if e else float("nan")
    return rms(q_err), len(q_err), rms(w_err), len(w_err), w_peak


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--deckland", required=True, help="the deckland binary")
    args = parser.parse_args()
    failures = []
    with tempfile.TemporaryDirectory() as root:
        results = {}
        for name, readout_s, key in [
            ("global", 0.0, False),
            ("rolling, readout in the calibration", READOUT_S, True),
            ("rolling, no readout key", READOUT_S, False),
        ]:
            directory = os.path.join(root, name.split(",")[0] + str(key))
            os.makedirs(directory)
            write_inputs(directory, readout_s, key)
            results[name] = measure(args.deckland, directory)
            q, nq, w, nw, peak = results[name]
            print(
                f"{name}: q RMS {q:.5f} ({nq} frames), W RMS {w:.4f} 1/s ({nw} frames, "
                f"{100 * w / peak:.2f} % of peak {peak:.3f})"
            )
        q, nq, w, nw, peak = results["global"]
        if nq < FRAMES - 3 or nw < FRAMES - 1:
            failures.append(f"global shutter: q in {nq}, W in {nw} of {FRAMES} frames")
        if not q < 0.004:
            failures.append(f"global shutter: q RMS {q}")
        if not w < 0.06 * peak:
            failures.append(f"global shutter: W RMS {w} against a peak of {peak}")
        w_rows = results["rolling, readout in the calibration"][2]
        w_none = results["rolling, no readout key"][2]
        if not w_rows < 2.0 * w:
            failures.append(f"rolling shutter with its readout: W RMS {w_rows} vs global {w}")
        if not w_none > 3 * w_rows:
            failures.append(f"the readout key changes little: {w_none} without vs {w_rows} with")
    for failure in failures:
        print("FAIL:", failure, file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
