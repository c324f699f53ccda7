"""Still images named on the command line."""

from pathlib import Path

import numpy as np

from vservo_cli.core.errors import VservoError

IMAGE_SUFFIXES = {".pgm", ".ppm", ".pbm", ".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp"}


def expand(paths: list[Path]) -> list[Path]:
    """Files as given, folders as their image files in name order; a missing path is exit 2."""
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            found = sorted(q for q in p.iterdir() if q.suffix.lower() in IMAGE_SUFFIXES)
            if not found:
                raise VservoError(f"{p}: folder holds no image ({', '.join(sorted(IMAGE_SUFFIXES))})")
            out.extend(found)
        elif p.exists():
            out.append(p)
        else:
            raise VservoError(f"{p}: no such file or folder")
    return out


def read_gray(path: Path) -> np.ndarray | None:
    """The image as 8-bit grey, or None when it cannot be decoded."""
    import cv2

    return cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
