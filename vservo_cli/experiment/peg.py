"""How a peg went over its post (section 3.3): the insertion judged truly at every iteration of a
finished loop."""

import math
from dataclasses import dataclass, field

import numpy as np

from vservo_cli.core.geometry import homogeneous, inverse
from vservo_cli.experiment.loop import LoopResult
from vservo_cli.experiment.scenario import Scenario, build
from vservo_cli.robot.model import fk


@dataclass(frozen=True)
class Insertion:
    """How a peg-in-hole run went (section 3.3), measured truly at every iteration, the approach
    included: how deep the peg went over the post, the most of the radial clearance it used around
    it, and the first iteration at which its wall cut the post, if any."""

    depth_mm: float
    required_mm: float  # the depth asked for (scenario peg.depth_mm)
    worst_mm: float  # the most of the radial clearance used while around the post
    clearance_mm: float
    above_mm: float  # how far above the post's top the image was learnt (scenario peg.above_mm)
    collided_at: int | None  # the first iteration whose peg wall cuts the post
    inserted: bool  # the whole depth reached, and no collision
    profile: tuple[np.ndarray, np.ndarray] = field(repr=False, default=())  # `insertion_profile`'s depth, used

    @property
    def status(self) -> str:
        return "inserted" if self.inserted else "collided" if self.collided_at is not None else "not inserted"


def insertion_profile(sc: Scenario, result: LoopResult) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per iteration, measured truly: how far (mm) the peg's rim (the target's origin) is below the
    post's top, along the post's axis; how much of the radial clearance its wall uses there — the
    axis' offset at the rim plus the overlap times the sine of the tilt; and that offset alone. The
    post's axis is the true target's z at the learnt position, its top ``peg.above_mm`` below the
    target's origin there (the image is learnt with the peg held above the post)."""
    setup = build(sc)
    learnt = fk(setup.true.robot, np.array(sc.task.learn_q, dtype=float)) @ setup.true.rig.e_M_o
    post = learnt @ homogeneous(np.eye(3), np.array([0.0, 0.0, -sc.peg.above_mm / 1e3]))
    depth, used, offset = [], [], []
    for m_M_o in result.trajectory:
        p_M_o = inverse(post) @ m_M_o
        d = -1e3 * p_M_o[2, 3]  # the insertion goes along the post's -z
        tilt = math.acos(min(1.0, abs(p_M_o[2, 2])))
        depth.append(d)
        offset.append(1e3 * math.hypot(*p_M_o[:2, 3]))
        used.append(offset[-1] + max(d, 0.0) * math.sin(tilt))
    return np.array(depth), np.array(used), np.array(offset)


def insertion(sc: Scenario, result: LoopResult) -> Insertion:
    """Judge the peg (section 3.3) at every iteration, the approach included. Whenever its rim is
    below the post's top and it is not wholly beside the post (axis offset under the sum of the
    radii), its wall must stay within the clearance (peg radius − post radius); the first iteration
    where it does not is a collision. Inserted: no collision, and the depth asked reached."""
    clearance = sc.peg.peg_radius_mm - sc.peg.post_radius_mm
    depth, used, offset = insertion_profile(sc, result)
    around = (depth > 0) & (offset < sc.peg.peg_radius_mm + sc.peg.post_radius_mm)
    cuts = around & (used > clearance)
    collided_at = int(np.argmax(cuts)) if cuts.any() else None
    deepest = float(depth[around].max()) if around.any() else 0.0
    worst = float(used[around].max()) if around.any() else 0.0
    inserted = collided_at is None and deepest >= sc.peg.depth_mm
    return Insertion(deepest, sc.peg.depth_mm, worst, clearance, sc.peg.above_mm, collided_at, inserted, (depth, used))
