"""The report's plots, drawn with matplotlib from what was computed elsewhere: Figs. 6-7 of every run,
the statistics' plots (the band, the sensitivity, the tolerance study's histograms), and the frames,
desired positions and insertion of Figs. 3-5 and 8 (computed in `scenes`)."""

from pathlib import Path

import numpy as np

from vservo_cli.core.camera import Camera, project
from vservo_cli.core.names import CONVERGED
from vservo_cli.reporting.band import short_label
from vservo_cli.reporting.canvas import figure, panel, save
from vservo_cli.reporting.scenes import Fig3Run, View, desired_dots
from vservo_cli.reporting.tables import AXES, status_of


def plot_fig6(result, path: Path, title: str = "") -> None:
    """Fig. 6's four panels over time: (a) the error P − P_d, (b) the control law (V, Ω), (c) the
    translation achieved (mm) and (d) the rotation achieved (deg), with the desired values dashed."""
    plt, fig, ax = figure(2, 2, (10, 6.5))
    series = result.series
    t, e, v = np.array(series.t), np.array(series.error), np.array(series.twist)
    labels = ("x", "y", "z")
    for i in range(3):
        ax[0, 0].plot(t, 1e3 * e[:, i], label=f"T{labels[i]} (mm)")
        ax[0, 0].plot(t, np.degrees(e[:, 3 + i]), "--", label=f"θu{labels[i]} (deg)")
        ax[0, 1].plot(t, 1e3 * v[:, i], label=f"V{labels[i]} (mm/s)")
        ax[0, 1].plot(t, np.degrees(v[:, 3 + i]), "--", label=f"Ω{labels[i]} (deg/s)")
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
    save(plt, fig, path)


def plot_fig7(result, path: Path, title: str = "") -> None:
    """Fig. 7: the target's position in the reference frame, (a) seen from above (x-y) and (b) in
    3-D, achieved (the robot's odometry) and the trajectory of(t) the law followed; (c) the velocity
    sent to the robot and (d) the velocity measured, the odometry's positions differentiated."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(12, 8.5), constrained_layout=True)
    ax = [fig.add_subplot(2, 2, 1), fig.add_subplot(2, 2, 2, projection="3d"),
          fig.add_subplot(2, 2, 3), fig.add_subplot(2, 2, 4)]  # fmt: skip
    achieved = 1e3 * np.array([M[:3, 3] for M in result.trajectory])
    reference = 1e3 * np.array([M[:3, 3] for M in result.reference])
    achieved -= achieved[0]
    reference -= reference[0]
    for a in ax[:2]:
        points = [
            (achieved, "-", "achieved (robot odometry)"),
            (reference, "--", "trajectory of(t) (as believed)"),
        ]
        for p, style, label in points:
            a.plot(*(p[:, :2].T if a is ax[0] else p.T), style, label=label)
    ax[0].set(xlabel="x (mm)", ylabel="y (mm)", title="(a) position, x-y view")
    ax[0].axis("equal")
    ax[1].set(xlabel="x (mm)", ylabel="y (mm)", zlabel="z (mm)", title="(b) position, x-y-z view")
    t, v = np.array(result.series.t), np.array(result.series.twist)
    progress = np.array(result.progress)  # mm and deg from the start, in the reference frame
    measured = np.gradient(progress, t, axis=0) if len(t) > 1 else np.zeros_like(progress)
    for i, n in enumerate("xyz"):
        ax[2].plot(t, 1e3 * v[:, i], label=f"V{n} (mm/s)")
        ax[2].plot(t, np.degrees(v[:, 3 + i]), "--", label=f"Ω{n} (deg/s)")
        ax[3].plot(t, measured[:, i], label=f"V{n} (mm/s)")
        ax[3].plot(t, measured[:, 3 + i], "--", label=f"Ω{n} (deg/s, of θu)")
    ax[2].set(xlabel="time (s)", title="(c) velocity sent to the robot")
    ax[3].set(xlabel="time (s)", title="(d) velocity measured (odometry)")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    fig.suptitle(title or "velocity control", fontsize=11)
    save(plt, fig, path)


def plot_run(result, sc, folder: Path, suffix: str = "", title: str = "") -> None:
    """A run's Fig. 6, and Fig. 7 for velocity control, as fig6SUFFIX.png (fig7SUFFIX.png) in ``folder``,
    titled by `run_title`."""
    if result.iterations:
        title = run_title(result, title or sc.name)
        plot_fig6(result, Path(folder) / f"fig6{suffix}.png", title)
        if sc.task.kind == "velocity":
            plot_fig7(result, Path(folder) / f"fig7{suffix}.png", title)


def run_title(result, name: str) -> str:
    """A plot's title: the run's name, and how it ended when it failed or steered on iterations
    without an inverse-model solution, so that no plot of a failed run passes for a good one."""
    if result.converged and not result.unreachable_iterations:
        return name
    return f"{name} — {'' if result.converged else 'FAILED: '}{status_of(result)}"


def plot_band(t1, t2, plots: Path) -> None:
    """Per task, per axis: the draws of each row (dots), ours (black bar) and the paper's (red ×)."""
    for block, rows in [("paper-table1", t1), *t2.items()]:
        rows = [r for r in rows[1:] if r.band is not None and r.band.draws is not None]
        if not rows:
            continue
        plt, fig, ax = figure(2, 3, (14, 7))
        for i, a in enumerate(ax.flat):
            for k, r in enumerate(rows):
                d = r.band.draws[:, i]
                a.plot(np.full(len(d), k) + np.linspace(-0.15, 0.15, len(d)), d, ".", color="C0", alpha=0.6)
                a.plot([k - 0.25, k + 0.25], [r.band.ours[i]] * 2, "k-", lw=2)
                if r.band.paper is not None:
                    a.plot(k, r.band.paper[i], "x", color="red", ms=9, mew=2)
            labels = [short_label(r.label) + (f" ({r.band.failed} left out)" if r.band.failed else "")
                      for r in rows]  # fmt: skip
            a.set_xticks(range(len(rows)), labels, rotation=30, fontsize=7)
            a.set_title(AXES[i], fontsize=9)
            a.grid(alpha=0.3)
        terms = ": achieved − desired" if rows[0].band.relative else ""
        fig.suptitle(
            f"{block}{terms}: rough calibrations drawn from the tolerances (dots, feature level), "
            "our table's row (bar), the paper's (red ×)",
            fontsize=10,
        )
        save(plt, fig, plots / f"band-{block}.png")


def plot_sensitivity(sens: dict, path: Path) -> None:
    """Per task, how far the arm truly ends from its goal against the calibration error (solid), and
    beside it, dashed, what the odometry reads through the believed e_M_o (the paper's measure,
    which carries that e_M_o's own error)."""
    plt, fig, ax = figure(1, 2, (11, 4))
    for s, pts in sens.items():
        ok = [p for p in pts if p.status == CONVERGED]
        failed = [p for p in pts if p.status != CONVERGED]
        for a, true, read in zip(ax, ("true_mm", "true_deg"), ("read_mm", "read_deg"), strict=True):
            (line,) = a.plot([100 * p.error for p in ok], [getattr(p, true) for p in ok], "o-", label=f"{s} (true)")
            a.plot([100 * p.error for p in ok], [getattr(p, read) for p in ok], "--", color=line.get_color(),
                   alpha=0.6, lw=1, label=f"{s} (odometry reads)")  # fmt: skip
            if failed:
                a.plot([100 * p.error for p in failed], [getattr(p, true) for p in failed], "x", color="red", ms=10, mew=2,
                       label=f"{s}: not converged")  # fmt: skip
    ax[0].set_ylabel("translation error (mm)")
    ax[1].set_ylabel("rotation error (deg)")
    for a in ax:
        a.set_xlabel("calibration error of px, py, u0, v0 (%)")
        a.set_yscale("symlog", linthresh=1.0)
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    fig.suptitle("how wrong the calibration may be: the arm's true distance from its goal (solid) and what the "
                 "odometry reads (dashed)", fontsize=10)  # fmt: skip
    save(plt, fig, path)


def plot_histograms(errors: dict[str, np.ndarray], target: tuple[float, float], path: Path) -> None:
    """Per task, the distribution of the true translation and rotation errors, the target dashed."""
    plt, fig, ax = figure(1, 2, (11, 4))
    for name, e in errors.items():
        finite = e[np.all(np.isfinite(e), axis=1)]
        for a, col in zip(ax, (0, 1), strict=True):
            a.hist(finite[:, col], bins=20, alpha=0.5, label=name)
    for a, limit, label in zip(ax, target, ("translation error (mm)", "rotation error (deg)"), strict=True):
        a.axvline(limit, color="k", ls="--", lw=1)
        a.set_xlabel(label)
        a.set_ylabel("runs")
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    fig.suptitle("true error at the end, calibrations drawn from the tolerances", fontsize=11)
    save(plt, fig, path)


def _draw_dots(a, dots: dict[int, np.ndarray], style: str, label: str) -> np.ndarray:
    """Dots by id (`scenes.desired_dots`) in red; returns their pixels."""
    uv = np.array(list(dots.values())).reshape(-1, 2)
    a.plot(uv[:, 0], uv[:, 1], style, color="red", ms=7, mew=1.5, label=label)
    return uv


def _draw_frame(a, cam: Camera, c_M_o: np.ndarray, length: float = 0.04) -> None:
    """The target frame's axes (x red, y green, z blue) at pose c_M_o."""
    ends = project(cam, c_M_o[:3, 3] + np.vstack([np.zeros(3), length * c_M_o[:3, :3].T]))
    for i, colour in enumerate(("red", "lime", "deepskyblue")):
        a.plot(*np.array([ends[0], ends[1 + i]]).T, "-", color=colour, lw=2)


def _zoom(a, cam: Camera, points: list[np.ndarray], margin: float = 60.0) -> None:
    """Frame the drawn points (the desired position may lie outside the image), within 25 % of the
    image's size beyond its borders."""
    p = np.vstack([q for q in points if len(q)])
    lo = np.maximum(p.min(axis=0) - margin, [-0.25 * cam.width, -0.25 * cam.height])
    hi = np.minimum(p.max(axis=0) + margin, [1.25 * cam.width, 1.25 * cam.height])
    side = max(hi - lo) / 2  # square, so that the views compare
    mid = (lo + hi) / 2
    a.set_xlim(mid[0] - side, mid[0] + side)
    a.set_ylim(mid[1] + side, mid[1] - side)


def _view(a, shown: View, cam: Camera, title: str) -> list[np.ndarray]:
    """One frame: the tracked dots (green), the target frame from their pose, and the desired
    position (red +) with the links from each dot to where it should be (green lines). Returns the
    pixels drawn."""
    panel(a, shown.image, cam, title)
    a.plot(shown.uv[:, 0], shown.uv[:, 1], "o", color="lime", ms=7, fillstyle="none", mew=1.5, label="tracked dots")
    if shown.c_M_o is not None:
        _draw_frame(a, cam, shown.c_M_o)
    drawn = [shown.uv]
    if shown.desired is not None:
        drawn += [_draw_dots(a, shown.desired, "+", "desired position")]
        for i, uv in zip(shown.ids, shown.uv, strict=True):
            if i in shown.desired:
                a.plot([uv[0], shown.desired[i][0]], [uv[1], shown.desired[i][1]], "-", color="lime", lw=0.8)
    return drawn


def plot_fig3_4(r: Fig3Run, folder: Path) -> None:
    """Fig. 3 (four frames of the run) as fig3.png and Fig. 4 (the initial position; the desired
    position without the head's control, as the first frame shows it; and with it, moved as the head
    turned) as fig4.png."""
    cam = r.camera
    plt, fig, ax = figure(1, len(r.shown), (4.2 * len(r.shown), 4.2))
    drawn = []
    for a, (title, shown) in zip(ax, r.shown, strict=True):
        drawn += _view(a, shown, cam, title)
    for a in ax:
        _zoom(a, cam, drawn)
    ax[0].legend(fontsize=7, loc="lower left")
    fig.suptitle(f"Fig. 3 — {r.scenario}: tracking, and the manipulator and the head controlled", fontsize=10)
    save(plt, fig, Path(folder) / "fig3.png")

    plt, fig, ax = figure(1, 3, (12.6, 3.8))
    titles = ("(a) initial position", "(b) desired position, no pan/tilt control",
              f"(c) desired position with pan/tilt control (it. {r.last})")  # fmt: skip
    for a, shown, title in zip(ax, r.initial, titles, strict=True):
        _view(a, shown, cam, title)
    ax[1].legend(fontsize=7, loc="lower left")
    fig.suptitle("Fig. 4 — the head's control moves the desired position in the image", fontsize=10)
    save(plt, fig, Path(folder) / "fig4.png")


def plot_fig5(image: np.ndarray, target, cases, folder: Path) -> None:
    """Fig. 5 as fig5.png: the desired position of a -500 mm move along the optical axis, drawn on
    the first frame, for each case of `scenes.fig5_desired`."""
    plt, fig, ax = figure(1, len(cases), (4.2 * len(cases), 3.6))
    for a, (e, cam, c_M_od) in zip(ax, cases, strict=True):
        panel(a, image, cam, f"calibration {100 * e:+.0f} %")
        _draw_dots(a, desired_dots(cam, target, c_M_od), "+", "desired position")
        a.set_xlim(-0.25 * cam.width, 1.25 * cam.width)
        a.set_ylim(1.25 * cam.height, -0.25 * cam.height)
    ax[0].legend(fontsize=7, loc="lower left")
    fig.suptitle(
        "Fig. 5 — calibration errors move the desired position (-500 mm along the optical axis)", fontsize=10
    )
    save(plt, fig, Path(folder) / "fig5.png")


def plot_insertion(sc, r, judged, folder: Path, images: bool) -> None:
    """Section 3.3 (Fig. 8) as insertion.png: over the run, how far the peg's rim is over the post,
    and the radial clearance its wall uses, against the clearance."""
    depth, used = judged.profile
    t = np.array(r.series.t)
    plt, fig, ax = figure(1, 2, (11, 4))
    ax[0].plot(t, depth)
    ax[0].axhline(sc.peg.depth_mm, color="k", ls="--", lw=1, label=f"required depth ({sc.peg.depth_mm:g} mm)")
    ax[0].set(xlabel="time (s)", ylabel="mm", title="peg's rim below the post's top (< 0: above it)")
    ax[1].plot(t, used)
    ax[1].axhline(
        judged.clearance_mm, color="r", ls="--", lw=1, label=f"clearance ({judged.clearance_mm:g} mm)"
    )
    ax[1].set(xlabel="time (s)", ylabel="mm", title="radial clearance used (axis offset + depth · sin tilt)")
    ax[1].set_ylim(0, max(3 * judged.clearance_mm, 1.0))
    for a in ax:
        if r.velocity_from is not None:
            a.axvline(t[r.velocity_from], color="grey", lw=1, label="insertion starts (velocity control)")
        if judged.collided_at is not None:
            a.axvline(t[judged.collided_at], color="r", lw=1.5, label="the wall cuts the post")
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    how = "through the image pipeline" if images else "feature level"
    fig.suptitle(f"{sc.name} {how}: {judged.status}", fontsize=10)
    save(plt, fig, Path(folder) / "insertion.png")


def plot_yield(curves: dict[str, np.ndarray], target: tuple[float, float], title: str, path: Path) -> None:
    """The distribution (CDF) of the true translation and rotation errors of each set of runs, the
    target marked: where a curve crosses the target's line is the fraction of runs within it."""
    plt, fig, ax = figure(1, 2, (11, 4))
    for name, e in curves.items():
        for a, col in zip(ax, (0, 1), strict=True):
            x = np.sort(e[:, col])
            a.step(x, np.arange(1, len(x) + 1) / len(x), where="post", label=f"{name} ({len(x)} runs)")
    for a, limit, label in zip(ax, target, ("translation error (mm)", "rotation error (deg)"), strict=True):
        a.axvline(limit, color="k", ls="--", lw=1, label=f"target {limit:g}")
        a.set(xlabel=label, ylabel="fraction of runs within", ylim=(0, 1.02))
        a.grid(alpha=0.3)
        a.legend(fontsize=8, loc="lower right")
    fig.suptitle(title, fontsize=11)
    save(plt, fig, path)
