"""The report's matplotlib canvas: a figure of panels off screen, a panel showing an image in its
pixel frame, and a PNG written atomically."""

import io
from pathlib import Path

import numpy as np

from vservo_cli.core.camera import Camera
from vservo_cli.io.atomic import write_bytes


def figure(rows: int, cols: int, size: tuple[float, float]):
    """pyplot, a figure and its axes, drawn without a display."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt, *plt.subplots(rows, cols, figsize=size, constrained_layout=True)


def save(plt, fig, path: Path) -> None:
    """The figure as a PNG at ``path`` (atomically), then closed."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    write_bytes(path, buf.getvalue())


def panel(a, image: np.ndarray, cam: Camera, title: str) -> None:
    """``image`` in grey with the image's border, untitled axes."""
    a.imshow(image, cmap="gray", vmin=0, vmax=255)
    a.plot([0, cam.width, cam.width, 0, 0], [0, 0, cam.height, cam.height, 0], "k-", lw=0.8)
    a.set_title(title, fontsize=9)
    a.set_xticks([])
    a.set_yticks([])
