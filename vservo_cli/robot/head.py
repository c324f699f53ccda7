"""The pan/tilt head and the rig it sits in (section 2.1): pt_M_c at given angles, pt_M_m and e_M_o."""

from dataclasses import dataclass

import numpy as np

from vservo_cli import kernels
from vservo_cli.core.geometry import inverse


@dataclass(frozen=True)
class PanTilt:
    """pt_M_c(pan, tilt) = R(pan_axis, a) · pan_M_tilt · R(tilt_axis, b) · tilt_M_c, where the joint
    angles (a, b) = scale · (pan, tilt) + offset come from the encoders' readings (pan, tilt)."""

    pan_axis: np.ndarray
    tilt_axis: np.ndarray
    pan_M_tilt: np.ndarray
    tilt_M_c: np.ndarray
    offset: tuple[float, float] = (0.0, 0.0)
    scale: tuple[float, float] = (1.0, 1.0)

    def __post_init__(self) -> None:
        for name in ("pan_axis", "tilt_axis", "pan_M_tilt", "tilt_M_c"):  # as the compiled kernel takes them
            object.__setattr__(self, name, np.ascontiguousarray(getattr(self, name), dtype=float))

    def angles(self, pan: float, tilt: float) -> tuple[float, float]:
        """The joint angles of the encoders' readings."""
        return self.scale[0] * pan + self.offset[0], self.scale[1] * tilt + self.offset[1]

    def pt_M_c(self, pan: float, tilt: float) -> np.ndarray:
        # A closed loop asks for the same angles several times an iteration: the last answer is kept
        # (outside the dataclass's fields, so equality and replace() ignore it).
        last = self.__dict__.get("_last")
        if last is not None and last[0] == pan and last[1] == tilt:
            return last[2].copy()
        a, b = self.angles(pan, tilt)
        M = kernels.pantilt(self.pan_axis, a, self.pan_M_tilt, self.tilt_axis, b, self.tilt_M_c)
        object.__setattr__(self, "_last", (pan, tilt, M))
        return M.copy()


@dataclass(frozen=True)
class Rig:
    """The rough extrinsics of section 2.1: pt_M_m and e_M_o hand-measured, the head's model."""

    pt_M_m: np.ndarray
    e_M_o: np.ndarray
    pantilt: PanTilt


def m_M_ec(rig: Rig, pan: float, tilt: float, cc_M_oc: np.ndarray) -> np.ndarray:
    """The end effector in F_m from the pose, eq. (31): m_M_pt · pt_M_cc · cc_M_oc · oc_M_ec."""
    return inverse(rig.pt_M_m) @ rig.pantilt.pt_M_c(pan, tilt) @ cc_M_oc @ inverse(rig.e_M_o)
