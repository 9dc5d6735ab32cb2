#!/usr/bin/env python3
"""Cross-check deckland's pyramidal Lucas-Kanade against OpenCV's calcOpticalFlowPyrLK.

Renders a landing with camera frames (`deckland land --frames`), runs `deckland perceive` on
that recording with its point tracks written out, then runs OpenCV's tracker on the same frames
from the same points with the same parameters (21x21 window, 3 levels = maxLevel 2, 30
iterations, epsilon 0.01 px, minEigThreshold 1e-4), one thread, and compares. deckland stops
its coarser levels at 0.1 px and starts each track at its IMU-predicted position; OpenCV starts
at the point itself.

Prints the median and 95th percentile of |ours - OpenCV| over points both trackers kept, and the
per-frame times: deckland's whole pipeline (grey conversion, pyramid, point selection, LK,
landmarks, q, W; image decoding excluded) and OpenCV's LK call alone.

Exit status 1 when the median difference exceeds --max-median-px (default 0.05), or when
--min-speedup is given and deckland's pipeline is not that many times faster.

Needs numpy and opencv-python-headless (pip install numpy opencv-python-headless).
"""

import argparse
import csv
import re
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import cv2
import numpy as np


def gray(path):
    """deckland's grey conversion: (77 R + 150 G + 29 B + 128) >> 8."""
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        sys.exit(f"cannot read {path}")
    b, g, r = (bgr[:, :, i].astype(np.uint32) for i in range(3))
    return ((77 * r + 150 * g + 29 * b + 128) >> 8).astype(np.uint8)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--deckland", default="target/release/deckland", help="the deckland binary")
    parser.add_argument("--scenario", default="default")
    parser.add_argument("--noise", type=float, default=0.005, help="render.noise_std of the frames")
    parser.add_argument("--work", help="working directory (default: a temporary one)")
    parser.add_argument("--max-frames", type=int, default=None,
                        help="frame pairs compared (default: all of them, the frames deckland's time covers; "
                             "with fewer, the two times cover different frames)")
    parser.add_argument("--max-median-px", type=float, default=0.05)
    parser.add_argument("--min-speedup", type=float, default=None)
    args = parser.parse_args()

    work = Path(args.work) if args.work else Path(tempfile.mkdtemp(prefix="deckland-lk-"))
    run = work / "run"
    subprocess.run(
        [args.deckland, "land", args.scenario, "--frames", "--no-plots", "--out", str(run),
         "--set", f"render.noise_std={args.noise}"],
        check=True, stdout=subprocess.DEVNULL,
    )
    tracks_csv = work / "tracks.csv"
    perceive = subprocess.run(
        [args.deckland, "perceive", "--frames", str(run / "frames"), "--calib", str(run / "camera.yaml"),
         "--imu", str(run / "imu.csv"), "--out", str(work / "measurements.csv"), "--tracks", str(tracks_csv),
         "--threads", "1"],
        check=True, capture_output=True, text=True,
    )
    match = re.search(r"perception: ([0-9.]+) ms per frame", perceive.stderr)
    if not match:
        sys.exit(f"no timing in deckland perceive's output:\n{perceive.stderr}")
    ours_ms = float(match.group(1))

    with open(run / "frames" / "frames.csv") as f:
        frames = [(float(r["t_s"]), run / "frames" / r["file"]) for r in csv.DictReader(f)]
    tracks = defaultdict(list)
    with open(tracks_csv) as f:
        for r in csv.DictReader(f):
            tracks[float(r["t_s"])].append(r)

    cv2.setNumThreads(1)
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 0.01)
    differences, opencv_s, pairs, both, ours_only, theirs_only = [], 0.0, 0, 0, 0, 0
    previous = gray(frames[0][1])
    last = len(frames) if args.max_frames is None else args.max_frames + 1
    for t_s, path in frames[1:last]:
        current = gray(path)
        rows = tracks.get(t_s, [])
        if rows:
            start = np.array([[float(r["previous_u"]), float(r["previous_v"])] for r in rows], np.float32)
            ours = np.array([[float(r["u"]), float(r["v"])] for r in rows], np.float32)
            ours_ok = np.array([r["status"] == "Tracked" for r in rows])
            began = time.perf_counter()
            theirs, status, _ = cv2.calcOpticalFlowPyrLK(
                previous, current, start.reshape(-1, 1, 2), None,
                winSize=(21, 21), maxLevel=2, criteria=criteria, minEigThreshold=1e-4,
            )
            opencv_s += time.perf_counter() - began
            pairs += 1
            theirs_ok = status.reshape(-1) == 1
            keep = ours_ok & theirs_ok
            both += int(keep.sum())
            ours_only += int((ours_ok & ~theirs_ok).sum())
            theirs_only += int((~ours_ok & theirs_ok).sum())
            differences.extend(np.linalg.norm(ours[keep] - theirs.reshape(-1, 2)[keep], axis=1))
        previous = current
    if not differences:
        sys.exit("no point tracked by both")
    d = np.array(differences)
    opencv_ms = 1e3 * opencv_s / pairs
    median = float(np.median(d))
    print(f"frame pairs {pairs}, points tracked by both {both} (only deckland {ours_only}, only OpenCV {theirs_only})")
    print(f"|deckland - OpenCV|: median {median:.4f} px, 95th percentile {np.percentile(d, 95):.4f} px, "
          f"fraction within 0.1 px {np.mean(d < 0.1):.3f}")
    print(f"deckland whole pipeline {ours_ms:.2f} ms/frame; OpenCV calcOpticalFlowPyrLK alone {opencv_ms:.2f} ms/frame; "
          f"deckland {opencv_ms / ours_ms:.2f}x the throughput")
    failed = median > args.max_median_px
    if args.min_speedup is not None and opencv_ms / ours_ms < args.min_speedup:
        print(f"speed-up below {args.min_speedup}")
        failed = True
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
