"""The plumb-bob lens model computed by OpenCV (opencv-python-headless, PyPI), for the lens test:
cv2.projectPoints of camera-frame points, cv2.undistortPointsIter of distorted pixels (P = K),
and cv2.initUndistortRectifyMap (R = I, new K = K) at sample pixels.

usage: opencv_lens.py INPUT.json   (K 3x3, D [k1 k2 p1 p2 k3], width, height, points, pixels, samples)
prints the three results as JSON
"""
import json
import sys

import cv2
import numpy as np

q = json.load(open(sys.argv[1]))
K = np.array(q["K"], dtype=np.float64).reshape(3, 3)
D = np.array(q["D"], dtype=np.float64)
pts = np.array(q["points"], dtype=np.float64).reshape(-1, 1, 3)
projected, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), K, D)
pix = np.array(q["pixels"], dtype=np.float64).reshape(-1, 1, 2)
criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-14)
undistorted = cv2.undistortPointsIter(pix, K, D, None, K, criteria)
map_x, map_y = cv2.initUndistortRectifyMap(K, D, None, K, (q["width"], q["height"]), cv2.CV_32FC1)
samples = [[float(map_x[v, u]), float(map_y[v, u])] for u, v in q["samples"]]
print(json.dumps({
    "projected": projected.reshape(-1, 2).tolist(),
    "undistorted": undistorted.reshape(-1, 2).tolist(),
    "rectify_map": samples,
    "opencv": cv2.__version__,
}))
