"""What the dot tracker really makes of a rendered dot, measured, and fitted as the feature-level
observer's model (vservo_cli/sim/centroid_noise.py): written as data to datasets/noise/centroid.yaml.

Run: python benchmarks/fit_centroid_noise.py [--seeds 4] [--workers 2] [--out datasets/noise/centroid.yaml]

1. The poses a real run passes through: paper-table1 and paper-table2-trans with every calibration
   perfect (the tolerance study's overrides, all zero), run in closed loop through the images
   (`TrackedImages`) at seeds 1..S; the true c_M_o of every frame recorded.
2. Each run's frames rendered again and tracked as `TrackedImages` does (its render options: image
   noise 2·pixel_noise/0.3 grey levels, texture 20, the run's scene), by four observers of the same
   scene: ``a`` the run's own noise draws, ``b`` other draws, ``0`` no image noise, ``2`` twice the
   noise (a's draws doubled).
3. Each tracked dot's error, tracked − the projection of its centre (what ProjectedDots delivers
   without noise), split into the geometric bias, centroid − centre (the rendered ellipse's area
   centroid, `Rendered.centroids`, against `Rendered.centres`; checked against the closed form of
   `centroid_noise.ellipses`), the rendering's part, tracked₀ − centroid, and the image noise's part,
   trackedₐ − tracked₀; each along the ellipse's minor and major axes, fitted by maximum likelihood
   as σ = s·(r/5 px)^q·cos^(−p) over the dots a feature-level observer sees (cos > EDGE_ON_COS); the
   rendering part's correlation between consecutive frames of a dot against how far the dot moved,
   fitted as exp(−d/ℓ); the noise part's correlation from frame to frame, and each part's
   correlation between the two coordinates.
"""

import argparse
import datetime
import json
import sys
import types
from multiprocessing import Pool
from pathlib import Path

import numpy as np
import yaml
from scipy.optimize import minimize, minimize_scalar

from vservo_cli.experiment.loop import run
from vservo_cli.experiment.scenario import build, load_scenario
from vservo_cli.experiment.tolerance.errors import params
from vservo_cli.sim.centroid_noise import R0_PX, ellipses
from vservo_cli.sim.world import EDGE_ON_COS, TrackedImages

ROOT = Path(__file__).resolve().parent.parent
TASKS = ("paper-table1", "paper-table2-trans")
OTHER_DRAWS = 7919  # the seed offset of observer b's noise (its scene, the texture, is a's)
COLUMNS = (
    "run", "frame", "row", "ua", "va", "ub", "vb", "u0", "v0", "u2", "v2", "cu", "cv", "gu", "gv",
    "shift_u", "shift_v", "minor_u", "minor_v", "radius_px", "cos",
)  # fmt: skip


def perfect(name: str) -> list[str]:
    """The overrides of a run with every calibration perfect, as the tolerance study writes them."""
    sc = load_scenario(name)
    setup = build(sc)
    sets = params({}, setup.true.robot.nq, len(setup.true.target.ids))
    return [f"{k}={json.dumps(v)}" for k, v in sets.items()]


def measure(task: tuple[int, str, int]) -> np.ndarray:
    """One run's samples (rows of COLUMNS): its poses recorded in closed loop through the images,
    then its frames rendered and tracked again by the four observers."""
    index, name, seed = task
    sc = load_scenario(name, [*perfect(name), f"seed={seed}"])
    poses: list[np.ndarray] = []
    run(sc, images=True, recorder=lambda k, t, world: poses.append(world.c_M_o()))
    setup = build(sc)
    target, cam, believed = setup.true.target, setup.true.camera, setup.believed.camera
    world = types.SimpleNamespace(target=target, camera=cam)
    a, b, zero, twice = (
        TrackedImages(target, believed, level, sc.seed, setup.true.water)
        for level in (sc.pixel_noise, sc.pixel_noise, 0.0, 2 * sc.pixel_noise)
    )
    b.seed += OTHER_DRAWS
    samples = []
    for k, c_M_o in enumerate(poses):
        seen = [dict(zip(*obs(world, c_M_o), strict=True)) for obs in (a, b, zero, twice)]
        shot = a.shot
        rows = np.array(sorted(set.intersection(*(set(s) for s in seen))), dtype=int)
        if not len(rows):
            continue
        c_P = target.xyz[rows] @ c_M_o[:3, :3].T + c_M_o[:3, 3]
        shape = ellipses(cam, c_P, target.normal[rows] @ c_M_o[:3, :3].T, target.radius[rows])
        tracked = [np.array([s[r] for r in rows]) for s in seen]
        samples.append(np.column_stack([
            np.full(len(rows), index), np.full(len(rows), k), rows, *tracked, shot.centres[rows],
            shot.centroids[rows], shape.shift, shape.minor, shape.radius_px, shape.cos,
        ]))  # fmt: skip
    return np.concatenate(samples)


def axes(e: np.ndarray, minor: np.ndarray) -> np.ndarray:
    """Errors (N,2) in (u, v) as their components along each ellipse's minor and major axes."""
    return np.c_[np.einsum("ij,ij->i", e, minor), minor[:, 0] * e[:, 1] - minor[:, 1] * e[:, 0]]


def fit_spread(e: np.ndarray, r: np.ndarray, c: np.ndarray) -> tuple[dict[str, float], float]:
    """σ = s·(r/R0_PX)^q·c^(−p) by maximum likelihood of zero-mean normal errors ``e``; the size's power
    q kept only where the data asks for it (the likelihood ratio against q = 0 beyond χ²₁'s 95 %,
    3.84). Returns the fit and the likelihood ratio (2 Δ log L)."""

    def nll(x):  # x = (log s, q, p)
        log_s = x[0] + x[1] * np.log(r / R0_PX) - x[2] * np.log(c)
        return float(np.sum(log_s + e**2 / (2 * np.exp(2 * log_s))))

    opts = {"xatol": 1e-8, "fatol": 1e-7, "maxiter": 6000}
    x0 = np.log(np.std(e))
    full = minimize(nll, [x0, 0.0, 0.0], method="Nelder-Mead", options=opts)
    sizeless = minimize(lambda x: nll([x[0], 0.0, x[1]]), [x0, 0.0], method="Nelder-Mead", options=opts)
    lr = 2 * (sizeless.fun - full.fun)
    log_s, q, p = full.x if lr > 3.84 else (sizeless.x[0], 0.0, sizeless.x[1])
    return {"s": float(np.exp(log_s)), "q": float(q), "p": float(p)}, float(lr)


def sigma(s: dict[str, float], r, c) -> np.ndarray:
    return s["s"] * (r / R0_PX) ** s["q"] * c ** -s["p"]


def consecutive(S: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i, j) of the same dot in consecutive frames of one run, both in the sample."""
    key = {(int(run), int(k), int(row)): i for i, (run, k, row) in enumerate(zip(S["run"], S["frame"], S["row"], strict=True))}
    pairs = [(i, key[(run, k + 1, row)]) for (run, k, row), i in key.items() if (run, k + 1, row) in key]
    return np.array(pairs, dtype=int).reshape(-1, 2).T


def fit_length(z: np.ndarray, z_next: np.ndarray, moved: np.ndarray) -> float:
    """ℓ of ρ = exp(−d/ℓ) by maximum likelihood of standardised pairs (z, z_next) of bivariate normals."""

    def nll(log_l):
        rho = np.clip(np.exp(-moved / np.exp(log_l)), 0.0, 0.999)
        return float(np.sum(0.5 * np.log(1 - rho**2) + (z**2 - 2 * rho * z * z_next + z_next**2) / (2 * (1 - rho**2))))

    return float(np.exp(minimize_scalar(nll, bounds=(np.log(1e-4), np.log(10.0)), method="bounded").x))


def corr(x, y) -> float:
    return float(np.corrcoef(x, y)[0, 1])


def main(argv: list[str]) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=4, help="closed-loop runs per task (seeds 1..N)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=ROOT / "datasets" / "noise" / "centroid.yaml")
    args = ap.parse_args(argv)
    tasks = [(i, name, seed) for i, (name, seed) in enumerate((n, s) for n in TASKS for s in range(1, args.seeds + 1))]
    with Pool(args.workers) as pool:
        A = np.concatenate(pool.map(measure, tasks))
    S = {c: A[:, i] for i, c in enumerate(COLUMNS)}
    uv = {k: A[:, [COLUMNS.index(f"u{k}"), COLUMNS.index(f"v{k}")]] for k in "ab02"}
    centre, centroid = np.c_[S["cu"], S["cv"]], np.c_[S["gu"], S["gv"]]
    minor, r, c = np.c_[S["minor_u"], S["minor_v"]], S["radius_px"], S["cos"]
    used = c > EDGE_ON_COS  # the dots a feature-level observer sees
    np.set_printoptions(precision=4, suppress=True)
    say = print

    say(f"{len(tasks)} closed-loop runs through the images ({', '.join(TASKS)}, seeds 1-{args.seeds}), "
        f"{len(np.unique(A[:, :2], axis=0))} frames, {len(A)} tracked dots "
        f"({used.sum()} at cos > {EDGE_ON_COS}, the dots ProjectedDots sees; the tracker measured "
        f"{(~used).sum()} more, at cos {c.min():.2f}-{EDGE_ON_COS})")  # fmt: skip
    say(f"apparent radius {r[used].min():.2f}-{r[used].max():.2f} px, cos of obliquity {c[used].min():.3f}-{c[used].max():.3f}")

    total = uv["a"] - centre
    say(f"\ntracked − projected centre: mean {total[used].mean(0)} px, std {total[used].std(0)} px "
        f"(i.i.d. 0.3 px is ProjectedDots' gaussian)")  # fmt: skip

    bias = centroid - centre
    closed = np.abs(S["shift_u"] - bias[:, 0]).max(), np.abs(S["shift_v"] - bias[:, 1]).max()
    b_ax = axes(bias, minor)
    say(f"(a) bias, centroid − centre: rms {np.sqrt(np.mean(bias[used] ** 2, axis=0))} px (u, v), "
        f"max |·| {np.abs(bias[used]).max():.4f} px; along the minor axis rms {np.sqrt(np.mean(b_ax[used, 0] ** 2)):.4f}, "
        f"across it {np.sqrt(np.mean(b_ax[used, 1] ** 2)):.5f}; closed form against the 96-gon's centroid: "
        f"within {max(closed):.1e} px")  # fmt: skip

    render = uv["0"] - centroid
    offset = render[used].mean(0)
    noise = uv["a"] - uv["0"]
    say(f"(b) the rest, tracked − centroid: std {(uv['a'] - centroid)[used].std(0)} px; "
        f"of it the rendering's part (no image noise) mean {offset} std {render[used].std(0)}, "
        f"the image noise's part std {noise[used].std(0)} (from two draws: {((uv['a'] - uv['b']) / np.sqrt(2))[used].std(0)})")  # fmt: skip
    cov_ab = np.mean(((uv["a"] - centroid - offset) * (uv["b"] - centroid - offset))[used], axis=0)
    say(f"    the part two noise draws share (cov) {np.sqrt(cov_ab)} px against the rendering part alone "
        f"{render[used].std(0)}: the rendering's part does not grow with the image noise")  # fmt: skip
    ratio = float(np.std((uv["2"] - uv["0"])[used]) / np.std(noise[used]))
    say(f"    twice the image noise: the noise part {ratio:.3f}× as large (linear in the image noise)")

    fits, rows = {}, []
    for part, e in (("noise", noise), ("render", render - offset)):
        e_ax = axes(e, minor)
        lr = {}
        for j, ax in enumerate(("minor", "major")):
            fits[f"{ax}_{part}"], lr[ax] = fit_spread(e_ax[used, j], r[used], c[used])
        say(f"\n{part} part along (minor, major) axes: std {e_ax[used].std(0)}, correlation between them "
            f"{corr(e_ax[used, 0], e_ax[used, 1]):+.3f} (in u, v: {corr(e[used, 0], e[used, 1]):+.3f})")  # fmt: skip
        say("    cos        n    r_px   σ_minor (fit)      σ_major (fit)")
        for lo, hi in ((0.25, 0.4), (0.4, 0.6), (0.6, 0.8), (0.8, 0.95), (0.95, 1.001)):
            m = used & (c >= lo) & (c < hi)
            fm = sigma(fits[f"minor_{part}"], r[m], c[m])
            fM = sigma(fits[f"major_{part}"], r[m], c[m])
            say(f"    {lo:.2f}-{hi:.2f} {m.sum():5d}  {r[m].mean():5.2f}   {e_ax[m, 0].std():.4f} ({np.sqrt(np.mean(fm**2)):.4f})"
                f"    {e_ax[m, 1].std():.4f} ({np.sqrt(np.mean(fM**2)):.4f})")  # fmt: skip
        for lo, hi in ((0, 4.5), (4.5, 5.5), (5.5, 10)):
            m = used & (r >= lo) & (r < hi)
            say(f"    r {lo:.1f}-{hi:.1f} px: n {m.sum():5d}, cos {c[m].mean():.2f}, σ {e_ax[m].std(0)}")
        rows.append((part, e_ax))
        say(f"    fitted σ = s·(r/5 px)^q·cos^(−p): minor {fits[f'minor_{part}']}, major {fits[f'major_{part}']}")
        say(f"    the size's power q against none: 2ΔlogL minor {lr['minor']:.1f}, major {lr['major']:.1f} "
            "(kept beyond 3.84, χ²₁'s 95 %)")
    if (~used).any():
        say(f"\nthe {(~used).sum()} dots the tracker measured at cos ≤ {EDGE_ON_COS} (ProjectedDots does not see "
            f"them): rendering part std {axes(render - offset, minor)[~used].std(0)} (minor, major)")  # fmt: skip

    i, j = consecutive({k: S[k] for k in ("run", "frame", "row")})
    keep = used[i] & used[j]
    i, j = i[keep], j[keep]
    moved = np.hypot(*(centre[j] - centre[i]).T)
    z = {}
    for part, e_ax in rows:
        fm, fM = (sigma(fits[f"{ax}_{part}"], r, c) for ax in ("minor", "major"))
        z[part] = e_ax / np.c_[fm, fM]
    say(f"\nconsecutive frames of one dot: {len(i)} pairs; the dot moved {np.median(moved):.3f} px (median), "
        f"{np.percentile(moved, 10):.4f}-{np.percentile(moved, 90):.3f} px (10-90 %)")  # fmt: skip
    say(f"    the noise part's correlation (minor, major): {corr(z['noise'][i, 0], z['noise'][j, 0]):+.3f}, "
        f"{corr(z['noise'][i, 1], z['noise'][j, 1]):+.3f} (none: drawn anew every frame)")  # fmt: skip
    zr = z["render"]
    length = fit_length(np.r_[zr[i, 0], zr[i, 1]], np.r_[zr[j, 0], zr[j, 1]], np.r_[moved, moved])
    say(f"    the rendering part's, against how far the dot moved (fitted exp(−d/ℓ), ℓ = {length:.4f} px):")
    say("    moved px         pairs   measured (minor, major)   exp(−d/ℓ)")
    bins = []
    for lo, hi in ((0, 0.01), (0.01, 0.03), (0.03, 0.06), (0.06, 0.12), (0.12, 0.3), (0.3, 100)):
        m = (moved >= lo) & (moved < hi)
        if m.sum() > 10:
            got = corr(zr[i[m], 0], zr[j[m], 0]), corr(zr[i[m], 1], zr[j[m], 1])
            bins.append([lo, hi, int(m.sum()), *got])
            say(f"    {lo:.2f}-{hi:6.2f}   {m.sum():6d}   {got[0]:+.3f}, {got[1]:+.3f}        "
                f"{np.mean(np.exp(-moved[m] / length)):.3f}")  # fmt: skip

    command = "python benchmarks/fit_centroid_noise.py" + (f" --seeds {args.seeds}" if args.seeds != 4 else "")
    data = {
        "fitted": [{
            "key": "model",
            "fitted_on": [f"{n}, every calibration perfect, seeds 1-{args.seeds}" for n in TASKS],
            "why": "the feature-level observer's noise, to agree with what the image pipeline's tracker makes: "
                   "the poses of closed-loop runs through the images, rendered and tracked again as "
                   "TrackedImages does, each tracked dot against its projected centre",
            "command": command,
            "date": datetime.date.today().isoformat(),
        }],
        "model": {
            "level_px": 0.3,
            **{k: {q: round(v, 6) for q, v in fits[k].items()}
               for k in ("minor_noise", "major_noise", "minor_render", "major_render")},
            "length_px": round(length, 5),
            "offset_px": [round(float(x), 5) for x in offset],
        },
        "sample": {
            "runs": len(tasks),
            "frames": len(np.unique(A[:, :2], axis=0)),
            "dots": int(used.sum()),
            "consecutive_pairs": len(i),
            "radius_px": [round(float(r[used].min()), 3), round(float(r[used].max()), 3)],
            "cos": [round(float(c[used].min()), 3), round(float(c[used].max()), 3)],
            "render": {"noise_grey_levels": 2.0, "texture": 20.0},
        },
        "measured": {
            "total_std_px": [round(float(x), 5) for x in total[used].std(0)],
            "render_std_px": [round(float(x), 5) for x in render[used].std(0)],
            "noise_std_px": [round(float(x), 5) for x in noise[used].std(0)],
            "bias_rms_px": [round(float(x), 5) for x in np.sqrt(np.mean(bias[used] ** 2, axis=0))],
            "bias_max_px": round(float(np.abs(bias[used]).max()), 5),
            "bias_closed_form_within_px": float(f"{max(closed):.1e}"),
            "twice_noise_ratio": round(ratio, 3),
            "noise_lag1_correlation": [round(corr(z["noise"][i, k], z["noise"][j, k]), 3) for k in (0, 1)],
            "render_lag1_correlation_by_move": [{"moved_px": [b[0], b[1]], "pairs": b[2], "minor": round(b[3], 3),
                                                 "major": round(b[4], 3)} for b in bins],
            "axes_correlation": {p: round(corr(e[used, 0], e[used, 1]), 3) for p, e in rows},
            "uv_correlation": {p: round(corr(e[used, 0], e[used, 1]), 3)
                               for p, e in (("noise", noise), ("render", render - offset))},
        },
    }
    header = (
        "# What the dot tracker makes of a rendered dot: the model of vservo_cli/sim/centroid_noise.py,\n"
        "# which ProjectedDots draws from at feature level (feature_noise: model). Data, written by\n"
        f"# `{command}`: run it again rather than edit by hand.\n"
        "# σ = s·(r/5 px)^q·cos^(−p) px along each ellipse's minor and major axis (r its semi-major axis\n"
        "# in px, cos its obliquity's), over the ranges of `sample` (beyond them, their ends); the noise\n"
        "# part at level_px (the pixel_noise of 2 grey levels of image noise) and in proportion to it,\n"
        "# the rendering part whatever the noise; length_px the rendering part's correlation length\n"
        "# along the dot's path, offset_px its mean (u, v). `measured` is what the fit printed.\n"
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(header + yaml.safe_dump(data, sort_keys=False, width=110, allow_unicode=True, default_flow_style=None), encoding="utf-8")
    say(f"\nwrote {args.out.relative_to(ROOT) if args.out.is_relative_to(ROOT) else args.out}")


if __name__ == "__main__":
    main(sys.argv[1:])
