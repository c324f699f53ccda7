"""The Monte Carlo band of Tables 1-2: each row re-run under rough calibrations drawn from the
default tolerances, the band of its achieved values and where the paper's value falls in it."""


import zlib

import numpy as np

from vservo_cli.core.names import CONVERGED
from vservo_cli.experiment import tolerance as tol
from vservo_cli.experiment.scenario import load_scenario, truth
from vservo_cli.experiment.sweep.jobs import Job
from vservo_cli.reporting.paper import TABLE1, TABLE2, row_params
from vservo_cli.reporting.tables import AXES, Band

BAND_SAMPLES = 64  # rough calibrations per row of the Monte Carlo band: its 1-99 % band more than the range


def band_jobs(samples: int, seed: int = 0) -> dict[tuple[str, str], list]:
    """The Monte Carlo band's runs: for each row of Tables 1-2, ``samples`` rough calibrations drawn
    from the default tolerances (every source: camera, head, rig, arm, target, latency, plant),
    replacing the scenario's written and fitted errors; the row's own settings (its calibration
    error E, measured q, the head fixed) on top. Each draw has its own noise (its own seed); a task's
    rows share their draws, errors and noise alike (common random numbers: two rows differ by what
    the rows say, not by luck). Feature level."""
    out = {}
    for name, rows in [("paper-table1", [(label, sets) for label, _, sets in TABLE1]), *TABLE2.items()]:
        sc = load_scenario(name)
        world = truth(sc)
        n_joints, n_dots = world.robot.nq, len(world.target.ids)
        variables = tol.variables(sc, n_joints, n_dots)
        rng = np.random.default_rng([seed, 12])
        z = rng.standard_normal((samples, len(variables)))
        seeds = [tol.seed_of(u) for u in np.random.default_rng([seed, 13, zlib.crc32(name.encode())]).random(samples)]
        for label, sets in rows:
            own = row_params(sets)
            out[(name, label)] = [
                Job(name, {**tol.params({v.column: float(x * v.sigma) for v, x in zip(variables, zi, strict=True)},
                                        n_joints, n_dots), **own, "seed": s},
                    labels={"block": name, "row": label, "sample": i})
                for i, (zi, s) in enumerate(zip(z, seeds, strict=True))
            ]  # fmt: skip
    return out


def fill_band(t1, t2, outcomes: dict[tuple[str, str], list]) -> None:
    """Each table row's band: the 1st and 99th percentiles, per axis, over the rough calibrations,
    and the percentile at which the paper's value falls. Table 1's desired position is learnt
    through each draw's rig, so it moves with the draws: its band is on achieved − desired. Runs that
    did not converge, or steered on iterations without an inverse-model solution, are counted and
    left out of the band (their true errors kept)."""
    for block, rows in [("paper-table1", t1), *t2.items()]:
        relative = block == "paper-table1"
        ours0 = np.array(rows[0].ours) if relative else np.zeros(6)
        paper0 = np.array(rows[0].paper) if relative and rows[0].paper is not None else np.zeros(6)
        for r in rows[1:]:
            runs = outcomes[(block, r.label)]
            good = [o for o in runs if o.status == CONVERGED and not o.unreachable_iterations]
            a = np.array([np.subtract(o.achieved, o.desired) if relative else o.achieved for o in good]).reshape(-1, 6)
            r.band = Band(len(runs), len(runs) - len(good), relative=relative)
            r.band.true = np.array([(o.error_mm, o.error_deg) for o in runs], dtype=float).reshape(-1, 2)
            r.band.ours = np.array(r.ours) - ours0
            r.band.paper = None if r.paper is None else np.array(r.paper) - paper0
            if len(a):
                r.band.lo, r.band.hi = np.percentile(a, 1, axis=0), np.percentile(a, 99, axis=0)
                r.band.median = np.median(a, axis=0)
                r.band.draws = a
                if r.band.paper is not None:
                    p = r.band.paper
                    r.band.percentile = 100 * ((a < p).sum(axis=0) + 0.5 * (a == p).sum(axis=0)) / len(a)


def outside_band(r) -> list[int]:
    """The axes on which the paper's value falls outside the row's 1-99 % band."""
    b = r.band
    if b is None or b.paper is None or b.lo is None:
        return []
    return [i for i in range(6) if b.paper[i] < b.lo[i] or b.paper[i] > b.hi[i]]


def short_label(label: str) -> str:
    return (
        label.replace("actual", "").replace("calibration ", "").replace("with measured q", "meas. q").strip()
        or "actual"
    )


def band_section(t1, t2) -> list[str]:
    """The band's section: per task, its plot, then each row's 1-99 % band per axis and the paper's
    percentile."""
    blocks = [("paper-table1", t1), *t2.items()]
    if not any(r.band is not None for _, rows in blocks for r in rows):
        return []
    n = next(r.band.n for _, rows in blocks for r in rows if r.band is not None)
    md = [
        "## Monte Carlo band: where the paper's rows fall among rough calibrations",
        "",
        f"For each row, {n} rough calibrations drawn from the default tolerances (every source: camera, "
        "head, rig, arm, target, latency, plant; `vservo tolerance`'s draws), in place of the scenario's "
        "written and fitted errors, with the row's own settings on top (its calibration error E, measured "
        "q, the head fixed); a task's rows share their draws. Feature level (projected dots), unlike the "
        f"tables above. Each cell: the 1–99 % band of our achieved value, and in brackets the percentile "
        f"at which the paper's value falls among the draws (with {n} draws the band is about their range, "
        "and a percentile moves in steps of "
        f"{100 / n:.0f} %). **Bold**: the paper's value is outside the band. Runs that did not converge or "
        "steered without an inverse-model solution are counted in the last column and left out of the band.",
        "",
    ]
    for block, rows in blocks:
        relative = any(r.band is not None and r.band.relative for r in rows)
        terms = (" — achieved − desired: the desired position is learnt through each draw's rig, so it moves "
                 "with the draws; the paper's rows taken from its own desired row") if relative else ""  # fmt: skip
        md += [f"### {block}{terms}", "", f"![band {block}](plots/band-{block}.png)", "",
               "| row | " + " | ".join(AXES) + " | left out |", "|---" * 8 + "|"]  # fmt: skip
        for r in rows[1:]:
            b = r.band or Band(0, 0)
            out = outside_band(r)
            cells = []
            for i in range(6):
                if b.lo is None:
                    cells.append("—")
                    continue
                cell = f"{b.lo[i]:.1f} … {b.hi[i]:.1f}"
                if b.percentile is not None:
                    cell += f" ({b.percentile[i]:.0f} %)"
                cells.append(f"**{cell}**" if i in out else cell)
            md.append(f"| {r.label} | " + " | ".join(cells) + f" | {b.failed} of {b.n} |")
        md.append("")
    return md
