"""Writes the OpenCV reference fixtures for deckland-vision's camera tests.

Run once with OpenCV from PyPI (`pip install opencv-python-headless numpy`); the outputs are
committed, so the tests need neither Python nor OpenCV:

- opencv_calibration.yaml: a calibration written by cv2.FileStorage, as OpenCV's calibration
  tools write it (OpenCV 5 writes a `%YAML 1.2` header, OpenCV 4 wrote `%YAML:1.0`; both tag
  the matrices `!!opencv-matrix`). opencv4_calibration.yaml is the same file with OpenCV 4's
  header line, made by replacing the first line.
- opencv_tag36h11_images.json: OpenCV's images of a few AprilTag 36h11 markers, one character
  per cell (1 white), with the white outer ring added.
- opencv_projections.json: cv2.projectPoints of 3-D points in the camera frame, and
  cv2.undistortPoints of pixels, with the same intrinsics and plumb-bob distortion.
"""

import json

import cv2
import numpy as np

WIDTH, HEIGHT = 640, 480
K = np.array([[520.5, 0.0, 321.7], [0.0, 518.25, 238.9], [0.0, 0.0, 1.0]])
DIST = np.array([-0.28, 0.093, 0.0012, -0.0007, -0.014])

fs = cv2.FileStorage("opencv_calibration.yaml", cv2.FILE_STORAGE_WRITE)
fs.write("image_width", WIDTH)
fs.write("image_height", HEIGHT)
fs.write("camera_matrix", K)
fs.write("distortion_coefficients", DIST.reshape(1, 5))
fs.release()

rng = np.random.default_rng(7)
points = np.column_stack(
    [rng.uniform(-0.45, 0.45, 60), rng.uniform(-0.35, 0.35, 60), np.ones(60)]
) * rng.uniform(0.5, 20.0, (60, 1))
pixels, _ = cv2.projectPoints(points, np.zeros(3), np.zeros(3), K, DIST)
grid = np.array([[u, v] for u in np.linspace(5, WIDTH - 5, 9) for v in np.linspace(5, HEIGHT - 5, 7)])
normalised = cv2.undistortPoints(
    grid.reshape(-1, 1, 2), K, DIST, criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-14)
).reshape(-1, 2)

with open("opencv_projections.json", "w") as f:
    json.dump(
        {
            "opencv_version": cv2.__version__,
            "width": WIDTH,
            "height": HEIGHT,
            "camera_matrix": K.tolist(),
            "distortion": DIST.tolist(),
            "points_in_camera_m": points.tolist(),
            "projected_px": pixels.reshape(-1, 2).tolist(),
            "pixels_px": grid.tolist(),
            "undistorted_normalised": normalised.tolist(),
        },
        f,
        indent=1,
    )

with open("opencv_calibration.yaml") as f:
    lines = f.read().split("\n")
with open("opencv4_calibration.yaml", "w") as f:
    f.write("\n".join(["%YAML:1.0"] + lines[1:]))

dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
tags = {}
for tag_id in (0, 1, 4, 123, 586):
    cells = (cv2.aruco.generateImageMarker(dictionary, tag_id, 8) > 127).astype(int)
    full = np.ones((10, 10), dtype=int)
    full[1:9, 1:9] = cells
    tags[str(tag_id)] = ["".join(str(v) for v in row) for row in full.tolist()]
with open("opencv_tag36h11_images.json", "w") as f:
    json.dump(
        {
            "opencv_version": cv2.__version__,
            "note": "cv2.aruco DICT_APRILTAG_36h11 marker images, 1 px per cell, white outer ring added; "
            "OpenCV draws them turned 180 degrees from the AprilTag reference layout",
            "tags": tags,
        },
        f,
        indent=1,
    )
