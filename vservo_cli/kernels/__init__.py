"""The one dispatch point for the compiled routines: ``kernels.NAME(...)`` runs the compiled kernel
(`compiled.py` over `native/*.c`, built by ``pip install .``) or its NumPy reference (`python.py`),
with one signature; the caller does not know which.

The compiled ones are used when they were built, unless the environment variable
``VSERVO_PURE_PYTHON`` is set to anything but ``0`` or empty; ``use("python")`` or
``use("compiled")`` switches in a running process (the tests run both). Names of `python.py` that
have no compiled twin (the camera's distortion, the pose's cost and Jacobian, the SE(3) algebra)
are the same on both.
"""

import contextlib
import os
from collections.abc import Iterator

from vservo_cli.kernels import python
from vservo_cli.kernels.python import (  # the references; use() below binds the active backend's
    CONVERGED,
    EXHAUSTED,
    NOISE_SIZE,
    RANK_TOL,
    SHAPE_SIZE,
    STALLED,
    STATE_COLUMNS,
    ArmStep,
    Blob,
    Branches,
    Chain,
    ChainRun,
    L_omega,
    Refined,
    Seen,
    Selected,
    WarmPose,
    WarmRun,
    arm_step,
    centroid_mixing,
    centroid_step,
    chain,
    chain_frames,
    chain_jacobian,
    cross,
    damped_least_squares,
    degenerate,
    disc_ellipses,
    distort,
    dls_chain,
    dot_noise,
    head_rates,
    homogeneous,
    housing_normalized,
    housing_rays,
    ik_gantry6,
    ik_rov_arm6,
    ik_select,
    into_limits,
    inverse,
    lm_on_pose,
    log6,
    measure,
    normalize,
    pantilt,
    pose_jacobian,
    pose_parameters_map,
    pose_std,
    pose_warm,
    posit,
    project,
    refine_lm,
    refine_quads,
    reprojection_cost,
    rotation,
    seen,
    seen_of,
    sinc,
    skew,
    thetau,
    warm_run,
)

COMPILED = (
    "arm_step", "damped_least_squares", "degenerate", "dls_chain", "dot_noise", "head_rates", "ik_gantry6", "ik_rov_arm6",
    "ik_select", "inverse", "measure", "normalize", "pantilt", "pose_std", "pose_warm", "posit", "project", "refine_lm",
    "refine_quads", "rotation", "seen", "thetau", "warm_run", "housing_normalized", "housing_rays",
)  # fmt: skip
BACKENDS = ("compiled", "python")
backend = "python"  # which one runs; read it through `active()`, set it through `use()`


def available() -> tuple[str, ...]:
    """The backends this installation has: the compiled one only where the extension was built."""
    try:
        from vservo_cli.kernels import compiled  # noqa: F401
    except ImportError:
        return ("python",)
    return BACKENDS


def use(name: str) -> None:
    """Run every kernel through ``name`` (``compiled`` or ``python``) from now on."""
    global backend
    if name not in available():
        raise ValueError(f"no {name!r} kernels here (have: {', '.join(available())})")
    if name == "compiled":
        from vservo_cli.kernels import compiled as module
    else:
        module = python
    globals().update({n: getattr(module, n) for n in COMPILED})
    backend = name


def compiled_loop():
    """The feature-level loop in one compiled call (`native/loop.c`: `experiment.compiled_loop`'s
    kernel), or None on the NumPy backend: its reference is no NumPy kernel but the per-run loop
    itself (`experiment.loop`), which the parity tests hold it to."""
    if backend != "compiled":
        return None
    from vservo_cli.kernels import compiled

    return compiled.feature_loop


def compiled_centre():
    """The head's centring before a run in one compiled call (`native/loop.c`), or None on the NumPy
    backend (its reference: `experiment.loop.centre_head`)."""
    if backend != "compiled":
        return None
    from vservo_cli.kernels import compiled

    return compiled.feature_centre


def active() -> str:
    """The backend the kernels run on now."""
    return backend


@contextlib.contextmanager
def using(name: str) -> Iterator[None]:
    """Run the kernels through ``name`` inside a ``with`` block, and through the one before after it."""
    before = backend
    use(name)
    try:
        yield
    finally:
        use(before)


use("python" if os.environ.get("VSERVO_PURE_PYTHON", "") not in ("", "0") else available()[0])

__all__ = [
    "BACKENDS",
    "CONVERGED",
    "EXHAUSTED",
    "NOISE_SIZE",
    "RANK_TOL",
    "SHAPE_SIZE",
    "STALLED",
    "STATE_COLUMNS",
    "ArmStep",
    "Blob",
    "Branches",
    "Chain",
    "ChainRun",
    "L_omega",
    "Refined",
    "Seen",
    "Selected",
    "WarmPose",
    "WarmRun",
    "active",
    "arm_step",
    "available",
    "centroid_mixing",
    "centroid_step",
    "chain",
    "chain_frames",
    "chain_jacobian",
    "cross",
    "damped_least_squares",
    "degenerate",
    "disc_ellipses",
    "distort",
    "dls_chain",
    "dot_noise",
    "head_rates",
    "homogeneous",
    "housing_normalized",
    "housing_rays",
    "ik_gantry6",
    "ik_rov_arm6",
    "ik_select",
    "into_limits",
    "inverse",
    "lm_on_pose",
    "log6",
    "measure",
    "normalize",
    "pantilt",
    "pose_jacobian",
    "pose_parameters_map",
    "pose_std",
    "pose_warm",
    "posit",
    "project",
    "refine_lm",
    "refine_quads",
    "reprojection_cost",
    "rotation",
    "seen",
    "seen_of",
    "sinc",
    "skew",
    "thetau",
    "use",
    "using",
    "warm_run",
]
