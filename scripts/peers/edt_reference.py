"""Writes scipy's exact Euclidean distance transform of a mask as a PFM file.

usage: edt_reference.py MASK.png OUT.pfm

Foreground is every non-zero pixel (any channel); the value is the distance to the nearest
zero pixel, as scipy.ndimage.distance_transform_edt computes it. Used by phyllo-image's
tests to check phyllo's distance transform against scipy.
"""
import sys

import cv2
import numpy as np
from scipy import ndimage


def write_pfm(path, image):
    h, w = image.shape
    with open(path, "wb") as f:
        f.write(f"Pf\n{w} {h}\n-1\n".encode("ascii"))
        f.write(np.flipud(image).astype("<f4").tobytes())


def main():
    mask_path, out_path = sys.argv[1], sys.argv[2]
    img = cv2.imread(mask_path, cv2.IMREAD_UNCHANGED)
    if img is None:
        sys.exit(f"cannot read {mask_path}")
    mask = img != 0 if img.ndim == 2 else np.any(img != 0, axis=2)
    write_pfm(out_path, ndimage.distance_transform_edt(mask).astype(np.float32))


if __name__ == "__main__":
    main()
