#!/usr/bin/python3
"""Cut the open hand out of OpenCV's documentation photo handSrc.jpg into hand_rgba.png.

Usage: make_hand_cutout.py PATH/TO/handSrc.jpg [OUT.png]

How the photo is obtained (Debian 12, without installing the package):
    cd "$(mktemp -d)" && apt-get download opencv-doc &&
    dpkg-deb --fsys-tarfile opencv-doc_*.deb | tar -x ./usr/share/doc/opencv-doc/opencv4/html/handSrc.jpg

Method: skin pixels are those whose YCrCb red-difference Cr exceeds the table's by a margin
(the table in that photo is grey-white, Cr ~125; skin Cr ~135-150). The largest connected
component, closed and opened by an elliptic kernel and with its holes filled, is the hand. The
output is cropped to the hand's bounding box (plus a margin) and downscaled so that the PNG stays
small. It prints the hand's centre (centroid of the mask) in the cut-out's pixels for README.md.
"""
import sys

import cv2
import numpy as np

CR_THRESHOLD = 133      # table Cr ~125, skin >= ~135: the gap is where the threshold sits
MARGIN_PX = 4
MAX_SIDE_PX = 320       # keeps the PNG well under 200 kB


def hand_mask(bgr: np.ndarray) -> np.ndarray:
    """uint8 mask (0/255) of the largest skin-coloured blob, holes filled."""
    cr = cv2.cvtColor(bgr, cv2.COLOR_BGR2YCrCb)[:, :, 1]
    mask = (cv2.GaussianBlur(cr, (5, 5), 0) > CR_THRESHOLD).astype(np.uint8) * 255
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (7, 7))
    mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, kernel)
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, kernel)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask)
    if n < 2:
        raise ValueError("no skin-coloured region found")
    largest = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    mask = np.where(labels == largest, 255, 0).astype(np.uint8)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    filled = np.zeros_like(mask)
    cv2.drawContours(filled, contours, -1, 255, thickness=cv2.FILLED)
    return filled


def main(argv):
    if len(argv) < 2:
        print(__doc__)
        return 2
    bgr = cv2.imread(argv[1], cv2.IMREAD_COLOR)
    if bgr is None:
        print(f"cannot read {argv[1]}", file=sys.stderr)
        return 1
    out = argv[2] if len(argv) > 2 else "hand_rgba.png"
    mask = hand_mask(bgr)
    x, y, w, h = cv2.boundingRect(mask)
    x0, y0 = max(0, x - MARGIN_PX), max(0, y - MARGIN_PX)
    x1, y1 = min(bgr.shape[1], x + w + MARGIN_PX), min(bgr.shape[0], y + h + MARGIN_PX)
    rgba = np.dstack([bgr[y0:y1, x0:x1], mask[y0:y1, x0:x1]])
    scale = min(1.0, MAX_SIDE_PX / max(rgba.shape[:2]))
    if scale < 1.0:
        rgba = cv2.resize(rgba, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    cv2.imwrite(out, rgba, [cv2.IMWRITE_PNG_COMPRESSION, 9])
    m = cv2.moments((rgba[:, :, 3] > 127).astype(np.uint8), binaryImage=True)
    print(f"wrote {out}: {rgba.shape[1]}x{rgba.shape[0]} px, "
          f"hand centre (u, v) = ({m['m10'] / m['m00']:.1f}, {m['m01'] / m['m00']:.1f}) px")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
