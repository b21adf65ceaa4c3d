#!/usr/bin/env python3
"""Camera intrinsics from photos of a printed chessboard, with OpenCV.

Prints the `camera` section of the car's config file (groundnav-car --config), with the
distortion coefficients OpenCV's calibrateCamera gives, and the RMS reprojection error.

    pip install opencv-python-headless
    python3 calibrate.py --cols 9 --rows 6 --square-mm 25 photos/*.jpg

--cols and --rows count the *inner* corners (a board of 10 x 7 squares has 9 x 6). Take 15-30
photos at the size the car streams (e.g. rpicam-still --width 640 --height 480), with the board
filling different parts of the image, tilted different ways, some near the corners.
"""
import argparse
import json
import sys

import cv2
import numpy as np


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cols", type=int, required=True, help="inner corners per row")
    p.add_argument("--rows", type=int, required=True, help="inner corners per column")
    p.add_argument("--square-mm", type=float, default=25.0, help="side of a square, mm")
    p.add_argument("photos", nargs="+")
    a = p.parse_args()

    board = np.zeros((a.rows * a.cols, 3), np.float32)
    board[:, :2] = np.mgrid[0 : a.cols, 0 : a.rows].T.reshape(-1, 2) * a.square_mm
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001)
    object_points, image_points, size = [], [], None
    for path in a.photos:
        gray = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
        if gray is None:
            print(f"{path}: not an image", file=sys.stderr)
            continue
        if size is not None and gray.shape[::-1] != size:
            print(f"{path}: {gray.shape[::-1]} is not {size}: skipped", file=sys.stderr)
            continue
        size = gray.shape[::-1]
        found, corners = cv2.findChessboardCorners(gray, (a.cols, a.rows), None)
        if not found:
            print(f"{path}: no {a.cols}x{a.rows} chessboard found", file=sys.stderr)
            continue
        corners = cv2.cornerSubPix(gray, corners, (11, 11), (-1, -1), criteria)
        object_points.append(board)
        image_points.append(corners)
    if len(image_points) < 5:
        print(f"only {len(image_points)} usable photos: take at least 10", file=sys.stderr)
        return 1
    rms, k, dist, _, _ = cv2.calibrateCamera(object_points, image_points, size, None, None)
    camera = {
        "width": size[0],
        "height": size[1],
        "fx": round(float(k[0, 0]), 2),
        "fy": round(float(k[1, 1]), 2),
        "cx": round(float(k[0, 2]), 2),
        "cy": round(float(k[1, 2]), 2),
        "distortion": [round(float(d), 6) for d in dist.ravel()[:5]],
    }
    print(json.dumps({"camera": camera}, indent=2))
    print(f"{len(image_points)} photos, RMS reprojection error {rms:.3f} px "
          "(under 0.5 is good; over 1, retake blurred or badly lit photos)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
