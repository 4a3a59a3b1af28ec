#!/usr/bin/python3
"""xwd_to_png: an X window dump (XWD, e.g. the framebuffer file of ``Xvfb -fbdir DIR``,
DIR/Xvfb_screen0, or the output of ``xwd -root``) of a 24/32-bit TrueColor screen -> PNG (OpenCV).

    /usr/bin/python3 tools/xwd_to_png.py DIR/Xvfb_screen0 out.png [--width 1280]

The XWD format (X11 XWDFile.h): a header of big-endian 32-bit fields, the window name, the
colormap (12 bytes per entry), then the pixels, ``bytes_per_line`` per row. Used by
tools/rviz_screenshot.sh; not a test. Exit 1 with a message on a dump it cannot read.
"""
import argparse
import struct
import sys

import cv2
import numpy as np

_FIELDS = ("header_size", "file_version", "pixmap_format", "pixmap_depth", "pixmap_width", "pixmap_height",
           "xoffset", "byte_order", "bitmap_unit", "bitmap_bit_order", "bitmap_pad", "bits_per_pixel",
           "bytes_per_line", "visual_class", "red_mask", "green_mask", "blue_mask", "bits_per_rgb",
           "colormap_entries", "ncolors")
_XWD_VERSION, _ZPIXMAP, _LSB_FIRST = 7, 2, 0


def read_xwd(data: bytes) -> np.ndarray:
    """The BGR image (H, W, 3) uint8 of an XWD dump of a 32 bits-per-pixel TrueColor screen.
    Raises ValueError on anything else."""
    h = dict(zip(_FIELDS, struct.unpack(">20I", data[:80])))
    if h["file_version"] != _XWD_VERSION or h["pixmap_format"] != _ZPIXMAP or h["bits_per_pixel"] != 32:
        raise ValueError(f"unsupported XWD dump (version {h['file_version']}, format {h['pixmap_format']}, "
                         f"{h['bits_per_pixel']} bits per pixel): start Xvfb with -screen 0 WxHx24")
    offset = h["header_size"] + 12 * h["ncolors"]
    w, hgt, stride = h["pixmap_width"], h["pixmap_height"], h["bytes_per_line"]
    if len(data) < offset + stride * hgt:
        raise ValueError(f"XWD dump truncated: {len(data)} bytes, {offset + stride * hgt} needed")
    rows = np.frombuffer(data, np.uint8, stride * hgt, offset).reshape(hgt, stride)
    words = rows[:, :4 * w].reshape(hgt, w, 4).view(">u4" if h["byte_order"] != _LSB_FIRST else "<u4")[..., 0]
    channels = []
    for mask in (h["blue_mask"], h["green_mask"], h["red_mask"]):
        shift = (mask & -mask).bit_length() - 1
        channels.append(((words & mask) >> shift).astype(np.uint8))
    return np.dstack(channels)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("xwd", help="XWD dump (e.g. Xvfb -fbdir's Xvfb_screen0)")
    p.add_argument("png", help="PNG to write")
    p.add_argument("--width", type=int, default=0, help="scale to this width [px] (0: as is)")
    args = p.parse_args(argv)
    with open(args.xwd, "rb") as f:
        data = f.read()
    try:
        image = read_xwd(data)
    except ValueError as exc:
        print(f"xwd_to_png: {args.xwd}: {exc}", file=sys.stderr)
        return 1
    if args.width and args.width != image.shape[1]:
        height = round(image.shape[0] * args.width / image.shape[1])
        image = cv2.resize(image, (args.width, height), interpolation=cv2.INTER_AREA)
    if not cv2.imwrite(args.png, image, [cv2.IMWRITE_PNG_COMPRESSION, 9]):
        print(f"xwd_to_png: cannot write {args.png}", file=sys.stderr)
        return 1
    print(f"xwd_to_png: wrote {args.png} ({image.shape[1]}x{image.shape[0]})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
