"""Tables, plots and reports: the paper's Figs. 6 and 7 for a run, and the suite's report."""

from pathlib import Path

import numpy as np

from vservo_cli.io.atomic import write_bytes

AXES = ("tx_mm", "ty_mm", "tz_mm", "rx_deg", "ry_deg", "rz_deg")


def _figure(rows: int, cols: int, size: tuple[float, float]):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt, *plt.subplots(rows, cols, figsize=size, constrained_layout=True)


def _save(plt, fig, path: Path) -> None:
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    write_bytes(path, buf.getvalue())


def plot_fig6(result, path: Path, title: str = "") -> None:
    """Fig. 6's four panels over time: (a) the error P − P_d, (b) the control law (V, Ω), (c) the
    translation achieved (mm) and (d) the rotation achieved (deg), with the desired values dashed."""
    plt, fig, ax = _figure(2, 2, (10, 6.5))
    data = np.array([r[:-1] for r in result.rows], dtype=float)
    t = data[:, 1]
    labels = ("x", "y", "z")
    for i in range(3):
        ax[0, 0].plot(t, 1e3 * data[:, 2 + i], label=f"T{labels[i]} (mm)")
        ax[0, 0].plot(t, np.degrees(data[:, 5 + i]), "--", label=f"θu{labels[i]} (deg)")
        ax[0, 1].plot(t, 1e3 * data[:, 8 + i], label=f"V{labels[i]} (mm/s)")
        ax[0, 1].plot(t, np.degrees(data[:, 11 + i]), "--", label=f"Ω{labels[i]} (deg/s)")
    progress = np.array(result.progress)
    for i in range(3):
        ax[1, 0].plot(t, progress[:, i], label=labels[i])
        ax[1, 1].plot(t, progress[:, 3 + i], label=labels[i])
        if result.desired is not None:
            ax[1, 0].axhline(result.desired[i], color=f"C{i}", ls=":", lw=1)
            ax[1, 1].axhline(result.desired[3 + i], color=f"C{i}", ls=":", lw=1)
    for a, name in zip(
        ax.ravel(),
        (
            "(a) error P − P_d",
            "(b) control law",
            "(c) translation achieved (mm)",
            "(d) rotation achieved (deg)",
        ),
        strict=True,
    ):
        a.set_title(name, fontsize=10)
        a.set_xlabel("time (s)")
        a.grid(alpha=0.3)
        a.legend(fontsize=7, ncol=2)
    fig.suptitle(title or "closed loop", fontsize=11)
    _save(plt, fig, path)


def plot_fig7(result, path: Path, title: str = "") -> None:
    """Fig. 7: the target's trajectory in the reference frame (achieved, and the trajectory of(t) the
    law followed), and its velocities over time."""
    plt, fig, ax = _figure(1, 2, (11, 4.5))
    achieved = 1e3 * np.array([M[:3, 3] for M in result.trajectory])
    reference = 1e3 * np.array([M[:3, 3] for M in result.reference])
    achieved -= achieved[0]
    reference -= reference[0]
    ax[0].plot(achieved[:, 1], achieved[:, 2], label="achieved (robot odometry)")
    ax[0].plot(reference[:, 1], reference[:, 2], "--", label="trajectory of(t) (as believed)")
    ax[0].set_xlabel("y (mm)")
    ax[0].set_ylabel("z (mm)")
    ax[0].axis("equal")
    data = np.array([r[:-1] for r in result.rows], dtype=float)
    for i, n in enumerate("xyz"):
        ax[1].plot(data[:, 1], 1e3 * data[:, 8 + i], label=f"V{n} (mm/s)")
        ax[1].plot(data[:, 1], np.degrees(data[:, 11 + i]), "--", label=f"Ω{n} (deg/s)")
    ax[1].set_xlabel("time (s)")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    fig.suptitle(title or "velocity control", fontsize=11)
    _save(plt, fig, path)
