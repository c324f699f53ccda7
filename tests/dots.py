"""A plain per-frame detector of white dots on black, independent of vservo's tracker, for checks."""

import cv2
import numpy as np


def bright_blobs_on_dark(gray: np.ndarray, threshold: int = 150, max_area: int = 5000) -> np.ndarray:
    """Centroids (N,2) and areas (N,) of bright, compact blobs whose surroundings are dark."""
    mask = (gray > threshold).astype(np.uint8)
    n, labels, stats, _centroids = cv2.connectedComponentsWithStats(mask, connectivity=8)
    out = []
    for k in range(1, n):
        x, y, w, h, area = stats[k]
        if not 8 <= area <= max_area or area < 0.55 * w * h:
            continue
        pad = max(3, int(0.5 * max(w, h)))
        x0, y0, x1, y1 = (
            max(x - pad, 0),
            max(y - pad, 0),
            min(x + w + pad, gray.shape[1]),
            min(y + h + pad, gray.shape[0]),
        )
        window = gray[y0:y1, x0:x1]
        ring = labels[y0:y1, x0:x1] != k
        # the moments of the grey levels over the blob give its centre, as a dot tracker would
        weights = np.where(labels[y0:y1, x0:x1] == k, window, 0).astype(float)
        if np.median(window[ring]) > 0.6 * window[~ring].mean():  # the surround must be much darker
            continue
        yy, xx = np.mgrid[y0:y1, x0:x1]
        out.append((np.sum(xx * weights) / weights.sum(), np.sum(yy * weights) / weights.sum(), area))
    return np.array(out).reshape(-1, 3)


def mire2_dots(gray: np.ndarray, previous: np.ndarray | None, reach: float = 25.0) -> np.ndarray | None:
    """The five dots of ViSP's mire-2 plate in model order (4 corners, then the centre), or None.

    In the first frame the largest blob is the centre and the corners are the four blobs nearest it,
    numbered counter-clockwise from the upper left; later, each dot is the blob nearest its previous
    position, within ``reach`` pixels."""
    blobs = bright_blobs_on_dark(gray)
    if len(blobs) < 5:
        return None
    if previous is None:
        centre = blobs[np.argmax(blobs[:, 2]), :2]
        others = blobs[np.argsort(np.linalg.norm(blobs[:, :2] - centre, axis=1))[1:5], :2]
        angles = np.arctan2(others[:, 1] - centre[1], others[:, 0] - centre[0])
        return np.vstack([others[np.argsort((angles + np.pi * 0.75) % (2 * np.pi))], centre])
    d = np.linalg.norm(blobs[None, :, :2] - previous[:, None, :], axis=2)
    nearest = np.argmin(d, axis=1)
    if len(set(nearest)) < 5 or d[np.arange(5), nearest].max() > reach:
        return None
    return blobs[nearest, :2]
